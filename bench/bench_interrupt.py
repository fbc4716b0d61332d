"""How long a stopped sweep takes to exit (prints its figures; not a test).

Starts ``gaitopt sweep`` (the study's 324-point grid, 2 workers) in a session of its own, waits
until its workers are solving (``--when solving``) or its library holds a gait (``--when
stored``; then the sweep also stores the finished segments it holds), sends the signal to the
whole process group as a terminal's Ctrl-C does, and prints the exit status, the seconds from
the signal to the exit, the gaits kept and whether any worker outlived the sweep.

Run: python bench/bench_interrupt.py [--signal INT|TERM] [--when solving|stored] [--no-refine]
"""

import argparse
import contextlib
import os
import signal
import sqlite3
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import psutil


def stored(library: Path) -> int:
    try:
        with contextlib.closing(sqlite3.connect(f"file:{library}?mode=ro", uri=True)) as conn:
            return int(conn.execute("SELECT COUNT(*) FROM gaits").fetchone()[0])
    except sqlite3.Error:
        return 0


def solving(proc: subprocess.Popen) -> bool:
    workers = psutil.Process(proc.pid).children(recursive=True)
    with contextlib.suppress(psutil.Error):
        return len(workers) >= 2 and sum(w.cpu_times().user for w in workers) > 5.0
    return False


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--signal", choices=["INT", "TERM"], default="INT")
    parser.add_argument("--when", choices=["solving", "stored"], default="stored")
    parser.add_argument("--no-refine", action="store_true")
    args = parser.parse_args()
    signum = getattr(signal, f"SIG{args.signal}")
    with tempfile.TemporaryDirectory() as tmp:
        library = Path(tmp) / "gaits.sqlite"
        argv = [sys.executable, "-m", "gaitopt.cli", "sweep", "--workers", "2"]
        argv += ["--library", str(library), "--json"] + (["--no-refine"] if args.no_refine else [])
        start = time.monotonic()
        proc = subprocess.Popen(
            argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True
        )
        ready = (lambda: stored(library) > 0) if args.when == "stored" else (lambda: solving(proc))
        while not ready():
            if proc.poll() is not None:
                sys.exit("the sweep ended before it could be signalled")
            time.sleep(0.5)
        workers = [c.pid for c in psutil.Process(proc.pid).children(recursive=True)]
        before, signalled = stored(library), time.monotonic()
        os.killpg(proc.pid, signum)
        _, err = proc.communicate()
        took = time.monotonic() - signalled
        time.sleep(1.0)
        alive = [p for p in workers if psutil.pid_exists(p)]
        alive = [p for p in alive if psutil.Process(p).status() != psutil.STATUS_ZOMBIE]
        summary = [line for line in err.splitlines() if "interrupted" in line]
        print(f"SIG{args.signal} when {args.when}, after {signalled - start:.1f} s of sweep")
        print(f"  exit status {proc.returncode}, {took:.1f} s after the signal")
        print(f"  gaits stored before {before}, kept {stored(library)}; workers left: {alive}")
        print(f"  {summary[-1] if summary else err.strip()[-300:]}")
        print(f"  load average {os.getloadavg()[0]:.1f} (2 cores)")


if __name__ == "__main__":
    main()

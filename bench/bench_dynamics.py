"""Benchmark of gaitopt's dynamics foundation (prints its figures; not a test).

    python bench/bench_dynamics.py            # generation and evaluation (about half a minute)
    python bench/bench_dynamics.py --build    # also time a fresh build of the compiled module (~3 min)

Figures:

- ``--build``: wall time and peak RSS of building ``gaitopt._pinocchio_casadi`` from this checkout's
  CMakeLists.txt in a fresh temporary build directory, against the running interpreter's
  site-packages (the same headers and libraries ``pip install .`` uses), measured with GNU
  ``/usr/bin/time -v`` (Debian package ``time``). The build is one translation unit, so the peak RSS is
  the compiler's. It takes minutes and most of a core: run it when nothing else heavy runs.
- generation of bolt's and talos's functions (the model functions plus one foot's frame functions):
  cold (empty cache), without cache (``use_cache=False``) and cached (a second ``symbolic_dynamics`` on
  the same cache directory). Target: cached ≤ 50 ms.
- evaluation time per call of M(q) and aba(q, v, tau): numeric Pinocchio (pin.crba / pin.aba on a
  reused Data), the casadi SX Function called from Python, and the same Function compiled to C
  (``gaitopt.model.codegen.compiled``: generated C, ``-O2``, ``casadi.external``), with the compile time.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import time
import timeit
from pathlib import Path

import casadi as ca
import numpy as np
import pinocchio as pin

REPO = Path(__file__).resolve().parents[1]
TIME = "/usr/bin/time"


def per_call(fn, min_time: float = 0.3) -> float:
    """Seconds per call of ``fn()`` (best of 5 runs of a loop lasting about ``min_time`` / 5)."""
    timer = timeit.Timer(fn)
    number, _ = timer.autorange()
    number = max(1, int(number * min_time / 5 / max(timer.timeit(number), 1e-9)))
    return min(timer.repeat(repeat=5, number=number)) / number


def table(headers: list[str], rows: list[list[str]]) -> str:
    widths = [max(len(str(x)) for x in col) for col in zip(headers, *rows, strict=True)]

    def line(cells):
        return "| " + " | ".join(str(c).ljust(w) for c, w in zip(cells, widths, strict=True)) + " |"

    sep = "|" + "|".join("-" * (w + 2) for w in widths) + "|"
    return "\n".join([line(headers), sep, *(line(r) for r in rows)])


def fmt_time(seconds: float) -> str:
    if seconds >= 1:
        return f"{seconds:.2f} s"
    if seconds >= 1e-3:
        return f"{seconds * 1e3:.1f} ms"
    return f"{seconds * 1e6:.1f} µs"


# --- build ---------------------------------------------------------------------------------------


def load_average() -> str:
    one, five, _ = os.getloadavg()
    return f"load average {one:.2f} (1 min), {five:.2f} (5 min) on {os.cpu_count()} cores"


def bench_build() -> None:
    if not Path(TIME).exists():
        sys.exit(f"{TIME} is missing: apt-get install time")
    print(f"before the build: {load_average()}")
    generator = ["-G", "Ninja"] if shutil.which("ninja") else []
    with tempfile.TemporaryDirectory(prefix="gaitopt_build_") as build:
        configure = [
            "cmake",
            "-S",
            str(REPO),
            "-B",
            build,
            *generator,
            "-DCMAKE_BUILD_TYPE=Release",
            f"-DPython_EXECUTABLE={sys.executable}",
        ]
        t0 = time.perf_counter()
        done = subprocess.run(configure, capture_output=True, text=True)
        if done.returncode:
            sys.exit(f"cmake configure failed:\n{done.stdout}\n{done.stderr}")
        configure_s = time.perf_counter() - t0
        log = Path(build) / "time.txt"
        subprocess.run(
            [TIME, "-v", "-o", str(log), "cmake", "--build", build, "-j", "1"],
            check=True,
            stdout=subprocess.DEVNULL,
        )
        report = log.read_text()
        wall = re.search(r"Elapsed \(wall clock\) time.*: (.+)", report).group(1).strip()
        rss_kb = int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", report).group(1))
        user = float(re.search(r"User time \(seconds\): ([\d.]+)", report).group(1))
        so = next(Path(build).glob("_pinocchio_casadi*.so"))
        size_mb = so.stat().st_size / 2**20
    print(f"after the build: {load_average()}\n")
    print(
        table(
            ["build step", "wall", "CPU (user)", "peak RSS", "module size"],
            [
                ["cmake configure", fmt_time(configure_s), "", "", ""],
                [
                    "compile + link (-j1)",
                    wall,
                    f"{user:.1f} s",
                    f"{rss_kb / 2**20:.2f} GiB",
                    f"{size_mb:.1f} MiB",
                ],
            ],
        )
    )
    print()


# --- generation --------------------------------------------------------------------------------------


FEET = {"bolt": "FL_FOOT", "talos": "left_sole_link"}


def load(name: str) -> pin.Model:
    import example_robot_data as erd

    return erd.load(name).model


def generate(model, foot, cache_dir, use_cache=True):
    from gaitopt import symbolic_dynamics

    dyn = symbolic_dynamics(model, cache_dir, use_cache=use_cache)
    dyn.frame_jacobian(foot)  # placement, jacobian and drift of the foot
    return dyn


def bench_generation(models: dict[str, pin.Model]) -> list[list[str]]:
    from gaitopt import load_robot, symbolic_dynamics

    symbolic_dynamics(load_robot("compass").model, use_cache=False)  # import and warm up once
    rows = []
    for name, model in models.items():
        foot = FEET[name]
        with tempfile.TemporaryDirectory(prefix="gaitopt_cache_") as cache:
            t0 = time.perf_counter()
            generate(model, foot, cache)
            cold = time.perf_counter() - t0
            cached = min(
                timeit.repeat(
                    lambda m=model, f=foot, c=cache: generate(m, f, c), number=1, repeat=7
                )
            )
        uncached = min(
            timeit.repeat(
                lambda m=model, f=foot: generate(m, f, None, use_cache=False), number=1, repeat=3
            )
        )
        target = "yes" if cached <= 0.050 else "NO"
        rows.append(
            [
                f"{name} (nv={model.nv})",
                fmt_time(cold),
                fmt_time(uncached),
                fmt_time(cached),
                target,
            ]
        )
    return rows


# --- evaluation ----------------------------------------------------------------------------------


def compile_external(functions: list[ca.Function], workdir: Path) -> tuple[dict, float]:
    """``functions`` through :func:`gaitopt.model.codegen.compiled` (C, -O2); (externals, compile s)."""
    from gaitopt.model.codegen import compiled

    t0 = time.perf_counter()
    out = {f.name(): compiled(f, workdir) for f in functions}
    return out, time.perf_counter() - t0


BATCH = 1000


def time_function(label, pin_call, sx: ca.Function, ext: ca.Function, args) -> list[str]:
    """Per-call times: pinocchio; the casadi Function from Python; the same inside a casadi map of
    ``BATCH`` states (no Python in the loop, as when IPOPT evaluates it), interpreted and compiled."""
    batch = [np.repeat(np.asarray(a)[:, None], BATCH, axis=1) for a in args]
    sx_map, ext_map = sx.map(BATCH), ext.map(BATCH)
    t_pin = per_call(pin_call)
    t_sx, t_ext = per_call(lambda: sx(*args)), per_call(lambda: ext(*args))
    t_sx_map = per_call(lambda: sx_map(*batch)) / BATCH
    t_ext_map = per_call(lambda: ext_map(*batch)) / BATCH
    return [
        label,
        str(sx.n_instructions()),
        fmt_time(t_pin),
        fmt_time(t_sx),
        fmt_time(t_ext),
        fmt_time(t_sx_map),
        fmt_time(t_ext_map),
        f"{t_sx_map / t_ext_map:.1f}x",
    ]


def bench_evaluation(models: dict[str, pin.Model]) -> tuple[list[list[str]], list[list[str]]]:
    from gaitopt import symbolic_dynamics

    rows, compile_rows = [], []
    for name, model in models.items():
        data = model.createData()
        dyn = symbolic_dynamics(model, use_cache=False)
        rng = np.random.default_rng(0)
        pin.seed(0)
        q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
        v, tau = rng.standard_normal(model.nv), rng.standard_normal(model.nv)
        with tempfile.TemporaryDirectory(prefix="gaitopt_codegen_") as tmp:
            compiled, compile_s = compile_external([dyn.mass_matrix, dyn.aba], Path(tmp))
            # what is timed is right
            np.testing.assert_allclose(
                compiled["aba"](q, v, tau).full().ravel(), pin.aba(model, data, q, v, tau), 1e-9
            )
            rows.append(
                [name]
                + time_function(
                    "M(q)",
                    lambda m=model, d=data, x=q: pin.crba(m, d, x),
                    dyn.mass_matrix,
                    compiled["mass_matrix"],
                    [q],
                )
            )
            rows.append(
                [name]
                + time_function(
                    "aba(q, v, tau)",
                    lambda m=model, d=data, x=q, y=v, z=tau: pin.aba(m, d, x, y, z),
                    dyn.aba,
                    compiled["aba"],
                    [q, v, tau],
                )
            )
        compile_rows.append([name, "M + aba", fmt_time(compile_s)])
    return rows, compile_rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--build", action="store_true", help="also time a fresh build of the compiled module"
    )
    args = parser.parse_args()

    print(
        f"python {sys.version.split()[0]}, pinocchio {pin.__version__}, casadi {ca.__version__}, "
        f"{sysconfig.get_platform()}"
    )
    print(load_average() + "\n")
    if args.build:
        bench_build()

    models = {name: load(name) for name in FEET}
    print("Generation (model functions + one foot's frame functions):")
    print(
        table(
            ["model", "cold (empty cache)", "no cache", "cached", "cached ≤ 50 ms"],
            bench_generation(models),
        )
    )
    print()
    rows, compile_rows = bench_evaluation(models)
    print("Evaluation per call (pinocchio: numeric, reused Data; casadi: numpy in, DM out):")
    print(
        table(
            [
                "model",
                "function",
                "SX instr.",
                "pinocchio",
                "SX (Python call)",
                "C -O2 (Python call)",
                f"SX in map({BATCH})",
                f"C -O2 in map({BATCH})",
                "SX / C (map)",
            ],
            rows,
        )
    )
    print()
    print("gcc -O2 compile time of the generated C:")
    print(table(["model", "functions", "compile"], compile_rows))


if __name__ == "__main__":
    main()

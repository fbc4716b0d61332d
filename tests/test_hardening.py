"""The hostile-user cases of issue 9, each as a regression test: bad input is one line and exit
status 2 before any work; nothing hangs; finished work is never lost; no file leaks its contents;
no process outlives its parent."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import sqlite3
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import numpy as np
import psutil
import pytest
from cli_runner import run
from library_fixtures import compass_gait

from gaitopt import inputs
from gaitopt.library.health import check_file, repair
from gaitopt.library.store import Library, LibraryError
from gaitopt.model.robot import RobotError, load_robot


def refused(argv: list[str], *words: str) -> str:
    code, out, err = run(argv)
    assert code == 2, (code, out, err)
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    for word in words:
        assert word in err, err
    return err


# --- models: physical sanity before any solve --------------------------------------------------
@pytest.mark.parametrize(
    ("param", "words"),
    [
        ("leg_mass=-5", ("leg_a", "mass -5", "leg_mass=-5")),
        ("leg_mass=0", ("leg_a", "mass 0")),
        ("leg_length=-1", ("leg_a", "length of -1")),
        ("leg_length=0", ("leg_a", "length of 0")),
    ],
)
def test_unphysical_robot_parameters_are_refused_at_once(param, words, no_solve):
    # `no_solve` fails the test if a solve starts: refused at once means before any solve
    # (a negative mass used to run for over 10 min in DOP853).
    refused(["solve", "--param", param], *words)


def _robot_files(tmp_path: Path, inertial: str, foot_z: float = -1.0, bounds: str = "") -> Path:
    legs = ""
    for side in "ab":
        legs += f"""
  <joint name="hip_{side}" type="revolute"><parent link="hip"/><child link="leg_{side}"/>
    <axis xyz="0 1 0"/><limit lower="-1.5" upper="1.5" effort="50" velocity="10"/></joint>
  <link name="leg_{side}"><inertial><origin xyz="0 0 -0.5"/>{inertial}</inertial></link>
  <joint name="foot_{side}_joint" type="fixed"><parent link="leg_{side}"/>
    <child link="foot_{side}"/><origin xyz="0 0 {foot_z}"/></joint>
  <link name="foot_{side}"/>"""
    (tmp_path / "walker.urdf").write_text(f'<robot name="walker"><link name="hip"/>{legs}</robot>')
    toml = tmp_path / "robot.toml"
    toml.write_text(
        textwrap.dedent(
            """\
            name = "walker"
            urdf = "walker.urdf"
            root_joint = "sagittal-translation"
            feet = ["foot_a", "foot_b"]
            hip_frame = "hip"
            actuated = ["hip_b"]
            [symmetry]
            swap = [["hip_a", "hip_b"]]
            """
        )
        + bounds
    )
    return toml


POINT_MASS = '<mass value="5"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>'


def test_a_sound_urdf_loads_and_unsound_ones_name_the_link(tmp_path):
    assert load_robot(_robot_files(tmp_path, POINT_MASS)).total_mass == pytest.approx(10.0)
    bad = {
        "mass -2 kg": '<mass value="-2"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/>',
        "no rigid body has": '<mass value="2"/><inertia ixx="-1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/>',
        "each moment at most": '<mass value="2"/><inertia ixx="5" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/>',
    }  # fmt: skip
    for words, inertial in bad.items():
        with pytest.raises(RobotError, match=words) as info:
            load_robot(_robot_files(tmp_path, inertial))
        assert "walker.urdf: link 'leg_a'" in str(info.value)


def test_a_foot_at_the_hip_is_a_zero_length_leg(tmp_path):
    with pytest.raises(RobotError, match="foot 'foot_a' is at the hip frame 'hip'"):
        load_robot(_robot_files(tmp_path, POINT_MASS, foot_z=0.0))


def test_robot_files_errors_name_the_file_and_key(tmp_path):
    toml = _robot_files(tmp_path, POINT_MASS, bounds='[bounds]\ntorque = "lots"\n')
    with pytest.raises(RobotError, match=r"robot.toml: bounds.torque must be a number, got 'lots'"):
        load_robot(toml)
    (tmp_path / "walker.urdf").write_bytes(np.random.default_rng(0).bytes(300))
    toml.write_text(toml.read_text().replace('torque = "lots"', "torque = 5"))
    with pytest.raises(RobotError, match=r"walker.urdf"):
        load_robot(toml)


def test_verification_has_a_time_budget(monkeypatch):
    """Past its budget a verification is a failed report, never a hang."""
    from gaitopt.results.verify import verify_gait

    monkeypatch.setenv("GAITOPT_VERIFY_SECONDS", "0")
    gait = compass_gait()
    report = verify_gait(gait, load_robot("compass"))
    assert report["max_state_error"] == np.inf
    assert "time budget" in report["failure"]


# --- options ------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["sweep", "--scheme", "foo"], ("--scheme", "foo", "lgr")),
        (["solve", "--torque-limit", "-5"], ("--torque-limit", "> 0")),
        (["sweep", "--torque-limit", "-5"], ("--torque-limit", "> 0")),
        (["solve", "--degree", "40"], ("--degree", "1 to 9")),
        (["solve", "--intervals", "0"], ("--intervals",)),
        (["sweep", "--workers", "0"], ("--workers",)),
        (["sweep", "--schedule", "parallel"], ("--schedule", "'parallel'", "serial, segments")),
        (["solve", "--friction", "-1"], ("--friction",)),
        (["solve", "--tolerance", "0"], ("--tolerance",)),
        (["solve", "--tolerance", "-1"], ("--tolerance",)),
        (["solve", "--step-length", "abc"], ("--step-length", "'abc'")),
        (["sweep", "--step-length", "abc"], ("--step-length", "'abc'")),
        (["solve", "--step-time", "0.2", "3.0"], ("--step-time", "MIN,MAX")),
        (["studio", "--port", "99999"], ("--port", "0 to 65535")),
        (["solve", "--param", "leg_mass"], ("--param", "NAME=VALUE")),
    ],
)
def test_bad_options_are_one_line_naming_the_option(argv, words, no_solve):
    refused(argv, *words)


def test_one_step_time_syntax_for_solve_and_sweep(no_solve, tmp_path):
    assert run(["solve", "--step-time", "0.2,3.0"])[0] == "solve"
    lib = str(tmp_path / "l.sqlite")
    assert run(["sweep", "--step-time", "0.2,3.0", "--step-length", "0.5", "--library", lib])[
        0
    ] == ("solve")


def test_tolerances_are_finite_and_positive():
    assert inputs.tolerance(1e-4) == 1e-4
    for bad in (0, -1, float("nan"), float("inf"), "x", True, None):
        with pytest.raises(inputs.InputError, match="tolerance"):
            inputs.tolerance(bad)


def test_outputs_are_checked_before_the_solve(tmp_path, no_solve):
    refused(["solve", "--out", str(tmp_path / "missing" / "run")], "does not exist")
    refused(["solve", "--out", str(tmp_path)], "is a directory")
    refused(["solve", "--png", str(tmp_path / "missing" / "f.png")], "--png")
    assert list(tmp_path.iterdir()) == []


def test_out_says_which_file_it_wrote(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = run(["solve", "--out", "myrun"])
    assert code == 0, err
    assert (tmp_path / "myrun.npz").is_file() and not (tmp_path / "myrun").exists()
    assert "saved             myrun.npz" in out


def test_show_refuses_foreign_and_damaged_gait_files(tmp_path):
    gait = compass_gait()
    good = gait.save(tmp_path / "good.npz")
    with np.load(good) as data:
        arrays = dict(data)
    meta = json.loads(str(arrays["meta"]))
    no_spec = {
        **arrays,
        "meta": np.array(json.dumps({k: v for k, v in meta.items() if k != "spec"})),
    }
    np.savez(tmp_path / "no_spec.npz", **no_spec)
    np.savez(tmp_path / "short.npz", **{**arrays, "q": arrays["q"][:3]})
    (tmp_path / "garbage.npz").write_bytes(b"\x93NUMPY garbage" + bytes(range(256)))
    for name, words in {
        "no_spec.npz": ("meta lacks spec",),
        "short.npz": ("q has shape (3, 4)",),
        "garbage.npz": ("not a gaitopt gait file",),
    }.items():
        err = refused(["show", str(tmp_path / name), "--no-browser"], *words)
        assert "allow_pickle" not in err


def test_a_gait_file_that_does_not_fit_its_robot_is_one_line_naming_the_file(tmp_path):
    """On main: a raw Pinocchio C++ message (wrong q columns) and a SciPy one naming no file
    (NaN in q)."""
    with np.load(compass_gait().save(tmp_path / "good.npz")) as data:
        arrays = dict(data)
    q = arrays["q"].copy()
    q[5, 2] = np.nan
    np.savez(tmp_path / "columns.npz", **{**arrays, "q": arrays["q"][:, :3]})
    np.savez(tmp_path / "nan.npz", **{**arrays, "q": q})
    out = str(tmp_path / "view.html")
    refused(["show", str(tmp_path / "columns.npz"), "--html", out], "columns.npz", "q has 3")
    refused(["show", str(tmp_path / "nan.npz"), "--html", out], "nan.npz", "non-finite", "5")
    assert not (tmp_path / "view.html").exists()


def test_output_into_a_closed_pipe_ends_quietly():
    """`gaitopt robots | head -c 0`: on main 'error: [Errno 32] Broken pipe'."""
    proc = _gaitopt("robots")
    proc.stdout.close()  # the reader is gone before the first line is written
    err = proc.stderr.read()
    proc.wait(timeout=HANG)
    assert err == "" and proc.returncode == 141


# --- libraries ------------------------------------------------------------------------------------
def _library(path: Path, n: int = 6) -> Path:
    robot = load_robot("compass")
    with Library(path, create=True) as library:
        for k in range(n):
            library.add(compass_gait(step_length=0.3 + 0.05 * k), robot)
    return path


def test_an_unwritable_library_fails_before_any_solve(tmp_path):
    library = Library(_library(tmp_path / "l.sqlite", 1))
    library._connection().execute("PRAGMA query_only = ON")  # SQLite refuses every write
    with pytest.raises(LibraryError, match="not writable .*readonly"):
        library.check_writable()
    library.close()


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes read-only files")
def test_a_read_only_library_file_fails_the_sweep_at_once(tmp_path, no_solve):
    path = _library(tmp_path / "l.sqlite", 1)
    path.chmod(0o444)
    refused(["sweep", "--library", str(path), "--step-length", "0.5"], "is read-only")


def test_a_library_in_a_missing_directory_fails_the_sweep_at_once(tmp_path, no_solve):
    refused(["sweep", "--library", str(tmp_path / "no" / "l.sqlite")], "no directory")
    assert list(tmp_path.iterdir()) == []


def test_a_storage_error_costs_only_its_own_gait(tmp_path, monkeypatch):
    """A disk that fills while the sweep stores point 0.4: the other points are kept, the
    sweep says how many were lost, and exits 1."""
    add = Library.add

    def add_or_fail(self, gait, *args, **kwargs):
        if abs(gait.spec.step_length - 0.4) < 1e-9:
            raise sqlite3.OperationalError("database or disk is full")
        return add(self, gait, *args, **kwargs)

    monkeypatch.setattr(Library, "add", add_or_fail)
    lib = tmp_path / "l.sqlite"
    argv = ["sweep", "--executor", "serial", "--step-length", "0.3,0.4,0.5", "--cost", "effort"]
    code, out, err = run([*argv, "--library", str(lib), "--json"])
    assert code == 1, err
    assert "could not be stored (OperationalError: database or disk is full)" in err
    monkeypatch.setattr(Library, "add", add)
    with Library(lib) as library:
        steps = sorted({round(e.spec.step_length, 3) for e in library.query()})
    assert steps == [0.3, 0.5]


def _damage(path: Path) -> None:
    """Overwrite pages in the middle of the file (not the header or schema page)."""
    data = bytearray(path.read_bytes())
    page = 4096
    middle = len(data) // page // 2
    data[middle * page : (middle + 2) * page] = np.random.default_rng(1).bytes(2 * page)
    path.write_bytes(bytes(data))


def test_a_damaged_library_is_reported_and_salvaged(tmp_path):
    path = _library(tmp_path / "l.sqlite", 8)
    with Library(path) as library:
        assert library.check() == []
    _damage(path)
    problems = check_file(path)
    assert problems and all(isinstance(p, str) for p in problems)
    code, out, err = run(["library", "check", str(path)])
    assert code == 1 and "problem(s)" in out and "Traceback" not in err
    copied, lost = repair(path, tmp_path / "saved.sqlite")
    assert copied >= 1 and copied + len(lost) >= 1
    assert check_file(tmp_path / "saved.sqlite") == []
    with Library(tmp_path / "saved.sqlite") as saved:
        assert len(saved) == copied
        for entry in saved.query():
            assert entry.gait().q.shape[1] == 4  # every salvaged gait is whole
    code, out, err = run(["library", "repair", str(path), "--out", str(tmp_path / "again.sqlite")])
    assert code == 0 and f"copied {copied} readable gaits" in out, err


# --- the studio -----------------------------------------------------------------------------------
@pytest.fixture
def studio(tmp_path):
    from viz.studio import make_server

    _library(tmp_path / "gaits.sqlite", 1)
    server = make_server("127.0.0.1", 0, library_dirs=[tmp_path])
    server.quiet = True
    server.start()
    yield server
    server.close()


def _call(server, method: str, path: str, body=None):
    import http.client

    conn = http.client.HTTPConnection(*server.server_address[:2], timeout=10)
    headers = {"Content-Type": "application/json"} if body is not None else {}
    conn.request(method, path, None if body is None else json.dumps(body), headers)
    response = conn.getresponse()
    out = response.status, response.getheader("Content-Type"), response.read()
    conn.close()
    return out


def test_studio_never_echoes_files_or_reveals_paths_outside_its_directories(studio):
    answers = {}
    for path in ("/etc/passwd", "/etc/no-such-file", "../../../etc/passwd"):
        status, _, body = _call(studio, "POST", "/api/library/open", {"path": path})
        assert status == 403 and b"root:" not in body
        answers[path] = json.loads(body)["error"]
    assert len(set(answers.values())) == 1  # the same answer whether the file exists or not


def test_studio_options_and_huge_ids_are_json_answers(studio, tmp_path):
    status, _, body = _call(studio, "OPTIONS", "/api/solve")
    assert status == 204 and body == b""
    status, ctype, body = _call(studio, "BREW", "/")
    assert status == 501 and ctype == "application/json"
    library = str(tmp_path / "gaits.sqlite")
    status, _, body = _call(studio, "POST", "/api/library/gait", {"path": library, "id": 10**23})
    assert status == 404 and "no gait with id" in json.loads(body)["error"]


# --- processes --------------------------------------------------------------------------------
def _wait_gone(pids: list[int], seconds: float = 10.0) -> list[int]:
    deadline = time.monotonic() + seconds
    alive = pids
    while alive and time.monotonic() < deadline:
        alive = [
            p for p in alive if psutil.pid_exists(p) and psutil.Process(p).status() != "zombie"
        ]
        time.sleep(0.2)
    return alive


def _gaitopt(*argv: str, **kwargs) -> subprocess.Popen:
    # Not from the checkout: `python -m` would import its source tree, which has no compiled
    # module; the installed gaitopt is what a user runs.
    kwargs.setdefault("cwd", tempfile.gettempdir())
    kwargs.setdefault("stdout", subprocess.PIPE)
    kwargs.setdefault("stderr", subprocess.PIPE)
    return subprocess.Popen([sys.executable, "-m", "gaitopt.cli", *argv], text=True, **kwargs)


def test_show_listens_on_loopback_and_its_server_dies_with_it(tmp_path):
    path = compass_gait().save(tmp_path / "g.npz")
    proc = _gaitopt("show", str(path), "--no-browser")
    try:
        assert "http://127.0.0.1:" in proc.stdout.readline() + proc.stdout.readline()
        servers = psutil.Process(proc.pid).children()
        assert servers
        listening = [c for s in servers for c in s.net_connections("inet") if c.status == "LISTEN"]
        assert listening and {c.laddr.ip for c in listening} == {"127.0.0.1"}
    finally:
        proc.kill()  # kill -9: no clean-up code runs in the parent
        proc.wait()
    assert _wait_gone([s.pid for s in servers]) == []


def _sweep(tmp_path: Path, *extra: str, **kwargs) -> subprocess.Popen:
    """The study grid's sweep, its output to files: a pipe nobody reads while the test waits
    fills (64 kB) and blocks the workers that write to it (a CI run hung so)."""
    lib = str(tmp_path / "l.sqlite")
    out, err = (open(tmp_path / f"sweep.{name}", "w") for name in ("out", "err"))  # noqa: SIM115
    proc = _gaitopt(
        "sweep", "--workers", "2", "--step-length", "0.1:0.9:0.01", "--library", lib, "--json",
        *extra, stdout=out, stderr=err, **kwargs,
    )  # fmt: skip
    out.close()  # the child has its own descriptors
    err.close()
    proc.output_files = (Path(out.name), Path(err.name))
    return proc


#: Seconds after which a process that should have ended is taken to hang: a guard against a
#: test waiting for ever, not a speed target (those are in bench/).
HANG = 300.0
#: Seconds a sweep may take to store its first gait (on a loaded 2-core machine: minutes).
FIRST_GAIT = 1800.0


def _workers(proc: subprocess.Popen, seconds: float = HANG) -> list[int]:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        children = psutil.Process(proc.pid).children(recursive=True)
        if len(children) >= 2:
            return [c.pid for c in children]
        time.sleep(0.2)
    raise AssertionError("the sweep started no workers")


def _solving(proc: subprocess.Popen, seconds: float = HANG) -> list[int]:
    """The sweep's workers, once they have spent a few seconds of CPU (they are solving)."""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        workers = [psutil.Process(p) for p in _workers(proc)]
        with contextlib.suppress(psutil.Error):
            if sum(w.cpu_times().user for w in workers) > 5.0:
                return [w.pid for w in workers]
        time.sleep(0.5)
    raise AssertionError("the sweep's workers never solved")


def _stored(library: Path) -> int:
    """Gaits in the library now (0 while it does not exist yet), read without writing."""
    try:
        with contextlib.closing(
            sqlite3.connect(f"file:{library}?mode=ro", uri=True, timeout=5)
        ) as conn:
            return int(conn.execute("SELECT COUNT(*) FROM gaits").fetchone()[0])
    except sqlite3.Error:
        return 0


def _first_gait(proc: subprocess.Popen, library: Path) -> int:
    deadline = time.monotonic() + FIRST_GAIT
    while time.monotonic() < deadline:
        assert proc.poll() is None, "the sweep ended before it could be interrupted"
        if n := _stored(library):
            return n
        time.sleep(0.5)
    raise AssertionError("the sweep stored no gait")


@pytest.mark.slow
def test_sweep_workers_die_with_a_killed_sweep(tmp_path):
    proc = _sweep(tmp_path)
    workers = _workers(proc)
    proc.kill()
    proc.wait()
    assert _wait_gone(workers) == []


def _interrupted(proc: subprocess.Popen, signum: int, workers: list[int]) -> str:
    """Signal the sweep's whole process group (what a terminal's Ctrl-C does) and check how it
    ends: 128 + the signal, the summary of what was kept, no worker left."""
    os.killpg(proc.pid, signum)
    proc.wait(timeout=HANG)
    err = proc.output_files[1].read_text()
    assert proc.returncode == 128 + signum, err
    assert "interrupted; kept" in err and "run the same command again to resume" in err
    assert "Traceback" not in err
    assert _wait_gone(workers) == []
    return err


@pytest.mark.slow
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_to_the_process_group_ends_a_sweep_keeping_what_it_stored(tmp_path, signum):
    library = tmp_path / "l.sqlite"
    proc = _sweep(tmp_path, "--no-refine", start_new_session=True)
    before = _first_gait(proc, library)
    workers = [c.pid for c in psutil.Process(proc.pid).children(recursive=True)]
    err = _interrupted(proc, signum, workers)
    kept = int(err.split("interrupted; kept ")[1].split()[0])
    assert kept == _stored(library) >= before  # nothing stored is lost, the summary is true
    assert check_file(library) == []


@pytest.mark.slow
def test_sigterm_ends_a_sweep_whose_workers_are_solving(tmp_path):
    """What `timeout` and systemd send: on main the sweep printed "interrupted" and went on until
    its workers were killed (~50 s), since they inherited the handler meant for the sweep."""
    proc = _sweep(tmp_path, start_new_session=True)
    workers = _solving(proc)
    _interrupted(proc, signal.SIGTERM, workers)
    assert check_file(tmp_path / "l.sqlite") == []


@pytest.mark.slow
def test_sigterm_ends_the_study_server_keeping_its_answers(tmp_path):
    import http.client

    from study_fixtures import make_study

    from gaitopt.study.responses import ResponseStore

    study_dir = make_study(tmp_path)[0]
    proc = _gaitopt("study", "serve", str(study_dir), "--port", "0", start_new_session=True)
    try:
        url = proc.stdout.readline().split()[2]
        host, port = url.removeprefix("http://").rstrip("/").split(":")
        conn = http.client.HTTPConnection(host, int(port), timeout=HANG)
        conn.request("POST", "/api/participants", b"{}", {"Content-Type": "application/json"})
        pid = json.loads(conn.getresponse().read())["participant"]
        conn.close()
        os.killpg(proc.pid, signal.SIGTERM)
        proc.communicate(timeout=HANG)
    finally:
        proc.kill()
    assert proc.returncode == 0
    with ResponseStore(study_dir / "responses.sqlite") as store:
        assert [p["id"] for p in store.participants()] == [pid]


def test_an_unreachable_dask_scheduler_is_a_one_line_error(tmp_path, monkeypatch):
    from gaitopt.sweeps import executors as sweep

    monkeypatch.setattr(sweep, "DASK_CONNECT_SECONDS", 2.0)
    lib = str(tmp_path / "l.sqlite")
    argv = ["sweep", "--executor", "dask", "--scheduler", "tcp://127.0.0.1:1", "--library", lib]
    refused([*argv, "--step-length", "0.5", "--cost", "effort"], "--scheduler", "no Dask")


# --- views ------------------------------------------------------------------------------------
def test_five_link_snapshot_colours_stance_and_swing_legs_like_the_compass():
    from viz import snapshot_figure

    def colours(robot_name: str, legs: dict[str, str]) -> dict[str, tuple]:
        robot = load_robot(robot_name)
        gait = compass_gait() if robot_name == "compass" else _five_link_gait(robot)
        fig = snapshot_figure(gait, robot, n=3)
        lines = {line.get_gid(): line.get_color() for line in fig.axes[0].lines}
        return {role: tuple(lines[f"link:{link}:0"]) for role, link in legs.items()}

    compass = colours("compass", {"stance": "leg_a", "swing": "leg_b"})
    five = colours("five_link", {"stance": "shank_a", "swing": "shank_b"})
    assert compass == five
    assert compass["stance"] != compass["swing"]
    assert all(np.ptp(c) > 0.3 for c in compass.values())  # colours, not greys


def _five_link_gait(robot):
    from gaitopt.results.gait import Gait, GaitSpec

    times = np.linspace(0, 0.6, 5)
    q = np.zeros((5, robot.nq))
    q[:, robot.index("base_z")] = 0.9
    zeros = np.zeros((5, robot.nv))
    return Gait(
        spec=GaitSpec(robot="five_link"),
        times=times,
        q=q,
        v=zeros,
        a=zeros,
        u=np.zeros((5, robot.nu)),
        lam=np.zeros((5, 2)),
        v_plus=np.zeros(robot.nv),
        impulse=np.zeros(2),
        success=True,
        status="synthetic",
        cost=0.0,
        iterations=0,
        solve_seconds=0.0,
        coordinate_names=robot.coordinate_names,
    )


def test_a_solve_has_a_time_budget():
    """IPOPT stops at its wall-clock budget and the gait says so (a result, not a hang)."""
    from gaitopt.problem.formulation import GaitProblem
    from gaitopt.solving.solver import IPOPT_DEFAULTS, GaitSolver

    assert IPOPT_DEFAULTS["ipopt.max_wall_time"] > 0
    gait = GaitSolver(GaitProblem("compass"), {"ipopt.max_wall_time": 1e-4}).solve(0.5)
    assert not gait.success and gait.status == "Maximum_WallTime_Exceeded"


def test_figure_names_are_checked_before_the_work(tmp_path, no_solve):
    refused(["solve", "--png", str(tmp_path / "f.jpeg")], "--png", ".png, .svg")
    lib = str(tmp_path / "l.sqlite")
    refused(["sweep", "--heat-map", str(tmp_path / "m.xyz"), "--library", lib], "--heat-map")
    assert list(tmp_path.iterdir()) == []

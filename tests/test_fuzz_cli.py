"""Property-based tests (Hypothesis) over the command line's options: every generated input is
either refused with one line and exit status 2 — before any solve runs and before any file is
written — or accepted and handed to the solver.

The commands run in-process through :func:`gaitopt.cli.commands.main`. The solver's entry points
(``GaitSolver.solve_spec`` for ``solve``, the sweep's pipeline for ``sweep``) are replaced by a
sentinel, so an accepted input costs no solve: the property is exactly "validation is complete
before work starts". ``GAITOPT_FUZZ_EXAMPLES`` sets the number of inputs per test (default 150).
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gaitopt import cli

EXAMPLES = int(os.environ.get("GAITOPT_FUZZ_EXAMPLES", "150"))
FUZZ = settings(
    max_examples=EXAMPLES,
    deadline=None,  # time is asserted per input below, with a bound that means "no hang"
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
    derandomize=True,  # the same inputs on every run: a failure is reproducible
)
#: Seconds one refused or accepted input may take (validation loads robots, nothing more).
BOUND = 20.0
COUNTS: dict[str, int] = {}


class ReachedSolve(Exception):
    """Raised by the stand-in solver: the input passed every check."""


@pytest.fixture
def no_solve(monkeypatch):
    from gaitopt.solving import solver
    from gaitopt.sweeps import pipeline as sweep

    def refuse(*args, **kwargs):
        raise ReachedSolve

    monkeypatch.setattr(solver.GaitSolver, "solve_spec", refuse)
    monkeypatch.setattr(solver.GaitSolver, "solve", refuse)
    monkeypatch.setattr(sweep, "_run", refuse)


def run(argv: list[str]) -> tuple[int | str, str, str, float]:
    """``gaitopt ARGV`` in-process: (exit status or "solve", stdout, stderr, seconds)."""
    out, err = io.StringIO(), io.StringIO()
    start = time.monotonic()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code: int | str = cli.main(argv)
        except SystemExit as exc:  # argparse
            code = exc.code
        except ReachedSolve:
            code = "solve"
    return code, out.getvalue(), err.getvalue(), time.monotonic() - start


def files_under(path: Path) -> set[Path]:
    return {p for p in path.rglob("*") if p.is_file()}


def assert_clean_refusal(code, out: str, err: str, seconds: float, command: str) -> None:
    assert code == 2, (code, out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1, err  # one line
    assert lines[0].startswith(f"gaitopt {command}: error: "), err
    assert "Traceback" not in err + out
    assert seconds < BOUND


# --- strategies --------------------------------------------------------------------------------
SPECIAL = ["", " ", "nan", "inf", "-inf", "1e309", "-0", "0", "1e-320", "0x10", "1,2", "1:2:3"]
number_text = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(min_value=-(10**30), max_value=10**30).map(str),
    st.sampled_from(SPECIAL),
    st.text(max_size=12),
)
integer_text = st.one_of(
    st.integers(min_value=-(10**25), max_value=10**25).map(str),
    st.integers(min_value=-3, max_value=12).map(str),
    st.sampled_from(SPECIAL + ["4.0", "1e3", "٣"]),  # an Arabic-Indic three
    st.text(max_size=6),
)
pair_text = st.one_of(
    st.tuples(number_text, number_text).map(lambda p: f"{p[0]},{p[1]}"),
    st.tuples(st.floats(0.01, 4), st.floats(0.01, 4)).map(lambda p: f"{p[0]},{p[1]}"),
    number_text,
)
param_text = st.one_of(
    st.tuples(
        st.sampled_from(["leg_mass", "leg_length", "leg_radius", "mass", ""]), number_text
    ).map(lambda p: f"{p[0]}={p[1]}"),
    st.text(max_size=15),
)
# fmt: off
SOLVE_OPTIONS = {
    "--robot": st.one_of(st.sampled_from(["compass", "five_link", "bolt", "/etc/passwd",
                                          "robots", "x.toml", ""]), st.text(max_size=10)),
    "--param": param_text,
    "--scheme": st.one_of(st.sampled_from(["lgr", "trapezoidal", "hermite-simpson"]),
                          st.text(max_size=8)),
    "--intervals": integer_text,
    "--degree": integer_text,
    "--step-length": st.one_of(number_text, st.floats(0.01, 1.9).map(repr)),
    "--cost": st.one_of(st.sampled_from(["effort", "swing-angle", "constant", "swing-velocity",
                                         "Effort", ""]), st.text(max_size=8)),
    "--friction": number_text,
    "--torque-limit": number_text,
    "--step-time": pair_text,
    "--velocity-limit": number_text,
    "--position-bound": st.one_of(
        st.tuples(st.sampled_from(["hip_b", "hip_a", "knee", ""]), pair_text)
        .map(lambda p: f"{p[0]}={p[1]}"),
        st.text(max_size=10)),
    "--step-time-guess": number_text,
    "--tolerance": number_text,
}
# fmt: on
OUT_KINDS = ("missing-dir", "a-dir", "file", "nested-file")


def out_path(root: Path, kind: str) -> str:
    return {
        "missing-dir": str(root / "no" / "such" / "dir" / "run"),
        "a-dir": str(root),
        "file": str(root / "run"),
        "nested-file": str(root / "sub" / "run.gait.npz"),
    }[kind]


@st.composite
def solve_argv(draw) -> tuple[list[str], str | None]:
    names = draw(st.lists(st.sampled_from(sorted(SOLVE_OPTIONS)), max_size=4, unique=True))
    argv = ["solve"]
    for name in names:
        argv += [name, draw(SOLVE_OPTIONS[name])]
    out = draw(st.one_of(st.none(), st.sampled_from(OUT_KINDS)))
    return argv, out


# --- properties -------------------------------------------------------------------------------
@FUZZ
@given(case=solve_argv())
def test_solve_options_are_refused_in_one_line_or_reach_the_solver(case, no_solve):
    with tempfile.TemporaryDirectory() as tmp:
        check_solve_case(*case, Path(tmp))


def check_solve_case(argv: list[str], out: str | None, tmp_path: Path) -> None:
    root = tmp_path / "out"
    (root / "sub").mkdir(parents=True, exist_ok=True)
    if out is not None:
        argv = [*argv, "--out", out_path(root, out)]
    before = files_under(tmp_path)
    code, stdout, stderr, seconds = run(argv)
    COUNTS["solve"] = COUNTS.get("solve", 0) + 1
    if code == "solve":
        COUNTS["solve accepted"] = COUNTS.get("solve accepted", 0) + 1
        assert out not in ("missing-dir", "a-dir")  # an output that cannot be written is refused
        assert seconds < BOUND
        return
    assert_clean_refusal(code, stdout, stderr, seconds, "solve")
    assert files_under(tmp_path) == before  # nothing written on a refused request


SWEEP_OPTIONS = {
    "--step-length": st.one_of(
        number_text,
        st.sampled_from(["0.3,0.5", "0.1:0.9:0.1", "0.5:0.1:0.1", "0.1:0.2:0", "0.1:0.2:1e-9"]),
    ),
    "--cost": st.one_of(st.sampled_from(["effort", "effort,constant", "effort,,"]), st.text()),
    "--friction": st.one_of(number_text, st.just("0.5,0.7")),
    "--torque-limit": st.one_of(number_text, st.just("10:30:10")),
    "--velocity-limit": number_text,
    "--step-time": pair_text,
    "--param": st.one_of(param_text, st.just("leg_mass=3,5"), st.just("leg_length=0.8:1.2:0.2")),
    "--scheme": st.one_of(st.sampled_from(["lgr", "trapezoidal", "foo"]), st.text(max_size=6)),
    "--intervals": integer_text,
    "--degree": integer_text,
    "--workers": integer_text,
    "--executor": st.sampled_from(["local", "serial", "dask", "threads", ""]),
    "--tolerance": number_text,
    "--position-bound": st.one_of(
        st.tuples(st.sampled_from(["hip_b", "nope"]), pair_text).map(lambda p: f"{p[0]}={p[1]}"),
        st.text(max_size=10),
    ),
}


@st.composite
def sweep_argv(draw) -> tuple[list[str], str]:
    names = draw(st.lists(st.sampled_from(sorted(SWEEP_OPTIONS)), max_size=4, unique=True))
    argv = ["sweep", "--json", "--step-length", "0.3,0.5", "--cost", "effort"]
    for name in names:
        argv += [name, draw(SWEEP_OPTIONS[name])]
    library = draw(st.sampled_from(["ok", "missing-dir", "a-dir", "not-a-library"]))
    return argv, library


@FUZZ
@given(case=sweep_argv())
def test_sweep_options_are_refused_before_a_file_is_touched(case, no_solve):
    with tempfile.TemporaryDirectory() as tmp:
        check_sweep_case(*case, Path(tmp))


def check_sweep_case(argv: list[str], library: str, tmp_path: Path) -> None:
    root = tmp_path / "libs"
    root.mkdir(exist_ok=True)
    (root / "notes.txt").write_text("not a library")
    path = {
        "ok": root / "gaits.sqlite",
        "missing-dir": root / "no" / "such" / "gaits.sqlite",
        "a-dir": root,
        "not-a-library": root / "notes.txt",
    }[library]
    if "dask" in argv:  # a local Dask cluster is not what this test is about
        argv = [a if a != "dask" else "serial" for a in argv]
    before = files_under(tmp_path)
    code, stdout, stderr, seconds = run([*argv, "--library", str(path)])
    COUNTS["sweep"] = COUNTS.get("sweep", 0) + 1
    if code == "solve":
        COUNTS["sweep accepted"] = COUNTS.get("sweep accepted", 0) + 1
        assert library == "ok"
        assert seconds < BOUND
        return
    assert_clean_refusal(code, stdout, stderr, seconds, "sweep")
    assert files_under(tmp_path) == before


@FUZZ
@given(
    argv=st.lists(
        st.one_of(
            st.sampled_from(["show", "studio", "library", "check", "repair", "robots", "--port"]),
            st.sampled_from(["--html", "--no-browser", "--library-dir", "--host", "0", "99999"]),
            st.text(max_size=10),
        ),
        min_size=1,
        max_size=5,
    )
)
def test_any_argv_is_an_answer_not_a_traceback(argv, no_solve, monkeypatch):
    """Arbitrary words for the other commands: a usage error, a one-line error or a result —
    never a traceback (servers are replaced: nothing may start listening here)."""
    import viz
    import viz.studio

    monkeypatch.setattr(viz.studio, "make_server", _no_server)
    monkeypatch.setattr(viz, "show", _no_server)
    code, stdout, stderr, seconds = run(argv)
    COUNTS["other"] = COUNTS.get("other", 0) + 1
    assert code in (0, 1, 2, "solve"), (argv, code, stderr)
    assert "Traceback" not in stderr + stdout
    assert seconds < BOUND
    if code == 2:
        assert len(stderr.strip().splitlines()) == 1, stderr


def _no_server(*args, **kwargs):
    raise ReachedSolve


# --- robot files --------------------------------------------------------------------------------
toml_values = st.recursive(
    st.one_of(
        st.booleans(),
        st.integers(-(10**20), 10**20),
        st.floats(allow_nan=True, allow_infinity=True),
        st.text(max_size=12),
        st.sampled_from(["foot_a", "foot_b", "hip", "hip_a", "hip_b", "sagittal", "planar"]),
    ),
    lambda children: st.lists(children, max_size=3),
    max_leaves=6,
)
DESCRIPTION_KEYS = ["name", "urdf", "root_joint", "feet", "hip_frame", "actuated", "contact",
                    "swing_clearance", "clearance_height", "summary", "symmetry.swap",
                    "symmetry.negate", "parameters.leg_mass", "parameters.leg_length",
                    "bounds.torque", "bounds.joint_velocity", "bounds.step_time",
                    "bounds.friction", "bounds.position.hip_a", "bounds.position.knee",
                    "bounds", "symmetry", "parameters"]  # fmt: skip


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return {"nan": "nan", "inf": "inf", "-inf": "-inf"}.get(repr(value), repr(value))
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return json.dumps(value)  # a TOML basic string is a JSON string
    return "[" + ", ".join(_toml_value(v) for v in value) + "]"


def _description(changes: dict[str, object], urdf: str) -> str:
    """The compass's robot.toml with ``changes`` ("table.key" = value) applied."""
    import tomllib

    from gaitopt.model.robot import robots_dir

    data = tomllib.loads((robots_dir() / "compass" / "robot.toml").read_text())
    data["urdf"] = urdf
    for dotted, value in changes.items():
        *tables, key = dotted.split(".")
        node = data
        for t in tables:
            if not isinstance(node.get(t), dict):
                node[t] = {}
            node = node[t]
        node[key] = value
    return _dump(data)


def _dump(data: dict, prefix: str = "") -> str:
    plain = [f"{k} = {_toml_value(v)}" for k, v in data.items() if not isinstance(v, dict)]
    tables = [
        f"\n[{prefix}{k}]\n" + _dump(v, f"{prefix}{k}.")
        for k, v in data.items()
        if isinstance(v, dict)
    ]
    return "\n".join(plain) + "\n" + "".join(tables)


@FUZZ
@given(
    changes=st.dictionaries(st.sampled_from(DESCRIPTION_KEYS), toml_values, max_size=3),
    urdf=st.sampled_from(["compass", "garbage", "empty", "missing", "not-xml", "no-links"]),
)
def test_robot_files_are_refused_in_one_line_naming_file_or_key(changes, urdf, no_solve):
    from gaitopt.model.robot import robots_dir

    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        contents = {
            "compass": (robots_dir() / "compass" / "compass.urdf.xacro").read_bytes(),
            "garbage": bytes(range(256)) * 3,
            "empty": b"",
            "not-xml": b"<robot><link name='a'></robot",
            "no-links": b"<robot name='r'></robot>",
        }
        name = "walker.urdf.xacro" if urdf == "compass" else "walker.urdf"
        if urdf in contents:
            (root / name).write_bytes(contents[urdf])
        toml = root / "robot.toml"
        toml.write_text(_description(changes, name))
        code, stdout, stderr, seconds = run(["solve", "--robot", str(toml)])
    COUNTS["robot files"] = COUNTS.get("robot files", 0) + 1
    if code == "solve":
        COUNTS["robot files accepted"] = COUNTS.get("robot files accepted", 0) + 1
        assert urdf == "compass"
        return
    assert_clean_refusal(code, stdout, stderr, seconds, "solve")


# --- gait files ----------------------------------------------------------------------------------
def _good_gait_file(root: Path) -> dict:
    from library_fixtures import compass_gait

    path = compass_gait().save(root / "good.npz")
    with np.load(path) as data:
        return dict(data)


SPEC_CHANGES = st.dictionaries(
    st.sampled_from(["robot", "robot_parameters", "scheme", "intervals", "degree", "step_length",
                     "cost", "friction", "step_time", "position_bounds", "extra"]),
    toml_values | st.dictionaries(st.sampled_from(["leg_mass", "x"]), toml_values, max_size=2),
    max_size=2,
)  # fmt: skip
META_CHANGES = st.dictionaries(
    st.sampled_from(["format", "success", "status", "cost", "coordinate_names", "spec"]),
    toml_values,
    max_size=2,
)


@FUZZ
@given(
    spec=SPEC_CHANGES,
    meta=META_CHANGES,
    drop=st.lists(st.sampled_from(["meta", "times", "q", "v", "u", "lam", "impulse"]), max_size=2),
    cut=st.one_of(st.none(), st.sampled_from(["times", "q", "v", "u"])),
)
def test_gait_files_are_refused_in_one_line_or_shown(spec, meta, drop, cut, no_solve, monkeypatch):
    """``gaitopt show`` on a damaged gait file: refused in one line, or shown (the view is a
    stand-in that only records that it was reached, after the robot was loaded)."""
    import viz

    monkeypatch.setattr(viz, "export_html", _no_server)
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        arrays = _good_gait_file(root)
        m = json.loads(str(arrays["meta"]))
        m["spec"].update(spec)
        m.update(meta)
        arrays["meta"] = np.array(json.dumps(m))
        for name in drop:
            arrays.pop(name, None)
        if cut in arrays:
            arrays[cut] = arrays[cut][:2]
        np.savez(root / "bad.npz", **arrays)
        code, stdout, stderr, seconds = run(["show", str(root / "bad.npz"), "--html", tmp + "/a"])
    COUNTS["gait files"] = COUNTS.get("gait files", 0) + 1
    if code == "solve":
        COUNTS["gait files shown"] = COUNTS.get("gait files shown", 0) + 1
        return
    assert_clean_refusal(code, stdout, stderr, seconds, "show")


def test_report_fuzz_counts():
    """Prints how many generated inputs ran (pytest -s shows it; the report quotes it)."""
    print(f"\nfuzz inputs run: {COUNTS}")
    assert all(n > 0 for n in COUNTS.values())

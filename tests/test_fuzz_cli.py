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
import warnings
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
#: Fewer inputs for the properties whose one input costs a library or a robot of its own (their
#: space is small: a sign-flip case is one of 57 subsets).
FEWER = settings(FUZZ, max_examples=max(10, EXAMPLES // 3))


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
    monkeypatch.setattr(sweep, "_pipeline", refuse)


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
        return json.dumps(value, ensure_ascii=False)  # a TOML basic string is a JSON string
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


TOML_KEYS = st.text(st.characters(min_codepoint=97, max_codepoint=122), min_size=1, max_size=14)
KNOWN_KEYS = {"name", "urdf", "root_joint", "feet", "hip_frame", "actuated", "contact", "summary",
              "swing_clearance", "clearance_height", "armature", "consistent_guess", "symmetry",
              "parameters", "nominal", "bounds"}  # fmt: skip
NAMES = st.lists(st.sampled_from(["foot_a", "foot_b", "hip_a", "hip_b", "hip"]), max_size=4)


@FUZZ
@given(
    table=st.sampled_from(["", "symmetry", "bounds"]),
    key=TOML_KEYS.filter(lambda k: k not in KNOWN_KEYS | {"swap", "negate", "position", "torque",
                         "joint_velocity", "base_velocity", "step_time", "friction"}),
    value=toml_values,
)  # fmt: skip
def test_an_unknown_key_anywhere_is_refused_naming_it(table, key, value, no_solve):
    """A typo is never silently dropped: any key the description does not know is refused."""
    changes = {f"{table}.{key}" if table else key: value}
    code, stdout, stderr, seconds = _run_description(changes)
    COUNTS["unknown keys"] = COUNTS.get("unknown keys", 0) + 1
    assert_clean_refusal(code, stdout, stderr, seconds, "solve")
    assert f"unknown key {table + '.' if table else ''}{key}" in stderr, stderr


@FUZZ
@given(field=st.sampled_from(["feet", "actuated", "symmetry.negate"]), names=NAMES)
def test_names_given_twice_are_refused(field, names, no_solve):
    code, stdout, stderr, seconds = _run_description({field: names})
    COUNTS["name lists"] = COUNTS.get("name lists", 0) + 1
    if len(set(names)) < len(names):  # the independent fact: a name appears twice
        assert_clean_refusal(code, stdout, stderr, seconds, "solve")
        assert "twice" in stderr, stderr
    elif code != "solve":
        assert_clean_refusal(code, stdout, stderr, seconds, "solve")


def _run_description(changes: dict) -> tuple:
    from gaitopt.model.robot import robots_dir

    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        xacro = (robots_dir() / "compass" / "compass.urdf.xacro").read_bytes()
        (root / "walker.urdf.xacro").write_bytes(xacro)
        (root / "robot.toml").write_text(_description(changes, "walker.urdf.xacro"))
        return run(["solve", "--robot", str(root / "robot.toml")])


MIRRORED = {  # robot -> its joint coordinates whose sign a mirror map may flip
    "core_biped": ["hip_pitch_l", "hip_pitch_r", "hip_roll_l", "hip_roll_r", "core_pitch",
                   "core_roll"],
    "five_link": ["hip_a", "hip_b", "knee_a", "knee_b"],
}  # fmt: skip


@FEWER
@given(data=st.data())
def test_sign_flips_in_the_mirror_map_are_caught_exactly_when_the_body_is_not_mirrored(
    data, no_solve
):
    """Toggle the negation of random joints of a shipped robot's map. The independent verdict is
    Pinocchio's: the map must be an involution and, for random configurations, put the stance
    foot and the centre of mass at the mirror images of the swing foot and the centre of mass."""
    import tomllib

    from gaitopt.model.robot import RobotError, load_robot, robots_dir

    name = data.draw(st.sampled_from(sorted(MIRRORED)))
    flips = data.draw(st.lists(st.sampled_from(MIRRORED[name]), unique=True, max_size=3))
    toml = robots_dir() / name / "robot.toml"
    negate = set(tomllib.loads(toml.read_text())["symmetry"]["negate"]) ^ set(flips)
    good = load_robot(name)
    with tempfile.TemporaryDirectory() as tmp:
        for file in (robots_dir() / name).iterdir():
            (Path(tmp) / file.name).write_bytes(file.read_bytes())
        text = toml.read_text()
        start = text.index("negate = [")
        end = text.index("]", start) + 1
        listed = ", ".join(json.dumps(n) for n in sorted(negate))
        (Path(tmp) / "robot.toml").write_text(f"{text[:start]}negate = [{listed}]{text[end:]}")
        start_time = time.monotonic()
        try:
            load_robot(Path(tmp) / "robot.toml")
            refused = None
        except RobotError as exc:
            refused = str(exc)
        assert time.monotonic() - start_time < BOUND
    COUNTS["mirror flips"] = COUNTS.get("mirror flips", 0) + 1
    S = good.symmetry.copy()
    for joint in flips:
        S[good.index(joint)] *= -1.0
    mirrors = np.allclose(S @ S, np.eye(good.nv)) and _mirror_error(good, S) < 1e-9
    if mirrors:
        assert refused is None, (flips, refused)
    else:
        COUNTS["mirror flips caught"] = COUNTS.get("mirror flips caught", 0) + 1
        assert refused is not None and "\n" not in refused, flips


def _mirror_error(robot, S: np.ndarray) -> float:
    """Feet and centre of mass against their mirror images (m), Pinocchio's kinematics."""
    import pinocchio as pin

    from gaitopt.model.symmetry import REFLECTION, configuration_symmetry

    model, data = robot.model, robot.model.createData()
    a, b = (model.getFrameId(f) for f in robot.description.feet)
    Sq = configuration_symmetry(robot, S)
    rng = np.random.default_rng(5)
    worst = 0.0
    for _ in range(4):
        q = pin.integrate(model, pin.neutral(model), rng.uniform(-0.5, 0.5, model.nv))
        pin.framesForwardKinematics(model, data, q)
        swing, com = (
            REFLECTION @ data.oMf[b].translation,
            REFLECTION @ pin.centerOfMass(model, data, q),
        )
        pin.framesForwardKinematics(model, data, Sq @ q)
        stance, com_m = data.oMf[a].translation, pin.centerOfMass(model, data, Sq @ q)
        worst = max(
            worst, float(np.linalg.norm(stance - swing)), float(np.linalg.norm(com_m - com))
        )
    return worst


# --- damaged libraries ----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def sound_library(tmp_path_factory) -> tuple[Path, dict[str, np.ndarray]]:
    """A sound 8-gait library and each gait's q by point (the facts a diagnosis is held to)."""
    from library_fixtures import compass_gait

    from gaitopt.library.store import Library
    from gaitopt.model.robot import load_robot

    path = tmp_path_factory.mktemp("fuzz-library") / "sound.sqlite"
    robot = load_robot("compass")
    with Library(path, create=True) as library:
        for k in range(8):
            library.add(compass_gait(step_length=0.3 + 0.05 * k), robot)
        return path, {e.point: e.gait().q for e in library.query()}


DAMAGE = st.one_of(
    st.tuples(st.just("truncate"), st.floats(0.0, 1.0)),
    st.tuples(
        st.just("overwrite"),
        st.floats(0.0, 1.0),
        st.integers(1, 3),
        st.binary(min_size=16, max_size=16),
    ),
    st.tuples(
        st.just("rows"),
        st.lists(st.integers(1, 8), min_size=1, max_size=3, unique=True),
        st.sampled_from(["{not json", "[]", '{"robot": 5}', "", "null", '"x"']),
    ),
)


def _damage(path: Path, damage: tuple) -> set[int]:
    """Apply ``damage`` to the library file; the ids of rows made unreadable on purpose."""
    import sqlite3

    kind = damage[0]
    if kind == "rows":
        with contextlib.closing(sqlite3.connect(path)) as conn:
            for gait_id in damage[1]:
                conn.execute("UPDATE gaits SET spec = ? WHERE id = ?", (damage[2], gait_id))
            conn.commit()
        return set(damage[1])
    data = bytearray(path.read_bytes())
    if kind == "truncate":
        path.write_bytes(bytes(data[: int(len(data) * damage[1])]))
        return set()
    pages = len(data) // 4096
    first = min(pages - 1, int(pages * damage[1]))
    seed = np.random.default_rng(int.from_bytes(damage[3], "big"))
    count = min(damage[2], pages - first)
    data[first * 4096 : (first + count) * 4096] = seed.bytes(count * 4096)
    path.write_bytes(bytes(data))
    return set()


def _named_ids(lines: list[str]) -> set[int]:
    """The ids a diagnosis names: ``gait 3: ...`` and ``gaits 4-9: ...`` lines."""
    import re

    named: set[int] = set()
    for line in lines:
        if m := re.match(r"gait (\d+):", line):
            named.add(int(m.group(1)))
        elif m := re.match(r"gaits (\d+)-(\d+):", line):
            named.update(range(int(m.group(1)), int(m.group(2)) + 1))
    return named


def _intact(path: Path, originals: dict[str, np.ndarray]) -> bool:
    """Whether the file is still the sound library (SQLite's own check, every gait as written)."""
    import sqlite3

    from gaitopt.library.store import Library

    try:
        with contextlib.closing(sqlite3.connect(f"file:{path}?mode=ro", uri=True)) as conn:
            if conn.execute("PRAGMA integrity_check").fetchall() != [("ok",)]:
                return False
        with Library(path, readonly=True) as library, warnings.catch_warnings():
            warnings.simplefilter("ignore")  # a skipped row is what this counts, not a warning
            found = {e.point: e.gait().q for e in library.query()}
    except Exception:
        return False
    return found.keys() == originals.keys() and all(
        np.array_equal(q, originals[k]) for k, q in found.items()
    )


@FEWER
@given(damage=DAMAGE)
def test_library_check_gives_a_true_diagnosis_of_any_damage(damage, sound_library):
    """Truncations at random offsets, random pages overwritten, rows with corrupted specs: check
    says sound exactly when the file is the sound library, lists at most a few lines (naming
    exactly the corrupted rows), and repair keeps only whole gaits, each as it was written."""
    from gaitopt.library.health import MAX_LISTED

    source, originals = sound_library
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "damaged.sqlite"
        path.write_bytes(source.read_bytes())
        broken = _damage(path, damage)
        code, stdout, stderr, seconds = run(["library", "check", str(path)])
        COUNTS["damaged libraries"] = COUNTS.get("damaged libraries", 0) + 1
        assert code in (0, 1) and seconds < BOUND, (code, stderr)
        assert stderr == "" and "Traceback" not in stdout
        lines = stdout.strip().splitlines()
        assert len(lines) <= MAX_LISTED + 1
        assert (code == 0) == _intact(path, originals), (damage, stdout)
        if broken:  # exactly the rows broken on purpose are named
            assert _named_ids(lines) == broken, (broken, stdout)
        code, stdout, stderr, seconds = run(
            ["library", "repair", str(path), "--out", str(Path(tmp) / "saved.sqlite")]
        )
        assert code in (0, 1) and seconds < BOUND and stderr == "", (code, stderr)
        saved = Path(tmp) / "saved.sqlite"
        assert saved.exists() == (code == 0)
        if code == 0:
            from gaitopt.library.store import Library

            with Library(saved) as library:
                for entry in library.query():
                    np.testing.assert_array_equal(entry.gait().q, originals[entry.point])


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

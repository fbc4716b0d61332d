"""Exports (gaitopt.results.export, ``gaitopt export``, ``gaitopt show --video``) read back with the
tools a researcher would use (pandas, scipy.io.loadmat, json), against the gait's own arrays,
independent interpolants (scipy, numpy) and the closed-form geometry of a hand-made compass step."""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pinocchio as pin
import pytest
from scipy.interpolate import CubicHermiteSpline
from scipy.io import loadmat

from gaitopt.cli import main
from gaitopt.library.store import Library
from gaitopt.model.robot import load_robot
from gaitopt.results.export import channels, export, prepare
from gaitopt.results.gait import Gait, jsonable
from viz._common import interpolator

sys.path.insert(0, str(Path(__file__).parent))
from synthetic_gaits import STEP_TIME, THETA_MAX, compass_feet, compass_gait  # noqa: E402

FIELDS = ("q", "v", "a", "u", "lam")
COMPASS_COLUMNS = ["base_x", "base_z", "hip_a", "hip_b"]


@pytest.fixture(scope="module")
def gait() -> Gait:
    return compass_gait()


@pytest.fixture(scope="module")
def compass():
    return load_robot("compass")


def _csv(path: Path) -> pd.DataFrame:
    frame = pd.read_csv(path)
    frame.columns = [c.split(" [")[0] for c in frame.columns]  # "q_hip_a [rad]" -> "q_hip_a"
    return frame


def _columns(frame, prefix: str, names: list[str]) -> np.ndarray:
    return frame[[f"{prefix}_{n}" for n in names]].to_numpy()


def test_csv_holds_the_collocation_points_exactly(gait, tmp_path):
    path = export(gait, tmp_path / "step.csv")
    frame = _csv(path)
    points = frame[frame["grid"] == "collocation"]
    assert np.array_equal(points["t"].to_numpy(), gait.times)
    for prefix, names, array in (
        ("q", COMPASS_COLUMNS, gait.q),
        ("v", COMPASS_COLUMNS, gait.v),
        ("a", COMPASS_COLUMNS, gait.a),
        ("u", ["hip_b"], gait.u),
        ("force", ["x", "z"], gait.lam),
    ):
        assert np.array_equal(_columns(points, prefix, names), array), prefix
    header = pd.read_csv(path, nrows=0).columns
    assert {"q_hip_a [rad]", "v_base_x [m/s]", "a_hip_b [rad/s^2]", "u_hip_b [N m]"} <= set(header)
    assert {"t [s]", "force_z [N]", "swing_foot_x [m]"} <= set(header)


def test_uniform_samples_follow_the_gaits_interpolation(gait, tmp_path):
    """q on the cubic Hermite curve through (q, v), the rest linear: checked against scipy's and
    numpy's own interpolants, on 37 times from 0 to the step time."""
    frame = _csv(export(gait, tmp_path / "step.csv", samples=37))
    uniform = frame[frame["grid"] == "uniform"]
    t = uniform["t"].to_numpy()
    assert len(t) == 37 and np.allclose(np.diff(t), STEP_TIME / 36) and t[-1] == gait.times[-1]
    hermite = CubicHermiteSpline(gait.times, gait.q, gait.v, axis=0)(t)
    assert np.allclose(_columns(uniform, "q", COMPASS_COLUMNS), hermite, rtol=0, atol=1e-12)
    drawn = interpolator(gait)(t)  # what the animation and the video show
    assert np.allclose(_columns(uniform, "q", COMPASS_COLUMNS), drawn, rtol=0, atol=1e-12)
    for prefix, names, array in (("v", COMPASS_COLUMNS, gait.v), ("force", ["x", "z"], gait.lam)):
        linear = np.column_stack([np.interp(t, gait.times, col) for col in array.T])
        assert np.allclose(_columns(uniform, prefix, names), linear, rtol=0, atol=1e-12)


def test_feet_are_where_the_closed_form_puts_them(gait, tmp_path):
    """The stance foot stays at the origin and the swing foot lands one step length ahead, at
    the points exactly and between them to the interpolation's accuracy."""
    frame = _csv(export(gait, tmp_path / "step.csv", samples=61))
    for kind, tol in (("collocation", 1e-12), ("uniform", 1e-5)):
        rows = frame[frame["grid"] == kind]
        _, foot_a, foot_b = compass_feet(rows["t"].to_numpy())
        stance = _columns(rows, "stance_foot", ["x", "y", "z"])
        swing = _columns(rows, "swing_foot", ["x", "y", "z"])
        assert np.allclose(stance[:, [0, 2]], foot_a, rtol=0, atol=tol), kind
        assert np.allclose(swing[:, [0, 2]], foot_b, rtol=0, atol=tol), kind
        assert np.allclose(swing[-1, [0, 2]], [2 * np.sin(THETA_MAX), 0.0], atol=1e-12)


def test_json_and_mat_reload_to_the_same_numbers(gait, tmp_path):
    doc = json.loads(export(gait, tmp_path / "step.json").read_text())
    assert doc["robot"] == "compass" and doc["spec"] == gait.spec.to_dict()
    assert doc["units"]["q_hip_a"] == "rad" and doc["units"]["u_hip_b"] == "N m"
    (step,) = doc["steps"]
    assert step["step"] is None and step["summary"]["step_length"] == gait.spec.step_length
    assert step["collocation"]["t"] == gait.times.tolist()
    assert step["collocation"]["q_hip_b"] == gait.q[:, 3].tolist()
    assert step["impact"]["v_plus"] == gait.v_plus.tolist()

    mat = loadmat(export(gait, tmp_path / "step.mat"), simplify_cells=True)
    assert mat["robot"] == "compass" and mat["spec"]["step_length"] == gait.spec.step_length
    assert json.loads(mat["spec_json"]) == gait.spec.to_dict()
    step = mat["steps"]  # one step: loadmat squeezes the 1x1 cell
    points = step["collocation"]
    for name in FIELDS:
        key = "force" if name == "lam" else name
        assert np.array_equal(
            np.reshape(points[key], getattr(gait, name).shape), getattr(gait, name)
        )
    assert list(mat["columns"]) == doc["columns"] and list(mat["units"]) == list(
        doc["units"].values()
    )
    table = pd.read_csv(export(gait, tmp_path / "step.csv"))
    assert np.array_equal(points["data"], table[table.grid == "collocation"].iloc[:, 1:].to_numpy())
    assert np.array_equal(
        step["uniform"]["data"], table[table.grid == "uniform"].iloc[:, 1:].to_numpy()
    )


def test_a_solved_gaits_spec_and_verification_travel_whole(compass, tmp_path):
    """A refined gait's report (nested records, lists of meshes, None) in both formats: as JSON
    text and fields in the .mat file, as the object in the JSON file."""
    from gaitopt.problem.formulation import GaitProblem
    from gaitopt.solving.solver import GaitSolver

    solved = GaitSolver(GaitProblem(compass, "lgr")).solve(0.5, "effort")
    assert solved.verified and solved.verification["refinement"]["rounds"] >= 1
    expected = json.loads(json.dumps(jsonable(solved.verification, nonfinite=lambda _: None)))
    doc = json.loads(export(solved, tmp_path / "s.json").read_text())
    assert doc["verification"] == expected == doc["steps"][0]["verification"]
    mat = loadmat(export(solved, tmp_path / "s.mat"), simplify_cells=True)
    assert json.loads(mat["verification_json"]) == json.loads(
        json.dumps(jsonable(solved.verification))
    )
    meshes = mat["verification"]["refinement"]["meshes"]
    record = solved.verification["refinement"]["meshes"]
    assert [m["intervals"] for m in meshes] == [m["intervals"] for m in record]
    assert [m["max_state_error"] for m in meshes] == [m["max_state_error"] for m in record]
    assert mat["verification"]["max_state_error"] == solved.verification["max_state_error"]
    points = mat["steps"]["collocation"]
    assert np.array_equal(points["q"], solved.q) and np.array_equal(points["t"], solved.times)


def test_a_quaternion_base_is_named_and_interpolated_on_its_manifold(bolt):
    """Bolt's free-flyer: q names the base's position and quaternion (unitless), v its linear and
    angular rates; resampled quaternions stay unit quaternions."""
    model = bolt.model
    times = np.linspace(0.0, 0.4, 9)
    yaw = 0.3 * times / times[-1]
    q = np.tile(pin.neutral(model), (len(times), 1))
    q[:, 3:7] = [pin.Quaternion(pin.rpy.rpyToMatrix(0, 0, y)).coeffs() for y in yaw]
    v = np.zeros((len(times), model.nv))
    v[:, 5] = 0.3 / times[-1]
    base = compass_gait()
    gait = Gait(
        **{
            **base.__dict__,
            "spec": type(base.spec)(robot="bolt", step_length=0.15),
            "times": times,
            "q": q,
            "v": v,
            "a": np.zeros_like(v),
            "u": np.zeros((len(times), bolt.nu)),
            "lam": np.tile([0.0, 0.0, 20.0], (len(times), 1)),
            "v_plus": np.zeros(model.nv),
            "impulse": np.zeros(3),
            "coordinate_names": list(bolt.coordinate_names),
        }
    )
    names = channels(gait, bolt)
    assert names.names["q"][:7] == [
        "base_x",
        "base_y",
        "base_z",
        "base_qx",
        "base_qy",
        "base_qz",
        "base_qw",
    ]
    assert names.units["q"][:7] == ["m"] * 3 + ["1"] * 4 and len(names.names["q"]) == model.nq
    assert names.units["v"][:6] == ["m/s"] * 3 + ["rad/s"] * 3
    assert set(names.units["q"][7:]) == {"rad"} and set(names.units["u"]) == {"N m"}
    data = prepare(gait, bolt, samples=17)
    quaternions = data.steps[0].uniform["q"][:, 3:7]
    assert np.allclose(np.linalg.norm(quaternions, axis=1), 1.0, atol=1e-12)
    yaws = [pin.rpy.matrixToRpy(pin.Quaternion(c).toRotationMatrix())[2] for c in quaternions]
    assert np.allclose(yaws, np.linspace(0.0, 0.3, 17), atol=1e-9)  # the geodesic, evenly


@pytest.fixture(scope="module")
def library(tmp_path_factory, compass):
    """A library with a single gait (id 1) and a stride (ids 2, 3) of hand-made compass steps."""
    path = tmp_path_factory.mktemp("export") / "gaits.sqlite"
    a, b = compass_gait(), compass_gait(points=21)
    a.spec = b.spec = dataclasses.replace(a.spec, turning=0.1)
    # a planar robot cannot turn: the stride's own numbers are given, as tests/test_library does
    stride = SimpleNamespace(
        steps=(a, b), verification={}, turning=0.1, success=True, heading_change=0.2, verified=True
    )
    with Library(path, create=True) as lib:
        lib.add(compass_gait(), compass)
        lib.add_stride(stride, compass)
    return path


def test_export_a_library_gait_and_both_steps_of_a_stride(library, tmp_path, capsys):
    out = tmp_path / "single.csv"
    assert main(["export", f"{library}:1", "--out", str(out)]) == 0
    single = pd.read_csv(out)
    assert "step" not in single and (single.grid == "collocation").sum() == 31
    assert (
        main(["export", f"{library}:3", "--format", "json", "--out", str(tmp_path / "s.json")]) == 0
    )
    doc = json.loads((tmp_path / "s.json").read_text())
    assert [s["step"] for s in doc["steps"]] == ["A", "B"]  # id 3 is step B: the whole stride
    assert [len(s["collocation"]["t"]) for s in doc["steps"]] == [31, 21]
    assert doc["verification"]["heading_change"] == 0.2 and doc["spec"]["turning"] == 0.1
    assert main(["export", f"{library}:2", "--out", str(tmp_path / "s.csv")]) == 0
    table = pd.read_csv(tmp_path / "s.csv")
    assert table.groupby(["step", "grid"]).size().to_dict() == {
        ("A", "collocation"): 31, ("A", "uniform"): 101, ("B", "collocation"): 21, ("B", "uniform"): 101,
    }  # fmt: skip
    assert (
        main(["export", f"{library}:2", "--format", "mat", "--out", str(tmp_path / "s.mat")]) == 0
    )
    mat = loadmat(tmp_path / "s.mat", simplify_cells=True)
    assert [s["step"] for s in mat["steps"]] == ["A", "B"]
    assert "wrote" in capsys.readouterr().out


def test_export_of_a_gait_file_and_of_a_strides_step_files(gait, tmp_path):
    gait.save(tmp_path / "walk.gait.npz")
    assert main(["export", str(tmp_path / "walk.gait.npz"), "--format", "mat"]) == 0
    assert (tmp_path / "walk.gait.mat").is_file()  # beside the source by default
    for label in "AB":
        gait.save(tmp_path / f"turn.{label}.npz")
    assert main(["export", str(tmp_path / "turn.npz"), "--samples", "5"]) == 0
    table = pd.read_csv(tmp_path / "turn.csv")
    assert list(table.step.unique()) == ["A", "B"] and (table.grid == "uniform").sum() == 10


@pytest.mark.parametrize(
    "args, message",
    [
        (["{gait}", "--format", "xlsx"], "invalid choice: 'xlsx'"),
        (["{gait}", "--out", "{tmp}/missing/out.csv"], "does not exist; create it first"),
        (["{library}:99"], "no gait with id 99"),
        (["{library}:one"], "must be an integer"),
        (["{tmp}/nowhere.sqlite:1"], "no gait library file"),
        (["{tmp}/nothing.npz"], "no gait file"),
        (
            ["{gait}", "--out", "{tmp}/out.csv", "--format", "mat"],
            "ends in .csv but the format is mat",
        ),
        (["{gait}", "--samples", "1"], "from 2 to"),
        (["{gait}", "--robot", "{tmp}/none/robot.toml"], "robot description not found"),
    ],
)
def test_bad_input_is_one_line_and_exit_2_before_any_work(
    args, message, gait, library, tmp_path, capsys
):
    source = tmp_path / "g.gait.npz"
    gait.save(source)
    before = set(tmp_path.iterdir())
    values = {"gait": source, "library": library, "tmp": tmp_path}
    assert _exit_code(["export", *(a.format(**values) for a in args)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err
    assert set(tmp_path.iterdir()) == before  # nothing written


def _exit_code(argv: list[str]) -> int:
    """``main``'s exit status, also where argparse refuses an option (it exits)."""
    try:
        return main(argv)
    except SystemExit as stop:
        return int(stop.code)


def test_show_writes_a_video_with_the_existing_video_code(gait, compass, tmp_path, capsys):
    from viz.video import video_frames

    gait.save(tmp_path / "walk.npz")
    out = tmp_path / "walk.gif"
    assert main(["show", str(tmp_path / "walk.npz"), "--video", str(out)]) == 0
    import imageio.v2 as imageio

    frames = imageio.mimread(out)
    expected = video_frames(gait, compass)
    assert len(frames) == len(expected) and frames[0].shape[:2] == expected[0].shape[:2]
    # the GIF's palette quantizes colours: the same picture, not the same bytes
    assert np.mean(np.abs(frames[5][..., :3].astype(float) - expected[5])) < 2.0
    assert "wrote" in capsys.readouterr().out
    code = main(["show", str(tmp_path / "walk.npz"), "--video", str(tmp_path / "walk.avi")])
    assert code == 2 and ".gif, .mp4" in capsys.readouterr().err

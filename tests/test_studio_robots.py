"""The studio with the user's own robot (``gaitopt studio --robot path/to/robot.toml``).

The robot is written as a researcher would: a plain URDF (the compass's shape, shorter and lighter
legs and weaker motors) and a robot.toml with a name of its own, in a directory of the test's. The
API must offer it beside the shipped robots, solve it to a verified gait of that very body (its
leg length is the URDF's, in the gait's robot record and in its trajectories), and a gait of it
stored in a library must be drawn by a studio that was not told about the robot. A bad file or a
taken name stops ``gaitopt studio`` in one line before any server starts.
"""

from __future__ import annotations

import io
import re

import numpy as np
import pandas as pd
import pytest
from cli_runner import ReachedSolve, run
from test_studio import Client, served_robots

from gaitopt.model.robot import leg_length, load_robot, shipped_robots
from gaitopt.problem.formulation import GaitProblem
from gaitopt.results.gait import Gait
from gaitopt.results.gait_robot import gait_robot
from gaitopt.solving.solver import GaitSolver
from viz.studio import make_server

LEG, MASS, TORQUE = 0.8, 3.0, 30.0


def _leg(side: str, leg: float, mass: float, torque: float) -> str:
    return f"""
  <joint name="hip_{side}" type="revolute">
    <parent link="hip"/><child link="leg_{side}"/><axis xyz="0 1 0"/>
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" effort="{torque}" velocity="10"/>
  </joint>
  <link name="leg_{side}">
    <inertial><origin xyz="0 0 {-leg / 2}"/><mass value="{mass}"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
    <visual><origin xyz="0 0 {-leg / 2}"/><geometry><cylinder radius="0.03" length="{leg}"/></geometry></visual>
  </link>
  <joint name="foot_{side}_joint" type="fixed">
    <parent link="leg_{side}"/><child link="foot_{side}"/><origin xyz="0 0 {-leg}"/>
  </joint>
  <link name="foot_{side}"/>"""


def write_robot(directory, name="stilts", leg=LEG, mass=MASS, torque=TORQUE):
    """A planar compass-shaped biped's URDF and robot.toml in ``directory``; the toml's path."""
    directory.mkdir(parents=True, exist_ok=True)
    legs = _leg("a", leg, mass, torque) + _leg("b", leg, mass, torque)
    (directory / f"{name}.urdf").write_text(
        f'<?xml version="1.0"?>\n<robot name="{name}">\n  <link name="hip"/>{legs}\n</robot>\n'
    )
    toml = directory / "robot.toml"
    toml.write_text(
        f'name = "{name}"\n'
        f'urdf = "{name}.urdf"\n'
        'summary = "A compass on shorter, lighter legs"\n'
        'root_joint = "sagittal-translation"\n'
        'feet = ["foot_a", "foot_b"]\n'
        'hip_frame = "hip"\n'
        'actuated = ["hip_b"]\n'
        "[symmetry]\n"
        'swap = [["hip_a", "hip_b"]]\n'
    )
    return toml


@pytest.fixture(scope="module")
def robot_toml(tmp_path_factory):
    return write_robot(tmp_path_factory.mktemp("own robot") / "stilts")


@pytest.fixture(scope="module")
def studio(robot_toml, tmp_path_factory):
    """A studio started with --robot (and a library directory for the library test)."""
    server = make_server(
        "127.0.0.1", 0, library_dirs=[tmp_path_factory.mktemp("libs")], robots=[robot_toml]
    )
    server.quiet = True
    server.start()
    yield Client(server)
    server.close()


@pytest.fixture(scope="module")
def solved(studio):
    """TL 0.3 effort on the user's robot, through the API (waiting for the job to finish)."""
    return studio.solve(robot="stilts", step_length=0.3, cost="effort")


# --- the API ---------------------------------------------------------------------------------
def test_options_list_the_users_robot_after_the_shipped_ones_with_the_same_fields(studio):
    status, options = studio.get("/api/options")
    assert status == 200
    names = [r["name"] for r in options["robots"]]
    assert names == [*shipped_robots(), "stilts"]
    compass, stilts = (options["robots"][names.index(n)] for n in ("compass", "stilts"))
    assert stilts.keys() == compass.keys()
    assert stilts["summary"] == "A compass on shorter, lighter legs"
    assert stilts["reach"] == pytest.approx(2 * LEG)  # twice the URDF's leg, as the solver checks
    assert stilts["torque_limit"] == TORQUE and stilts["actuated"] == ["hip_b"]


def test_a_solve_of_the_users_robot_is_a_verified_gait_of_that_body(studio, solved, robot_toml):
    s = solved["summary"]
    assert solved["robot"] == "stilts" and solved["start"] == "cold"
    assert s["success"] is True and s["verified"] is True and s["robot"] == "stilts"
    direct = GaitSolver(GaitProblem(load_robot(robot_toml), "lgr")).solve(0.3, "effort")
    assert s["step_time"] == pytest.approx(direct.step_time, rel=1e-6)  # the same problem
    assert s["cost"] == pytest.approx(direct.cost, rel=1e-6, abs=1e-9)

    status, gait = studio.get(f"/api/gaits/{solved['gait_id']}")
    assert status == 200
    assert gait["robot"]["name"] == "stilts" and gait["limits"]["torque"] == TORQUE
    # The body walking is the URDF's: the hip stays one leg length from the stance foot (at the
    # origin), a 1 m compass's hip would be at 1 m.
    names = gait["robot"]["coordinates"]
    q = np.array(gait["trajectories"]["q"])
    x, z = q[:, names.index("base_x")], q[:, names.index("base_z")]
    assert np.hypot(x, z) == pytest.approx(LEG, abs=1e-6)

    # ... and so is the robot its downloaded file carries (shown anywhere with `gaitopt show`).
    status, raw = studio.get(f"/api/gaits/{solved['gait_id']}/gait.npz")
    assert status == 200
    path = robot_toml.parent / "download.gait.npz"
    path.write_bytes(raw)
    carried = gait_robot(Gait.load(path))
    assert carried.name == "stilts" and leg_length(carried) == pytest.approx(LEG)
    assert sum(i.mass for i in carried.model.inertias) == pytest.approx(2 * MASS)

    # The trajectories' CSV is `gaitopt export`'s table: the same columns and numbers as an
    # export of the downloaded file, the gait's own q at the collocation points exactly.
    status, text = studio.get(f"/api/gaits/{solved['gait_id']}/trajectories.csv")
    assert status == 200
    table = pd.read_csv(io.StringIO(text.decode() if isinstance(text, bytes) else text))
    exported = robot_toml.parent / "exported.csv"
    code, _, err = run(["export", str(path), "--format", "csv", "--out", str(exported)])
    assert code == 0, err
    pd.testing.assert_frame_equal(table, pd.read_csv(exported))
    points = table[table["grid"] == "collocation"]
    downloaded = Gait.load(path)
    np.testing.assert_array_equal(points["q_hip_b [rad]"], downloaded.q[:, names.index("hip_b")])


def test_a_library_gait_of_the_users_robot_is_drawn_by_a_studio_not_told_about_it(
    studio, solved, tmp_path
):
    status, added = studio.post(
        "/api/library/add", {"gait": solved["gait_id"], "path": "own.sqlite", "create": True}
    )
    assert status == 200 and added["added"], added
    other = make_server("127.0.0.1", 0, added["path"])  # no --robot
    other.quiet = True
    other.start()
    try:
        fresh = Client(other)
        assert "stilts" not in [r["name"] for r in fresh.get("/api/options")[1]["robots"]]
        status, gait = fresh.post("/api/library/gait", {"id": added["id"]})
        assert status == 200, gait
        assert gait["robot"]["name"] == "stilts" and gait["summary"]["verified"] is True
        status, html = fresh.get(f"/api/gaits/{gait['id']}/animation.html")
        assert status == 200 and b"<html" in html.lower()
    finally:
        other.close()


def test_unknown_robots_are_still_400_naming_the_choices(studio):
    status, reply = studio.post("/api/solve", {"robot": "stilt", "step_length": 0.3})
    assert status == 400
    assert "unknown robot 'stilt'" in reply["error"] and "stilts" in reply["error"]


# --- the command line ------------------------------------------------------------------------
@pytest.fixture
def no_server(monkeypatch):
    """The studio's server replaced: reaching it means the input passed every check."""
    import viz.studio

    def refuse(*args, **kwargs):
        raise ReachedSolve

    monkeypatch.setattr(viz.studio, "make_server", refuse)


def _studio(*robots) -> tuple[object, str]:
    argv = ["studio", "--port", "0", "--no-browser"]
    for robot in robots:
        argv += ["--robot", str(robot)]
    code, stdout, stderr = run(argv)
    assert stdout == "" and "Traceback" not in stderr
    return code, stderr


def test_bad_robot_files_stop_the_studio_in_one_line_naming_the_file(tmp_path, no_server):
    missing = tmp_path / "nowhere" / "robot.toml"
    code, stderr = _studio(missing)
    assert code == 2
    assert (
        stderr.strip()
        == f"gaitopt studio: error: --robot {missing}: no such file (give the path to a robot.toml)"
    )

    broken = tmp_path / "broken" / "robot.toml"
    broken.parent.mkdir()
    broken.write_text('name = "broken\n')
    no_urdf = write_robot(tmp_path / "no_urdf", name="no_urdf")
    (no_urdf.parent / "no_urdf.urdf").unlink()
    no_legs = write_robot(tmp_path / "no_legs", name="no_legs", leg=0.0)
    urdf = no_legs.parent / "no_legs.urdf"  # no cylinders of length 0: the feet are at the hip
    urdf.write_text(re.sub(r"<visual>.*?</visual>", "", urdf.read_text()))
    cases = (
        (broken, "malformed robot description"),
        (no_urdf, "URDF file not found"),
        (no_legs, "needs legs of positive length"),
    )
    for path, reason in cases:
        code, stderr = _studio(path)
        assert code == 2, stderr
        assert len(stderr.strip().splitlines()) == 1, stderr
        assert stderr.startswith(f"gaitopt studio: error: --robot {path}: "), stderr
        assert reason in stderr


def test_a_robot_name_already_taken_is_one_line_saying_so(tmp_path, no_server):
    compass = write_robot(tmp_path / "compass", name="compass")
    code, stderr = _studio(compass)
    assert code == 2 and len(stderr.strip().splitlines()) == 1
    assert f"--robot {compass}: its name 'compass' is a shipped robot's" in stderr

    first, second = write_robot(tmp_path / "one"), write_robot(tmp_path / "two")
    code, stderr = _studio(first, second)
    assert code == 2 and len(stderr.strip().splitlines()) == 1
    assert f"--robot {second}: its name 'stilts' is that of --robot {first}" in stderr

    assert _studio(first)[0] == "solve"  # a good file passes on to the server


def test_gaitopt_studio_robot_serves_it(robot_toml):
    assert served_robots("--robot", str(robot_toml))[-1] == "stilts"

"""Posture (issue 23): tilt and heading rows against rotation matrices computed independently, the
swing leg's angle against the study's q_sw, rotor inertia from a URDF's transmissions, the
posture checks verification makes, and bad posture input refused in one line before any solve.
The walks themselves (verified, not degenerate) are in tests/test_walk3d.py (slow)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest
import tomllib
from scipy.spatial.transform import Rotation

import gaitopt
from gaitopt.model import posture
from gaitopt.model.description import Posture, RobotDescription
from gaitopt.model.kinematics import Kinematics, clearance_floor
from gaitopt.model.robot import Robot, RobotError, leg_length, robots_dir
from gaitopt.model.urdf import transmission_armature
from gaitopt.results.gait import GaitSpec
from gaitopt.results.verify import ContactModel, _Violations

ROOT = Path(__file__).resolve().parents[1]
KNEE_BIPED = ROOT / "bench" / "fixtures" / "knee_biped" / "robot.toml"


@pytest.fixture(scope="module")
def core():
    return gaitopt.load_robot("core_biped")


def _random_quaternions(n: int, seed: int = 3) -> np.ndarray:
    return Rotation.random(n, random_state=seed).as_quat()  # (x, y, z, w), Pinocchio's order


def test_tilt_and_heading_rows_are_the_rotation_matrix_entries():
    """R[2,2] is cos(tilt) and sin(ψ)R00 ∓ cos(ψ)R10 >= 0 iff |heading| <= ψ, with R from
    scipy (not the quaternion formula the rows use)."""
    q = ca.SX.sym("q", 7)
    rows = ca.Function("rows", [q], [ca.vertcat(*posture.rotation_entries(q, 0))])
    yaw = np.radians(20.0)
    heading_rows = ca.Function("h", [q], [posture.heading_rows(q, 0, yaw)])
    for quat in _random_quaternions(50):
        R = Rotation.from_quat(quat).as_matrix()
        value = np.array(rows(np.r_[0, 0, 0, quat])).ravel()
        np.testing.assert_allclose(value, [R[2, 2], R[0, 0], R[1, 0]], atol=1e-12)
        tilt = np.arccos(np.clip(R[2, 2], -1, 1))  # angle between body z and world z
        assert np.isclose(np.cos(tilt), value[0])
        heading = np.arctan2(R[1, 0], R[0, 0])
        inside = bool(np.all(np.array(heading_rows(np.r_[0, 0, 0, quat])).ravel() >= 0))
        assert inside == (abs(heading) <= yaw)


def test_numeric_angles_agree_with_scipy(core):
    quats = _random_quaternions(20, seed=8)
    qs = np.tile(pin.neutral(core.model), (len(quats), 1))
    qs[:, 3:7] = quats
    tilt, heading = posture.angles(core, qs)
    R = Rotation.from_quat(quats).as_matrix()
    z_axis = R[:, :, 2]
    np.testing.assert_allclose(np.cos(tilt), z_axis[:, 2], atol=1e-12)
    np.testing.assert_allclose(heading, np.arctan2(R[:, 1, 0], R[:, 0, 0]), atol=1e-12)


def test_the_compass_swing_angle_is_the_studys_q_sw():
    """The study's q_sw is the swing leg's absolute angle (hip_b): with hip at r(sin q_st, cos
    q_st) over the stance foot, swing_leg gives q_sw and its rate q̇_sw exactly, through and past
    a horizontal leg (where the swing-angle optimum goes; asin(dx / ℓ) was NaN there)."""
    robot = gaitopt.load_robot("compass")
    kin = Kinematics(robot)
    assert robot.swing_hip == robot.description.hip_frame  # the compass keeps its hip frame
    q, v = ca.SX.sym("q", robot.nq), ca.SX.sym("v", robot.nv)
    leg = ca.Function("leg", [q, v], list(kin.swing_leg(q, v)))
    rng = np.random.default_rng(11)
    r = robot.parameters["leg_length"]
    horizontal = [(0.1, np.pi / 2), (-0.2, -np.pi / 2)]
    rows = [(q_st, q_sw, *rng.uniform(-1.0, 1.0, 2)) for q_st, q_sw in horizontal]
    rows += [
        (rng.uniform(-1, 1), rng.uniform(-2.5, 2.5), *rng.uniform(-1, 1, 2)) for _ in range(20)
    ]
    for q_st, q_sw, dq_st, dq_sw in rows:
        qn = np.array([r * np.sin(q_st), r * np.cos(q_st), q_st, q_sw])
        vn = np.array([r * np.cos(q_st) * dq_st, -r * np.sin(q_st) * dq_st, dq_st, dq_sw])
        angle, rate = (float(x) for x in leg(qn, vn))
        assert angle == pytest.approx(q_sw, abs=1e-12)
        assert rate == pytest.approx(dq_sw, abs=1e-12)


def test_a_3d_swing_angle_is_measured_from_the_swing_hip(core):
    """core_biped: from its right hip joint, not the pelvis centre: the fore-aft offset of hip
    and foot over the leg's length (0.8 m, the xacro's), as the angle of a straight leg."""
    assert core.swing_hip == "hip_pitch_r"
    assert core.swing_reach == pytest.approx(core.parameters["leg_length"])
    kin = Kinematics(core)
    q = ca.SX.sym("q", core.nq)
    angle = ca.Function("a", [q], [kin.swing_leg(q, ca.SX.zeros(core.nv))[0]])
    model, data = core.model, core.model.createData()
    for seed in range(5):
        qn = pin.randomConfiguration(model, -np.ones(core.nq) * 0.5, np.ones(core.nq) * 0.5)
        pin.forwardKinematics(model, data, qn)
        pin.updateFramePlacements(model, data)
        hip = data.oMi[model.getJointId("hip_pitch_r")].translation
        foot = data.oMf[model.getFrameId("foot_r")].translation
        d = hip - foot
        assert float(angle(qn)) == pytest.approx(np.arcsin(d[0] / 0.8), abs=1e-12), seed
        if abs(d[1]) < 1e-12:  # a leg in the sagittal plane: the angle of the leg itself
            assert float(angle(qn)) == pytest.approx(np.arctan2(d[0], d[2]), abs=1e-12)


def test_a_knee_lifting_the_foot_does_not_turn_the_swing_angle():
    """Bolt: bending the swing knee (foot up, not forward) changes atan2(dx, dz) a lot and the
    swing angle only by what the foot moves fore-aft (its rate is that offset's rate)."""
    robot = gaitopt.load_robot("bolt")
    kin = Kinematics(robot)
    q, v = ca.SX.sym("q", robot.nq), ca.SX.sym("v", robot.nv)
    leg = ca.Function("leg", [q, v], list(kin.swing_leg(q, v)))
    model, data = robot.model, robot.model.createData()
    qn = pin.neutral(model)
    knee, hip_id = robot.config_index("FR_KFE"), model.getJointId(robot.swing_hip)
    foot = model.getFrameId("FR_FOOT")
    for bend in (0.0, -1.0, -2.0):
        qn[knee] = bend
        vn = np.zeros(robot.nv)
        vn[robot.index("FR_KFE")] = 1.0
        pin.forwardKinematics(model, data, qn, vn)
        pin.updateFramePlacements(model, data)
        d = data.oMi[hip_id].translation - data.oMf[foot].translation
        rate = -pin.getFrameVelocity(model, data, foot, pin.LOCAL_WORLD_ALIGNED).linear[0]
        angle, angle_rate = (float(x) for x in leg(qn, vn))
        assert angle == pytest.approx(np.arcsin(d[0] / robot.swing_reach), abs=1e-12)
        expected = rate / np.sqrt(robot.swing_reach**2 - d[0] ** 2)
        assert angle_rate == pytest.approx(expected, abs=1e-9)


def test_the_clearance_bump_starts_flat_and_lies_below_the_parabola():
    tau = np.linspace(0, 1, 101)
    bump = clearance_floor(0.03, tau)
    assert bump[50] == pytest.approx(0.03) and bump[0] == bump[-1] == 0.0
    assert np.all(bump <= 0.03 * 4 * tau * (1 - tau) + 1e-15)
    slope = np.gradient(bump, tau)
    assert abs(slope[0]) < 1e-2 and abs(slope[-1]) < 1e-2


def test_default_posture_per_robot(core):
    assert posture.resolve(gaitopt.load_robot("compass")) == {}  # the study's problem
    ceiling = round(leg_length(core) / 3, 3)  # a third of the leg, hip to foot
    assert posture.resolve(core) == {
        "tilt": posture.DEFAULT_TILT,
        "yaw": posture.DEFAULT_YAW,
        "weight": posture.DEFAULT_WEIGHT,
        "acceleration": posture.DEFAULT_ACCELERATION,
        "swing_height": ceiling,
    }
    free = posture.resolve(core, cost={"swing-velocity": 1.0, "effort": 0.0})
    assert free["acceleration"] == posture.TORQUE_FREE_ACCELERATION  # a cost blind to torques
    mix = posture.resolve(core, cost={"swing-velocity": 1.0, "effort": 0.5})
    assert mix["acceleration"] == posture.DEFAULT_ACCELERATION
    five = posture.resolve(gaitopt.load_robot("five_link"))  # planar: no tilt, but the terms
    assert "tilt" not in five and five["weight"] == posture.DEFAULT_WEIGHT
    assert five["swing_height"] == round(leg_length(gaitopt.load_robot("five_link")) / 3, 3)
    assert posture.resolve(core, {"tilt": 10.0, "weight": 0.0, "swing_height": "inf"}) == {
        "tilt": 10.0,
        "yaw": posture.DEFAULT_YAW,
        "acceleration": posture.DEFAULT_ACCELERATION,
    }  # inf lifts the ceiling
    assert posture.resolve(gaitopt.load_robot("compass"), {"swing_height": 0.2}) == {
        "swing_height": 0.2
    }


def test_the_posture_distance_is_zero_at_the_nominal_pose_and_grows_with_tilt(core):
    q = ca.SX.sym("q", core.nq)
    distance = ca.Function("d", [q], [posture.distance(core, q)])
    upright = pin.neutral(core.model)
    upright[:3] = [0.4, -0.1, 0.8]  # the base's position is free
    assert float(distance(upright)) == pytest.approx(0.0, abs=1e-12)
    tipped = upright.copy()
    tipped[3:7] = Rotation.from_euler("y", 0.1).as_quat()
    torque, _ = posture.scales(core)
    # |2 vec(quaternion)|² = (2 sin(θ/2))² for a rotation θ
    assert float(distance(tipped)) == pytest.approx(torque**2 * (2 * np.sin(0.05)) ** 2)


def test_verification_flags_a_base_past_its_tilt_bound(core):
    """_Violations measures tilt from the configurations (numeric Pinocchio), in rad past the
    spec's bound; a gait without posture bounds (written before) is not checked."""
    qs = np.tile(pin.neutral(core.model), (4, 1))
    qs[:, 3:7] = Rotation.from_euler("x", [[0.0], [0.1], [0.3], [0.2]]).as_quat()
    spec = GaitSpec(robot="core_biped", posture={"tilt": np.degrees(0.25), "yaw": 20.0})
    checks = _Violations(None)
    checks._posture(core, spec, qs, (2, 2))
    assert checks.worst["posture"] == pytest.approx(0.05, abs=1e-9)
    assert checks.per_interval["posture"] == pytest.approx([0.0, 0.05], abs=1e-9)
    unchecked = _Violations(None)
    unchecked._posture(core, GaitSpec(robot="core_biped"), qs, (2, 2))
    assert "posture" not in unchecked.worst


def _swing_heights(robot, qs) -> np.ndarray:
    """The swing foot's height at each configuration, as verification measures it."""
    contact = ContactModel(robot)
    return np.array([contact.position(q, robot.description.feet[1])[2] for q in qs])


def test_verification_flags_a_swing_foot_above_its_ceiling():
    """The ceiling is held on the swing foot's height from numeric Pinocchio's kinematics, here
    against the compass's closed form (hip at r(sin q_st, cos q_st) over the stance foot, the
    swing foot r below the hip along the swing leg's absolute angle q_sw), in m past the spec's
    bound; a gait whose spec has no ceiling (the compass's, gaits written before) is not checked."""
    robot = gaitopt.load_robot("compass")
    r = robot.parameters["leg_length"]
    q_st, q_sw = np.array([0.3, -0.1, 0.0, 0.2]), np.array([-0.3, 0.5, 1.2, 0.1])
    qs = np.column_stack([r * np.sin(q_st), r * np.cos(q_st), q_st, q_sw])
    height = r * np.cos(q_st) - r * np.cos(q_sw)
    np.testing.assert_allclose(_swing_heights(robot, qs), height, atol=1e-12)
    checks = _Violations(None)
    checks._ceiling(GaitSpec(robot="compass", posture={"swing_height": 0.5}), height.reshape(2, 2))
    assert checks.worst["swing_height"] == pytest.approx(height.max() - 0.5, abs=1e-12)
    excess = np.maximum(height.reshape(2, 2) - 0.5, 0.0).max(axis=1)
    assert checks.per_interval["swing_height"] == pytest.approx(excess, abs=1e-12)
    unchecked = _Violations(None)
    unchecked._ceiling(GaitSpec(robot="compass"), height.reshape(2, 2))
    assert "swing_height" not in unchecked.worst


def test_a_ceiling_holds_the_compass_swing_foot_at_the_points_and_raises_the_optimum():
    """The compass keeps the study's NLP (no ceiling rows); asked for a ceiling, its swing-angle
    optimum (one unrefined solve) keeps the foot below it at every point (numeric Pinocchio) and
    costs more than the free optimum, which swings the foot far above it."""
    from gaitopt.problem.formulation import GaitProblem
    from gaitopt.solving.solver import GaitError, GaitSolver

    robot = gaitopt.load_robot("compass")
    free = GaitSolver(GaitProblem(robot))
    assert not free.problem.swing_ceiling
    with pytest.raises(GaitError, match="swing_ceiling=True"):
        free.solve(0.3, "swing-angle", posture={"swing_height": 0.3}, refine=False)
    loose = free.solve(0.3, "swing-angle", refine=False, verify=False)
    capped = GaitSolver(GaitProblem(robot, swing_ceiling=True)).solve(
        0.3, "swing-angle", posture={"swing_height": 0.3}, refine=False, verify=False
    )
    assert loose.success and capped.success
    assert _swing_heights(robot, loose.q).max() > 0.6
    assert _swing_heights(robot, capped.q).max() <= 0.3 + 1e-6
    assert capped.spec.posture == {"swing_height": 0.3}
    assert capped.cost > loose.cost + 0.1


TRANSMISSION = """<robot name="t" xmlns:drake="http://drake.mit.edu">
  <link name="a"><inertial><mass value="1"/>
    <inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
  <link name="b"><inertial><mass value="1"/>
    <inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 1 0"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <transmission name="t1"><type>transmission_interface/SimpleTransmission</type>
    <joint name="j1"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="m1"><mechanicalReduction>30</mechanicalReduction>{inertia}</actuator>
  </transmission>
</robot>"""


def test_armature_comes_from_a_transmission_only_with_a_rotor_inertia():
    with_inertia = TRANSMISSION.format(inertia='<drake:rotor_inertia value="6e-5"/>')
    assert transmission_armature(with_inertia) == {"j1": pytest.approx(6e-5 * 30**2)}
    assert transmission_armature(TRANSMISSION.format(inertia="")) == {}  # a ratio alone: none
    bad = TRANSMISSION.format(inertia='<drake:rotor_inertia value="-1"/>')
    with pytest.raises(RobotError, match="rotor inertia must be >= 0"):
        transmission_armature(bad)


def test_a_robot_takes_its_transmissions_armature_unless_robot_toml_gives_one(tmp_path):
    urdf = KNEE_BIPED.with_name("knee_biped.urdf").read_text()
    given = urdf.replace(
        "<mechanicalReduction>9</mechanicalReduction>",
        '<mechanicalReduction>9</mechanicalReduction><drake:rotor_inertia value="1e-4"/>',
    ).replace('<robot name="knee_biped">', '<robot name="knee_biped" xmlns:drake="drake">')
    (tmp_path / "knee_biped.urdf").write_text(given)
    data = tomllib.loads(KNEE_BIPED.read_text())
    robot = Robot(RobotDescription.from_dict(data, tmp_path, "robot.toml"))
    assert robot.armature_source == "URDF"
    for name in robot.description.actuated:
        assert robot.model.armature[robot.index(name)] == pytest.approx(1e-4 * 81)
    own = Robot(RobotDescription.from_dict({**data, "armature": 0.02}, tmp_path, "robot.toml"))
    assert own.armature_source == "robot.toml"
    assert own.model.armature[own.index("knee_l")] == pytest.approx(0.02)
    plain = gaitopt.load_robot(KNEE_BIPED)  # ratios, no rotor inertia: no armature
    assert plain.armature_source is None and not plain.model.armature.any()


def _description(**posture_table):
    path = robots_dir() / "core_biped" / "robot.toml"
    data = tomllib.loads(path.read_text())
    data["posture"] = posture_table
    return lambda: Robot(RobotDescription.from_dict(data, path.parent, str(path)))


def _resolved(**posture_table):
    """A description's posture, loaded and resolved as a gait problem does (before any solve)."""
    return lambda: posture.resolve(_description(**posture_table)())


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ({"tilt": 0}, r"posture.tilt must be an angle in degrees with 0 < tilt < 90, got 0"),
        ({"tilt": 90}, r"posture.tilt must be .* got 90"),
        ({"yaw": -5}, r"posture.yaw must be .* got -5"),
        ({"weight": -1e-3}, r"posture.weight must be a weight >= 0"),
        ({"acceleration": "x"}, r"posture.acceleration must be a number"),
        ({"height": [1.0, 2.0]}, r"posture.height \[1, 2\] m excludes the nominal pose's base"),
        ({"pitch": 3}, r"posture.pitch is not a posture key"),
        ({"swing_height": 0}, r"posture.swing_height must be a height in m > 0 \(inf lifts"),
        ({"swing_height": "high"}, r"posture.swing_height must be a number"),
    ],
)
def test_bad_posture_in_robot_toml_names_the_key(table, message):
    with pytest.raises(RobotError, match=message):
        _resolved(**table)()


def test_posture_height_bounds_base_z(core):
    robot = _description(height=[0.6, 1.0])()
    lo, hi = robot.position_bounds()
    assert (lo[robot.config_index("base_z")], hi[robot.config_index("base_z")]) == (0.6, 1.0)
    assert replace(core.description.posture) == Posture()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--robot", "core_biped", "--tilt", "0"], "--tilt must be an angle"),
        (["--robot", "core_biped", "--yaw", "90"], "--yaw must be an angle"),
        (["--robot", "core_biped", "--posture-weight", "-1"], "--posture-weight must be a weight"),
        (["--robot", "core_biped", "--acceleration-weight", "-2"], "--acceleration-weight"),
        (["--robot", "core_biped", "--height", "1.5,2"], "height [1.5, 2] m excludes"),
        (["--robot", "core_biped", "--swing-height", "-0.1"], "--swing-height must be a height"),
        (["--robot", "bolt", "--swing-height", "nan"], "--swing-height must be a finite"),
        (["--robot", "compass", "--tilt", "10"], "no free-flyer base to tilt, and its base does"),
        (["--robot", "five_link", "--yaw", "10"], "(--position-bound base_pitch=MIN,MAX)"),
    ],
)
def test_bad_posture_on_the_command_line_is_one_line_and_exit_2(args, message, capsys, monkeypatch):
    """In-process, with the solver replaced by a failure: refused before any solve."""
    from gaitopt.cli.commands import main
    from gaitopt.solving import solver

    def no_solve(*_, **__):
        raise AssertionError("a solve started")

    monkeypatch.setattr(solver.GaitSolver, "solve_spec", no_solve)
    width = ["--step-width", "0.2"] if "core_biped" in args else []
    try:
        status = main(["solve", *args, *width])
    except SystemExit as exc:  # argparse's own refusals
        status = exc.code
    err = capsys.readouterr().err
    assert status == 2, err
    assert message in err and len(err.strip().splitlines()) == 1, err

"""3D robots walk verified, upright and not degenerate, without invented rotor inertia (issue 23).

Every fact is measured independently of the optimizer: tilt and heading from scipy rotations of the
trajectory's quaternions, feet from numeric Pinocchio on a dense resampling, and the swing-velocity
cost against the Cauchy–Schwarz bound ∫θ̇² dt ≥ (θ(T) − θ(0))² / T, with θ = asin(dx / ℓ) from numeric
Pinocchio.
Slow (minutes each on 2 cores): ``pytest -m slow tests/test_walk3d.py``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial.transform import Rotation

import gaitopt
from gaitopt.model.robot import leg_length
from gaitopt.problem.formulation import GaitProblem
from gaitopt.results.metrics import dense_times, resample_q
from gaitopt.solving.solver import GaitSolver

pytestmark = pytest.mark.slow

KNEE_BIPED = (
    Path(__file__).resolve().parents[1] / "bench" / "fixtures" / "knee_biped" / "robot.toml"
)


def _dense(gait, robot, samples: int = 16) -> np.ndarray:
    return resample_q(robot, gait.times, gait.q, dense_times(gait.times, samples), gait.v)


def _feet(robot, qs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    model, data = robot.model, robot.model.createData()
    ids = [model.getFrameId(f) for f in robot.description.feet]
    out = []
    for q in qs:
        pin.framesForwardKinematics(model, data, q)
        out.append([data.oMf[i].translation.copy() for i in ids])
    out = np.array(out)
    return out[:, 0], out[:, 1]


def _check_walk(gait, robot, tilt_deg: float = 20.0, yaw_deg: float = 20.0) -> None:
    """Verified; base within its posture bounds (+ the state tolerance, which verification
    allows between the points); stance foot still; swing foot above ground, below ℓ/3."""
    assert gait.verified, gait.verification.get("verified_reasons")
    qs = _dense(gait, robot)
    R = Rotation.from_quat(qs[:, 3:7]).as_matrix()
    tilt = np.degrees(np.arccos(np.clip(R[:, 2, 2], -1, 1)))
    heading = np.degrees(np.arctan2(R[:, 1, 0], R[:, 0, 0]))
    margin = np.degrees(gait.tolerance)
    assert tilt.max() <= tilt_deg + margin, tilt.max()
    assert np.abs(heading).max() <= yaw_deg + margin, heading
    stance, swing = _feet(robot, qs)
    slip = np.linalg.norm(stance - stance[0], axis=1).max()
    assert slip <= 1e-3  # no slip (m)
    assert swing[:, 2].max() <= leg_length(robot) / 3
    assert swing[:, 2].min() >= -gait.tolerance  # clearance holds to the state tolerance
    # the gait's own report says the same (gaitopt.results.plausibility, another resampling)
    report = gait.summary()
    assert report["max_tilt_deg"] == pytest.approx(tilt.max(), abs=0.1)
    assert report["swing_peak_height"] == pytest.approx(swing[:, 2].max(), abs=1e-3)
    assert report["stance_slip"] == pytest.approx(slip, abs=1e-4)


@pytest.fixture(scope="module")
def core_solver():
    return GaitSolver(GaitProblem("core_biped", "lgr"))


def test_the_prototype_walks_upright_without_rotor_inertia(core_solver):
    robot = core_solver.problem.robot
    assert not robot.model.armature.any()
    gait = core_solver.solve(0.3, "effort", step_width=0.2)
    _check_walk(gait, robot)
    assert gait.verification["violations"]["posture"] <= gait.tolerance
    regularization = gait.solver_stats["regularization"]
    assert 0 < regularization["posture"] + regularization["acceleration"] < 0.1 * gait.cost


def test_tighter_posture_bounds_hold_on_the_trajectory(core_solver):
    gait = core_solver.solve(0.3, "effort", step_width=0.2, posture={"tilt": 4.0, "yaw": 5.0})
    assert gait.spec.posture["tilt"] == 4.0 and gait.spec.posture["yaw"] == 5.0
    _check_walk(gait, core_solver.problem.robot, tilt_deg=4.0, yaw_deg=5.0)


def test_swing_velocity_is_not_degenerate_on_the_prototype(core_solver):
    """The cost is bounded below by the swing angle's travel (Cauchy–Schwarz), far from the
    5e-15 a pelvis-to-toe angle held constant gave, and the toe stays low."""
    robot = core_solver.problem.robot
    gait = core_solver.solve(0.3, "swing-velocity", step_width=0.2)
    _check_walk(gait, robot)
    model, data = robot.model, robot.model.createData()

    def angle(q):
        pin.framesForwardKinematics(model, data, q)
        d = data.oMi[model.getJointId(robot.swing_hip)].translation
        d = d - data.oMf[model.getFrameId(robot.description.feet[1])].translation
        return np.arcsin(d[0] / robot.swing_reach)  # the fore-aft angle the cost measures

    travel = angle(gait.q[-1]) - angle(gait.q[0])
    bound = travel**2 / gait.step_time
    assert bound > 1e-2
    assert gait.cost >= 0.99 * bound


def test_the_swing_angle_cost_walks_bolt_under_its_swing_foot_ceiling():
    """Without a ceiling Bolt's swing-angle optimum raised its foot to 0.32-0.34 m (two thirds of
    its leg) and kicked; by default the foot stays below a third of the leg, the bound active."""
    robot = gaitopt.load_robot("bolt")
    gait = GaitSolver(GaitProblem(robot, "lgr")).solve(0.2, "swing-angle", step_width=0.127)
    assert gait.spec.posture["swing_height"] == pytest.approx(leg_length(robot) / 3, abs=1e-3)
    _check_walk(gait, robot)
    active = gait.summary()["active_bounds"]
    assert any(b.startswith("swing foot at its height bound") for b in active), active


def test_a_new_3d_biped_from_its_urdf_and_robot_toml_walks():
    robot = gaitopt.load_robot(KNEE_BIPED)
    assert not robot.model.armature.any()  # its transmissions give ratios, no rotor inertia
    gait = GaitSolver(GaitProblem(robot, "lgr")).solve(0.2, "effort", step_width=0.2)
    _check_walk(gait, robot)

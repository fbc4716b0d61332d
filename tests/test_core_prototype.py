"""The study's core-actuated 3D prototype: rotor inertia (armature, an option: its URDF gives none)
in the dynamics, checked against numeric Pinocchio on the model without it, and a verified walking
gait without any."""

from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest
import tomllib

import gaitopt
from gaitopt.model.robot import RobotDescription, RobotError, robots_dir
from gaitopt.problem.formulation import GaitProblem
from gaitopt.solving.solver import GaitSolver

TOML = robots_dir() / "core_biped" / "robot.toml"


@pytest.fixture(scope="module")
def core():
    return gaitopt.load_robot("core_biped")


@pytest.fixture(scope="module")
def geared(core):
    """The prototype with a geared motor's rotor inertia at every actuator (0.05 kg m²)."""
    armature = dict.fromkeys(core.description.actuated, 0.05)
    return gaitopt.model.robot.Robot(replace(core.description, armature=armature))


def _bare_model(robot) -> pin.Model:
    """The same URDF built by Pinocchio directly: no armature."""
    return pin.buildModelFromXML(robot.urdf_xml, pin.JointModelFreeFlyer())


def test_armature_is_each_actuated_joints_rotor_inertia(geared):
    core = geared
    bare = _bare_model(core)
    assert not bare.armature.any()
    rng = np.random.default_rng(5)
    q = pin.randomConfiguration(core.model, -np.ones(core.nq), np.ones(core.nq))
    v, a = rng.standard_normal(core.nv), rng.standard_normal(core.nv)
    expected = np.zeros(core.nv)
    for name in core.description.actuated:
        expected[core.index(name)] = 0.05
    # M(q) gains the rotor inertias on its diagonal, and the joint torques armature × acceleration
    M = pin.crba(core.model, core.model.createData(), q)
    M0 = pin.crba(bare, bare.createData(), q)
    np.testing.assert_allclose(np.triu(M - M0), np.diag(expected), atol=1e-12)
    tau = pin.rnea(core.model, core.model.createData(), q, v, a)
    tau0 = pin.rnea(bare, bare.createData(), q, v, a)
    np.testing.assert_allclose(tau - tau0, expected * a, atol=1e-10)
    # the symbolic dynamics the optimizer uses see them too
    symbolic = np.array(core.dynamics.rnea(q, v, a)).ravel()
    np.testing.assert_allclose(symbolic, tau, atol=1e-10)


def test_armature_can_name_joints_one_by_one(core):
    description = replace(core.description, armature={"hip_pitch_l": 0.2})
    robot = gaitopt.model.robot.Robot(description)
    expected = np.zeros(robot.nv)
    expected[robot.index("hip_pitch_l")] = 0.2
    np.testing.assert_array_equal(robot.model.armature, expected)


@pytest.mark.parametrize(
    ("armature", "message"),
    [
        (-0.1, "robot.toml: armature must be >= 0"),
        ({"knee": 0.1}, "armature names joint 'knee', which is not in the URDF"),
        ("heavy", "robot.toml: armature must be a number"),
        ({"core_pitch": -1.0}, "robot.toml: armature.core_pitch must be >= 0"),
    ],
)
def test_bad_armature_is_refused_by_name(armature, message):
    data = tomllib.loads(TOML.read_text())
    data["armature"] = armature
    with pytest.raises(RobotError, match=message):
        gaitopt.model.robot.Robot(RobotDescription.from_dict(data, TOML.parent, str(TOML)))


def test_the_core_prototype_walks_verified(core):
    """TL 0.3 m, 0.2 m wide, effort, no rotor inertia (its URDF gives none): verified at the
    default tolerance on the first mesh (the posture terms and the clearance's flat ends make
    its light pelvis well posed; see gaitopt.model.posture)."""
    assert not core.model.armature.any()
    solver = GaitSolver(GaitProblem(core, "lgr", 10, 4, costs=("effort",)))
    gait = solver.solve(0.3, "effort", step_width=0.2, refine=False)
    report = gait.verification
    assert gait.success and gait.verified, report.get("reasons")
    assert report["max_state_error"] < 1e-3 and report["periodicity_error"] < 1e-4
    data = core.model.createData()
    pin.framesForwardKinematics(core.model, data, gait.q[-1])
    swing = data.oMf[core.model.getFrameId("foot_r")].translation
    stance = data.oMf[core.model.getFrameId("foot_l")].translation
    np.testing.assert_allclose(swing - stance, [0.3, -0.2, 0.0], atol=1e-6)
    assert np.abs(gait.u).max() <= 40.0 + 1e-6


def test_the_consistent_guess_balances_the_dynamics_in_least_squares(core):
    """The core's default guess (``consistent_guess = true``): a = dv/dt, and at every point the
    torques and stance-foot force are the least-squares solution of RNEA(q, v, a) = B u + Jᵀ λ,
    checked with numeric Pinocchio (RNEA and the foot's world-aligned Jacobian)."""
    from gaitopt.problem.guess import default_guess

    assert core.description.consistent_guess
    built = GaitProblem(core, "lgr", 10, 4, costs=("effort",)).built
    T = 0.5
    w = default_guess(built, 0.3, T, 0.2)
    x, times = built.x, built.points() * T
    Q, V, A, U, L = (x.get(w, k) for k in ("q", "v", "a", "u", "lam"))
    np.testing.assert_allclose(A, np.gradient(V, times, axis=1))
    model, data = core.model, core.model.createData()
    foot, B = model.getFrameId("foot_l"), np.asarray(core.actuation)
    explained = 0
    for j in range(len(times)):
        q, v, a = Q[:, j], V[:, j], A[:, j]
        tau = pin.rnea(model, data, q, v, a)
        J = pin.computeFrameJacobian(model, data, q, foot, pin.LOCAL_WORLD_ALIGNED)[:3]
        M = np.hstack([B, J.T])
        residual = tau - M @ np.concatenate([U[:, j], L[:, j]])
        np.testing.assert_allclose(M.T @ residual, 0.0, atol=1e-8 * (1 + np.abs(tau).max()))
        explained += np.linalg.norm(residual) < np.linalg.norm(tau)
    assert explained == len(times)  # the efforts explain part of every point's dynamics


def test_consistent_guess_must_be_a_boolean():
    data = tomllib.loads(TOML.read_text())
    data["consistent_guess"] = "yes"
    with pytest.raises(RobotError, match="consistent_guess"):
        RobotDescription.from_dict(data, TOML.parent, str(TOML))

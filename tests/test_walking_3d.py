"""A 3D gait of a quaternion free-flyer (ODRI Bolt), re-checked with numeric Pinocchio: kinematics at
the boundaries, the contact dynamics and friction cone at the points, and forward simulation on the
manifold. The mesh is coarse to keep the test fast; the thresholds are the errors of that mesh."""

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

import gaitopt
from gaitopt.model.configuration import relabel
from gaitopt.problem.formulation import GaitProblem
from gaitopt.results.verify import ContactModel
from gaitopt.solving.solver import GaitError, GaitSolver

STEP, WIDTH = 0.15, 0.2


@pytest.fixture(scope="module")
def solver(bolt):
    return GaitSolver(GaitProblem(bolt, "lgr", 8, 4))


@pytest.fixture(scope="module")
def gait(solver):
    return solver.solve(STEP, "effort", step_width=WIDTH, refine=False)  # formulation facts


def _foot(robot, q, name):
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    return data.oMf[robot.model.getFrameId(name)].translation.copy()


def test_bolt_walks_with_unit_quaternions(gait):
    assert gait.success, gait.status
    norms = np.linalg.norm(gait.q[:, 3:7], axis=1)
    np.testing.assert_allclose(norms, 1.0, atol=1e-9)
    assert gait.spec.step_width == WIDTH


def test_feet_land_where_asked_by_numeric_kinematics(gait, bolt):
    np.testing.assert_allclose(_foot(bolt, gait.q[0], "FL_FOOT"), 0.0, atol=1e-8)
    np.testing.assert_allclose(_foot(bolt, gait.q[-1], "FR_FOOT"), [STEP, -WIDTH, 0.0], atol=1e-8)
    np.testing.assert_allclose(_foot(bolt, gait.q[-1], "FL_FOOT"), 0.0, atol=1e-3)
    # the trailing foot starts one step behind, on the other side's footprint line
    np.testing.assert_allclose(_foot(bolt, gait.q[0], "FR_FOOT"), [-STEP, -WIDTH, 0], atol=1e-3)


def test_points_satisfy_numeric_contact_dynamics_in_the_cone(gait, bolt):
    contact = ContactModel(bolt)
    mu = gait.spec.friction
    for j in range(len(gait.times)):
        a, lam = contact.forward(gait.q[j], gait.v[j], gait.u[j], "FL_FOOT")
        np.testing.assert_allclose(a, gait.a[j], atol=1e-6)
        np.testing.assert_allclose(lam, gait.lam[j], atol=1e-6)
        assert np.hypot(lam[0], lam[1]) <= mu * lam[2] + 1e-8


def test_periodicity_through_impact_and_mirror_by_numeric_pinocchio(gait, bolt):
    contact = ContactModel(bolt)
    v_plus, impulse = contact.impact(gait.q[-1], gait.v[-1], "FR_FOOT")
    np.testing.assert_allclose(v_plus, gait.v_plus, atol=1e-8)
    np.testing.assert_allclose(bolt.symmetry @ v_plus, gait.v[0], atol=1e-8)
    q0 = relabel(bolt, gait.q[-1], STEP, WIDTH)
    np.testing.assert_allclose(pin.difference(bolt.model, gait.q[0], q0), 0.0, atol=1e-8)
    assert impulse[2] > 0


def test_forward_simulation_on_the_manifold(gait):
    ver = gait.verification
    assert ver["engine"] == "pinocchio"
    assert ver["max_position_error"] < 2e-3
    assert ver["max_end_error"] < 0.1
    assert ver["periodicity_error"] < 3e-2
    assert ver["max_violation"] < 3e-3
    assert ver["impact_valid"] is True


def test_the_base_sways_sideways(gait):
    sway = np.ptp(gait.coordinate("base_y"))
    assert sway > 1e-3  # the planar model cannot sway; a 3D step shifts weight over the stance foot


def test_friction_cone_rejects_a_force_outside_it(solver, gait):
    built = solver.built
    g = ca.Function("g", [built.nlp["x"], built.nlp["p"]], [built.nlp["g"]])
    block = built.constraint_block("friction[3]")
    p = np.zeros(built.p.size)
    built.p.put(p, "friction", 0.8)
    w = gait.warm["x"].copy()
    lam = built.x.get(w, "lam").copy()
    assert float(g(w, p)[block]) >= 0.0  # the solved force is inside
    lam[:, 3] = [0.7, 0.6, 1.0]  # |λ_T| = 0.92 > μ λ_N = 0.8
    built.x.put(w, "lam", lam)
    assert float(g(w, p)[block]) < built.lbg[block][0]
    lam[:, 3] = [0.5, 0.6, 1.0]  # |λ_T| = 0.78 < 0.8
    built.x.put(w, "lam", lam)
    assert float(g(w, p)[block]) > 0.0


def test_unreachable_step_width_is_refused(solver):
    with pytest.raises(GaitError, match="step width 1.5 m .* beyond what the hips"):
        solver.spec(STEP, step_width=1.5)


def test_planar_robot_has_no_step_width():
    solver = GaitSolver(GaitProblem("compass"))
    with pytest.raises(GaitError, match="planar.*step width must be 0"):
        solver.spec(0.5, step_width=0.1)


@pytest.mark.parametrize(
    ("name", "driven"),
    [
        ("core_biped", {"core_pitch", "core_roll", "hip_pitch_l", "hip_roll_l"}),
        ("core_biped_passive", {"hip_pitch_l", "hip_roll_l", "hip_pitch_r", "hip_roll_r"}),
    ],
)
def test_core_prototype_variants_share_one_body(name, driven):
    robot = gaitopt.load_robot(name, torso_mass=8.0)
    assert robot.nq == 13 and robot.nv == 12
    assert driven <= set(robot.description.actuated)
    assert ("core_pitch" in robot.description.actuated) == (name == "core_biped")
    # xacro parameters reach the model: 8 kg torso + pelvis 2 + legs 2 x 3 + small links 0.5
    assert robot.total_mass == pytest.approx(16.3)
    model, data = robot.model, robot.model.createData()
    q = pin.neutral(model)
    pin.framesForwardKinematics(model, data, q)
    foot = data.oMf[model.getFrameId("foot_r")].translation
    np.testing.assert_allclose(foot, [0.0, -0.1, -0.8], atol=1e-12)  # hip_width / 2, leg_length


def test_a_3d_walk_puts_each_step_on_its_footprints(gait, bolt):
    from viz._common import frame_positions, walk

    times, configs, index = walk(gait, bolt, steps=3, fps=60)
    feet = frame_positions(bolt, configs, ["FL_FOOT", "FR_FOOT"])
    # step 1 stands on the right foot where step 0 put it; step 2 on the left, two steps ahead
    np.testing.assert_allclose(
        feet["FR_FOOT"][index == 1],
        np.broadcast_to([STEP, -WIDTH, 0.0], (np.sum(index == 1), 3)),
        atol=1e-3,
    )
    np.testing.assert_allclose(
        feet["FL_FOOT"][index == 2],
        np.broadcast_to([2 * STEP, 0, 0], (np.sum(index == 2), 3)),
        atol=1e-3,
    )
    np.testing.assert_allclose(np.linalg.norm(configs[:, 3:7], axis=1), 1.0, atol=1e-9)


def test_warm_start_guesses_stay_on_the_manifold(gait, bolt):
    from gaitopt.problem.guess import default_guess, resample_gait

    other = GaitProblem(bolt, "hermite-simpson", 5).built
    for w in (resample_gait(other, gait), default_guess(other, STEP, 0.35, WIDTH)):
        Q = other.x.get(w, "q")
        np.testing.assert_allclose(np.linalg.norm(Q[3:7], axis=0), 1.0, atol=1e-12)
    # the default guess's poses stand on the stance foot with the swing foot where asked
    w = default_guess(other, STEP, 0.35, WIDTH)
    Q = other.x.get(w, "q")
    np.testing.assert_allclose(_foot(bolt, Q[:, 0], "FL_FOOT"), 0.0, atol=1e-6)
    np.testing.assert_allclose(_foot(bolt, Q[:, -1], "FR_FOOT"), [STEP, -WIDTH, 0], atol=1e-6)


def test_the_sway_descriptor_is_the_hips_sideways_travel_over_the_leg(gait, bolt):
    """Stagger's 3D clause reads ``sway``: the hip frame's world-y travel (here by numeric
    forward kinematics at the gait's points; the descriptor samples between them too) over the
    leg length along the chain (:func:`gaitopt.model.robot.leg_length`)."""
    import pinocchio as pin

    from gaitopt.model.robot import leg_length
    from gaitopt.styles.descriptors import gait_descriptors

    data = bolt.model.createData()
    hip = bolt.model.getFrameId(bolt.description.hip_frame)
    ys = []
    for q in gait.q:
        pin.framesForwardKinematics(bolt.model, data, q)
        ys.append(data.oMf[hip].translation[1])
    sway = gait_descriptors(gait, bolt)["sway"]
    assert sway * leg_length(bolt) == pytest.approx(np.ptp(ys), rel=0.02)
    assert sway > 0

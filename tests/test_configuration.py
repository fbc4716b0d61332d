"""Configuration manifolds: the quaternion free-flyer's chart against numeric Pinocchio, the manifold
collocation defects against a Lie-group integration done independently, and the mirror map."""

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

import gaitopt
from gaitopt.model.configuration import ConfigurationSpace, configuration_symmetry, relabel
from gaitopt.model.robot import RobotDescription, RobotError
from gaitopt.problem.transcription import make_transcription


@pytest.fixture(scope="module")
def space(bolt):
    return ConfigurationSpace(bolt)


def _random_q(model, rng):
    q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
    q[:3] = rng.standard_normal(3)
    return q


def test_chart_matches_numeric_pinocchio(bolt, space):
    rng, model = np.random.default_rng(1), bolt.model
    for _ in range(5):
        q0 = _random_q(model, rng)
        q1 = pin.integrate(model, q0, 0.5 * rng.standard_normal(model.nv))
        v = rng.standard_normal(model.nv)
        xi = np.array(space.difference(q0, q1)).ravel()
        np.testing.assert_allclose(xi, pin.difference(model, q0, q1), atol=1e-12)
        rate = np.array(space.chart_rate(q0, q1, v)).ravel()
        np.testing.assert_allclose(rate, pin.dDifference(model, q0, q1, pin.ARG1) @ v, atol=1e-12)
        back = np.array(space.integrate(q0, xi)).ravel()
        np.testing.assert_allclose(pin.difference(model, q1, back), 0.0, atol=1e-12)


def test_joint_chart_rate_is_the_derivative_of_the_chart(bolt):
    """ξ̇ of the polynomial chart against a central difference along numeric pin.integrate."""
    space, model, rng = ConfigurationSpace(bolt, "joint"), bolt.model, np.random.default_rng(5)
    for _ in range(5):
        q0 = _random_q(model, rng)
        q = pin.integrate(model, q0, 0.5 * rng.standard_normal(model.nv))
        v, eps = rng.standard_normal(model.nv), 1e-6

        def chart(x, q0=q0):
            return np.array(space.chart_point(q0, x)).ravel()

        numeric = chart(pin.integrate(model, q, eps * v)) - chart(pin.integrate(model, q, -eps * v))
        rate = np.array(space.chart_point_rate(q0, q, v)).ravel()
        np.testing.assert_allclose(rate, numeric / (2 * eps), atol=1e-8)
        np.testing.assert_allclose(chart(q0), 0.0, atol=1e-15)


def _lie_midpoint(model, q0, velocity, times, substeps=2000):
    """q at ``times`` with q̇ = v(t) on the group, by small midpoint steps of pin.integrate
    (no chart involved)."""
    q, t, out = q0.copy(), 0.0, []
    for t_next in times:
        dt = (t_next - t) / substeps
        for n in range(substeps):
            q = pin.integrate(model, q, dt * velocity(t + (n + 0.5) * dt))
        t = t_next
        out.append(q.copy())
    return np.array(out).T


def _defects(space, tr, T, q0, velocity, acceleration, euclidean=False):
    tau = tr.points() * T
    Q = _lie_midpoint(space.model, q0, velocity, tau)
    V = np.array([velocity(t) for t in tau]).T
    Vdot = np.array([acceleration(t) for t in tau]).T
    h = T / tr.intervals
    if euclidean:  # raw coordinates, as if q̇ = v held for the quaternion's vector part
        parts = tr.defects(ca.DM(np.delete(Q, 6, axis=0)), ca.DM(V), h)
    else:
        parts = space.defects(tr, ca.DM(Q), ca.DM(V), ca.DM(Vdot), h)
    return np.abs(np.concatenate([np.array(ca.evalf(d)).ravel() for d in parts])).max()


@pytest.mark.parametrize("chart", ["joint", "pinocchio"])
def test_manifold_defects_vanish_on_a_true_motion(bolt, chart):
    """A base spinning and translating (v varying in time) integrated on the group: the chart
    defects at the LGR points shrink at the scheme's order; the naive Euclidean ones do not."""
    rng = np.random.default_rng(2)
    v0, v1 = 3.0 * rng.standard_normal(bolt.nv), 3.0 * rng.standard_normal(bolt.nv)

    def velocity(t):
        return v0 + np.sin(5.0 * t) * v1

    def acceleration(t):
        return 5.0 * np.cos(5.0 * t) * v1

    q0, T = _random_q(bolt.model, rng), 0.2
    space = ConfigurationSpace(bolt, chart)
    assert space.chart == chart
    coarse = _defects(space, make_transcription("lgr", 2, 4), T, q0, velocity, acceleration)
    fine = _defects(space, make_transcription("lgr", 4, 4), T, q0, velocity, acceleration)
    assert fine < 1e-4
    assert coarse / fine > 16.0  # at least fourth order in h
    naive = _defects(space, make_transcription("lgr", 4, 4), T, q0, velocity, acceleration, True)
    assert naive > 1e-2


def test_unit_norm_residual(space):
    q = pin.neutral(space.model)
    assert float(ca.evalf(ca.sumsqr(space.unit_norms(ca.DM(q))))) == 0.0
    q[3:7] *= 1.1
    assert float(ca.evalf(space.unit_norms(ca.DM(q)))[0]) == pytest.approx(0.21)


def test_mirror_map_is_an_involution_and_swaps_the_feet(bolt):
    rng, model = np.random.default_rng(3), bolt.model
    data = model.createData()
    Sq = configuration_symmetry(bolt)
    reflect = np.diag([1.0, -1.0, 1.0])

    def foot(q, name):
        pin.framesForwardKinematics(model, data, q)
        return data.oMf[model.getFrameId(name)].translation.copy()

    for _ in range(5):
        q = _random_q(model, rng)
        np.testing.assert_allclose(Sq @ (Sq @ q), q, atol=0)
        np.testing.assert_allclose(bolt.symmetry @ bolt.symmetry, np.eye(bolt.nv))
        # a left step seen in the mirror is a right step: each foot lands where the other's mirror is
        np.testing.assert_allclose(
            foot(Sq @ q, "FL_FOOT"), reflect @ foot(q, "FR_FOOT"), atol=1e-12
        )
        np.testing.assert_allclose(
            foot(Sq @ q, "FR_FOOT"), reflect @ foot(q, "FL_FOOT"), atol=1e-12
        )


def test_relabel_puts_the_landed_foot_at_the_origin(bolt):
    model, data = bolt.model, bolt.model.createData()
    rng = np.random.default_rng(4)
    q = _random_q(model, rng)
    pin.framesForwardKinematics(model, data, q)
    swing = data.oMf[model.getFrameId("FR_FOOT")].translation
    q[:2] += np.array([0.15, -0.1]) - swing[:2]  # the swing foot at (TL, -W) = (0.15, -0.1)
    q0 = relabel(bolt, q, 0.15, 0.1)
    pin.framesForwardKinematics(model, data, q0)
    np.testing.assert_allclose(
        data.oMf[model.getFrameId("FL_FOOT")].translation[:2], 0.0, atol=1e-12
    )


def _description(**changes):
    path = gaitopt.model.robot.robots_dir() / "bolt" / "robot.toml"
    import tomllib

    data = tomllib.loads(path.read_text())
    data.update(changes)
    return RobotDescription.from_dict(data, base=path.parent, source="test")


def test_free_flyer_without_mirror_map_is_refused():
    with pytest.raises(RobotError, match="free-flyer robot needs a mirror map"):
        gaitopt.model.robot.Robot(_description(symmetry={}))


def test_mirror_map_that_is_not_an_involution_is_refused():
    sym = {"swap": [["FL_HAA", "FR_HAA"]], "negate": ["base_y", "base_wx", "base_wz", "FL_HAA"]}
    with pytest.raises(RobotError, match="not an involution.*FL_HAA"):
        gaitopt.model.robot.Robot(_description(symmetry=sym))


def test_mirror_map_that_is_not_a_reflection_is_refused():
    swap = [["FL_HAA", "FR_HAA"], ["FL_HFE", "FR_HFE"], ["FL_KFE", "FR_KFE"]]
    sym = {"swap": swap, "negate": ["base_y", "FL_HAA", "FR_HAA"]}
    with pytest.raises(RobotError, match="not a reflection"):
        gaitopt.model.robot.Robot(_description(symmetry=sym))


def test_missing_foot_frame_is_refused():
    with pytest.raises(RobotError, match="frame 'FL_TOE' is not in the URDF"):
        gaitopt.model.robot.Robot(_description(feet=["FL_TOE", "FR_FOOT"]))


def test_unknown_example_robot_data_file_is_refused():
    with pytest.raises(RobotError, match="not in example-robot-data"):
        _description(urdf="example-robot-data:nobody_description/robots/nobody.urdf")

"""Turning: the heading-changing relabelling against numeric Pinocchio SE(3), its consistency with
the mirror map, and a Bolt stride whose measured heading change is twice the per-step turn, re-checked
by forward simulation with numeric Pinocchio. The mesh is coarse to keep the test fast; thresholds
are that mesh's errors (as in test_walking_3d)."""

import math

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

import gaitopt
from gaitopt.inputs import InputError
from gaitopt.model.configuration import configuration_symmetry, relabel, turn
from gaitopt.problem.formulation import GaitProblem
from gaitopt.results.gait import Gait
from gaitopt.results.stride import Stride
from gaitopt.results.verify import ContactModel
from gaitopt.solving.solver import GaitError
from gaitopt.solving.stride import StrideSolver, simulated_end

STEP, WIDTH, PSI = 0.15, 0.2, 0.15
P = np.diag([1.0, -1.0, 1.0])  # the reflection y -> -y


@pytest.fixture(scope="module")
def configs(bolt):
    rng = np.random.default_rng(3)
    model = bolt.model
    out = []
    for _ in range(4):
        q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
        q[:3] = rng.uniform(-0.5, 0.5, 3)
        out.append(q)
    return out


def _frame(psi, x, y) -> pin.SE3:
    return pin.SE3(pin.rpy.rpyToMatrix(0.0, 0.0, psi), np.array([x, y, 0.0]))


def _mirror(M: pin.SE3) -> pin.SE3:
    return pin.SE3(P @ M.rotation @ P, P @ M.translation)


def _foot(robot, q, name):
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    return data.oMf[robot.model.getFrameId(name)].translation.copy()


def _same_pose(robot, qa, qb, atol=1e-12):
    np.testing.assert_allclose(pin.difference(robot.model, qa, qb), 0.0, atol=atol)


def test_turn_is_the_se3_change_of_frame(bolt, configs):
    for q in configs:
        seen = turn(bolt, q, 0.4, (0.3, -0.1))
        expected = _frame(0.4, 0.3, -0.1).inverse() * pin.XYZQUATToSE3(q[:7])
        np.testing.assert_allclose(
            pin.XYZQUATToSE3(seen[:7]).homogeneous, expected.homogeneous, atol=1e-14
        )
        np.testing.assert_array_equal(seen[7:], q[7:])  # joints do not see the frame


def test_relabel_with_heading_moves_then_mirrors(bolt, configs):
    for q in configs:
        out = relabel(bolt, q, STEP, WIDTH, PSI)
        base = _mirror(_frame(PSI, STEP, -WIDTH).inverse() * pin.XYZQUATToSE3(q[:7]))
        np.testing.assert_allclose(
            pin.XYZQUATToSE3(out[:7]).homogeneous, base.homogeneous, atol=1e-14
        )
        # legs swap: the new stance (left) foot is the old right foot, seen from the turned frame
        right = _frame(PSI, STEP, -WIDTH).inverse().act(_foot(bolt, q, "FR_FOOT"))
        np.testing.assert_allclose(_foot(bolt, out, "FL_FOOT"), P @ right, atol=1e-12)


def test_turning_then_mirroring_is_mirroring_then_the_opposite_turn(bolt, configs):
    Sq = configuration_symmetry(bolt)
    for q in configs:
        _same_pose(bolt, Sq @ (Sq @ q), q)  # the mirror is an involution
        lhs = Sq @ turn(bolt, q, PSI, (STEP, -WIDTH))
        rhs = turn(bolt, Sq @ q, -PSI, (STEP, WIDTH))
        _same_pose(bolt, lhs, rhs)
        # two relabellings compose as the SE(3) product of their (mirrored) frames
        back = relabel(bolt, relabel(bolt, q, STEP, WIDTH, PSI), -STEP, WIDTH, -PSI)
        moved = _frame(PSI, STEP, -WIDTH) * _mirror(_frame(-PSI, -STEP, -WIDTH))
        expected = moved.inverse() * pin.XYZQUATToSE3(q[:7])
        np.testing.assert_allclose(
            pin.XYZQUATToSE3(back[:7]).homogeneous, expected.homogeneous, atol=1e-13
        )
        # no heading: exactly the straight relabelling every one-step gait uses
        np.testing.assert_allclose(
            relabel(bolt, q, STEP, WIDTH, 1e-300), relabel(bolt, q, STEP, WIDTH), atol=1e-15
        )


def test_symbolic_heading_matches_numbers(bolt, configs):
    q, h = ca.SX.sym("q", bolt.nq), ca.SX.sym("h")
    fn = ca.Function("relabel", [q, h], [relabel(bolt, q, STEP, WIDTH, h)])
    for value in configs:
        np.testing.assert_allclose(
            np.array(fn(value, -0.3)).ravel(), relabel(bolt, value, STEP, WIDTH, -0.3), atol=1e-15
        )


# --- a Bolt stride -------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def strides(bolt):
    solver = StrideSolver(GaitProblem(bolt, "lgr", 8, 4))
    straight = solver.step_solver.solve(STEP, "effort", step_width=WIDTH, refine=False)
    turning = solver.solve(STEP, PSI, "effort", step_width=WIDTH, guess=straight, refine=False)
    return straight, turning, solver


def _world_yaw_of_b_end(robot, stride: Stride, q_end) -> float:
    """Yaw of step B's end pose in step A's frame: un-mirror, then B's frame (A's landing, turned)."""
    end = _frame(PSI, STEP, -WIDTH) * _mirror(pin.XYZQUATToSE3(q_end[:7]))
    return math.atan2(end.rotation[1, 0], end.rotation[0, 0])


@pytest.mark.slow
def test_a_turning_stride_changes_heading_by_twice_the_turn(strides, bolt):
    _, stride, _ = strides
    assert stride.success, stride.status
    a, b = stride.steps
    start = pin.XYZQUATToSE3(a.q[0][:7]).rotation
    yaw0 = math.atan2(start[1, 0], start[0, 0])
    # from the solution
    assert _world_yaw_of_b_end(bolt, stride, b.q[-1]) - yaw0 == pytest.approx(2 * PSI, abs=1e-8)
    assert stride.heading_change == pytest.approx(2 * PSI, abs=1e-8)
    # from forward simulation of step B's last interval with numeric Pinocchio
    q_sim, _ = simulated_end(bolt, ContactModel(bolt), b)
    assert _world_yaw_of_b_end(bolt, stride, q_sim) - yaw0 == pytest.approx(2 * PSI, abs=5e-3)
    # each step still lands where the one-step problem puts it, in its own frame
    for step in stride.steps:
        np.testing.assert_allclose(_foot(bolt, step.q[0], "FL_FOOT"), 0.0, atol=1e-8)
        np.testing.assert_allclose(
            _foot(bolt, step.q[-1], "FR_FOOT"), [STEP, -WIDTH, 0.0], atol=1e-8
        )


@pytest.mark.slow
def test_stride_steps_verify_on_their_own_dynamics(strides):
    straight, stride, _ = strides
    for step in stride.steps:
        ver = step.verification
        assert ver["engine"] == "pinocchio"
        assert ver["max_position_error"] < 3e-3  # the coarse mesh's error, as a straight step's
        assert ver["max_violation"] < 5e-3  # between the points: a coarse mesh
        assert ver["impact_valid"] is True
        assert ver["periodic_with"] == "the other step of its stride"
    links = stride.verification["link_errors"]
    assert max(links.values()) < 3e-2
    # the steps differ: a turning step is not the mirror image of the next one
    a, b = stride.steps
    assert np.abs(a.q - b.q).max() > 1e-2
    assert np.abs(a.q - straight.q).max() > 1e-2


@pytest.mark.slow
def test_the_mirror_image_of_a_left_turn_is_a_right_turn(strides):
    _, stride, solver = strides
    n = solver.step_solver.built.x.size
    x = stride.warm["x"]
    left = solver.link_residuals(x, STEP, WIDTH, PSI)
    swapped = np.concatenate([x[n:], x[:n]])  # step B (in its mirrored frame) first, then step A
    right = solver.link_residuals(swapped, STEP, WIDTH, -PSI)
    assert np.abs(left).max() < 1e-8 and np.abs(right).max() < 1e-8
    straight = solver.link_residuals(swapped, STEP, WIDTH, 0.0)
    assert np.abs(straight).max() > 0.1  # the links do see the turn


@pytest.mark.slow
def test_a_stride_warm_starts_a_neighbouring_turn(strides):
    _, stride, solver = strides
    more = solver.solve(STEP, 1.5 * PSI, "effort", step_width=WIDTH, guess=stride, verify=False)
    assert more.success, more.status
    assert more.heading_change == pytest.approx(3 * PSI, abs=1e-8)


def test_bad_turning_input_is_refused(bolt):
    solver = StrideSolver(GaitProblem(bolt, "lgr", 8, 4))
    with pytest.raises(InputError, match="turning must be a finite number"):
        solver.solve(STEP, float("nan"), step_width=WIDTH)


def test_planar_robots_cannot_turn():
    compass = gaitopt.load_robot("compass")
    with pytest.raises(ValueError, match="'compass' has no free-flyer base.*turning must be 0"):
        relabel(compass, np.zeros(compass.nq), 0.5, 0.0, 0.1)
    with pytest.raises(GaitError, match="no free-flyer base, so no yaw to turn"):
        StrideSolver(GaitProblem(compass)).solve(0.5, 0.1)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--turning", "0.1"], "'compass' has no free-flyer base"),
        (["--turning", "nan"], "argument --turning: must be a finite number"),
    ],
)
def test_cli_refuses_bad_turning_in_one_line(argv, message, capsys, tmp_path, monkeypatch):
    from gaitopt.cli import main

    monkeypatch.chdir(tmp_path)
    try:
        status = main(["solve", *argv])
    except SystemExit as exc:  # the parser's own refusal
        status = exc.code
    assert status == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
    assert not list(tmp_path.iterdir())  # nothing written


@pytest.mark.slow
def test_both_steps_refine_on_one_mesh_with_every_break_either_asks_for(strides, bolt):
    from gaitopt.results.verify import DEFAULT_TOLERANCE
    from gaitopt.solving.mesh import LADDER, Budget, propose
    from gaitopt.solving.stride import shared_mesh

    _, stride, _ = strides
    mesh = shared_mesh(stride, bolt, DEFAULT_TOLERANCE, Budget())
    assert mesh.intervals in LADDER and mesh.fractions.sum() == pytest.approx(1.0)
    breaks = np.cumsum(mesh.fractions)
    for step in stride.steps:
        asked = propose(step, bolt, DEFAULT_TOLERANCE, Budget())
        assert asked is not None  # the coarse mesh misses the tolerance (see the errors above)
        assert mesh.degree >= asked.degree
        for b in np.cumsum(asked.fractions):
            assert np.min(np.abs(breaks - b)) < 1e-9


@pytest.mark.slow
def test_a_stride_is_drawn_as_its_two_steps_in_turn(strides, bolt, tmp_path):
    from gaitopt.cli.show import stride_steps
    from viz import snapshot_figure
    from viz._common import frame_positions, walk

    _, stride, _ = strides
    a, b = stride.steps
    times, configs, index = walk(stride.steps, bolt, steps=3, fps=60)
    assert np.all(np.diff(times) > 0)
    feet = frame_positions(bolt, configs, ["FL_FOOT", "FR_FOOT"])
    # each step's stance foot stands where the step before landed: step 1 on A's landing point,
    # step 2 on B's (B's frame is A's landing turned by psi; B lands at (TL, -W) mirrored in it)
    landing_b = _frame(PSI, STEP, -WIDTH).act(P @ np.array([STEP, -WIDTH, 0.0]))
    for k, foot, expected in ((0, "FL_FOOT", [0, 0, 0]), (1, "FR_FOOT", [STEP, -WIDTH, 0])):
        np.testing.assert_allclose(feet[foot][index == k][0], expected, atol=1e-8)  # a point
        # between the points the interpolated stance foot stays within this coarse mesh's error
        assert np.abs(feet[foot][index == k] - expected).max() < 1e-3
    np.testing.assert_allclose(feet["FL_FOOT"][index == 2][0], landing_b, atol=1e-8)
    # and the walk turns by psi per step: step 2 starts at A's start heading + 2 psi
    start = configs[index == 2][0]
    yaw = math.atan2(*pin.XYZQUATToSE3(start[:7]).rotation[[1, 0], 0])
    yaw0 = math.atan2(*pin.XYZQUATToSE3(a.q[0][:7]).rotation[[1, 0], 0])
    assert yaw - yaw0 == pytest.approx(2 * PSI, abs=1e-6)
    # the snapshot shows both steps in three views; the files of a stride pair up in `show`
    fig = snapshot_figure(stride.steps, bolt, n=4, path=tmp_path / "stride.png")
    side, front, top = fig.axes
    gids = {line.get_gid() for line in top.lines}
    assert {"link:base_link:7", "swing_path", "swing_path:1", "stance_foot:1"} <= gids
    (marker,) = [line for line in top.lines if line.get_gid() == "stance_foot:1"]
    np.testing.assert_allclose(marker.get_xydata()[0], [STEP, -WIDTH], atol=1e-6)
    paths = [a.save(tmp_path / "turn.A.npz"), b.save(tmp_path / "turn.B.npz")]
    for path in paths:
        pair = stride_steps(Gait.load(path), path)
        assert [g.solver_stats["stride"]["step"] for g in pair] == ["A", "B"]

"""Adaptive meshes and verified gaits: each gait is refined until forward simulation confirms it.

The facts held here are independent of the refinement code: the verification's own forward
simulation (numeric Pinocchio) for the errors and path constraints between the points; the values
an independent implementation converged to on fine meshes (N = 320 Hermite–Simpson) for the
optima; exact polynomial facts for non-uniform meshes.
"""

import math
import sqlite3

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest
from library_fixtures import compass_gait

from gaitopt.library.store import Library
from gaitopt.model.robot import load_robot
from gaitopt.problem.formulation import GaitProblem
from gaitopt.problem.transcription import Radau, make_transcription
from gaitopt.results.gait import GaitSpec
from gaitopt.results.verify import ContactModel, Tolerance, assess, local_grid
from gaitopt.solving.mesh import (
    LADDER,
    MERGE_SHARE,
    RELAX_ROUNDS,
    RELAX_WORTH,
    Budget,
    Mesh,
    _coarsen,
    _Run,
    _same,
    propose,
    refine_to,
)
from gaitopt.solving.solver import GaitError, GaitSolver, as_tolerance

#: Converged optima at TL = 0.5 of an independent implementation (see the refinement issue).
INDEPENDENT = {"effort": 10.1523, "swing-velocity": 0.32341, "constant": 55.075}


@pytest.fixture(scope="module")
def compass():
    return load_robot("compass")


@pytest.fixture(scope="module")
def solver():
    return GaitSolver(GaitProblem("compass", "lgr"))


# --- non-uniform meshes -----------------------------------------------------------------------
def test_defects_and_quadrature_are_exact_on_a_non_uniform_mesh():
    tr = Radau(5, 3)
    mesh = np.array([0.1, 0.35, 0.05, 0.3, 0.2])
    T = 1.3
    t = tr.points(mesh) * T
    rng = np.random.default_rng(1)
    coeffs = rng.normal(size=4)  # cubic: LGR of degree 3 is exact for it
    x, xdot = np.polyval(coeffs, t)[None, :], np.polyval(np.polyder(coeffs), t)[None, :]
    residuals = tr.defects(ca.DM(x), ca.DM(xdot), T * mesh)
    assert max(float(np.max(np.abs(np.array(ca.evalf(r))))) for r in residuals) < 1e-10
    for degree in range(5):  # Radau quadrature of degree 3 is exact to degree 4
        exact = T ** (degree + 1) / (degree + 1)
        assert T * tr.quadrature(mesh) @ t**degree == pytest.approx(exact, rel=1e-12)
    np.testing.assert_allclose(tr.mesh_of(t), mesh, rtol=1e-12)


def test_a_mesh_must_be_positive_fractions_summing_to_one():
    tr = Radau(3, 4)
    with pytest.raises(ValueError, match="3 positive fractions summing to 1"):
        tr.points(np.array([0.5, 0.5, 0.1]))
    with pytest.raises(ValueError, match="positive"):
        tr.points(np.array([0.5, 0.6, -0.1]))


# --- the next mesh ----------------------------------------------------------------------------
def _gait_with_errors(errors, u=None, degree=4):
    """A compass gait on a uniform LGR mesh whose verification reports ``errors`` per interval."""
    n = len(errors)
    tr = make_transcription("lgr", n, degree)
    gait = compass_gait(points=tr.n_points, intervals=n, degree=degree, scheme="lgr")
    gait.times = tr.points() * gait.step_time
    if u is not None:
        gait.u = u(gait.times)
    gait.verification = {
        "interval_state_errors": list(errors),
        "max_state_error": max(errors),
        "interval_violations": {},
    }
    return gait


def test_intervals_far_above_the_tolerance_are_split_and_far_below_merged(compass):
    errors = [1e-6, 1e-6, 1e-6, 1e-6, 5e-2, 1e-6, 1e-6, 1e-6, 1e-6, 1e-6]
    gait = _gait_with_errors(errors)
    mesh = propose(gait, compass, Tolerance())
    assert mesh is not None and mesh.intervals in LADDER and mesh.degree == 4
    assert mesh.fractions.sum() == pytest.approx(1.0) and np.all(mesh.fractions > 0)
    breaks = np.concatenate([[0.0], np.cumsum(mesh.fractions)])
    inside = (breaks > 0.4 + 1e-9) & (breaks < 0.5 - 1e-9)
    # need = 5e-2 / 5e-4 = 100: ceil(100^(1/5)) = 3 parts (then maybe halved to fill the ladder)
    assert inside.sum() >= 2
    # the quiet intervals were merged in pairs before padding: the widest is wider than 1/10
    assert mesh.fractions.max() >= 0.1 - 1e-12


def test_a_round_merges_at_most_an_eighth_of_the_intervals_the_quietest_first():
    fractions = np.full(64, 1 / 64)
    breaks = np.concatenate([[0.0], np.cumsum(fractions)])
    need = np.full(64, 1e-6)
    need[:16] = 1e-3  # quiet, but less so
    kept = _coarsen(breaks, need, fractions, degree=4)
    assert len(breaks) - len(kept) == 64 // MERGE_SHARE
    dropped = np.setdiff1d(np.round(breaks, 12), np.round(kept, 12))
    assert np.all(dropped > 16 / 64)  # the quietest pairs went first


def test_a_smooth_gait_with_evenly_spread_errors_raises_the_degree(compass):
    gait = _gait_with_errors([4e-3] * 10)
    mesh = propose(gait, compass, Tolerance())
    assert mesh == Mesh(mesh.fractions, 6) and mesh.intervals == 10


def test_an_unresolved_mesh_is_split_even_where_its_error_is_evenly_spread(compass):
    # need = 0.3 / 5e-4 = 600 > (4 + 1)²: two more degrees cannot give that, smaller intervals can
    mesh = propose(_gait_with_errors([0.3] * 10), compass, Tolerance())
    assert mesh.degree == 4 and mesh.intervals > 10


def test_a_refinement_that_would_return_to_a_tried_mesh_only_splits(compass):
    errors = [1e-6, 1e-6, 1e-6, 1e-6, 5e-2, 1e-6, 1e-6, 1e-6, 1e-6, 1e-6]
    run = _Run(_gait_with_errors(errors), compass, None, Tolerance(), Budget(), "casadi")
    first = run.propose()
    assert first.fractions.max() >= 0.1 - 1e-12  # merged quiet intervals
    run.tried.append(first)  # as if it had been solved, and the gait came back here
    second = run.propose()
    split_only = propose(run.gait, compass, Tolerance(), coarsen=False)
    assert np.allclose(second.fractions, split_only.fractions)
    assert second.fractions.max() <= 0.1 + 1e-12  # no interval merged


def test_a_round_that_makes_the_need_worse_is_backed_off_and_split_only(compass):
    """The next mesh comes from the best round, split only, unless that mesh was tried."""
    good = _gait_with_errors([1e-6] * 4 + [5e-3] + [1e-6] * 5)
    worse = _gait_with_errors([1e-6] * 4 + [6e-3] + [1e-6] * 5)
    run = _Run(good, compass, None, Tolerance(), Budget(), "casadi")
    run._solve = lambda mesh, smoothing: worse  # a round whose mesh made the gait worse
    coarsened = run.propose()
    assert coarsened.fractions.max() >= 0.1 - 1e-12  # it merged quiet intervals
    assert run.step(coarsened, 0.0) and run.gait is worse
    assert run.back_off() and run.gait is good and run.log.meshes[-1]["backed_off"]
    split_only = propose(good, compass, Tolerance(), coarsen=False)
    assert np.allclose(run.propose(coarsen=False).fractions, split_only.fractions)
    # that split-only mesh solved, worse again: going back would repeat it, so the run goes on
    run.tried.append(split_only)
    assert run.step(split_only, 0.0) and not run.back_off() and run.gait is worse


def _marked(errors, verified: bool, smoothing: float, cost: float):
    gait = _gait_with_errors(errors)
    gait.verification["verified"] = verified
    gait.solver_stats = {"smoothing": smoothing}
    gait.cost = cost
    return gait


def test_a_relaxed_smoothing_gets_several_rounds_to_verify_again(compass):
    """Relaxing 1e-7 -> 1e-8 is kept once a later round verifies; a run that never verifies
    again goes back to the smoothed gait it had."""
    smoothed = _marked([1e-4] * 10, True, 1e-7, -3.00)
    rounds = iter(
        [_marked([2e-2] * 10, False, 1e-8, -3.05)]  # the relaxed solve on the same mesh
        + [_marked([e] * 10, False, 1e-8, -3.04) for e in (9e-3, 4e-3)]  # refined, not yet
        + [_marked([3e-4] * 10, True, 1e-8, -3.03)]  # verified on the third round
    )
    run = _Run(smoothed, compass, None, Tolerance(), Budget(), "casadi")
    run._solve = lambda mesh, smoothing: next(rounds)
    assert run.relax() and run.gait.verified and run.smoothing == 1e-8
    assert run.gait.cost == -3.03 and len(run.log.meshes) == 1 + 4  # relaxed, then 3 rounds
    never = iter([_marked([2e-2] * 10, False, 1e-9, -3.1)] * (RELAX_ROUNDS + 1))
    run._solve = lambda mesh, smoothing: next(never)
    verified = run.gait
    assert not run.relax() and run.gait is verified and run.smoothing == 1e-8


def test_relaxing_to_no_smoothing_stops_when_its_refinement_stalls(compass):
    """Unsmoothed, a round that does not cut the state error 4x is the chattering smoothing
    was for: relaxing ends there, back on the smoothed gait (one round, not RELAX_ROUNDS). A
    smoothed relaxation (1e-7 -> 1e-8) whose first round stalls the same way goes on."""
    smoothed = _marked([1e-4] * 10, True, 1e-8, -3.03)
    unsmoothed = iter(
        [_marked([9e-3] * 10, False, 0.0, -3.05)]
        + [_marked([e] * 10, False, 0.0, -3.04) for e in (5e-3, 5e-3, 2.4e-3, 1.5e-3, 1e-3, 9e-4)]
    )
    solves = []
    run = _Run(smoothed, compass, None, Tolerance(), Budget(), "casadi")
    run._solve = lambda mesh, smoothing: solves.append(smoothing) or next(unsmoothed)
    assert not run.relax() and run.gait is smoothed and run.smoothing == 1e-8
    assert solves == [0.0, 0.0]  # the relaxed solve and one round
    assert "stalled" in run.log.meshes[-1]["discarded"]
    # refine_to's pass after confirming the gait with another engine does not try it again
    assert not run.relax() and solves == [0.0, 0.0] and run.gait is smoothed
    slow = iter(
        [_marked([e] * 10, False, 1e-8, -3.04) for e in (3.4e-2, 2.4e-2, 1.9e-3)]
        + [_marked([3e-4] * 10, True, 1e-8, -3.03)]
    )
    run = _Run(
        _marked([1e-4] * 10, True, 1e-7, -3.0), compass, None, Tolerance(), Budget(), "casadi"
    )
    run._solve = lambda mesh, smoothing: next(slow)
    assert run.relax() and run.gait.verified and run.smoothing == 1e-8


def test_a_chattering_gait_is_relaxed_to_the_least_smoothing_not_to_none(compass):
    """Smoothing switched on because a plain round stalled (the state error cut by less than 4x:
    a chattering singular arc) is relaxed 1e-7 -> 1e-8 and no further: no solve without
    smoothing. Switched on because the plain rounds ran out (errors still falling fast),
    relaxing goes on to none, as before."""
    from gaitopt.solving.mesh import PLAIN_ROUNDS, SMOOTHING, SMOOTHING_MIN, _refine

    def run_with(plain_errors):
        start = _marked([0.2] * 10, False, 0.0, -3.0)
        rounds = iter([_marked([e] * 10, False, 0.0, -3.0) for e in plain_errors])
        solves = []

        def solve(mesh, smoothing):
            solves.append(smoothing)
            run.log.rounds += 1  # as _Run._solve counts them
            if smoothing == 0.0 and len(solves) <= len(plain_errors):
                return next(rounds)  # the plain rounds, unverified
            return _marked([1e-4] * 10, True, smoothing, -3.0 - 1e5 * smoothing)  # 1e-7: -3.01

        run = _Run(start, compass, None, Tolerance(), Budget(), "casadi")
        run._solve = solve
        run.propose = lambda coarsen=True: Mesh(np.full(10, 0.1), 4)
        _refine(run, compass, Budget(), relax=True)
        return run, solves

    run, solves = run_with([0.1])  # 0.2 -> 0.1: stalled after one round
    assert run.chatters and solves == [0.0, SMOOTHING, SMOOTHING_MIN]
    assert run.gait.verified and run.smoothing == SMOOTHING_MIN
    falling = [0.2 / 10 ** (k + 1) for k in range(PLAIN_ROUNDS)]  # 10x per round: converging
    run, solves = run_with(falling)
    assert not run.chatters and solves == [0.0] * PLAIN_ROUNDS + [SMOOTHING, SMOOTHING_MIN, 0.0]
    assert run.gait.verified and run.smoothing == 0.0


class _Engines:
    """``solver_for`` of :func:`refine_to` whose ``verify`` gives the verdicts in turn (the
    engine asked for, confirming a gait the rounds verified), and records each engine it ran."""

    def __init__(self, verdicts) -> None:
        self.verdicts, self.calls = list(verdicts), []

    def __call__(self, intervals, degree):
        return self

    def verify(self, gait, engine, tolerance):
        self.calls.append(engine)
        gait.verification["verified"] = self.verdicts.pop(0)
        return gait


def test_refinement_goes_on_with_the_engine_asked_only_where_it_rejects_the_gait(
    compass, monkeypatch
):
    """Rounds are verified with CVODES; the gait they verify is confirmed once with the engine
    asked. Confirmed, refinement ends; rejected, it goes on with that engine until it verifies."""
    solved = []

    def solve(run, mesh, smoothing):  # each round verifies with the engine it is run with
        solved.append(run.engine)
        return _marked([1e-4] * 10, True, smoothing, -3.0)

    monkeypatch.setattr(_Run, "_solve", solve)
    engines = _Engines([True])
    start = _marked([2e-2] * 10, False, 0.0, -3.0)
    gait = refine_to(start, compass, engines, Tolerance(), Budget(), "pinocchio")
    assert gait.verified and engines.calls == ["pinocchio"] and solved == ["casadi"]
    solved.clear()
    engines = _Engines([False])  # numeric Pinocchio rejects what CVODES verified
    start = _marked([2e-2] * 10, False, 0.0, -3.0)
    gait = refine_to(start, compass, engines, Tolerance(), Budget(), "pinocchio")
    assert solved[:2] == ["casadi", "pinocchio"] and gait.verified
    assert engines.calls == ["pinocchio"]  # later rounds are verified by it already


def test_a_relaxed_gait_of_the_same_cost_on_a_larger_mesh_is_not_kept(compass):
    """Neighbours in a sweep continue from the gait kept: the smaller mesh, when the costs agree
    to RELAXED."""
    smoothed = _marked([1e-4] * 10, True, 1e-7, 55.1)
    rounds = iter([_marked([2e-2] * 10, False, 1e-8, 55.1), _marked([1e-4] * 20, True, 1e-8, 55.1)])
    run = _Run(smoothed, compass, None, Tolerance(), Budget(), "casadi")
    run._solve = lambda mesh, smoothing: next(rounds)
    assert not run.relax() and run.gait is smoothed and run.smoothing == 1e-7
    assert run.log.meshes[-1]["discarded"]


def test_a_relaxed_gait_that_costs_the_same_before_refining_is_not_refined(compass):
    """Refining it could only end on a larger mesh for the same cost: one solve, then back."""
    smoothed = _marked([1e-4] * 10, True, 1e-8, -3.0)
    solves = []
    relaxed = _marked([2e-2] * 10, False, 0.0, -3.0 * (1 + 0.9 * RELAX_WORTH))
    run = _Run(smoothed, compass, None, Tolerance(), Budget(), "casadi")
    run._solve = lambda mesh, smoothing: solves.append(smoothing) or relaxed
    assert not run.relax() and run.gait is smoothed and run.smoothing == 1e-8
    assert solves == [0.0] and "before refining" in run.log.meshes[-1]["discarded"]
    # a relaxed gait that costs less by more than RELAX_WORTH is refined on
    cheaper = iter([_marked([2e-2] * 10, False, 0.0, -3.1), _marked([1e-4] * 20, True, 0.0, -3.1)])
    run = _Run(smoothed, compass, None, Tolerance(), Budget(), "casadi")
    run._solve = lambda mesh, smoothing: next(cheaper)
    assert not run.relax() and run.gait.cost == -3.1 and run.smoothing == 0.0


def test_a_small_cost_is_relaxed_by_its_relative_change(compass):
    """Swing-velocity at TL 0.5 costs 0.33: 0.5 % is worth refining for, though it is below
    RELAX_WORTH x (1 + cost)."""
    smoothed = _marked([1e-4] * 10, True, 1e-7, 0.32661)
    rounds = iter(
        [_marked([2e-2] * 10, False, 1e-8, 0.3250), _marked([1e-4] * 20, True, 1e-8, 0.32484)]
    )
    run = _Run(smoothed, compass, None, Tolerance(), Budget(), "casadi")
    run._solve = lambda mesh, smoothing: next(rounds)
    assert RELAX_WORTH * (1 + 0.32661) > 0.32661 - 0.3250
    assert run.relax() and run.gait.cost == 0.32484 and run.smoothing == 1e-8


def test_nearly_equal_meshes_count_as_the_same_mesh():
    mesh = Mesh(np.full(10, 0.1), 4)
    nudged = Mesh(mesh.fractions + np.r_[1e-4, -1e-4, [0.0] * 8], 4)
    moved = Mesh(mesh.fractions + np.r_[0.03, -0.03, [0.0] * 8], 4)
    assert _same(mesh, nudged) and not _same(mesh, moved)
    assert not _same(mesh, Mesh(mesh.fractions, 6))


def test_a_switching_interval_is_cut_at_the_switch(compass):
    # the torque saturates in the first part of interval 3 only: a switch at about t/T = 0.33
    gait = _gait_with_errors(
        [1e-4, 1e-4, 1e-4, 2e-2, 1e-4, 1e-4, 1e-4, 1e-4, 1e-4, 1e-4],
        u=lambda t: np.where(t / t[-1] < 0.33, 50.0, 10.0)[:, None],
    )
    mesh = propose(gait, compass, Tolerance())
    breaks = np.concatenate([[0.0], np.cumsum(mesh.fractions)])
    k = int(np.searchsorted(breaks, 0.33)) - 1  # the new interval holding the switch
    assert breaks[k] < 0.33 < breaks[k + 1] and breaks[k + 1] - breaks[k] <= 0.025  # short
    assert mesh.degree == 4  # a saturating gait is not smooth: no degree raise


def test_nothing_to_do_and_out_of_budget_are_none(compass):
    assert propose(_gait_with_errors([1e-5] * 10), compass, Tolerance()) is None
    huge = _gait_with_errors([1.0] * 10, u=lambda t: np.full((t.size, 1), 50.0))
    assert propose(huge, compass, Tolerance(), Budget(max_intervals=12)) is None


# --- verified solves --------------------------------------------------------------------------
@pytest.mark.parametrize("cost", ["effort", pytest.param("swing-velocity", marks=pytest.mark.slow)])
def test_the_verified_optimum_converges_as_the_tolerance_tightens(solver, cost):
    costs = {}
    for tol in (1e-2, 1e-3, 1e-4):
        gait = solver.solve(0.5, cost, tolerance=tol, engine="casadi")
        assert gait.verified, gait.verification["verified_reasons"]
        assert gait.verification["max_state_error"] <= tol
        assert gait.verification["periodicity_error"] <= tol / 10
        costs[tol] = gait.cost
    assert abs(costs[1e-3] - costs[1e-4]) <= abs(costs[1e-2] - costs[1e-4]) + 1e-9
    assert costs[1e-4] == pytest.approx(INDEPENDENT[cost], rel=5e-3)


def test_a_minimum_time_gait_verifies_within_its_torque_and_friction_limits(solver):
    """The minimum-time ('constant') gait, friction-limited: its control stays within ±50 N m
    between the nodes, and the forward-simulated contact force within the friction cone."""
    gait = solver.solve(0.5, "constant", engine="casadi")
    assert gait.verified, gait.verification["verified_reasons"]
    violations = gait.verification["violations"]
    assert violations["torque"] <= 0.01 * 50.0
    assert violations["friction"] <= 0.01 * 98.1
    assert gait.cost == pytest.approx(INDEPENDENT["constant"], rel=5e-3)
    usage = np.abs(gait.lam[:, 0]) / gait.lam[:, 1]
    assert usage.max() > 0.69  # the friction cone is active: the check above is not idle


def test_torque_between_the_points_is_checked_on_the_control_polynomial():
    """A minimum-time gait of the plain problem (no torque checks between its nodes) overshoots
    its torque limit between them: each interval's reported torque violation is the largest
    |u| − limit of its Lagrange polynomial through the control nodes on the verification's
    samples (computed here with NumPy's polynomial fit)."""
    plain = {"control_samples": 0, "continuous_control": False, "smoothing_term": False}
    solver = GaitSolver(GaitProblem("compass", "lgr", **plain))
    gait = solver.solve(0.5, "constant", refine=False, engine="casadi")
    tr = solver.built.transcription
    report = gait.verification["interval_violations"]["torque"]
    local = local_grid(tr, 8)
    expected = []
    for k in range(tr.intervals):
        nodes = tr.nodes_of(k, control=True)
        t, span = gait.times[nodes], gait.times[tr.interval_slice(k)]
        samples = span[0] + (span[-1] - span[0]) * local
        poly = np.polynomial.Polynomial.fit(t, gait.u[nodes, 0], len(t) - 1)
        expected.append(max(0.0, np.max(np.abs(poly(samples))) - gait.spec.torque_limit))
    assert max(expected) > 1.0  # the check is not idle: the coarse gait overshoots
    np.testing.assert_allclose(report, expected, rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize("name", ["compass", "bolt"])
def test_batched_contact_forces_are_those_of_each_state(name, bolt):
    """The verification's batched contact forces equal the per-state KKT solve, which holds the
    stance foot still (J a + J̇ v = 0), on random states of a planar and a 3D (quaternion) robot."""
    robot = bolt if name == "bolt" else load_robot(name)
    contact = ContactModel(robot)
    rng = np.random.default_rng(3)
    qs = np.array(
        [
            pin.randomConfiguration(robot.model, -np.ones(robot.nq), np.ones(robot.nq))
            for _ in range(6)
        ]
    )
    vs, us = rng.normal(size=(6, robot.nv)), rng.normal(size=(6, robot.nu))
    stance = robot.description.feet[0]
    batched = contact.forces(qs, vs, us, stance)
    for q, v, u, lam in zip(qs, vs, us, batched, strict=True):
        a, expected = contact.forward(q, v, u, stance)
        np.testing.assert_allclose(lam, expected, rtol=1e-9, atol=1e-9)
        pin.forwardKinematics(robot.model, contact.data, q, v, a)
        held = pin.getFrameClassicalAcceleration(
            robot.model, contact.data, contact.frame_id(stance), pin.LOCAL_WORLD_ALIGNED
        )
        np.testing.assert_allclose(held.linear[contact.axes], 0.0, atol=1e-8)


def test_a_refined_solve_warm_starts_with_transferred_multipliers(solver):
    """A finer mesh from a coarse gait's primal *and* multipliers takes fewer IPOPT iterations
    than from its primal alone."""
    coarse = solver.solve(0.5, "swing-velocity", refine=False)
    finer = solver.on_mesh(20)
    spec = GaitSpec(**{**coarse.spec.to_dict(), "intervals": 20, "step_time": (0.2, 3.0)})
    primal = finer.solve_spec(spec, guess=coarse, verify=False)
    both = finer.solve_spec(spec, guess=coarse, guess_problem=solver.built, verify=False)
    assert primal.success and both.success
    assert both.iterations < primal.iterations
    assert both.cost == pytest.approx(primal.cost, rel=1e-6)


def test_a_gait_that_misses_its_budget_says_why(solver):
    gait = solver.solve(0.5, "swing-velocity", tolerance=1e-6, budget=Budget(rounds=1))
    assert gait.success and gait.verified is False
    assert gait.verification["refinement"]["stopped"] == "1 refinement rounds"
    assert any("state error" in r for r in gait.verification["verified_reasons"])
    summary = gait.summary()
    assert summary["refinement_stopped"] == "1 refinement rounds"
    assert summary["refinement_rounds"] == 1
    # the whole solve's wall time holds every IPOPT second, and then some (builds, verification)
    assert summary["wall_seconds"] > summary["total_solve_seconds"] > summary["solve_seconds"]


def test_refinement_has_no_clock_unless_asked(solver):
    """By default a budget is rounds and mesh sizes (the same gait on a loaded machine); a
    wall-clock cap is an option, and when it ends refinement the report says so."""
    assert Budget().seconds is None and not Budget().out_of_time(1e9)
    assert Budget(seconds=5.0).out_of_time(5.5) and not Budget(seconds=5.0).out_of_time(4.5)
    gait = solver.solve(0.5, "swing-velocity", tolerance=1e-6, budget=Budget(seconds=1e-9))
    assert gait.verification["refinement"]["stopped"] == "time budget of 1e-09 s"
    assert gait.verification["refinement"]["rounds"] == 0 and gait.verified is False


def test_velocity_bounds_have_a_margin_relative_to_their_limit(solver, compass):
    """Like the torque's: 1 % of the velocity limit between the points (10 rad/s: 0.1 rad/s),
    whatever the state tolerance; a tighter limit has a tighter margin."""
    spec = solver.spec(0.5, "effort")
    report = {"max_state_error": 0.0, "periodicity_error": 0.0, "violations": {"velocity": 0.05}}
    assert assess(report, spec, compass, Tolerance()) == []
    assert assess(report, spec, compass, Tolerance.at(1e-5)) == []
    report["violations"]["velocity"] = 0.2
    assert assess(report, spec, compass, Tolerance()) == ["velocity violation 0.2 > 0.1"]
    slow = solver.spec(0.5, "effort", velocity_limit=2.0)
    report["violations"]["velocity"] = 0.05
    assert assess(report, slow, compass, Tolerance()) == ["velocity violation 0.05 > 0.02"]


@pytest.mark.parametrize("bad", [0, -1e-3, math.nan, math.inf, "abc"])
def test_a_bad_tolerance_is_refused_before_any_solve(bad):
    with pytest.raises(ValueError, match="tolerance"):
        as_tolerance(bad)


@pytest.mark.parametrize(
    "budget", [{"rounds": 0}, {"max_intervals": 0}, {"seconds": -1}, {"seconds": 0}]
)
def test_a_bad_budget_is_refused(budget):
    with pytest.raises(ValueError, match="budget"):
        Budget(**budget)


# --- libraries ---------------------------------------------------------------------------------
def test_a_library_from_before_verification_opens_with_its_gaits_not_verified(tmp_path, compass):
    path = tmp_path / "old.sqlite"
    with Library(path, create=True) as lib:
        lib.add(compass_gait(), compass)
    with sqlite3.connect(path) as db:  # the schema before this change had no such columns
        db.execute("ALTER TABLE gaits DROP COLUMN verified")
        db.execute("ALTER TABLE gaits DROP COLUMN tolerance")
    with Library(path) as lib:
        (entry,) = lib.query()
        assert entry.summary.get("verified") is None
        assert lib.query(verified=True) == []
        assert lib.lowest(entry.point) is None  # lowest *verified* branch
        assert lib.lowest(entry.point, verified=False).id == entry.id


def test_a_coarse_solve_frees_only_the_control_rows_between_nodes_and_intervals(compass):
    built = GaitProblem(compass, "lgr").built
    q_bounds, v_bounds = compass.position_bounds(None), compass.velocity_bounds(None)
    lbg, ubg = built.constraint_bounds(q_bounds, v_bounds)
    lbc, ubc = built.constraint_bounds(q_bounds, v_bounds, coarse=True)
    freed = np.zeros(lbg.size, dtype=bool)
    for block, start, stop in built.g.names:
        if block.startswith(("control_bound[", "control_jump[")):
            freed[start:stop] = True
    assert freed.any()
    assert np.all(np.isinf(lbc[freed]) & np.isinf(ubc[freed]))
    assert np.array_equal(lbc[~freed], lbg[~freed]) and np.array_equal(ubc[~freed], ubg[~freed])
    assert np.all(np.isfinite(lbg[freed]) | np.isfinite(ubg[freed]))  # bounded unless coarse


def test_the_plain_problem_of_coarse_sweeps_has_no_control_rows(compass):
    plain = GaitProblem(compass, "lgr", control_samples=0, continuous_control=False).built
    full = GaitProblem(compass, "lgr").built
    blocks = {b.split("[")[0] for b, _, _ in plain.g.names}
    assert not blocks & {"control_bound", "control_jump"}
    assert {"control_bound", "control_jump"} <= {b.split("[")[0] for b, _, _ in full.g.names}
    refined = GaitProblem(compass, "lgr", continuous_control=False).with_mesh(16)
    assert refined.continuous_control is False  # a refined mesh keeps the problem's options


def test_the_plain_problem_has_no_smoothing_term_and_solves_the_same_gait(compass):
    """Coarse sweeps build it without refinement's smoothing term: the same optimum as the full
    problem at zero smoothing, and smoothing asked of it is refused with a way out."""
    plain = GaitSolver(GaitProblem(compass, "lgr", smoothing_term=False))
    full = GaitSolver(GaitProblem(compass, "lgr"))
    spec = full.spec(0.5, "swing-velocity")
    a = plain.solve_spec(spec, verify=False, coarse=True)
    b = full.solve_spec(spec, verify=False, coarse=True)
    assert a.success and b.success
    assert a.cost == pytest.approx(b.cost, rel=1e-6)
    assert a.step_time == pytest.approx(b.step_time, rel=1e-6)
    for solver, term in ((plain, False), (full, True)):
        nlp, mask = solver.built.nlp, np.zeros(solver.built.p.size)
        solver.built.p.put(mask, "smoothing", 1.0)
        weight = nlp["p"][int(np.flatnonzero(mask)[0])]
        assert ca.depends_on(nlp["f"], weight) is term
    assert plain.problem.with_mesh(16).smoothing_term is False
    with pytest.raises(GaitError, match="smoothing_term=True"):
        plain.solve_spec(spec, smoothing=1e-7, verify=False)


@pytest.mark.parametrize("value", ["0", "-5", "abc", "nan"])
def test_a_bad_budget_option_is_one_line_before_any_solve(value, capsys, tmp_path, monkeypatch):
    from gaitopt.cli import main

    monkeypatch.chdir(tmp_path)
    for command in (["solve"], ["sweep", "--library", "x.sqlite"]):
        with pytest.raises(SystemExit) as stop:
            main([*command, "--budget", value])
        assert stop.value.code == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and "--budget" in err
    assert not list(tmp_path.iterdir())

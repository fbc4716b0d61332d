"""The gait problem end to end, checked against facts that do not come from the transcription:
numeric Pinocchio kinematics and dynamics, forward simulation, the impact map, and the figures of
an independent implementation of the study's problem."""

import json
import subprocess
import sys

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

import gaitopt
from gaitopt.problem.formulation import GaitProblem
from gaitopt.results.verify import DEFAULT_TOLERANCE, ContactModel
from gaitopt.solving.solver import GaitError, GaitSolver, refine, velocity_backoff


@pytest.fixture(scope="module")
def compass():
    return gaitopt.load_robot("compass")


@pytest.fixture(scope="module")
def solver(compass):
    return GaitSolver(GaitProblem(compass))


@pytest.fixture(scope="module")
def effort_gait(solver):
    return solver.solve(0.5, "effort")


def _frame(robot, q, name):
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    return data.oMf[robot.model.getFrameId(name)].translation


def test_benchmark_gait_matches_the_independent_implementation(effort_gait):
    """An independent implementation found the fast effort-optimal step at TL = 0.5:
    t_f ≈ 0.6 s and ∫u² ≈ 10.2."""
    g = effort_gait
    assert g.success, g.status
    assert g.step_time == pytest.approx(0.6, abs=0.05)
    assert g.cost == pytest.approx(10.2, rel=0.03)
    assert g.speed == pytest.approx(0.5 / g.step_time)


def test_gait_is_verified_by_forward_simulation(effort_gait):
    ver = effort_gait.verification
    # the target is 1e-4 rad; velocities inside LGR intervals are less accurate (order d+1)
    assert ver["max_position_error"] < 1e-4
    assert ver["max_state_error"] < 5e-3
    assert ver["max_end_error"] < 1e-4
    assert ver["periodicity_error"] < 1e-4
    assert ver["max_violation"] < 1e-6
    assert ver["impact_valid"] is True
    assert ver["impact_model_error"] < 1e-8


def test_landing_stance_and_periodicity_from_numeric_kinematics(effort_gait, compass):
    g = effort_gait
    np.testing.assert_allclose(_frame(compass, g.q[0], "foot_a")[[0, 2]], 0.0, atol=1e-9)
    np.testing.assert_allclose(_frame(compass, g.q[-1], "foot_b")[[0, 2]], [0.5, 0.0], atol=1e-9)
    # where the stance foot was at impact (it drifts only by the discretization error)
    np.testing.assert_allclose(_frame(compass, g.q[0], "foot_b")[[0, 2]], [-0.5, 0.0], atol=1e-5)
    # relabelling: the legs swap their absolute angles at impact (the study's q_st+ = q_sw-)
    assert g.coordinate("hip_a")[0] == pytest.approx(g.coordinate("hip_b")[-1], abs=1e-9)
    assert g.coordinate("hip_b")[0] == pytest.approx(g.coordinate("hip_a")[-1], abs=1e-9)


def test_nodes_satisfy_numeric_contact_dynamics(effort_gait, compass):
    g, model = effort_gait, ContactModel(compass)
    for j in range(0, len(g.times), 5):
        a, lam = model.forward(g.q[j], g.v[j], g.u[j], "foot_a")
        np.testing.assert_allclose(a, g.a[j], atol=1e-7)
        np.testing.assert_allclose(lam, g.lam[j], atol=1e-6)
    normal, tangential = g.lam[:, 1], g.lam[:, 0]
    assert np.all(normal > 0)
    assert np.all(np.abs(tangential) <= 0.7 * normal + 1e-8)
    assert np.max(np.abs(g.u)) <= 50 + 1e-8


def test_impact_conserves_momentum_about_the_landing_foot(effort_gait, compass):
    """A plastic impulse at the landing foot leaves angular momentum about that foot unchanged."""
    g = effort_gait
    model, data = compass.model, compass.model.createData()
    foot = _frame(compass, g.q[-1], "foot_b")

    def momentum(v):
        pin.computeCentroidalMomentum(model, data, g.q[-1], v)
        com = pin.centerOfMass(model, data, g.q[-1])
        h = data.hg
        return h.angular + np.cross(com - foot, h.linear)

    np.testing.assert_allclose(momentum(g.v_plus), momentum(g.v[-1]), atol=1e-9)
    # ... and energy is lost, never gained
    M = pin.crba(model, data, g.q[-1])
    M = np.triu(M) + np.triu(M, 1).T
    assert g.v_plus @ M @ g.v_plus < g.v[-1] @ M @ g.v[-1]


@pytest.mark.parametrize("scheme", ["trapezoidal", "hermite-simpson"])
def test_every_transcription_finds_the_same_gait(scheme, effort_gait):
    g = GaitSolver(GaitProblem("compass", scheme)).solve(0.5, "effort", guess=effort_gait)
    assert g.success
    assert g.cost == pytest.approx(effort_gait.cost, rel=1e-2)
    assert g.step_time == pytest.approx(effort_gait.step_time, rel=1e-2)
    assert g.verification["max_state_error"] < 2e-3


def test_warm_start_from_a_neighbour_takes_fewer_iterations(solver, effort_gait):
    cold = solver.solve(0.51, "effort", verify=False)
    warm = solver.solve(0.51, "effort", guess=effort_gait, verify=False)
    assert warm.success and cold.success
    assert warm.cost == pytest.approx(cold.cost, rel=1e-6)
    assert warm.iterations < cold.iterations


@pytest.mark.parametrize("cost", ["swing-angle", "swing-velocity", "constant"])
def test_the_studys_other_costs_solve_and_report_their_error(solver, cost, effort_gait):
    g = solver.solve(0.5, cost, refine=False)  # the default resolution, as it is
    assert g.success, g.status
    ver = g.verification
    assert np.isfinite(ver["max_state_error"]) and np.isfinite(ver["periodicity_error"])
    if g.step_time > 2.0:
        # slow steps need far finer meshes: the default resolution says so instead of hiding it
        assert ver["max_state_error"] > effort_gait.verification["max_state_error"]


def test_constant_cost_is_one_hundred_times_the_step_time(solver):
    g = solver.solve(0.5, "constant", verify=False)
    assert g.cost == pytest.approx(100 * g.step_time, rel=1e-9)


def test_user_cost_and_constraint(compass):
    problem = GaitProblem(compass)
    problem.add_cost("hip-height", lambda t, x, u, lam: -x[1])  # prefer a high hip
    problem.add_constraint("gentle", lambda t, x, u, lam: u, -5.0, 5.0)
    g = GaitSolver(problem).solve(0.4, {"effort": 1.0, "hip-height": 0.1})
    assert g.success
    assert np.max(np.abs(g.u)) <= 5.0 + 1e-7


def test_impact_validity_can_be_imposed(compass):
    g = GaitSolver(GaitProblem(compass, impact_validity=True)).solve(
        0.5, "swing-angle", refine=False
    )
    assert g.success
    assert g.verification["impact_valid"] is True
    assert g.verification["trailing_foot_liftoff_velocity"] >= -1e-7


def test_an_infeasible_problem_is_a_result(solver):
    g = solver.solve(0.9, "effort", step_time=(0.2, 0.25), verify=False)
    assert g.success is False
    assert "Infeasible" in g.status or "Restoration" in g.status


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"step_length": 2.5}, "reach"),
        ({"step_length": -0.1}, "reach"),
        ({"cost": "fast"}, "swing-angle"),
        ({"step_time": (1.0, 0.5)}, "step_time"),
    ],
)
def test_bad_requests_fail_before_solving(solver, kwargs, match):
    args = {"step_length": 0.5, "cost": "effort", **kwargs}
    with pytest.raises(GaitError, match=match):
        solver.spec(args.pop("step_length"), args.pop("cost"), **args)


def test_unknown_robot_names_the_choices():
    with pytest.raises(gaitopt.RobotError, match="compass"):
        gaitopt.load_robot("cassie")


def test_save_and_load_round_trip(effort_gait, tmp_path):
    path = effort_gait.save(tmp_path / "g.gait")
    back = gaitopt.Gait.load(path)
    for name in ("times", "q", "v", "a", "u", "lam", "v_plus", "impulse"):
        np.testing.assert_array_equal(getattr(back, name), getattr(effort_gait, name))
    assert back.spec == effort_gait.spec
    assert back.summary() == effort_gait.summary()
    (tmp_path / "bad.npz").write_bytes(b"not a gait")
    with pytest.raises(ValueError, match="not a gaitopt gait"):
        gaitopt.Gait.load(tmp_path / "bad.npz")


def test_mesh_refinement_reaches_its_tolerance(compass, solver):
    coarse = GaitSolver(GaitProblem(compass, intervals=5)).solve(0.5, "effort")
    assert coarse.verification["max_state_error"] > 3e-4
    fine = refine(coarse, compass, tolerance=3e-4)
    assert fine.spec.intervals > coarse.spec.intervals
    assert fine.verification["max_state_error"] <= 3e-4
    assert fine.cost == pytest.approx(coarse.cost, rel=1e-2)


def test_five_link_walker_from_the_same_code():
    walker = gaitopt.load_robot("five_link")
    g = GaitSolver(GaitProblem(walker)).solve(0.4, "effort")
    assert g.success, g.status
    assert walker.nu == 4
    ver = g.verification
    assert ver["max_state_error"] < 5e-3 and ver["periodicity_error"] < 1e-3
    # the swing foot clears the ground, lifted mid-step, at every point
    heights = np.array([_frame(walker, q, "foot_b")[2] for q in g.q])
    tau = g.times / g.step_time
    bump = 0.03 * 16 * (tau[1:-1] * (1 - tau[1:-1])) ** 2  # flat at lift-off and landing
    assert np.all(heights[1:-1] >= bump - 1e-7)
    assert heights.max() > 0.02


def test_cli_solve_json(tmp_path):
    # cwd: run the installed gaitopt, not the source tree (which has no compiled module)
    out = subprocess.run(
        [sys.executable, "-m", "gaitopt.cli", "solve", "--step-length", "0.45", "--json"],
        capture_output=True,
        text=True,
        check=True,
        cwd=tmp_path,
    )
    result = json.loads(out.stdout)
    for key in (
        "success",
        "cost",
        "step_time",
        "speed",
        "solve_seconds",
        "iterations",
        "max_state_error",
        "periodicity_error",
        "impact_valid",
    ):
        assert key in result
    assert result["success"] is True


def test_cli_bad_input_is_one_clear_line(tmp_path):
    out = subprocess.run(
        [sys.executable, "-m", "gaitopt.cli", "solve", "--step-length", "3"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert out.returncode == 2
    assert "reach" in out.stderr and "Traceback" not in out.stderr


@pytest.mark.parametrize("cost", ["effort", "swing-velocity"])
def test_verification_engines_agree(solver, compass, cost):
    """CVODES on the symbolic dynamics and DOP853 on numeric Pinocchio tell the same story."""
    from gaitopt.results.verify import DEFAULT_TOLERANCE, verify_gait

    g = solver.solve(0.45, cost, verify=False)
    a = verify_gait(g, compass, engine="pinocchio")
    b = verify_gait(g, compass, engine="casadi")
    assert b["engine"] == "casadi"
    np.testing.assert_allclose(
        a["interval_state_errors"], b["interval_state_errors"], rtol=1e-3, atol=1e-7
    )
    # over the whole step CVODES (at 1e-8) and DOP853 (1e-10) differ by their integration error,
    # ~1e-7: 1 % of the periodicity tolerance gaits are held to
    periodicity = DEFAULT_TOLERANCE.periodicity
    assert b["periodicity_error"] == pytest.approx(a["periodicity_error"], abs=1e-2 * periodicity)
    assert b["impact_valid"] == a["impact_valid"]


def test_verification_catches_a_wrong_trajectory(effort_gait, compass):
    """Perturb one interior point: the forward simulation must notice."""
    from dataclasses import replace

    from gaitopt.results.verify import verify_gait

    v = effort_gait.v.copy()
    v[7, 2] += 0.05
    report = verify_gait(replace(effort_gait, v=v), compass, engine="casadi")
    assert report["max_state_error"] > 1e-2


@pytest.mark.parametrize("step_length", [0.1, 0.3, 0.7, 0.9])
@pytest.mark.parametrize("cost", ["swing-angle", "swing-velocity", "constant", "effort"])
def test_default_guess_works_across_the_studys_range(solver, step_length, cost):
    """No warm start, no hand-tuned guess: the robot-agnostic default reaches a solution."""
    g = solver.solve(step_length, cost, verify=False)
    assert g.success, (step_length, cost, g.status)


def test_slow_effort_branch_matches_the_independent_implementation(compass):
    """The independent implementation's second effort optimum at TL = 0.5: a slow step near the
    step-time bound with an order of magnitude less effort (∫u² ≈ 0.87). Found from a slow
    step-time guess, then refined: the coarse default mesh misjudges slow steps, which is why
    refinement exists."""
    coarse = GaitSolver(GaitProblem(compass)).solve(0.5, "effort", step_time_guess=2.9)
    assert coarse.step_time > 2.0
    fine = refine(coarse, compass, tolerance=1e-3)
    assert fine.success
    assert fine.verification["max_state_error"] <= 1e-3
    assert fine.cost == pytest.approx(0.87, abs=0.03)
    assert fine.step_time == pytest.approx(2.64, abs=0.1)


def test_warm_start_options_can_be_chosen_and_reach_refined_meshes(effort_gait):
    solver = GaitSolver(GaitProblem("compass"), warm_options={"ipopt.mu_init": 3e-6})
    assert solver.warm_options["ipopt.mu_init"] == 3e-6
    assert solver.warm_options["ipopt.warm_start_init_point"] == "yes"  # the rest kept
    assert solver.on_mesh(16).warm_options == solver.warm_options
    assert solver.refined_warm_options["ipopt.mu_init"] == 3e-6  # the caller's win everywhere
    assert GaitSolver(GaitProblem("compass")).refined_warm_options["ipopt.mu_init"] == 1e-4
    warm = solver.solve(0.51, "effort", guess=effort_gait, verify=False)
    assert warm.success


def test_points_are_held_inside_velocity_bounds_by_the_back_off_unless_asked_not_to(solver):
    """Back-offs keep the simulated motion inside the bounds the points touch (half the state
    tolerance); a coarse sweep's gaits, never refined, go without them."""
    spec = solver.spec(0.5, "constant", velocity_limit=2.0)  # minimum time: |v| on its bound
    held = solver.solve_spec(spec, verify=False, coarse=True)
    free = solver.solve_spec(spec, verify=False, coarse=True, backoff=False)
    assert held.success and free.success
    margin = velocity_backoff(DEFAULT_TOLERANCE)
    assert np.abs(held.v).max() == pytest.approx(2.0 - margin, abs=1e-6)
    assert np.abs(free.v).max() == pytest.approx(2.0, abs=1e-6)
    assert held.solver_stats["backoff"] and not free.solver_stats["backoff"]


def test_a_solve_from_a_verified_neighbour_starts_on_its_mesh(solver, effort_gait):
    """Continuation as in the sweep: one solve on the neighbour's verified mesh, not a first
    solve on the default mesh and a refinement again."""
    assert (
        effort_gait.verified and effort_gait.spec.intervals != solver.built.transcription.intervals
    )
    gait = solver.solve(0.51, "effort", guess=effort_gait)
    assert gait.verified and gait.step_length == 0.51
    first = gait.verification["refinement"]["meshes"][0]
    assert first["intervals"] == effort_gait.spec.intervals
    assert first["iterations"] < effort_gait.verification["refinement"]["iterations"]


def test_a_problem_built_with_only_its_cost_finds_the_same_gait(compass, effort_gait):
    """``costs=("effort",)`` leaves the other terms out of the NLP (a smaller objective graph),
    and finds the gait the full build finds with their weights at zero; refinement keeps it."""
    problem = GaitProblem(compass, costs=("effort",))
    assert problem.cost_names == ["effort"]
    solver = GaitSolver(problem)
    g = solver.solve(0.5, "effort")
    assert g.success and g.verified
    assert g.cost == pytest.approx(effort_gait.cost, rel=1e-6)
    assert g.step_time == pytest.approx(effort_gait.step_time, rel=1e-6)
    if g.q.shape == effort_gait.q.shape:
        assert np.allclose(g.q, effort_gait.q, atol=1e-5)
    assert solver.on_mesh(16).problem.cost_names == ["effort"]
    full = GaitProblem(compass).built

    def objective_size(built):
        return ca.Function("f", [built.nlp["x"], built.nlp["p"]], [built.nlp["f"]]).n_instructions()

    assert objective_size(problem.built) < objective_size(full)
    with pytest.raises(GaitError, match="unknown cost 'swing-angle'; choose from effort"):
        solver.spec(0.5, "swing-angle")


def test_costs_must_name_built_in_terms():
    with pytest.raises(ValueError, match="'speed'.*choose from swing-angle"):
        GaitProblem("compass", costs=("effort", "speed"))
    with pytest.raises(ValueError, match="got none"):
        GaitProblem("compass", costs=())

"""3D walking benchmark (prints its figures; not a test).

Bolt (ODRI, quaternion free-flyer, 3D point contacts) at a step length of 0.15 m and a step width
of 0.2 m with the effort cost, at the default LGR resolution: solve time from the default guess
(IPOPT only, and with the guess's IK), warm-started from the neighbouring gait at 0.14 m, IPOPT
iterations and time per iteration (of a warm solve: evaluating the NLP's functions and derivatives,
and the rest, IPOPT's own, mostly its linear solver), NLP size (variables, constraints, nonzeros of
the constraint Jacobian and the Lagrangian's Hessian, instructions of the Hessian), and the warm
gait verified as it is (forward simulation with numeric Pinocchio on the manifold) at the default
tolerance. ``mesh_*``: the same warm start on the verified neighbour's refined mesh, the one that
verifies (the default mesh does not, for Bolt or the compass); ``cold_verified_s`` is ``solve()`` from the default guess with its refinement until
verified (its problems built), ``first_verified`` the first such solve's gait. The core-actuated
prototype (0.3 m, 0.2 m wide) and the compass are printed beside it. Each problem is built with
only the effort term (``GaitProblem(costs=("effort",))``); ``--all-costs`` builds all four, as a
sweep does. Targets (issue 10): Bolt from the default guess <= 5 s, warm <= 0.5 s, on this
2-core machine. ``--dynamics`` prints the graph sizes of ABA and its derivatives (Bolt, Talos) and
ABA's sensitivity to a quaternion off unit norm. ``--strides`` prints Bolt's turning strides
(0.15 m, 0.2 m wide, ψ per step): each verified, warm from the previous one. ``--warm-mu MU`` sets
IPOPT's initial barrier parameter of warm starts, here 3e-6 unless given (the solver's default is
1e-5; measured with it: Bolt warm 25 iterations on 10x4 and 41 on the verified 20x4 mesh instead of
20 and 18, and 6.9 s instead of 4.0 s to the verified gait from the default guess).
``--watchdog N`` sets IPOPT's ``watchdog_shortened_iter_trigger`` of warm starts. Why: the core
prototype's warm start backtracks its first 10 steps (an |d| of 77, step sizes ~1e-3) until the
watchdog (after 10 by default) takes a full step; with 1 it takes 10 iterations instead of 24
(0.24 s instead of 0.61 s, the same optimum). Bolt's do not backtrack (18 iterations either way),
and on the compass's swing-angle line it is 3x slower (46 s -> 149 s for TL 0.40-0.49): hence an
option, not a default.

Run: python bench/bench_3d.py [--robots bolt core_biped compass] [--repeats N] [--dynamics] [--gaits]
     [--strides [PSI ...]] [--warm-mu MU] [--watchdog N] [--all-costs]
"""

import argparse
import statistics
import time

from gaitopt.problem.formulation import GaitProblem
from gaitopt.solving.solver import GaitSolver

CASES = {"bolt": (0.15, 0.2), "core_biped": (0.3, 0.2), "compass": (0.5, 0.0)}


def measure(
    robot: str, repeats: int, warm_options: dict | None = None, all_costs: bool = False
) -> dict:
    step, width = CASES[robot]
    t0 = time.perf_counter()
    # only the effort term is built (GaitProblem(costs=...)) unless all_costs: the sweep's build
    problem = GaitProblem(robot, "lgr", costs=None if all_costs else ("effort",))
    solver = GaitSolver(problem, warm_options=warm_options)
    first = solver.solve(step, "effort", step_width=width)  # builds the NLP and the solver
    build = time.perf_counter() - t0 - first.solve_seconds
    start = time.perf_counter()
    again = solver.solve(step, "effort", step_width=width)  # its problems built: solve + refine
    verified_s = time.perf_counter() - start
    neighbour = solver.solve(step - 0.01, "effort", step_width=width, verify=False)
    cold, total, warm, functions = [], [], [], []
    for _ in range(repeats):
        start = time.perf_counter()
        g = solver.solve(step, "effort", step_width=width, verify=False)
        total.append(time.perf_counter() - start)
        cold.append(g.solve_seconds)
        w = solver.solve(step, "effort", step_width=width, guess=neighbour, verify=False)
        warm.append(w.solve_seconds)
        functions.append(w.solver_stats["t_wall_functions"] / max(w.iterations, 1))
    solver.verify(w)  # the coarse warm gait as it is, at the default tolerance (no refinement)
    mesh = on_verified_mesh(solver, step, width, repeats)
    ver = mesh["gait"].verification
    built = problem.built
    ipopt = solver._solver(True)  # the warm solver: its derivative functions' sizes
    hess, jac = ipopt.get_function("nlp_hess_l"), ipopt.get_function("nlp_jac_g")
    ms_warm = 1e3 * statistics.median(warm) / max(w.iterations, 1)
    return {
        "robot": robot,
        "nq/nv/nu": f"{problem.robot.nq}/{problem.robot.nv}/{problem.robot.nu}",
        "intervals": problem.transcription.intervals,
        "variables": built.x.size,
        "constraints": len(built.lbg),
        "jacobian_nnz": jac.sparsity_out("jac_g_x").nnz(),
        "hessian_nnz": hess.sparsity_out("triu_hess_gamma_x_x").nnz(),
        "hessian_instr": hess.n_instructions(),
        "build_s": build,
        "cold_s": statistics.median(cold),
        "cold_with_guess_s": statistics.median(total),
        "cold_iter": g.iterations,
        "cold_verified_s": verified_s,
        "cold_verified": again.verified,
        "ms_per_iter": 1e3 * statistics.median(cold) / max(g.iterations, 1),
        "warm_s": statistics.median(warm),
        "warm_iter": w.iterations,
        "warm_ms_per_iter": ms_warm,
        " functions_ms": 1e3 * statistics.median(functions),
        " ipopt_linsol_ms": ms_warm - 1e3 * statistics.median(functions),
        "warm_verified": w.verified,
        "warm_state_error": w.verification["max_state_error"],
        "verified_mesh": mesh["mesh"],
        "mesh_variables": mesh["variables"],
        "mesh_constraints": mesh["constraints"],
        "mesh_warm_s": mesh["warm_s"],
        "mesh_warm_iter": mesh["gait"].iterations,
        "mesh_ms_per_iter": mesh["ms_per_iter"],
        " mesh_functions_ms": mesh["functions_ms"],
        "mesh_verify_s": mesh["verify_s"],
        "mesh_warm_verified": mesh["gait"].verified,
        "solve_from_neighbour_s": mesh["solve_s"],  # solve(guess=...): solve, verify, refine
        "solve_from_neighbour_verified": mesh["solve_verified"],
        "T": mesh["gait"].step_time,
        "cost": mesh["gait"].cost,
        "success": mesh["gait"].success,
        "position_error": ver["max_position_error"],
        "state_error": ver["max_state_error"],
        "periodicity_error": ver["periodicity_error"],
        "max_violation": ver["max_violation"],
        "impact_valid": ver["impact_valid"],
        "first_verified": first.verified,
        "first_intervals": first.spec.intervals,
    }


def on_verified_mesh(solver: GaitSolver, step: float, width: float, repeats: int) -> dict:
    """Warm from the verified neighbour (step - 0.01 m) on its own refined mesh, with its
    multipliers, as a verified sweep continues (see :func:`gaitopt.sweeps.pipeline._continue`); then the
    gait verified as it is. Why: the default mesh does not verify Bolt's gait (state error ~2e-2),
    so a verified warm start is a solve on the refined mesh, not on the default one."""
    from gaitopt.solving.mesh import verified_smoothing

    neighbour = solver.solve(step - 0.01, "effort", step_width=width)  # verified, refined
    family = solver.on_mesh(neighbour.spec.intervals, neighbour.spec.degree)
    spec = family.spec(step, "effort", step_width=width)
    smoothing = verified_smoothing(neighbour)
    runs = [
        family.solve_spec(
            spec, guess=neighbour, mesh=neighbour.mesh, smoothing=smoothing, verify=False
        )
        for _ in range(repeats)
    ]
    gait = sorted(runs, key=lambda g: g.solve_seconds)[len(runs) // 2]
    start = time.perf_counter()
    family.verify(gait)
    verify_s = time.perf_counter() - start
    start = time.perf_counter()  # the user's path: GaitSolver.continue_from, verified
    user = solver.solve(step, "effort", step_width=width, guess=neighbour)
    solve_s = time.perf_counter() - start
    its = max(gait.iterations, 1)
    return {
        "gait": gait,
        "mesh": f"{neighbour.spec.intervals}x{neighbour.spec.degree}",
        "variables": family.built.x.size,
        "constraints": len(family.built.lbg),
        "warm_s": gait.solve_seconds,
        "ms_per_iter": 1e3 * gait.solve_seconds / its,
        "functions_ms": 1e3 * gait.solver_stats["t_wall_functions"] / its,
        "verify_s": verify_s,
        "solve_s": solve_s,
        "solve_verified": user.verified,
    }


def dynamics_figures(name: str) -> dict:
    """Graph sizes of ABA, d(ABA)/dq and M(q), and ABA's sensitivity to a quaternion off unit norm
    (norm error 1e-6: relative change of the output), for a free-flyer model."""
    import casadi as ca
    import numpy as np
    import pinocchio as pin

    import gaitopt

    if name == "talos":
        from example_robot_data.robots_loader import getModelPath

        urdf = "talos_data/robots/talos_reduced.urdf"
        model = gaitopt.load_model(f"{getModelPath(urdf)}/{urdf}", "free-flyer")
    else:
        model = gaitopt.load_robot(name).model
    dyn = gaitopt.symbolic_dynamics(model, use_cache=False)
    q, v, tau = ca.SX.sym("q", model.nq), ca.SX.sym("v", model.nv), ca.SX.sym("tau", model.nv)
    a = dyn.aba(q, v, tau)
    daba = ca.Function("daba", [q, v, tau], [ca.jacobian(a, q)])
    base = ca.Function("dbase", [q, v, tau], [ca.jacobian(a, q[:7])])
    dmass = ca.Function("dM", [q], [ca.jacobian(ca.vec(dyn.mass_matrix(q)), q)])
    rng = np.random.default_rng(0)
    q0 = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
    q0[:3] = 0.0
    v0, t0 = rng.standard_normal(model.nv), rng.standard_normal(model.nv)
    drift = q0.copy()
    drift[3:7] *= 1.0 + 1e-6
    a0 = np.array(dyn.aba(q0, v0, t0)).ravel()
    a1 = np.array(dyn.aba(drift, v0, t0)).ravel()
    return {
        "model": name,
        "aba_instructions": dyn.aba.n_instructions(),
        "daba_dq_instructions": daba.n_instructions(),
        "daba_dbase_instructions": base.n_instructions(),
        "dM_dq_instructions": dmass.n_instructions(),
        "aba_norm_sensitivity": float(np.linalg.norm(a1 - a0) / np.linalg.norm(a0)),
    }


def bolt_gaits(
    points=((0.10, 0.2), (0.15, 0.2), (0.20, 0.2), (0.15, 0.15), (0.15, 0.25)),
    warm_options: dict | None = None,
):
    """Bolt at several step lengths and widths (each warm from the previous), verified."""
    from gaitopt.results.metrics import lateral_sway

    solver = GaitSolver(GaitProblem("bolt", "lgr"), warm_options=warm_options)
    previous = None
    for step, width in points:
        g = solver.solve(step, "effort", step_width=width, guess=previous)
        if g.success:
            previous = g
        ver = g.verification
        print(
            f"bolt TL {step:.2f} W {width:.2f}: success {g.success}, T {g.step_time:.3f} s, "
            f"{g.iterations} it, {g.solve_seconds:.2f} s, position error "
            f"{ver['max_position_error']:.1e}, state error {ver['max_state_error']:.1e}, "
            f"periodicity {ver['periodicity_error']:.1e}, violation {ver['max_violation']:.1e}, "
            f"impact valid {ver['impact_valid']}, sway {lateral_sway(g, solver.problem.robot):.3f} m"
        )


def bolt_strides(turns=(0.1, 0.2, 0.3), warm_options: dict | None = None) -> None:
    """Bolt's turning strides, each verified (refined if need be), warm from the previous one."""
    from gaitopt.solving.stride import StrideSolver

    strides = StrideSolver(GaitSolver(GaitProblem("bolt", "lgr"), warm_options=warm_options))
    previous = None
    for psi in turns:
        start = time.perf_counter()
        s = strides.solve(0.15, psi, "effort", step_width=0.2, guess=previous)
        wall = time.perf_counter() - start
        if s.success:
            previous = s
        errors = [g.verification.get("max_state_error", float("nan")) for g in s.steps]
        links = s.verification.get("link_errors", {})
        print(
            f"bolt stride psi {psi:.2f}: success {s.success}, verified {s.verified}, heading change "
            f"{s.heading_change:.4f} rad, {s.steps[0].spec.intervals} intervals, {s.iterations} it "
            f"({1e3 * s.solve_seconds / max(s.iterations, 1):.0f} ms each), IPOPT {s.solve_seconds:.2f}"
            f" s, wall {wall:.1f} s, state errors {errors[0]:.1e}/{errors[1]:.1e}, link errors "
            + "/".join(f"{v:.1e}" for v in links.values())
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", nargs="+", default=list(CASES), choices=list(CASES))
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument(
        "--dynamics", action="store_true", help="only the ABA graph sizes (bolt, talos)"
    )
    parser.add_argument("--gaits", action="store_true", help="only Bolt at several TL and W")
    parser.add_argument("--strides", type=float, nargs="*", help="only Bolt's turning strides")
    parser.add_argument(
        "--warm-mu", type=float, default=3e-6, help="IPOPT mu_init of warm starts (3e-6)"
    )
    parser.add_argument(
        "--watchdog",
        type=int,
        help="IPOPT watchdog_shortened_iter_trigger of warm starts (IPOPT's default: 10)",
    )
    parser.add_argument(
        "--all-costs", action="store_true", help="build all four cost terms (a sweep's build)"
    )
    args = parser.parse_args()
    warm_options = {"ipopt.mu_init": args.warm_mu} if args.warm_mu else {}
    if args.watchdog:
        warm_options["ipopt.watchdog_shortened_iter_trigger"] = args.watchdog
    warm_options = warm_options or None
    if args.strides is not None:
        bolt_strides(tuple(args.strides) or (0.1, 0.2, 0.3), warm_options)
        return
    if args.gaits:
        bolt_gaits(warm_options=warm_options)
        return
    if args.dynamics:
        for name in ("bolt", "talos"):
            print(dynamics_figures(name))
        return
    rows = [measure(r, args.repeats, warm_options, args.all_costs) for r in args.robots]
    for key in rows[0]:
        cells = [f"{r[key]:.3g}" if isinstance(r[key], float) else str(r[key]) for r in rows]
        print(f"{key:>18}  " + "  ".join(f"{c:>12}" for c in cells))


if __name__ == "__main__":
    main()

"""3D walking benchmark (prints its figures; not a test).

Bolt (ODRI, quaternion free-flyer, 3D point contacts) at a step length of 0.15 m and a step width
of 0.2 m with the effort cost, at the default LGR resolution: solve time from the default guess
(IPOPT only, and with the guess's IK), warm-started from the neighbouring gait at 0.14 m, IPOPT
iterations and time per iteration, NLP size, and the verified errors (forward simulation with numeric
Pinocchio on the manifold). The core-actuated prototype (0.3 m, 0.2 m wide) and the compass are
printed beside it. Targets (issue 10): Bolt from the default guess <= 5 s, warm <= 0.5 s, on this
2-core machine. ``--dynamics`` prints the graph sizes of ABA and its derivatives (Bolt, Talos) and
ABA's sensitivity to a quaternion off unit norm. ``--strides`` prints Bolt's turning strides
(0.15 m, 0.2 m wide, ψ per step): each verified, warm from the previous one. ``--warm-mu MU`` sets
IPOPT's initial barrier parameter of warm starts (the solver's default is 1e-5).

Run: python bench/bench_3d.py [--robots bolt core_biped compass] [--repeats N] [--dynamics] [--gaits]
     [--strides [PSI ...]] [--warm-mu MU]
"""

import argparse
import statistics
import time

from gaitopt.problem import GaitProblem
from gaitopt.solver import GaitSolver

CASES = {"bolt": (0.15, 0.2), "core_biped": (0.3, 0.2), "compass": (0.5, 0.0)}


def measure(robot: str, repeats: int, warm_options: dict | None = None) -> dict:
    step, width = CASES[robot]
    t0 = time.perf_counter()
    problem = GaitProblem(robot, "lgr")
    solver = GaitSolver(problem, warm_options=warm_options)
    first = solver.solve(step, "effort", step_width=width)  # builds the NLP and the solver
    build = time.perf_counter() - t0 - first.solve_seconds
    neighbour = solver.solve(step - 0.01, "effort", step_width=width, verify=False)
    cold, total, warm = [], [], []
    for _ in range(repeats):
        start = time.perf_counter()
        g = solver.solve(step, "effort", step_width=width, verify=False)
        total.append(time.perf_counter() - start)
        cold.append(g.solve_seconds)
        w = solver.solve(step, "effort", step_width=width, guess=neighbour, verify=False)
        warm.append(w.solve_seconds)
    ver = first.verification
    built = problem.built
    return {
        "robot": robot,
        "nq/nv/nu": f"{problem.robot.nq}/{problem.robot.nv}/{problem.robot.nu}",
        "intervals": problem.transcription.intervals,
        "variables": built.x.size,
        "constraints": len(built.lbg),
        "build_s": build,
        "cold_s": statistics.median(cold),
        "cold_with_guess_s": statistics.median(total),
        "cold_iter": g.iterations,
        "ms_per_iter": 1e3 * statistics.median(cold) / max(g.iterations, 1),
        "warm_s": statistics.median(warm),
        "warm_iter": w.iterations,
        "T": first.step_time,
        "cost": first.cost,
        "success": first.success,
        "position_error": ver["max_position_error"],
        "state_error": ver["max_state_error"],
        "periodicity_error": ver["periodicity_error"],
        "max_violation": ver["max_violation"],
        "impact_valid": ver["impact_valid"],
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
    from gaitopt.metrics import lateral_sway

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
    from gaitopt.stride import StrideSolver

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
    parser.add_argument("--warm-mu", type=float, help="IPOPT mu_init of warm starts")
    args = parser.parse_args()
    warm_options = {"ipopt.mu_init": args.warm_mu} if args.warm_mu else None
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
    rows = [measure(robot, args.repeats, warm_options) for robot in args.robots]
    for key in rows[0]:
        cells = [f"{r[key]:.3g}" if isinstance(r[key], float) else str(r[key]) for r in rows]
        print(f"{key:>18}  " + "  ".join(f"{c:>12}" for c in cells))


if __name__ == "__main__":
    main()

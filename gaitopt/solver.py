"""IPOPT on a built gait problem: bounds and parameters per solve, warm starts, mesh refinement.

Why separate from the problem: building the NLP (symbolic graph, exact Hessian) is the expensive,
structural part; a solve only sets numbers — step length, cost weights, friction, limits, a guess.
A sweep builds once and calls :meth:`GaitSolver.solve` hundreds of times.

Warm starts come in two strengths. Any earlier gait (any scheme or resolution) is resampled as the
primal guess. A gait from the *same* solver also carries IPOPT's multipliers; then IPOPT starts
near the solution with a small barrier parameter, which is what makes a continuation step cost a few
iterations.
"""

from __future__ import annotations

import time
from dataclasses import replace
from typing import Any

import casadi as ca
import numpy as np

from gaitopt.costs import cost_weights
from gaitopt.gait import Gait, GaitSpec
from gaitopt.guess import default_guess, resample_gait
from gaitopt.problem import GaitProblem
from gaitopt.robot import RobotError

IPOPT_DEFAULTS: dict[str, Any] = {
    "ipopt.print_level": 0,
    "ipopt.sb": "yes",
    "print_time": False,
    "ipopt.max_iter": 1000,
    "ipopt.tol": 1e-8,
    "ipopt.linear_solver": "mumps",
    # MUMPS' own scaling costs more than it saves on these small, well-scaled KKT systems.
    "ipopt.mumps_scaling": 0,
    "ipopt.mumps_permuting_scaling": 0,
}
WARM_START = {
    "ipopt.warm_start_init_point": "yes",
    "ipopt.mu_init": 1e-5,  # measured: fewest iterations over the study grid (1e-6: +18%)
    "ipopt.warm_start_bound_push": 1e-9,
    "ipopt.warm_start_bound_frac": 1e-9,
    "ipopt.warm_start_slack_bound_push": 1e-9,
    "ipopt.warm_start_slack_bound_frac": 1e-9,
    "ipopt.warm_start_mult_bound_push": 1e-9,
}


class GaitError(ValueError):
    """A gait request that cannot be posed (found before any solve); the message says why."""


def leg_length(robot) -> float:
    """Distance from the hip frame to a foot along the kinematic chain (joint offsets summed)."""
    model = robot.model
    foot = model.frames[model.getFrameId(robot.description.feet[1])]
    hip = model.frames[model.getFrameId(robot.description.hip_frame)]
    length = float(np.linalg.norm(foot.placement.translation))
    joint = foot.parentJoint
    while joint > hip.parentJoint and joint > 0:
        length += float(np.linalg.norm(model.jointPlacements[joint].translation))
        joint = model.parents[joint]
    return length


def pendulum_step_time(robot) -> float:
    """About the swing period of the legs as pendulums, 2 sqrt(L / g): a fast step's time."""
    g = float(np.linalg.norm(robot.model.gravity.linear))
    return 2.0 * np.sqrt(leg_length(robot) / g)


def _check_step_width(robot, step_length: float, step_width: float, reach: float) -> None:
    """A step width needs a lateral base coordinate and must be within the legs' reach."""
    if step_width == 0.0:
        return
    if "base_y" not in robot.coordinate_names:
        raise GaitError(
            f"robot {robot.name!r} is planar (no base_y): its step width must be 0, got {step_width}"
        )
    if not np.hypot(step_length, step_width) < reach:
        raise GaitError(
            f"step width {step_width} m with step length {step_length} m puts the feet "
            f"{np.hypot(step_length, step_width):.3f} m apart, beyond what the hips of "
            f"{robot.name!r} can reach ({reach:.3f} m): choose a smaller step width"
        )


class GaitSolver:
    """Solves a :class:`GaitProblem` again and again with different numbers."""

    def __init__(self, problem: GaitProblem, ipopt_options: dict[str, Any] | None = None) -> None:
        self.problem = problem
        self.options = {**IPOPT_DEFAULTS, **(ipopt_options or {})}
        self._solvers: dict[bool, ca.Function] = {}
        self._reach = 2.0 * leg_length(problem.robot)

    @property
    def built(self):
        return self.problem.built

    def _solver(self, warm: bool) -> ca.Function:
        if warm not in self._solvers:
            opts = {**self.options, **(WARM_START if warm else {})}
            self._solvers[warm] = ca.nlpsol("gait", "ipopt", self.built.nlp, opts)
        return self._solvers[warm]

    # --- one solve ---------------------------------------------------------------------------
    def spec(
        self,
        step_length: float,
        cost: str | dict[str, float] = "effort",
        *,
        friction: float | None = None,
        torque_limit: float | None = None,
        step_time: tuple[float, float] | None = None,
        velocity_limit: float | None = None,
        position_bounds: dict[str, tuple[float, float]] | None = None,
        step_width: float = 0.0,
    ) -> GaitSpec:
        """The full, validated description of one gait request (raises :class:`GaitError`)."""
        prob, robot = self.problem, self.problem.robot
        bounds = robot.description.bounds
        if not 0.0 < float(step_length) < self._reach:
            raise GaitError(
                f"step length {step_length} m is outside what {robot.name!r} can reach: choose "
                f"0 < step_length < {self._reach:.3f} m (twice its leg length)"
            )
        _check_step_width(robot, float(step_length), float(step_width), self._reach)
        try:
            weights = cost_weights(cost, prob.cost_names)
        except ValueError as exc:
            raise GaitError(str(exc)) from None
        step_time = tuple(float(t) for t in (step_time or bounds.step_time))
        if not 0.0 < step_time[0] <= step_time[1]:
            raise GaitError(f"step_time bounds must satisfy 0 < lower <= upper, got {step_time}")
        position_bounds = {k: (float(a), float(b)) for k, (a, b) in (position_bounds or {}).items()}
        for name, (a, b) in position_bounds.items():
            try:
                robot.index(name)
            except RobotError as exc:
                raise GaitError(str(exc)) from None
            if not a <= b:
                raise GaitError(f"position bounds of {name!r} must satisfy lower <= upper")
        if velocity_limit is not None and not velocity_limit > 0:
            raise GaitError(f"velocity_limit must be positive, got {velocity_limit}")
        tr = prob.transcription
        return GaitSpec(
            robot=robot.name,
            robot_parameters=dict(robot.parameters),
            scheme=prob.scheme,
            intervals=tr.intervals,
            degree=getattr(tr, "degree", 0),
            step_length=float(step_length),
            step_width=float(step_width),
            cost={k: w for k, w in weights.items() if w},
            friction=float(bounds.friction if friction is None else friction),
            torque_limit=float(bounds.torque if torque_limit is None else torque_limit),
            step_time=step_time,
            impact_validity=prob.impact_validity,
            swing_clearance=prob.swing_clearance,
            velocity_limit=None if velocity_limit is None else float(velocity_limit),
            position_bounds=position_bounds,
        )

    def solve(
        self,
        step_length: float,
        cost: str | dict[str, float] = "effort",
        *,
        guess: Gait | None = None,
        step_time_guess: float | None = None,
        friction: float | None = None,
        torque_limit: float | None = None,
        step_time: tuple[float, float] | None = None,
        velocity_limit: float | None = None,
        position_bounds: dict[str, tuple[float, float]] | None = None,
        verify: bool = True,
        step_width: float = 0.0,
    ) -> Gait:
        """One gait. An infeasible problem is a Gait with ``success = False``, not an exception."""
        spec = self.spec(
            step_length,
            cost,
            friction=friction,
            torque_limit=torque_limit,
            step_time=step_time,
            velocity_limit=velocity_limit,
            position_bounds=position_bounds,
            step_width=step_width,
        )
        return self.solve_spec(spec, guess=guess, step_time_guess=step_time_guess, verify=verify)

    def solve_spec(
        self,
        spec: GaitSpec,
        *,
        guess: Gait | None = None,
        step_time_guess: float | None = None,
        verify: bool = True,
        engine: str = "pinocchio",
    ) -> Gait:
        built = self.built
        lbx, ubx = self._bounds(spec)
        p = np.zeros(built.p.size)
        built.p.put(p, "step_length", spec.step_length)
        built.p.put(p, "friction", spec.friction)
        built.p.put(p, "step_width", spec.step_width)
        built.p.put(p, "weights", [spec.cost.get(n, 0.0) for n in self.problem.cost_names])
        args: dict[str, Any] = {"p": p, "lbx": lbx, "ubx": ubx, "lbg": built.lbg, "ubg": built.ubg}
        warm = guess is not None and guess.warm is not None and guess.warm["x"].size == built.x.size
        if warm:
            args.update(x0=guess.warm["x"], lam_x0=guess.warm["lam_x"], lam_g0=guess.warm["lam_g"])
        elif guess is not None:
            args["x0"] = resample_gait(built, guess, step_time_guess)
        else:
            T0 = step_time_guess or self.default_step_time()
            T0 = float(np.clip(T0, *spec.step_time))
            args["x0"] = default_guess(built, spec.step_length, T0, spec.step_width)
        args["x0"] = np.clip(args["x0"], lbx, ubx)
        solver = self._solver(warm)
        start = time.perf_counter()
        sol = solver(**args)
        seconds = time.perf_counter() - start
        gait = self._gait(spec, sol, args["p"], solver.stats(), seconds)
        if verify:
            from gaitopt.verify import verify_gait

            gait.verification = verify_gait(
                gait, self.problem.robot, self.problem.clearance_height, engine=engine
            )
        return gait

    def default_step_time(self) -> float:
        """The step-time guess when none is given: :func:`pendulum_step_time`."""
        return pendulum_step_time(self.problem.robot)

    def _bounds(self, spec: GaitSpec) -> tuple[np.ndarray, np.ndarray]:
        built, robot = self.built, self.problem.robot
        x = built.x
        lbx, ubx = np.full(x.size, -np.inf), np.full(x.size, np.inf)
        q_lo, q_hi = robot.position_bounds(spec.position_bounds)
        v_lo, v_hi = robot.velocity_bounds(spec.velocity_limit)
        P = built.n_points
        x.put(lbx, "T", spec.step_time[0])
        x.put(ubx, "T", spec.step_time[1])
        x.put(lbx, "q", np.repeat(q_lo[:, None], P, axis=1))
        x.put(ubx, "q", np.repeat(q_hi[:, None], P, axis=1))
        x.put(lbx, "v", np.repeat(v_lo[:, None], P, axis=1))
        x.put(ubx, "v", np.repeat(v_hi[:, None], P, axis=1))
        x.put(lbx, "u", -spec.torque_limit)
        x.put(ubx, "u", spec.torque_limit)
        return lbx, ubx

    def _gait(self, spec: GaitSpec, sol: dict, p, stats: dict, seconds: float) -> Gait:
        built = self.built
        w = np.array(sol["x"]).ravel()
        x = built.x
        T = float(x.get(w, "T")[0])
        return Gait(
            spec=spec,
            times=built.tau * T,
            q=x.get(w, "q").T.copy(),
            v=x.get(w, "v").T.copy(),
            a=x.get(w, "a").T.copy(),
            u=x.get(w, "u").T.copy(),
            lam=x.get(w, "lam").T.copy(),
            v_plus=x.get(w, "v_plus").copy(),
            impulse=x.get(w, "impulse").copy(),
            success=bool(stats.get("success", False)),
            status=str(stats.get("return_status", "unknown")),
            cost=float(built.cost(w, p)),
            iterations=int(stats.get("iter_count", -1)),
            solve_seconds=seconds,
            coordinate_names=list(self.problem.robot.coordinate_names),
            solver_stats={"t_wall_total": stats.get("t_wall_total")},
            warm={
                "x": w,
                "lam_x": np.array(sol["lam_x"]).ravel(),
                "lam_g": np.array(sol["lam_g"]).ravel(),
            },
        )


def solve(
    robot="compass",
    step_length: float = 0.5,
    cost: str | dict[str, float] = "effort",
    *,
    scheme: str = "lgr",
    intervals: int | None = None,
    degree: int = 4,
    impact_validity: bool = False,
    guess: Gait | None = None,
    verify: bool = True,
    **bounds,
) -> Gait:
    """Build and solve one gait in a call (for many gaits, keep a :class:`GaitSolver`)."""
    problem = GaitProblem(robot, scheme, intervals, degree, impact_validity=impact_validity)
    return GaitSolver(problem).solve(step_length, cost, guess=guess, verify=verify, **bounds)


def refine(
    gait: Gait,
    robot,
    tolerance: float = 1e-4,
    max_intervals: int = 400,
    solver_for=None,
    **problem_options,
) -> Gait:
    """Re-solve on finer meshes (intervals doubled) until the verified state error is ≤ tolerance.

    Why: slow steps (T near its bound) need far finer meshes than fast ones for the same accuracy,
    and only an independent forward simulation can tell how fine is fine enough. ``solver_for``
    (intervals → GaitSolver) lets a caller that refines many gaits re-use built problems.
    """
    spec = gait.spec
    verify = {k: v for k, v in problem_options.items() if k == "engine"}
    options = {k: v for k, v in problem_options.items() if k != "engine"}
    if solver_for is None:

        def solver_for(intervals: int) -> GaitSolver:
            problem = GaitProblem(
                robot,
                spec.scheme,
                intervals,
                spec.degree or 4,
                impact_validity=spec.impact_validity,
                swing_clearance=spec.swing_clearance,
                **options,
            )
            return GaitSolver(problem)

    while gait.verification.get("max_state_error", np.inf) > tolerance:
        intervals = spec.intervals * 2
        if intervals > max_intervals:
            break
        spec = replace(spec, intervals=intervals)
        finer = solver_for(intervals).solve_spec(spec, guess=gait, **verify)
        if not finer.success:
            break  # keep the last gait that solved; its report says how good it is
        gait = finer
    return gait

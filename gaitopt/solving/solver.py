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

import os
import time
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import casadi as ca
import numpy as np

from gaitopt import inputs
from gaitopt.model import posture as posture_model
from gaitopt.model.robot import RobotError, leg_length, pendulum_step_time
from gaitopt.problem.costs import cost_weights
from gaitopt.problem.formulation import GaitProblem
from gaitopt.problem.guess import default_guess, resample_gait, transfer_multipliers
from gaitopt.results.gait import Gait, GaitSpec
from gaitopt.results.verify import DEFAULT_TOLERANCE, Tolerance
from gaitopt.solving import memory
from gaitopt.solving.mesh import Budget
from gaitopt.solving.progress import (
    Event,
    IterationCallback,
    Solve,
    finished,
    listened,
    listening,
    report,
    wants_iterations,
)

#: Wall-clock seconds one IPOPT solve may take (``GAITOPT_SOLVE_SECONDS`` or the
#: ``ipopt.max_wall_time`` option override it): past it the gait fails with status
#: ``Maximum_WallTime_Exceeded`` instead of running on.
SOLVE_SECONDS = float(os.environ.get("GAITOPT_SOLVE_SECONDS", 600.0))

IPOPT_DEFAULTS: dict[str, Any] = {
    "ipopt.max_wall_time": SOLVE_SECONDS,
    "ipopt.print_level": 0,
    "ipopt.sb": "yes",
    "print_time": False,
    "ipopt.max_iter": 1000,
    "ipopt.tol": 1e-8,
    "ipopt.linear_solver": "mumps",
    # MUMPS' own scaling costs more than it saves on these small, well-scaled KKT systems.
    "ipopt.mumps_scaling": 0,
    "ipopt.mumps_permuting_scaling": 0,
    # MUMPS' workspace beyond its estimate (percent; IPOPT's default 1000). Why 50: MUMPS
    # allocates and clears it at every factorization, and on these KKT systems the estimate
    # holds (IPOPT raises it and refactors if not). Measured, same iterates: swing-angle gait
    # at TL 0.81 on 128 intervals 31-33 -> 28.6 ms per iteration; Bolt warm on 20x4 59-61 -> 56.
    "ipopt.mumps_mem_percent": 50,
}
WARM_START = {
    "ipopt.warm_start_init_point": "yes",
    # Measured, total IPOPT iterations of warm starts: one continuation pass of the compass study
    # grid (324 points, the plain problem), 12 neighbouring Bolt pairs (TL 0.12-0.17 m, W
    # 0.18-0.22 m) and 4 core-prototype pairs (TL 0.28-0.31 m), each at 10x4: mu_init 1e-5:
    # 4365, 297 and 138; 3e-6: 3933, 222 and 109. It stays 1e-5: at 3e-6 the warm start of a
    # style term (tests/test_styles_synthesis.py, "bound=0.2") leaves its guess's optimum for
    # another one. Pass ``GaitSolver(warm_options={"ipopt.mu_init": 3e-6})`` for continuation
    # where that cannot matter. Pushing the bound multipliers to 1e-5 instead of 1e-9 helps Bolt
    # (197) but breaks the core prototype (1305: one pair fails at 1000).
    "ipopt.mu_init": 1e-5,
    "ipopt.warm_start_bound_push": 1e-9,
    "ipopt.warm_start_bound_frac": 1e-9,
    "ipopt.warm_start_slack_bound_push": 1e-9,
    "ipopt.warm_start_slack_bound_frac": 1e-9,
    "ipopt.warm_start_mult_bound_push": 1e-9,
}
#: Warm starts of refined solves (``coarse=False``: refinement rounds, and continuation on a
#: neighbour's refined mesh) start IPOPT's barrier higher. Measured on the swing-angle line, TL
#: 0.40-0.49: 987 refinement iterations against 1679 with 1e-5, the same costs (1e-3: costlier
#: optima); the other costs within ±7 %. The passes keep 1e-5 (1e-4 there: +10 % iterations).
#: MUMPS orders them by approximate minimum fill (AMF) rather than its automatic choice: on the
#: refined meshes the KKT factorization dominates an iteration (LGR couples all points of an
#: interval), and AMF's is 10-20 % cheaper there (measured, swing-angle gait at TL 0.45: 43 ->
#: 36 ms per iteration on 128 intervals, 87 -> 70 on 256, the same iterates); on the passes'
#: 10 intervals it is no faster.
REFINED_WARM_START = {"ipopt.mu_init": 1e-4, "ipopt.mumps_pivot_order": 2}


#: Seconds this process has spent building NLPs and their IPOPT solvers (:func:`build_seconds`).
_BUILD_SECONDS = [0.0]


def build_seconds() -> float:
    """Seconds this process has spent building gait problems and IPOPT solvers so far.

    Why: a sweep's worker builds each problem it uses once and keeps it, so a task's duration
    depends on what its worker ran before; the sweep's task graph records the builds inside each
    task (:mod:`gaitopt.sweeps.taskgraph`), which a fresh worker would pay again."""
    return _BUILD_SECONDS[0]


def _same_mesh(guess: Gait, built, fractions: np.ndarray) -> bool:
    """Whether ``guess`` was solved on this very NLP and mesh (so its multipliers fit)."""
    if guess.warm is None or guess.warm["x"].size != built.x.size:
        return False
    spec, tr = guess.spec, built.transcription
    if (spec.scheme, spec.intervals) != (built.problem.scheme, tr.intervals):
        return False
    if spec.degree != getattr(tr, "degree", 0):
        return False
    return bool(np.allclose(tr.mesh_of(guess.times), fractions, rtol=0, atol=1e-12))


#: The derivative functions of an NLP that every IPOPT solver of it can share.
_DERIVATIVES = {"grad_f": "nlp_grad_f", "jac_g": "nlp_jac_g", "hess_lag": "nlp_hess_l"}


def ipopt_solvers(name: str, nlp: dict, options: dict[str, Any]):
    """``make(extra)``: IPOPT solvers of ``nlp`` with ``options`` updated by ``extra``, that share
    one set of derivative functions (gradient, constraint Jacobian, Lagrangian Hessian).

    Why: ``nlpsol`` differentiates the SX graph anew for every solver, and a gait problem has up
    to three (cold, warm, refined warm start) per mesh size. Measured on the compass at 80×4
    intervals: 1.05 s for the first, 0.25 s for each one that reuses its derivatives (160×4:
    2.5 s against 0.75 s)."""
    shared: dict[str, ca.Function] = {}

    def make(extra: dict[str, Any]) -> ca.Function:
        solver = ca.nlpsol(name, "ipopt", nlp, {**options, **extra, **shared})
        if not shared:
            shared.update({key: solver.get_function(fn) for key, fn in _DERIVATIVES.items()})
        return solver

    return make


class GaitError(ValueError):
    """A gait request that cannot be posed (found before any solve); the message says why."""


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


def _neighbour(guess: Gait | None, spec: GaitSpec) -> bool:
    """Whether ``guess`` is a verified neighbour of ``spec``: the same cost, so its mesh and
    multipliers fit (a guess of another cost, e.g. a style recipe warm-started from an effort
    gait, is a primal guess only: on its mesh and multipliers measured, it stayed at the effort
    optimum)."""
    return guess is not None and bool(guess.verified) and guess.spec.cost == spec.cost


class GaitSolver:
    """Solves a :class:`GaitProblem` again and again with different numbers."""

    def __init__(
        self,
        problem: GaitProblem,
        ipopt_options: dict[str, Any] | None = None,
        warm_options: dict[str, Any] | None = None,
    ) -> None:
        """``ipopt_options`` override :data:`IPOPT_DEFAULTS` for every solve; ``warm_options``
        override :data:`WARM_START` and :data:`REFINED_WARM_START` for warm starts (e.g.
        ``{"ipopt.mu_init": 3e-6}``, which Bolt's warm starts prefer to the compass grid's)."""
        self.problem = problem
        self.options = {**IPOPT_DEFAULTS, **(ipopt_options or {})}
        self._warm = dict(warm_options or {})  # the caller's: they win over both defaults
        self.warm_options = {**WARM_START, **self._warm}
        self.refined_warm_options = {**WARM_START, **REFINED_WARM_START, **self._warm}
        self._solvers: dict[tuple[str, bool], ca.Function] = {}
        self._make_solver = None  # ipopt_solvers of the built NLP, on first use
        self._iterations: IterationCallback | None = None  # reports IPOPT's iterations
        #: Solvers of the same problem on other mesh sizes (shared by the whole family).
        self._family: dict[tuple[int, int], GaitSolver] = {}
        self._reach = 2.0 * leg_length(problem.robot)

    @property
    def built(self):
        if self.problem.is_built:
            return self.problem.built
        start = time.perf_counter()
        built = self.problem.built
        _BUILD_SECONDS[0] += time.perf_counter() - start
        return built

    def _solver(self, warm: bool, coarse: bool = True, iterations: bool = False) -> ca.Function:
        """The IPOPT solver of a cold start, a warm start, or a refined warm start, with the
        callback that reports IPOPT's iterations if ``iterations`` (built on first use: each kind
        is one ``nlpsol`` of this problem, all sharing its derivatives).

        Why a solver of its own for iterations rather than the callback in every one: a Python
        callback at every iteration is where a signal's handler runs during a solve, and CasADi
        swallows what it raises there (a sweep worker's SIGTERM, Ctrl-C); solves no one watches
        keep CasADi's own handling of them."""
        kind = "warm" if warm and coarse else "refined" if warm else "cold"
        if (kind, iterations) not in self._solvers:
            if self._make_solver is None:
                self._make_solver = ipopt_solvers("gait", self.built.nlp, self.options)
            extra = {"cold": {}, "warm": self.warm_options, "refined": self.refined_warm_options}
            extra = extra[kind]
            if iterations:
                extra = {**extra, "iteration_callback": self._iteration_callback()}
            start = time.perf_counter()
            self._solvers[kind, iterations] = self._make_solver(extra)
            _BUILD_SECONDS[0] += time.perf_counter() - start
            memory.built(self)  # over the process's budget: older solvers are let go
        else:
            memory.used(self)
        return self._solvers[kind, iterations]

    def release(self) -> None:
        """Drop this problem's IPOPT solvers and their derivatives (rebuilt on next use): what
        :mod:`gaitopt.solving.memory` does to the least recently used when memory runs short."""
        self._solvers.clear()
        self._make_solver = None

    def _iteration_callback(self) -> IterationCallback:
        """The callback that reports this problem's IPOPT iterations (made once)."""
        if self._iterations is None:
            built, tr = self.built, self.problem.transcription
            degree = getattr(tr, "degree", 0)
            sizes = (built.x.size, len(built.lbg), built.p.size)
            self._iterations = IterationCallback(*sizes, tr.intervals, degree)
        return self._iterations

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
        posture: dict[str, Any] | None = None,
    ) -> GaitSpec:
        """The full, validated description of one gait request (raises :class:`GaitError`).

        ``posture`` overrides the robot's ``[posture]`` (``tilt``, ``yaw`` in degrees, ``height``
        as (MIN, MAX) m, i.e. base_z's bounds, ``weight``, ``acceleration``)."""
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
        inputs.limits(
            friction=friction,
            torque_limit=torque_limit,
            velocity_limit=velocity_limit,
            step_length=step_length,
        )
        resolved = self._posture(posture, position_bounds, weights)
        tr = prob.transcription
        torque = robot.torque_limits  # the URDF's effort limits, unless robot.toml sets one
        per_joint = {}
        if torque_limit is None and torque.size and np.ptp(torque) > 0:
            per_joint = dict(zip(robot.description.actuated, map(float, torque), strict=True))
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
            torque_limit=float(
                torque_limit
                if torque_limit is not None
                else (torque.max() if torque.size else bounds.torque)
            ),
            step_time=step_time,
            impact_validity=prob.impact_validity,
            swing_clearance=prob.swing_clearance,
            velocity_limit=None if velocity_limit is None else float(velocity_limit),
            position_bounds=position_bounds,
            posture=resolved,
            torque_limits=per_joint,
        )

    def _posture(self, posture: dict[str, Any] | None, position_bounds: dict, cost) -> dict:
        """The resolved posture of a request (see :func:`gaitopt.model.posture.resolve`); a
        ``height`` override becomes base_z's position bound (in ``position_bounds``)."""
        robot = self.problem.robot
        posture = dict(posture or {})
        try:
            if posture.get("height") is not None:
                if "base_z" in position_bounds:
                    raise GaitError("height and a base_z position bound both bound the base height")
                height = posture_model.check_height(robot, posture["height"], "height")
                position_bounds["base_z"] = tuple(float(h) for h in height)
            posture.pop("height", None)
            resolved = posture_model.resolve(robot, posture, cost)
        except inputs.InputError as exc:
            raise GaitError(str(exc)) from None
        if (resolved.get("weight") or resolved.get("acceleration")) and not (
            self.problem.posture_terms
        ):
            raise GaitError(
                "this problem was built without the posture terms, so a posture or acceleration "
                "weight cannot be applied; build it with GaitProblem(..., posture_terms=True)"
            )
        if "swing_height" in resolved and not self.problem.swing_ceiling:
            raise GaitError(
                "this problem was built without the swing-foot ceiling, so swing_height cannot "
                "be applied; build it with GaitProblem(..., swing_ceiling=True)"
            )
        return resolved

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
        refine: bool = True,
        tolerance: Tolerance | float = DEFAULT_TOLERANCE,
        budget: Budget | None = None,
        engine: str = "pinocchio",
        step_width: float = 0.0,
        posture: dict[str, Any] | None = None,
        progress: Callable[[Event], object] | None = None,
    ) -> Gait:
        """One gait, verified and — unless ``refine=False`` — refined on adaptive meshes until it
        meets ``tolerance`` (a :class:`~gaitopt.results.verify.Tolerance`, or a state tolerance) or
        ``budget`` ends; then it is returned with ``verified = False`` and the reasons.
        An infeasible problem is a Gait with ``success = False``, not an exception.

        ``progress(event)``, if given, hears each solve and refinement round
        (:class:`~gaitopt.solving.progress.Solve`, :class:`~gaitopt.solving.progress.RefinementRound`;
        :func:`gaitopt.solving.progress.listening` also hears IPOPT's iterations)."""
        spec = self.spec(
            step_length,
            cost,
            friction=friction,
            torque_limit=torque_limit,
            step_time=step_time,
            velocity_limit=velocity_limit,
            position_bounds=position_bounds,
            step_width=step_width,
            posture=posture,
        )
        tolerance = as_tolerance(tolerance)
        with listening(progress):
            if verify and refine and _neighbour(guess, spec):
                gait = self.continue_from(spec, guess, tolerance, budget, engine)
                if gait is not None:
                    return gait
            gait = self.solve_spec(
                spec,
                guess=guess,
                step_time_guess=step_time_guess,
                verify=verify,
                tolerance=tolerance,
                engine=engine,
                coarse=True,  # the first solve is the plain problem; refinement restores the rest
            )
            if verify and refine and gait.success:
                gait = self.refine(gait, tolerance, budget, engine)
        return gait

    def continue_from(
        self,
        spec: GaitSpec,
        guide: Gait,
        tolerance: Tolerance = DEFAULT_TOLERANCE,
        budget: Budget | None = None,
        engine: str = "pinocchio",
    ) -> Gait | None:
        """``spec`` solved on the mesh of ``guide``, a verified neighbour (warm-started with its
        primal and, where they fit, its multipliers; with its smoothing), then refined from there
        if needed; None if that solve fails.

        Why: a neighbour's verified mesh usually verifies the next gait too, so one solve there
        replaces a first solve on the default mesh and its whole refinement (measured on Bolt:
        1.2 s against 7.8 s for ``solve(guess=neighbour)`` re-solving on 10 intervals)."""
        from gaitopt.solving.mesh import verified_smoothing

        family = self.on_mesh(guide.spec.intervals, guide.spec.degree)
        spec = replace(spec, intervals=guide.spec.intervals, degree=guide.spec.degree)
        gait = family.solve_spec(
            spec,
            guess=guide,
            mesh=guide.mesh,
            smoothing=verified_smoothing(guide),
            engine=engine,
            tolerance=tolerance,
        )
        if not gait.success:
            return None
        return family.refine(gait, tolerance, budget, engine, relax=False)

    def refine(
        self,
        gait: Gait,
        tolerance: Tolerance | float = DEFAULT_TOLERANCE,
        budget: Budget | None = None,
        engine: str = "pinocchio",
        relax: bool = True,
        progress: Callable[[Event], object] | None = None,
    ) -> Gait:
        """``gait`` (verified) re-solved on adaptive meshes until it meets ``tolerance``; see
        :func:`gaitopt.solving.mesh.refine_to`. Problems of each mesh size are built once and kept.
        ``progress(event)``, if given, hears each round (as in :meth:`solve`)."""
        from gaitopt.solving.mesh import refine_to

        tolerance, budget = as_tolerance(tolerance), budget or Budget()
        robot = self.problem.robot
        with listening(progress):
            return refine_to(gait, robot, self.on_mesh, tolerance, budget, engine, relax)

    def on_mesh(self, intervals: int, degree: int | None = None) -> GaitSolver:
        """This solver's problem with ``intervals`` intervals of ``degree`` (built on first use,
        then kept: refinement is a parameter change after that)."""
        tr = self.problem.transcription
        degree = getattr(tr, "degree", 0) if degree is None else degree
        if (intervals, degree) == (tr.intervals, getattr(tr, "degree", 0)):
            return self
        key = (int(intervals), int(degree))
        if key not in self._family:
            problem = self.problem.with_mesh(intervals, degree or None)
            self._family[key] = GaitSolver(problem, self.options, self._warm)
            self._family[key]._family = self._family
        return self._family[key]

    def solve_spec(
        self,
        spec: GaitSpec,
        *,
        guess: Gait | None = None,
        step_time_guess: float | None = None,
        mesh: np.ndarray | None = None,
        guess_problem=None,
        smoothing: float = 0.0,
        verify: bool = True,
        engine: str = "pinocchio",
        tolerance: Tolerance = DEFAULT_TOLERANCE,
        coarse: bool = False,
        backoff: bool = True,
        report_solve: bool = True,
    ) -> Gait:
        """Solve one gait posed by ``spec`` on this solver's intervals, spaced by ``mesh`` (the
        interval fractions; uniform if None); with ``verify``, verify it and mark it verified (or
        not, with reasons) against ``tolerance``. ``coarse``: the plain collocation problem, for
        first solves and continuation (see :meth:`BuiltProblem.constraint_bounds`). ``backoff``:
        hold the points inside their bounds by ``tolerance``'s back-offs (see :meth:`numbers`);
        False for gaits that are not refined (a coarse sweep's), whose mesh errors dwarf them.

        A guess from this solver on the same mesh warm-starts IPOPT with its multipliers too; any
        other gait is resampled onto the mesh as a primal guess, and, given the built problem it
        was solved on (``guess_problem``, same scheme), its multipliers are transferred too.

        ``solver_stats["wall_seconds"]``: this call's wall time (the build on first use, the
        guess, IPOPT and the verification), beside ``solve_seconds``, IPOPT's alone.

        Progress listeners (:mod:`gaitopt.solving.progress`) hear IPOPT's iterations and, unless
        ``report_solve`` is False (a refinement round, which reports itself), the finished solve."""
        called = time.perf_counter()
        built = self.built
        fractions = built.transcription.check_mesh(mesh)
        p, lbx, ubx, lbg, ubg = self.numbers(spec, tolerance, fractions, smoothing, coarse, backoff)
        args: dict[str, Any] = {"p": p, "lbx": lbx, "ubx": ubx, "lbg": lbg, "ubg": ubg}
        warm = guess is not None and _same_mesh(guess, built, fractions)
        if warm:
            args.update(x0=guess.warm["x"], lam_x0=guess.warm["lam_x"], lam_g0=guess.warm["lam_g"])
        elif guess is not None:
            args["x0"] = resample_gait(built, guess, step_time_guess, fractions)
            if guess_problem is not None and guess.warm is not None:
                lam_x, lam_g = transfer_multipliers(guess_problem, guess, built, fractions)
                args.update(lam_x0=lam_x, lam_g0=lam_g)
                warm = True
        else:
            T0 = step_time_guess or self.default_step_time()
            T0 = float(np.clip(T0, *spec.step_time))
            args["x0"] = default_guess(built, spec.step_length, T0, spec.step_width, fractions)
        args["x0"] = np.clip(args["x0"], lbx, ubx)
        # IPOPT's iterations for whoever listens for them (unless the caller gave a callback)
        counted = wants_iterations() and "iteration_callback" not in self.options
        solver = self._solver(warm, coarse, counted)
        if counted:
            self._iterations.start(lbx, ubx, lbg, ubg)
        start = time.perf_counter()
        sol = solver(**args)
        seconds = time.perf_counter() - start
        if counted:  # a listener's exception, or an interruption CasADi swallowed, raised here
            self._iterations.finish(solver.stats().get("return_status"))
        stats = {**solver.stats(), "coarse": coarse, "backoff": backoff}
        gait = self._gait(spec, sol, args["p"], stats, seconds, fractions, smoothing)
        if verify:
            self.verify(gait, engine, tolerance)
        gait.solver_stats["wall_seconds"] = time.perf_counter() - called
        if report_solve and listened():
            report(solve_event(gait))
        return gait

    def numbers(
        self,
        spec: GaitSpec,
        tolerance: Tolerance = DEFAULT_TOLERANCE,
        mesh: np.ndarray | None = None,
        smoothing: float = 0.0,
        coarse: bool = False,
        backoff: bool = True,
    ) -> tuple[np.ndarray, ...]:
        """What one solve of ``spec`` gives IPOPT besides its guess: parameters ``p``, variable
        bounds and constraint bounds (``p, lbx, ubx, lbg, ubg``) on ``mesh`` (uniform if None).

        Points are held inside their bounds and cones by back-offs derived from ``tolerance``
        (see :func:`velocity_backoff`, :func:`force_backoff`), unless ``backoff`` is False.

        Why the back-offs cost: on one pass of the study grid's swing-angle line they add 258 IPOPT
        iterations of 1695 (measured), so coarse sweeps, which do not refine, go without."""
        built, robot = self.built, self.problem.robot
        if smoothing and not self.problem.smoothing_term:
            raise GaitError(
                f"this problem was built without the smoothing term, so smoothing={smoothing:g} "
                "cannot be applied; build it with GaitProblem(..., smoothing_term=True) to refine"
            )
        fractions = built.transcription.check_mesh(mesh)
        margin = velocity_backoff(tolerance) if backoff else 0.0
        v_bounds = backed_off(*robot.velocity_bounds(spec.velocity_limit), margin)
        q_bounds = backed_off(*robot.position_bounds(spec.position_bounds), margin)
        lbx, ubx = self._bounds(spec, q_bounds, v_bounds)
        p = np.zeros(built.p.size)
        built.p.put(p, "step_length", spec.step_length)
        built.p.put(p, "friction", spec.friction)
        built.p.put(p, "step_width", spec.step_width)
        built.p.put(p, "weights", [spec.cost.get(n, 0.0) for n in self.problem.cost_names])
        built.p.put(p, "mesh", fractions)
        built.p.put(p, "torque_limit", self.torque_limits(spec))
        built.p.put(p, "force_backoff", force_backoff(robot, tolerance) if backoff else 0.0)
        built.p.put(p, "smoothing", smoothing)
        posture = spec.posture
        built.p.put(
            p, "regularization", [posture.get("weight", 0.0), posture.get("acceleration", 0.0)]
        )
        # a stride's steps turn: each one's heading spans the turn too (see gaitopt.solving.stride)
        yaw = np.radians(posture.get("yaw", 89.0)) + abs(spec.turning) - margin
        built.p.put(p, "yaw_limit", min(yaw, np.radians(89.0)))
        tilt = np.radians(posture["tilt"]) - margin if "tilt" in posture else None
        ceiling = posture["swing_height"] - margin if "swing_height" in posture else None
        lbg, ubg = built.constraint_bounds(q_bounds, v_bounds, coarse, tilt, ceiling)
        return p, lbx, ubx, lbg, ubg

    def verify(self, gait: Gait, engine: str = "pinocchio", tolerance=DEFAULT_TOLERANCE) -> Gait:
        """Verify ``gait`` (see :func:`gaitopt.results.verify.verify_gait`) and mark it against
        ``tolerance``; returns the gait, its ``verification`` replaced. The report also holds the
        gait's plausibility (:mod:`gaitopt.results.plausibility`: active bounds, base tilt,
        swing-foot peak, stance slip), so that a degenerate gait that verifies shows as one."""
        from gaitopt.results.plausibility import plausibility
        from gaitopt.results.verify import mark, verify_gait

        robot = self.problem.robot
        report = verify_gait(gait, robot, self.problem.clearance_height, engine=engine)
        mark(report, gait.spec, robot, tolerance, gait.success)
        if np.all(np.isfinite(gait.q)) and np.all(np.isfinite(gait.v)):
            report["plausibility"] = plausibility(gait, robot)
        gait.verification = report
        return gait

    def torque_limits(self, spec: GaitSpec) -> np.ndarray:
        """Each actuator's torque limit in ``spec`` (nu,)."""
        return spec.torque_limits_of(self.problem.robot.description.actuated)

    def default_step_time(self) -> float:
        """The step-time guess when none is given: :func:`pendulum_step_time`."""
        return pendulum_step_time(self.problem.robot)

    def _bounds(self, spec: GaitSpec, q_bounds, v_bounds) -> tuple[np.ndarray, np.ndarray]:
        built = self.built
        x = built.x
        lbx, ubx = np.full(x.size, -np.inf), np.full(x.size, np.inf)
        q_lo, q_hi = q_bounds
        v_lo, v_hi = v_bounds
        P = built.n_points
        x.put(lbx, "T", spec.step_time[0])
        x.put(ubx, "T", spec.step_time[1])
        x.put(lbx, "q", np.repeat(q_lo[:, None], P, axis=1))
        x.put(ubx, "q", np.repeat(q_hi[:, None], P, axis=1))
        x.put(lbx, "v", np.repeat(v_lo[:, None], P, axis=1))
        x.put(ubx, "v", np.repeat(v_hi[:, None], P, axis=1))
        limits = self.torque_limits(spec)[:, None]
        x.put(lbx, "u", -limits)
        x.put(ubx, "u", limits)
        return lbx, ubx

    def _regularization(self, w: np.ndarray, p: np.ndarray) -> dict[str, Any]:
        """What the posture and acceleration terms added to the objective (weighted), reported
        apart from the gait's cost as refinement's smoothing is; nothing without the terms."""
        if not self.problem.posture_terms:
            return {}
        terms = np.asarray(self.built.regularization_terms(w, p), dtype=float).ravel()
        weights = self.built.p.get(p, "regularization")
        return {
            "regularization": {
                "posture": float(weights[0] * terms[0]),
                "acceleration": float(weights[1] * terms[1]),
            }
        }

    def _gait(
        self, spec: GaitSpec, sol: dict, p, stats: dict, seconds: float, mesh, smoothing: float
    ) -> Gait:
        built = self.built
        w = np.array(sol["x"]).ravel()
        x = built.x
        T = float(x.get(w, "T")[0])
        return Gait(
            spec=spec,
            times=built.points(mesh) * T,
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
            robot_record=self.problem.robot.record,  # the file draws anywhere
            solver_stats={
                "t_wall_total": stats.get("t_wall_total"),
                # of it, evaluating the NLP's functions and derivatives (the rest is IPOPT's,
                # mostly the linear solver): where a solve's time goes
                "t_wall_functions": sum(v for k, v in stats.items() if k.startswith("t_wall_nlp")),
                "smoothing": smoothing,
                "coarse": bool(stats.get("coarse", False)),  # the plain problem: see solve_spec
                "backoff": bool(stats.get("backoff", True)),  # points held inside their bounds
                **self._regularization(w, p),
            },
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
    refine: bool = True,
    tolerance: Tolerance | float = DEFAULT_TOLERANCE,
    budget: Budget | None = None,
    progress: Callable[[Event], object] | None = None,
    **bounds,
) -> Gait:
    """Build, solve, verify and refine one gait in a call (for many, keep a :class:`GaitSolver`);
    ``progress`` as in :meth:`GaitSolver.solve`."""
    problem = GaitProblem(
        robot,
        scheme,
        intervals,
        degree,
        impact_validity=impact_validity,
        **posture_model.problem_options(bounds.get("posture")),
    )
    return GaitSolver(problem).solve(
        step_length,
        cost,
        guess=guess,
        verify=verify,
        refine=refine,
        tolerance=tolerance,
        budget=budget,
        progress=progress,
        **bounds,
    )


def refine(
    gait: Gait,
    robot,
    tolerance: Tolerance | float = DEFAULT_TOLERANCE,
    budget: Budget | None = None,
    engine: str = "pinocchio",
    **problem_options,
) -> Gait:
    """Refine ``gait`` (of ``robot``) on adaptive meshes until it verifies at ``tolerance``.

    A convenience for one gait: it builds the problems it needs; keep a :class:`GaitSolver` and
    call :meth:`GaitSolver.refine` to re-use them across gaits."""
    spec = gait.spec
    problem = GaitProblem(
        robot,
        spec.scheme,
        spec.intervals,
        spec.degree or 4,
        impact_validity=spec.impact_validity,
        swing_clearance=spec.swing_clearance,
        **{**posture_model.problem_options(spec.posture), **problem_options},
    )
    solver = GaitSolver(problem)
    tolerance = as_tolerance(tolerance)
    if gait.verification.get("tolerance") != tolerance.to_dict():
        solver.verify(gait, engine, tolerance)
    return solver.refine(gait, tolerance, budget, engine)


def solve_event(gait: Gait, stride: bool = False) -> Solve:
    """The :class:`~gaitopt.solving.progress.Solve` event of a finished solve of ``gait``."""
    return Solve(**finished(gait, stride=stride))


def force_backoff(robot, tolerance: Tolerance) -> float:
    """How far inside (N) the contact-force constraints a solve holds its points: half the
    margin verification allows between them (see :func:`gaitopt.results.verify.margins`)."""
    from gaitopt.results.verify import robot_weight

    return 0.5 * tolerance.force * robot_weight(robot)


def velocity_backoff(tolerance: Tolerance) -> float:
    """How far inside the position and velocity bounds a solve holds its points: half the state
    tolerance (the simulated motion may differ from the optimized one by that much)."""
    return 0.5 * tolerance.state


def backed_off(lo: np.ndarray, hi: np.ndarray, margin: float) -> tuple[np.ndarray, np.ndarray]:
    """Bounds moved inwards by ``margin``, but by at most a quarter of their width each.

    Why the cap: a back-off is a safety margin for the verification, and bounds narrower than
    twice it (a velocity limit of 1e-4 with the default tolerance's 5e-4) would cross, which
    IPOPT refuses as an ill-posed problem instead of solving a tight one."""
    width = np.where(np.isfinite(hi - lo), hi - lo, np.inf)
    shift = np.minimum(margin, 0.25 * width)
    return lo + shift, hi - shift


def as_tolerance(tolerance: Tolerance | float) -> Tolerance:
    """A :class:`Tolerance` from itself or a state tolerance (a number)."""
    if isinstance(tolerance, Tolerance):
        return tolerance
    try:
        value = float(tolerance)
    except (TypeError, ValueError):
        raise ValueError(f"tolerance must be a number > 0, got {tolerance!r}") from None
    return Tolerance.at(value)

"""Turning gaits: a stride of two steps whose heading changes by the same angle at every step.

Why two steps: a gait is one left-stance step, made periodic by the mirror map (the right-stance
step is its mirror image). Mirroring flips the sense of a turn, so a left-stance step that turns
+ψ is followed by a right-stance step that, seen in its own mirrored frame, turns −ψ: with one step
the heading would zig-zag. Constant turning is periodic over a stride instead — step A (left
stance) then step B (right stance, in its mirrored frame, so again a left-stance step of the same
one-step problem), each turning the walking frame by ψ about its new stance foot.

The stride NLP is the one-step NLP (:class:`gaitopt.problem.formulation.BuiltProblem`) evaluated on two
decision vectors x_A, x_B with the same parameters, its periodicity rows (``periodic_q``,
``periodic_v``) replaced by links to the *other* step's start:

    q_B(0) = relabel(q_A(T), TL, W, +ψ),   v_B(0) = S v_A⁺,
    q_A(0) = relabel(q_B(T), TL, W, −ψ),   v_A(0) = S v_B⁺

(see :func:`gaitopt.model.configuration.relabel`; the base velocity is in the body frame, which a
change of the walking frame leaves alone). ψ is an NLP parameter: one build serves every turn.

Verification: each step is a :class:`~gaitopt.results.gait.Gait` verified on its own dynamics by
:func:`gaitopt.results.verify.verify_gait`; its ``periodicity_error`` is then replaced by the link error of
the stride (the simulated pre-impact state of the step through the impact map and the turning
relabelling, against the other step's start), since a turning step is not periodic on its own.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from typing import Any

import casadi as ca
import numpy as np
import pinocchio as pin
from scipy.integrate import solve_ivp

from gaitopt import inputs
from gaitopt.model.configuration import check_turning, relabel
from gaitopt.problem.formulation import GaitProblem
from gaitopt.results.gait import Gait, GaitSpec
from gaitopt.results.stride import Stride
from gaitopt.results.verify import DEFAULT_TOLERANCE, ContactModel, Tolerance, mark
from gaitopt.solving.mesh import LADDER, Budget, Mesh, propose
from gaitopt.solving.progress import RefinementRound, finished, listened, report
from gaitopt.solving.solver import GaitError, GaitSolver, as_tolerance, ipopt_solvers, solve_event

#: The one-step rows a stride replaces by its links.
PERIODIC_BLOCKS = ("periodic_q", "periodic_v")


def _turning(robot, turning) -> float:
    """The turning angle as a float, refused (GaitError) where the robot cannot turn."""
    psi = inputs.number(turning, "turning")
    try:
        check_turning(robot, psi if psi else 1.0)
    except ValueError as exc:
        raise GaitError(str(exc)) from None
    return psi


class StrideSolver:
    """Solves turning strides of one :class:`GaitProblem` (built once, ψ a parameter)."""

    def __init__(self, problem: GaitProblem | GaitSolver, ipopt_options=None) -> None:
        self.step_solver = problem if isinstance(problem, GaitSolver) else GaitSolver(problem)
        self.options = {**self.step_solver.options, **(ipopt_options or {})}
        self.problem = self.step_solver.problem
        self.robot = self.problem.robot
        self._nlp: dict[str, Any] | None = None
        self._solvers: dict[bool, ca.Function] = {}
        self._make_solver = None  # ipopt_solvers of the stride NLP, on first use
        #: Stride solvers of the same problem on other meshes (shared by the whole family).
        self._family: dict[tuple[int, int], StrideSolver] = {}

    # --- the stride NLP ------------------------------------------------------------------------
    @property
    def nlp(self) -> dict[str, Any]:
        """The stride NLP (x = [x_A; x_B], p = [p_step; ψ]) and the kept rows of each step."""
        if self._nlp is None:
            self._nlp = self._build()
        return self._nlp

    def _build(self) -> dict[str, Any]:
        built, robot = self.step_solver.built, self.robot
        check_turning(robot, 0.0)
        n, m = built.x.size, built.p.size
        step = ca.Function(
            "step", [built.nlp["x"], built.nlp["p"]], [built.nlp["f"], built.nlp["g"]]
        )
        xa, xb = ca.SX.sym("x_A", n), ca.SX.sym("x_B", n)
        p, psi = ca.SX.sym("p", m), ca.SX.sym("turning")
        fa, ga = step(xa, p)
        fb, gb = step(xb, p)
        keep = np.ones(len(built.lbg), dtype=bool)
        for name in PERIODIC_BLOCKS:
            keep[built.constraint_block(name)] = False
        rows = np.nonzero(keep)[0].tolist()
        TL, W = p[built.p.slice("step_length")], p[built.p.slice("step_width")]
        links = [
            self._link(xa, xb, TL, W, psi),  # A's end → B's start
            self._link(xb, xa, TL, W, -psi),  # B's end (its mirrored frame) → A's start
        ]
        g = ca.vertcat(ga[rows], gb[rows], *links)
        nlp = {"x": ca.vertcat(xa, xb), "p": ca.vertcat(p, psi), "f": fa + fb, "g": g}
        link = ca.Function("links", [nlp["x"], nlp["p"]], [ca.vertcat(*links)])
        return {"nlp": nlp, "rows": np.array(rows), "links": link, "n_links": links[0].numel()}

    def link_residuals(self, x, step_length, step_width, turning) -> np.ndarray:
        """The links' residuals (zero on a stride) at a stride vector x = [x_A; x_B]."""
        built = self.step_solver.built
        p = np.zeros(built.p.size)
        built.p.put(p, "step_length", step_length)
        built.p.put(p, "step_width", step_width)
        return np.array(self.nlp["links"](x, np.append(p, turning))).ravel()

    def _link(self, x_from, x_to, TL, W, heading) -> ca.SX:
        """Rows that are zero iff the start of ``x_to`` is the relabelled end of ``x_from``."""
        built, robot = self.step_solver.built, self.robot
        q_end, v_plus = _end(built, x_from)
        q0, v0 = _start(built, x_to)
        q_next = relabel(robot, q_end, TL, W, heading)
        return ca.vertcat(built.config.mismatch(q_next, q0), v0 - ca.DM(robot.symmetry) @ v_plus)

    def _solver(self, warm: bool) -> ca.Function:
        if warm not in self._solvers:
            if self._make_solver is None:
                self._make_solver = ipopt_solvers("stride", self.nlp["nlp"], self.options)
            extra = self.step_solver.warm_options if warm else {}
            self._solvers[warm] = self._make_solver(extra)
        return self._solvers[warm]

    # --- one solve -----------------------------------------------------------------------------
    def on_mesh(self, intervals: int, degree: int | None = None) -> StrideSolver:
        """This stride problem on ``intervals`` intervals (built on first use, then kept)."""
        step = self.step_solver.on_mesh(intervals, degree)
        if step is self.step_solver:
            return self
        key = (
            step.problem.transcription.intervals,
            getattr(step.problem.transcription, "degree", 0),
        )
        if key not in self._family:
            self._family[key] = StrideSolver(step, self.options)
            self._family[key]._family = self._family
        return self._family[key]

    def solve(
        self,
        step_length: float,
        turning: float,
        cost: str | dict[str, float] = "effort",
        *,
        step_width: float = 0.0,
        guess: Stride | Gait | None = None,
        verify: bool = True,
        refine: bool = True,
        tolerance: Tolerance | float = DEFAULT_TOLERANCE,
        **bounds,
    ) -> Stride:
        """A stride turning ``turning`` rad at each step (positive: to the left), verified.

        ``guess``: a stride (warm start with its multipliers, on its mesh), a one-step gait of the
        same scheme (used for both steps, on its mesh), or None: then the straight one-step gait
        is solved first — with ``refine``, refined until it meets ``tolerance`` — and the stride
        is solved on its mesh, warm from it (at ψ = 0 it solves the stride NLP). With ``refine``
        and ``verify``, a stride that misses ``tolerance`` is then refined (:meth:`refine`)."""
        psi = _turning(self.robot, turning)
        spec = self.step_solver.spec(step_length, cost, step_width=step_width, **bounds)
        return self.solve_spec(
            spec, psi, guess=guess, verify=verify, refine=refine, tolerance=tolerance
        )

    def solve_spec(
        self,
        spec: GaitSpec,
        turning: float,
        *,
        guess: Stride | Gait | None = None,
        verify: bool = True,
        refine: bool = True,
        tolerance: Tolerance | float = DEFAULT_TOLERANCE,
        budget: Budget | None = None,
    ) -> Stride:
        """:meth:`solve` for a validated one-step ``spec`` (see :meth:`GaitSolver.spec`; its
        ``turning``, if any, is replaced by ``turning``). The stride's steps carry ``turning`` in
        their spec; ``budget`` bounds the refinement of both (the straight step's and the
        stride's: :class:`~gaitopt.solving.mesh.Budget`); ``verification["solves"]`` counts the
        iterations it took (the straight
        step's, when it started from none; the first stride solve's; all of them)."""
        psi = _turning(self.robot, turning)
        tolerance = as_tolerance(tolerance)
        spec, straight = replace(spec, turning=0.0), 0
        if guess is None:
            guess = self.step_solver.solve_spec(spec, verify=refine, tolerance=tolerance)
            if refine and guess.success:
                guess = self.step_solver.refine(guess, tolerance, budget)
            straight = int(guess.summary()["total_iterations"])
        solver, mesh = self, None
        reference = guess.steps[0] if isinstance(guess, Stride) else guess
        if reference.spec.scheme == self.problem.scheme:
            solver = self.on_mesh(reference.spec.intervals, reference.spec.degree or None)
            mesh = reference.mesh
            spec = replace(spec, intervals=reference.spec.intervals, degree=reference.spec.degree)
        stride = solver._solve(spec, psi, guess, mesh, verify, tolerance)
        first, more = stride.iterations, 0
        if verify and refine and stride.success and not stride.verified:
            stride = solver.refine(stride, tolerance, budget)
            more = stride.verification["refinement"]["iterations"]
        stride.verification["solves"] = {
            "start": "stride" if isinstance(guess, Stride) else "step",
            "straight_iterations": straight,
            "first_iterations": first,
            "iterations": straight + first + more,
        }
        return stride

    def _solve(self, spec, psi, guess, mesh, verify, tolerance, report_solve=True) -> Stride:
        args, warm = self._arguments(spec, psi, guess, tolerance, mesh)
        solver = self._solver(warm)
        start = time.perf_counter()
        sol = solver(**args)
        seconds = time.perf_counter() - start
        stride = self._stride(spec, psi, sol, args["p"], solver.stats(), seconds, mesh)
        if verify:
            self.verify(stride, tolerance)
        if report_solve and listened():  # a refinement round reports itself
            report(solve_event(_worst_step(stride), stride=True))
        return stride

    def _arguments(self, spec: GaitSpec, psi: float, guess, tolerance: Tolerance, mesh):
        """IPOPT's arguments for one stride solve, and whether it is a warm start."""
        step, built = self.step_solver, self.step_solver.built
        p_step, lbx, ubx, lbg, ubg = step.numbers(spec, tolerance, mesh)
        rows = self.nlp["rows"]
        links = np.zeros(2 * self.nlp["n_links"])
        args: dict[str, Any] = {
            "p": np.append(p_step, psi),
            "lbx": np.concatenate([lbx, lbx]),
            "ubx": np.concatenate([ubx, ubx]),
            "lbg": np.concatenate([lbg[rows], lbg[rows], links]),
            "ubg": np.concatenate([ubg[rows], ubg[rows], links]),
        }
        if isinstance(guess, Stride) and guess.warm is not None:
            if guess.warm["x"].size == args["lbx"].size:
                w = guess.warm
                args.update(x0=w["x"], lam_x0=w["lam_x"], lam_g0=w["lam_g"])
            else:
                args.update(self._from_other_mesh(guess, mesh))
            args["x0"] = np.clip(args["x0"], args["lbx"], args["ubx"])
            return args, True
        if guess.warm is None or guess.warm["x"].size != built.x.size:
            guess = step.solve_spec(spec, guess=guess, mesh=mesh, verify=False)
        args.update(self._from_step(guess))
        args["x0"] = np.clip(args["x0"], args["lbx"], args["ubx"])
        return args, True

    def _from_step(self, gait: Gait) -> dict[str, np.ndarray]:
        """A warm start of the stride from a one-step gait of this problem used as both steps.

        Why its multipliers fit: with x_A = x_B, each link is the step's periodicity row on the
        same variables, so the step's KKT point with the periodicity multipliers on both links is
        a KKT point of the stride at ψ = 0; a turn is then a continuation step from it."""
        built, w = self.step_solver.built, gait.warm
        rows = self.nlp["rows"]
        periodic = np.concatenate([w["lam_g"][built.constraint_block(b)] for b in PERIODIC_BLOCKS])
        return {
            "x0": np.concatenate([w["x"], w["x"]]),
            "lam_x0": np.concatenate([w["lam_x"], w["lam_x"]]),
            "lam_g0": np.concatenate([w["lam_g"][rows], w["lam_g"][rows], periodic, periodic]),
        }

    def _from_other_mesh(self, stride: Stride, mesh) -> dict[str, np.ndarray]:
        """A warm start from a stride on another mesh: each step resampled onto this one, its
        multipliers transferred (:func:`gaitopt.problem.guess.transfer_multipliers`); the links are the
        same rows on every mesh, so theirs are copied."""
        from gaitopt.problem.guess import resample_gait, transfer_multipliers

        built, rows = self.step_solver.built, self.nlp["rows"]
        fractions = built.transcription.check_mesh(mesh)
        x0, lam_x0, lam_g0 = [], [], []
        for step in stride.steps:
            old = self.on_mesh(step.spec.intervals, step.spec.degree or None).step_solver.built
            lam_x, lam_g = transfer_multipliers(old, step, built, fractions)
            x0.append(resample_gait(built, step, None, fractions))
            lam_x0.append(lam_x)
            lam_g0.append(lam_g[rows])
        lam_g0.append(stride.warm["lam_g"][-2 * self.nlp["n_links"] :])
        return {
            "x0": np.concatenate(x0),
            "lam_x0": np.concatenate(lam_x0),
            "lam_g0": np.concatenate(lam_g0),
        }

    def refine(
        self,
        stride: Stride,
        tolerance: Tolerance | float = DEFAULT_TOLERANCE,
        budget: Budget | None = None,
    ) -> Stride:
        """``stride`` re-solved on finer meshes until it meets ``tolerance`` or
        ``budget`` ends. Both steps share one mesh: the union of the breaks that
        :func:`gaitopt.solving.mesh.propose` asks for each step (it refines where an interval's error
        or violation is too large). Returns the last stride that solved."""
        tolerance, budget = as_tolerance(tolerance), budget or Budget()
        if stride.verified is None or any(
            g.verification.get("tolerance") != tolerance.to_dict() for g in stride.steps
        ):
            stride = self.verify(stride, tolerance)  # refinement reads each interval's errors
        rounds, seconds, stopped, iterations = 0, 0.0, "", 0
        start = time.perf_counter()
        while not stride.verified:
            if rounds >= budget.rounds:
                stopped = f"{budget.rounds} refinement rounds"
                break
            if budget.out_of_time(time.perf_counter() - start):
                stopped = f"time budget of {budget.seconds:g} s"
                break
            mesh = shared_mesh(stride, self.robot, tolerance, budget)
            if mesh is None:
                stopped = f"no finer mesh within {budget.max_intervals} intervals is proposed"
                break
            solver = self.on_mesh(mesh.intervals, mesh.degree)
            spec = replace(stride.steps[0].spec, intervals=mesh.intervals, degree=mesh.degree)
            finer = solver._solve(
                spec, stride.turning, stride, mesh.fractions, True, tolerance, report_solve=False
            )
            rounds, seconds = rounds + 1, seconds + finer.solve_seconds
            iterations += finer.iterations
            if listened():
                report(_round(finer, rounds))
            if not finer.success:
                stopped = f"the stride on {mesh.intervals} intervals did not solve ({finer.status})"
                break
            stride = finer
        stride.verification["refinement"] = {
            "rounds": rounds,
            "stopped": stopped or ("verified" if stride.verified else ""),
            "iterations": iterations,
            "solve_seconds": seconds,
        }
        return stride

    def _stride(self, spec, psi, sol, p, stats, seconds, mesh) -> Stride:
        n, built = self.step_solver.built.x.size, self.step_solver.built
        x = np.array(sol["x"]).ravel()
        lam_x, lam_g = np.array(sol["lam_x"]).ravel(), np.array(sol["lam_g"]).ravel()
        rows, kept = self.nlp["rows"], len(self.nlp["rows"])
        steps = []
        for i, heading in enumerate((psi, -psi)):
            full = np.zeros(len(built.lbg))
            full[rows] = lam_g[
                i * kept : (i + 1) * kept
            ]  # the links' multipliers stay with the stride
            part = {"x": x[i * n : (i + 1) * n], "lam_x": lam_x[i * n : (i + 1) * n], "lam_g": full}
            step_spec = replace(spec, turning=psi)  # both steps: the stride's turn per step
            gait = self.step_solver._gait(step_spec, part, p[:-1], stats, seconds, mesh, 0.0)
            gait.solver_stats["stride"] = {"step": "AB"[i], "turning": heading}
            steps.append(gait)
        return Stride(
            steps=(steps[0], steps[1]),
            turning=psi,
            success=bool(stats.get("success", False)),
            status=str(stats.get("return_status", "unknown")),
            iterations=int(stats.get("iter_count", -1)),
            solve_seconds=seconds,
            warm={"x": x, "lam_x": lam_x, "lam_g": lam_g},
        )

    # --- verification --------------------------------------------------------------------------
    def verify(self, stride: Stride, tolerance: Tolerance | float = DEFAULT_TOLERANCE) -> Stride:
        """Verify each step on its own dynamics, then the links between them (see module doc)."""
        tolerance = as_tolerance(tolerance)
        robot, contact = self.robot, ContactModel(self.robot)
        a, b = stride.steps
        links = {}
        for step, other, heading, name in (
            (a, b, stride.turning, "AB"),
            (b, a, -stride.turning, "BA"),
        ):
            self.step_solver.verify(step, tolerance=tolerance)
            try:
                error = link_error(robot, contact, step, other, heading)
            except RuntimeError:  # a step that cannot be simulated does not link: not verified
                error = math.inf
            step.verification["periodicity_error"] = error
            step.verification["periodic_with"] = "the other step of its stride"
            mark(step.verification, step.spec, robot, tolerance, step.success)
            links[name] = error
        stride.verification = {
            "link_errors": links,
            "heading_change": stride.heading_change,
            "verified": stride.verified,
        }
        return stride


def _worst_step(stride: Stride) -> Gait:
    """The step of ``stride`` with the larger state error (the one a progress line shows)."""
    return max(stride.steps, key=lambda g: g.verification.get("max_state_error") or 0.0)


def _round(stride: Stride, number: int) -> RefinementRound:
    """The progress event of a stride's refinement round ``number`` (its worse step's error,
    the stride's verdict: both steps and their links)."""
    facts = finished(_worst_step(stride), verified=bool(stride.verified), stride=True)
    return RefinementRound(round=number, **facts)


def shared_mesh(stride: Stride, robot, tolerance: Tolerance, budget: Budget) -> Mesh | None:
    """One mesh for both steps of ``stride``: the union of the breaks :func:`propose` asks for
    each step (the current mesh for a step that needs none), the highest degree asked, padded
    to a :data:`~gaitopt.solving.mesh.LADDER` size by halving the largest intervals; None if neither step
    asks for a finer mesh or it would exceed ``budget.max_intervals``."""
    current = stride.steps[0].mesh
    proposals = [propose(step, robot, tolerance, budget) for step in stride.steps]
    if all(p is None for p in proposals):
        return None
    breaks = np.unique(
        np.round(
            np.concatenate(
                [[0.0], *[np.cumsum(current if p is None else p.fractions) for p in proposals]]
            ),
            12,
        )
    )
    breaks[-1] = 1.0
    degree = max(p.degree for p in proposals if p is not None)
    size = next((n for n in LADDER if n >= len(breaks) - 1), None)
    if size is None or size > budget.max_intervals:
        return None
    while len(breaks) - 1 < size:  # halve the largest interval
        k = int(np.argmax(np.diff(breaks)))
        breaks = np.insert(breaks, k + 1, 0.5 * (breaks[k] + breaks[k + 1]))
    return Mesh(np.diff(breaks), degree)


def _end(built, x) -> tuple[ca.SX, ca.SX]:
    """Symbolic q(T) and v⁺ of a step's decision vector."""
    nq, P = built.problem.robot.nq, built.n_points
    q = x[built.x.slice("q")]
    return q[(P - 1) * nq : P * nq], x[built.x.slice("v_plus")]


def _start(built, x) -> tuple[ca.SX, ca.SX]:
    """Symbolic q(0) and v(0) of a step's decision vector."""
    nq, nv = built.problem.robot.nq, built.problem.robot.nv
    return x[built.x.slice("q")][:nq], x[built.x.slice("v")][:nv]


def link_error(robot, contact: ContactModel, step: Gait, other: Gait, heading: float) -> float:
    """Max |·| of the next step's start minus ``step``'s simulated end (its last interval run by
    numeric Pinocchio from its first point), through the impact map and the turning relabelling."""
    q_minus, v_minus = simulated_end(robot, contact, step)
    v_plus, _ = contact.impact(q_minus, v_minus, robot.description.feet[1])
    q_next = relabel(robot, q_minus, step.spec.step_length, step.spec.step_width, heading)
    dq = pin.difference(robot.model, other.q[0], q_next)
    return float(max(np.abs(dq).max(), np.abs(robot.symmetry @ v_plus - other.v[0]).max()))


def simulated_end(robot, contact: ContactModel, gait: Gait) -> tuple[np.ndarray, np.ndarray]:
    """The pre-impact state of ``gait`` by forward simulation of its last interval (DOP853,
    numeric Pinocchio on the manifold, the optimized control polynomial), as verification does."""
    from gaitopt.problem.transcription import make_transcription

    spec, model, nv = gait.spec, robot.model, robot.nv
    tr = make_transcription(spec.scheme, spec.intervals, spec.degree or 4)
    s = tr.interval_slice(tr.intervals - 1)
    nodes = tr.nodes_of(tr.intervals - 1, control=True)
    t_nodes, u_nodes = gait.times[nodes], gait.u[nodes]
    coeffs = np.polyfit(t_nodes - t_nodes[0], u_nodes, len(nodes) - 1)
    q_s, stance = gait.q[s.start], robot.description.feet[0]

    def rhs(t, x):
        q, v = pin.integrate(model, q_s, x[:nv]), x[nv:]
        u = sum(c * (t - t_nodes[0]) ** (len(coeffs) - 1 - i) for i, c in enumerate(coeffs))
        a, _ = contact.forward(q, v, u, stance)
        return np.concatenate([pin.dDifference(model, q_s, q, pin.ARG1) @ v, a])

    t0, t1 = gait.times[s.start], gait.times[s.stop - 1]
    x0 = np.concatenate([np.zeros(nv), gait.v[s.start]])
    sim = solve_ivp(rhs, (t0, t1), x0, method="DOP853", rtol=1e-10, atol=1e-10)
    if not sim.success:
        raise RuntimeError(f"simulation of the step's last interval failed: {sim.message}")
    x = sim.y[:, -1]
    return pin.integrate(model, q_s, x[:nv]), x[nv:]


def solve_stride(
    robot="bolt",
    step_length: float = 0.15,
    turning: float = 0.1,
    cost: str | dict[str, float] = "effort",
    *,
    step_width: float = 0.0,
    scheme: str = "lgr",
    intervals: int | None = None,
    degree: int = 4,
    verify: bool = True,
    tolerance: Tolerance | float = DEFAULT_TOLERANCE,
    **bounds,
) -> Stride:
    """Build and solve one turning stride in a call (for many, keep a :class:`StrideSolver`)."""
    problem = GaitProblem(robot, scheme, intervals, degree)
    return StrideSolver(problem).solve(
        step_length,
        turning,
        cost,
        step_width=step_width,
        verify=verify,
        tolerance=tolerance,
        **bounds,
    )

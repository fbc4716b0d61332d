"""The periodic hybrid gait problem: one step of single support, a plastic impact, and periodicity.

Decision variables, at every transcription point j: configuration q, velocity v, acceleration a,
actuator torques u, stance-foot reaction force λ; once: the step time T, the post-impact velocity v⁺
and the swing-foot impact impulse Λ. Constraints, all in terms of the robot's symbolic dynamics:

- swing phase (every point): ``rnea(q, v, a) = B u + J_stᵀ λ`` and ``J_st a + J̇_st v = 0``
  (the stance foot does not accelerate); ``λ_N ≥ ε`` and friction ``|λ_T| ≤ μ λ_N``;
- the transcription's defects between [q; v] and [v; a] (for a quaternion base in a chart at each
  interval's first point, and every quaternion of unit norm: see :mod:`gaitopt.model.configuration`);
- posture (a free-flyer base, every point): tilt ``R[2, 2] ≥ cos(tilt)`` and heading within ±yaw
  of the walking direction (see :mod:`gaitopt.model.posture`);
- landing: the swing foot is at (TL, −W, ground) at T (W, the step width, is 0 for planar robots);
- impact (plastic, impulsive): ``M (v⁺ − v⁻) = J_swᵀ Λ`` and ``J_sw v⁺ = 0``; optionally valid
  (``Λ_N ≥ 0`` and the trailing foot lifts off);
- swing clearance (if asked): the swing foot above ``16 h τ²(1 − τ)²`` at the points between the
  ends, not moving down at t = 0 and not up at T;
- swing ceiling (robots with more joints than the compass, or if asked): the swing foot at most
  ``swing_height`` above the ground at the points between the ends (see
  :mod:`gaitopt.model.posture`);
- periodicity through the relabelling S of the robot's symmetry (its mirror map for a 3D robot):
  ``q(0) = S q(T) − TL e_x − W e_y`` (a tangent-space difference on a manifold),
  ``v(0) = S v⁺``. This also pins the stance foot at the origin at t = 0.

Nothing here knows which robot it is: all of it is the robot's description and dynamics. The problem
is built once (CasADi SX) with the step length, friction and cost weights as parameters, so a sweep
re-solves it without rebuilding.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from gaitopt import inputs
from gaitopt.model import posture as posture_model
from gaitopt.model.configuration import ConfigurationSpace, relabel
from gaitopt.model.kinematics import Kinematics, clearance_floor
from gaitopt.model.robot import Robot, load_robot
from gaitopt.problem.costs import BUILTIN_COSTS, Point, as_point_function
from gaitopt.problem.transcription import (
    SCHEMES,
    Transcription,
    derivative_matrix,
    lagrange,
    make_transcription,
)

#: Default resolution per scheme: chosen so the verified state error at the benchmark gait
#: (compass, TL = 0.5, effort) is below 1e-4; slow steps need mesh refinement (see solver).
DEFAULT_INTERVALS = {"lgr": 10, "hermite-simpson": 40, "trapezoidal": 120}


@dataclass
class UserConstraint:
    name: str
    fn: Callable[[Point], ca.SX]
    lower: float | np.ndarray
    upper: float | np.ndarray


def _is_zero(value) -> bool:
    """A quadrature weight that is exactly zero (numeric, or a structurally zero symbol)."""
    return (float(value) == 0.0) if isinstance(value, int | float) else bool(value.is_zero())


def _builtin_costs(names: Sequence[str] | None) -> dict[str, Callable[[Point], ca.SX]]:
    """The built-in cost terms named by ``names`` (all of them if None), in the order given."""
    if names is None:
        return dict(BUILTIN_COSTS)
    if isinstance(names, str):
        names = (names,)
    unknown = [n for n in names if n not in BUILTIN_COSTS]
    if unknown or not names:
        got = ", ".join(map(repr, unknown)) if unknown else "none"
        raise ValueError(
            f"costs must name built-in cost terms, got {got}; choose from "
            f"{', '.join(BUILTIN_COSTS)} (add others with add_cost)"
        )
    return {n: BUILTIN_COSTS[n] for n in dict.fromkeys(names)}


class Layout:
    """Named blocks of a flat decision vector (or parameter vector), with bounds and guesses."""

    def __init__(self) -> None:
        self.blocks: dict[str, tuple[int, tuple[int, ...]]] = {}
        self.size = 0
        self.symbols: list[ca.SX] = []

    def add(self, name: str, shape: tuple[int, ...]) -> ca.SX:
        n = int(np.prod(shape))
        self.blocks[name] = (self.size, shape)
        self.size += n
        sym = ca.SX.sym(name, *shape) if len(shape) == 2 else ca.SX.sym(name, n)
        self.symbols.append(ca.vec(sym))
        return sym

    def vector(self) -> ca.SX:
        return ca.vertcat(*self.symbols)

    def slice(self, name: str) -> slice:
        start, shape = self.blocks[name]
        return slice(start, start + int(np.prod(shape)))

    def get(self, flat: np.ndarray, name: str) -> np.ndarray:
        """The block ``name`` of a flat numeric vector, in its shape (matrices column-major)."""
        _, shape = self.blocks[name]
        return np.asarray(flat[self.slice(name)]).reshape(shape, order="F")

    def put(self, flat: np.ndarray, name: str, value) -> None:
        _, shape = self.blocks[name]
        flat[self.slice(name)] = np.broadcast_to(value, shape).ravel(order="F")


@dataclass
class Constraints:
    """Constraint residuals with their bounds, collected in order, each block named."""

    exprs: list[ca.SX] = field(default_factory=list)
    lower: list[np.ndarray] = field(default_factory=list)
    upper: list[np.ndarray] = field(default_factory=list)
    names: list[tuple[str, int, int]] = field(default_factory=list)
    size: int = 0

    def add(self, name: str, expr, lower=0.0, upper=0.0) -> None:
        expr = ca.vec(ca.SX(expr))
        n = expr.numel()
        self.exprs.append(expr)
        self.lower.append(np.broadcast_to(np.asarray(lower, float), (n,)).copy())
        self.upper.append(np.broadcast_to(np.asarray(upper, float), (n,)).copy())
        self.names.append((name, self.size, self.size + n))
        self.size += n

    def equal(self, name: str, expr) -> None:
        self.add(name, expr, 0.0, 0.0)

    def positive(self, name: str, expr) -> None:
        self.add(name, expr, 0.0, np.inf)


class GaitProblem:
    """A periodic walking step of ``robot`` under transcription ``scheme``.

    Structural choices are made here (robot, scheme, resolution, which constraints exist); the values
    that change between gaits (step length, cost weights, friction, torque and step-time limits) are
    given to :meth:`solve`, which re-uses the same built problem.
    """

    def __init__(
        self,
        robot: Robot | str = "compass",
        scheme: str = "lgr",
        intervals: int | None = None,
        degree: int = 4,
        *,
        impact_validity: bool = False,
        swing_clearance: bool | None = None,
        clearance_height: float | None = None,
        min_normal_force: float = 1e-3,
        regularization: float = 0.0,
        control_samples: int = 8,
        path_midpoints: bool = False,
        continuous_control: bool = True,
        costs: Sequence[str] | None = None,
        smoothing_term: bool = True,
        posture_terms: bool | None = None,
        swing_ceiling: bool | None = None,
    ) -> None:
        _check_structure(scheme, intervals, degree)  # before any work, one message per input
        chosen = _builtin_costs(costs)  # before loading the robot, like the other inputs
        self.robot = load_robot(robot) if not isinstance(robot, Robot) else robot
        self.transcription: Transcription = make_transcription(
            scheme, intervals or DEFAULT_INTERVALS[scheme], degree
        )
        self.scheme = scheme
        d = self.robot.description
        self.impact_validity = bool(impact_validity)
        self.swing_clearance = d.swing_clearance if swing_clearance is None else swing_clearance
        self.clearance_height = d.clearance_height if clearance_height is None else clearance_height
        self.min_normal_force = float(min_normal_force)
        self.regularization = float(regularization)
        #: Local samples per interval where the control polynomial is held within the torque
        #: limit between its nodes (0: only at the nodes).
        self.control_samples = int(control_samples)
        #: Whether bounds and contact-force constraints also hold midway between the points.
        #: Off by default: the rows double IPOPT's time per iteration (measured: 48 intervals,
        #: 25 vs 11 ms) and tighten the optimum where a bound is active over an arc, while
        #: refinement resolves the violations verification finds between the points by splitting
        #: the intervals that have them (measured on the study's swing-velocity line, TL 0.40 to
        #: 0.59: verified meshes of 16 to 32 intervals instead of 24 to 48).
        self.path_midpoints = bool(path_midpoints)
        #: Whether LGR controls are continuous across intervals (see ``_control_jumps``); off,
        #: with ``control_samples=0``, is the plain collocation problem of coarse sweeps.
        self.continuous_control = bool(continuous_control)
        #: Whether the NLP has refinement's control-smoothing term (weighted by the ``smoothing``
        #: parameter, zero unless refinement switches it on). Off in the plain problem of coarse
        #: sweeps, which never refine: a zero-weight term still costs its Hessian entries.
        self.smoothing_term = bool(smoothing_term)
        #: The running-cost terms the NLP is built with. All four built-in terms by default, so
        #: one build serves every cost mix of a sweep by weight parameters; ``costs=("effort",)``
        #: builds only those named. Why: a zero-weight term still sits in the exact Hessian
        #: (measured on Bolt: the built-ins other than effort are 0.50M of its 1.93M
        #: instructions); a problem that solves one cost need not evaluate the others.
        self.costs: dict[str, Callable[[Point], ca.SX]] = chosen
        #: Whether the NLP has the posture and acceleration terms (their weights are parameters,
        #: per solve: ``GaitSpec.posture``). None: where the robot's default weights are not zero
        #: (robots with more joints than the compass), so the compass's NLP is the study's.
        defaults = (
            posture_model.resolve(self.robot) if None in (posture_terms, swing_ceiling) else {}
        )
        if posture_terms is None:
            posture_terms = bool(defaults.get("weight") or defaults.get("acceleration"))
        self.posture_terms = bool(posture_terms)
        #: Whether the NLP has the swing-foot ceiling's rows (their bound is a parameter, per
        #: solve: ``GaitSpec.posture["swing_height"]``). None: where the robot's default posture
        #: has one (robots with more joints than the compass), so the compass's NLP is the study's.
        if swing_ceiling is None:
            swing_ceiling = "swing_height" in defaults
        self.swing_ceiling = bool(swing_ceiling)
        self.user_constraints: list[UserConstraint] = []
        self._built = None

    def __repr__(self) -> str:
        return f"GaitProblem({self.robot.name!r}, {self.transcription!r})"

    def with_mesh(self, intervals: int, degree: int | None = None) -> GaitProblem:
        """The same problem (robot, options, costs, constraints) on ``intervals`` intervals of
        ``degree``: what mesh refinement re-solves on."""
        tr = self.transcription
        other = GaitProblem(
            self.robot,
            self.scheme,
            intervals,
            getattr(tr, "degree", 4) if degree is None else degree,
            impact_validity=self.impact_validity,
            swing_clearance=self.swing_clearance,
            clearance_height=self.clearance_height,
            min_normal_force=self.min_normal_force,
            regularization=self.regularization,
            control_samples=self.control_samples,
            path_midpoints=self.path_midpoints,
            continuous_control=self.continuous_control,
            smoothing_term=self.smoothing_term,
            posture_terms=self.posture_terms,
            swing_ceiling=self.swing_ceiling,
        )
        other.costs = dict(self.costs)  # the same terms, built-in subset and user terms alike
        other.user_constraints = list(self.user_constraints)
        return other

    # --- extension API -----------------------------------------------------------------------
    def add_cost(self, name: str, fn: Callable) -> None:
        """Register a running cost ``∫ fn dt``; ``fn(t, x, u, lam)`` or ``fn(point)``."""
        self._check_unbuilt()
        if name in self.costs:
            raise ValueError(f"a cost named {name!r} exists already")
        self.costs[name] = as_point_function(fn)

    def add_constraint(self, name: str, fn: Callable, lower=0.0, upper=np.inf) -> None:
        """Register a path constraint ``lower ≤ fn ≤ upper`` at every point."""
        self._check_unbuilt()
        self.user_constraints.append(UserConstraint(name, as_point_function(fn), lower, upper))

    def _check_unbuilt(self) -> None:
        if self._built is not None:
            raise RuntimeError("the problem is built already; add costs and constraints first")

    @property
    def cost_names(self) -> list[str]:
        return list(self.costs)

    # --- the NLP -----------------------------------------------------------------------------
    @property
    def is_built(self) -> bool:
        """Whether :attr:`built` has been built (building it is the expensive step)."""
        return self._built is not None

    @property
    def built(self) -> BuiltProblem:
        if self._built is None:
            self._built = BuiltProblem(self)
        return self._built


class BuiltProblem:
    """The NLP of a :class:`GaitProblem` as CasADi SX expressions, with its variable layout.

    The mesh (interval fractions), step length, friction, torque limit and cost weights are NLP
    parameters: only the number of intervals and the scheme's degree are structure."""

    def __init__(self, problem: GaitProblem) -> None:
        self.problem = problem
        robot, tr = problem.robot, problem.transcription
        self.transcription = tr
        self.kin = Kinematics(robot)
        self.config = ConfigurationSpace(robot)  # manifold defects for quaternion free-flyers
        nq, nv, nu, nc, P = robot.nq, robot.nv, robot.nu, robot.ncontact, tr.n_points
        self.n_points = P

        x = self.x = Layout()
        T = x.add("T", (1,))
        Q, V, A = x.add("q", (nq, P)), x.add("v", (nv, P)), x.add("a", (nv, P))
        U, L = x.add("u", (nu, P)), x.add("lam", (nc, P))
        v_plus, impulse = x.add("v_plus", (nv,)), x.add("impulse", (nc,))

        p = self.p = Layout()
        step_length, friction = p.add("step_length", (1,)), p.add("friction", (1,))
        weights = p.add("weights", (len(problem.costs),))
        # one torque limit per actuator (a URDF's effort limits differ by joint)
        mesh, torque_limit = p.add("mesh", (tr.intervals,)), p.add("torque_limit", (nu,))
        # Contact forces are held this far (N) inside their constraints, so that between the
        # points, where only verification sees them, they stay within its margins.
        self.backoff = p.add("force_backoff", (1,))
        smoothing = p.add("smoothing", (1,))  # weight of ∫|du/dt|², see _control_rate
        step_width = p.add("step_width", (1,))
        # the posture and acceleration terms' weights, and the heading bound (rad)
        regularization, yaw = p.add("regularization", (2,)), p.add("yaw_limit", (1,))
        self.base = posture_model.free_flyer(robot)
        tau = tr.points(mesh)  # normalized point times, symbolic in the mesh

        g = self.g = Constraints()
        B = ca.DM(robot.actuation)
        points = [
            Point(T * tau[j], Q[:, j], V[:, j], A[:, j], U[:, j], L[:, j], self.kin)
            for j in range(P)
        ]
        for j, pt in enumerate(points):
            self._swing_phase(g, pt, B, friction, tau[j], j)
            self._posture(g, pt, yaw, j)
        for k, defect in enumerate(self.config.defects(tr, Q, V, A, T * mesh)):
            g.equal(f"defect[{k}]", defect)
        if not self.config.euclidean:
            g.equal(
                "unit_quaternion", ca.vertcat(*[self.config.unit_norms(Q[:, j]) for j in range(P)])
            )
        extrapolate = tr.start_control_weights()
        if extrapolate is not None:
            nodes = tr.nodes_of(0, control=True)
            g.equal("start_control", U[:, 0] - U[:, nodes] @ ca.DM(extrapolate))
        self._control_between_nodes(g, U, torque_limit)
        self._control_jumps(g, U)
        self._path_between_points(g, Q, V, L, friction)
        self._boundary(
            g, Q[:, -1], V[:, -1], v_plus, impulse, Q[:, 0], V[:, 0], step_length, step_width
        )

        w = tr.quadrature(mesh)
        terms = [
            T * sum(w[j] * fn(pt) for j, pt in enumerate(points) if not _is_zero(w[j]))
            for fn in problem.costs.values()
        ]
        self.cost_terms = ca.Function("cost_terms", [x.vector(), p.vector()], [ca.vertcat(*terms)])
        self.objective = ca.dot(weights, ca.vertcat(*terms))
        self.cost = ca.Function("cost", [x.vector(), p.vector()], [self.objective])
        # Optional effort regularization (off by default: the study's problem); costs reported
        # in gaits leave it out.
        effort = T * sum(
            w[j] * ca.sumsqr(pt.u) for j, pt in enumerate(points) if not _is_zero(w[j])
        )
        regularizers = self._regularizers(points, w, T)
        #: (x, p) -> the posture and acceleration terms (unweighted), reported apart from the cost
        self.regularization_terms = ca.Function(
            "regularization_terms", [x.vector(), p.vector()], [regularizers]
        )
        self.nlp = {
            "x": x.vector(),
            "p": p.vector(),
            "f": self.objective
            + problem.regularization * effort
            + (ca.dot(regularization, regularizers) if problem.posture_terms else 0)
            + (smoothing * self._control_rate(U, T * mesh) if problem.smoothing_term else 0),
            "g": ca.vertcat(*g.exprs),
        }
        self.lbg, self.ubg = np.concatenate(g.lower), np.concatenate(g.upper)

    def points(self, fractions=None) -> np.ndarray:
        """Normalized times of the points on the mesh ``fractions`` (uniform if None)."""
        return self.transcription.points(fractions)

    @property
    def tau(self) -> np.ndarray:
        """Normalized times of the points on the uniform mesh."""
        return self.points()

    def _regularizers(self, points: list[Point], w, T) -> ca.SX:
        """∫ posture distance dt and ∫ acceleration² dt (see :mod:`gaitopt.model.posture`), or
        zeros for a problem built without them."""
        if not self.problem.posture_terms:
            return ca.SX.zeros(2)
        robot = self.problem.robot
        pairs = [(w[j], pt) for j, pt in enumerate(points) if not _is_zero(w[j])]
        return T * ca.vertcat(
            sum(wj * posture_model.distance(robot, pt.q) for wj, pt in pairs),
            sum(wj * posture_model.acceleration(robot, pt.a) for wj, pt in pairs),
        )

    def _posture(self, g: Constraints, pt: Point, yaw, j: int) -> None:
        """A free-flyer base's tilt and heading rows at one point: ``tilt[j]`` (its lower
        bound, cos(tilt), is set per solve in :meth:`constraint_bounds`) and ``heading[j]``."""
        if self.base is None:
            return
        g.add(f"tilt[{j}]", posture_model.tilt_rows(pt.q, self.base), -np.inf, np.inf)
        g.positive(f"heading[{j}]", posture_model.heading_rows(pt.q, self.base, yaw))

    def _control_rate(self, U: ca.SX, h: ca.SX) -> ca.SX:
        """∫ |du/dt|² over the step, by each interval's control polynomial at its nodes.

        Why: minimum-time and singular gaits chatter, or touch the friction cone with torque
        spikes one interval wide, which no mesh resolves; weighted by a small ``smoothing``
        (a parameter, zero unless refinement needs it, see :mod:`gaitopt.solving.mesh`) this term
        removes them for a small change of the study's cost."""
        tr = self.transcription
        nodes = tr.tau[tr.local_control_nodes()]
        D = derivative_matrix(nodes, nodes)
        w = tr.weights[tr.local_control_nodes()]
        total = 0
        for k in range(tr.intervals):
            rate = U[:, tr.nodes_of(k, control=True)] @ ca.DM(D.T)  # (nu, n) times h_k
            total += ca.sum2(ca.sum1(rate**2) * ca.DM(w).T) / h[k]
        return total

    def _control_jumps(self, g: Constraints, U: ca.SX) -> None:
        """Continuous controls for schemes whose interval start is not a control node (LGR):
        each interval's control at its start equals that of the point it shares with the
        previous interval.

        Why: the shared point's forces and path constraints are those of the previous interval's
        control; a jump there would be a torque step whose forces no constraint checks (and the
        verification would find them violated). Switches of bang-bang gaits are resolved by
        small intervals around them instead (see :mod:`gaitopt.solving.mesh`)."""
        tr = self.transcription
        weights = tr.start_control_weights()
        if weights is None or tr.intervals < 2 or not self.problem.continuous_control:
            return
        for k in range(1, tr.intervals):
            start = U[:, tr.nodes_of(k, control=True)] @ ca.DM(weights)
            g.equal(f"control_jump[{k}]", start - U[:, tr.interval_slice(k).start])

    def _path_between_points(self, g: Constraints, Q, V, L, friction) -> None:
        """Bounds on q and v and the contact-force constraints at the midpoints between each
        interval's points, on the scheme's own interpolants.

        Why: a collocation solution meets its path constraints at its points only; where a bound
        is active over an arc (joint speed, friction), the motion between the points crosses it.
        These rows are linear in the decision variables, so they cost little."""
        tr, prob = self.transcription, self.problem
        if not prob.path_midpoints:
            return
        local = (tr.tau[1:] + tr.tau[:-1]) / 2.0
        eye = np.eye(len(tr.tau))
        W = ca.DM([[lagrange(tr.tau, eye[j], s) for s in local] for j in range(len(tr.tau))])
        planar = prob.robot.description.contact == "planar"
        for k in range(tr.intervals):
            sl = tr.interval_slice(k)
            g.add(f"path_q[{k}]", Q[:, sl] @ W)  # bounds per solve: constraint_bounds
            g.add(f"path_v[{k}]", V[:, sl] @ W)
            lam = L[:, sl] @ W
            normal, tangential = lam[-1, :], lam[:-1, :]
            g.add(f"path_normal[{k}]", normal - self.backoff, prob.min_normal_force, np.inf)
            if planar:
                cone = ca.vertcat(friction * normal - tangential, friction * normal + tangential)
                cone = cone - self.backoff
            else:
                cone = (friction * normal) ** 2 - ca.sum1(tangential**2)
            g.positive(f"path_friction[{k}]", cone)

    def constraint_bounds(
        self,
        q_bounds: tuple,
        v_bounds: tuple,
        coarse: bool = False,
        tilt: float | None = None,
        swing_height: float | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """lbg, ubg of one solve: the q and v bounds of the rows between the points, the
        tilt rows' lower bound cos(``tilt``) (rad; None: unbounded) and the swing-foot ceiling's
        rows' upper bound ``swing_height`` (m; None: unbounded).

        ``coarse``: the plain collocation problem, the control bounded at its nodes only and free
        to jump between intervals (those rows unbounded). Why: on a coarse mesh these rows only
        slow continuation down (measured on one pass of the study grid: +61 % IPOPT iterations
        on the minimum-time line, +22 % on the swing-angle line) for a gait that verification rejects anyway; the refined solves restore them."""
        lbg, ubg = self.lbg.copy(), self.ubg.copy()
        names = {block for block, _, _ in self.g.names}
        if coarse:
            for block, start, stop in self.g.names:
                if block.startswith(("control_bound[", "control_jump[")):
                    lbg[start:stop], ubg[start:stop] = -np.inf, np.inf
        for block, start, stop in self.g.names:
            if block.startswith("tilt["):
                lbg[start:stop] = -np.inf if tilt is None else np.cos(tilt)
            elif block.startswith("swing_height["):
                ubg[start:stop] = np.inf if swing_height is None else swing_height
        for k in range(self.transcription.intervals):
            for name, (lo, hi) in (("path_q", q_bounds), ("path_v", v_bounds)):
                if f"{name}[{k}]" in names:
                    rows = self.constraint_block(f"{name}[{k}]")
                    n = rows.stop - rows.start
                    lbg[rows] = np.tile(lo, n // len(lo))
                    ubg[rows] = np.tile(hi, n // len(hi))
        return lbg, ubg

    def _control_between_nodes(self, g: Constraints, U: ca.SX, torque_limit: ca.SX) -> None:
        """|u| ≤ limit on each interval's control polynomial between its nodes, not only at them.

        Why: torque bounds hold at the nodes by variable bounds, but a polynomial through nodes
        at ±limit overshoots in between (bang-bang and singular gaits put their nodes there), and
        the overshoot is a torque the motor cannot give. A few linear rows per interval stop it.
        """
        tr, samples = self.transcription, self.problem.control_samples
        weights = tr.control_samples(samples) if samples else np.zeros((0, 0))
        if weights.shape[0] == 0:
            return
        W = ca.DM(weights.T)
        limit = ca.repmat(torque_limit, 1, weights.shape[0])  # (nu, S)
        for k in range(tr.intervals):
            between = U[:, tr.nodes_of(k, control=True)] @ W  # (nu, S)
            g.positive(
                f"control_bound[{k}]",
                ca.vertcat(ca.vec(limit - between), ca.vec(limit + between)),
            )

    def _swing_phase(self, g: Constraints, pt: Point, B, friction, tau, j: int) -> None:
        kin, robot, prob = self.kin, self.problem.robot, self.problem
        J = kin.contact_jacobian(kin.stance, pt.q)
        dyn = robot.dynamics
        g.equal(f"dynamics[{j}]", dyn.rnea(pt.q, pt.v, pt.a) - B @ pt.u - J.T @ pt.lam)
        g.equal(f"contact[{j}]", J @ pt.a + kin.contact_drift(kin.stance, pt.q, pt.v))
        normal, tangential = pt.lam[-1], pt.lam[:-1]
        g.add(f"normal_force[{j}]", normal - self.backoff, prob.min_normal_force, np.inf)
        if robot.description.contact == "planar":
            g.positive(
                f"friction[{j}]",
                ca.vertcat(friction * normal - tangential, friction * normal + tangential)
                - self.backoff,
            )
        else:  # friction cone, written as μ²λ_N² − |λ_T|² ≥ 0 with λ_N ≥ ε > 0
            g.positive(f"friction[{j}]", (friction * normal) ** 2 - ca.sumsqr(tangential))
        if prob.swing_clearance and 0 < j < self.n_points - 1:
            height = kin.position(kin.swing, pt.q)[2]
            g.positive(f"clearance[{j}]", height - clearance_floor(prob.clearance_height, tau))
        if prob.swing_ceiling and 0 < j < self.n_points - 1:
            # its upper bound, the ceiling, is set per solve in constraint_bounds
            g.add(f"swing_height[{j}]", kin.position(kin.swing, pt.q)[2], -np.inf, np.inf)
        for c in prob.user_constraints:
            g.add(f"{c.name}[{j}]", c.fn(pt), c.lower, c.upper)

    def _boundary(self, g, q_end, v_minus, v_plus, impulse, q0, v0, step_length, width) -> None:
        kin, robot = self.kin, self.problem.robot
        landing = kin.position(kin.swing, q_end)
        target = ca.SX.zeros(3)
        target[0] = step_length
        target[1] = -width  # the swing foot (feet[1], the right) lands beside the stance foot
        g.equal("landing", landing[kin.axes] - target[kin.axes])
        J_sw = kin.contact_jacobian(kin.swing, q_end)
        M = robot.dynamics.mass_matrix(q_end)
        g.equal("impact_momentum", M @ (v_plus - v_minus) - J_sw.T @ impulse)
        g.equal("impact_rest", J_sw @ v_plus)
        g.equal("periodic_q", self.config.mismatch(relabel(robot, q_end, step_length, width), q0))
        g.equal("periodic_v", v0 - ca.DM(robot.symmetry) @ v_plus)
        if self.problem.swing_clearance:
            # The swing foot starts and ends on the ground and stays above it in between, so it
            # cannot start downwards or land upwards (both follow from the clearance, which the
            # points between the ends hold only). Why rows: without them the trailing foot left
            # the impact moving down and the swing foot landed from below the ground (measured,
            # core prototype without rotor inertia: -0.09 and +0.07 m/s), reversed within
            # milliseconds in the first and last intervals: a chatter no mesh resolved.
            g.positive("liftoff", kin.velocity(kin.swing, q0, v0)[2])
            g.positive("touchdown", -kin.velocity(kin.swing, q_end, v_minus)[2])
        if self.problem.impact_validity:
            g.positive("impact_normal_impulse", impulse[-1])
            trailing = kin.contact_jacobian(kin.stance, q_end) @ v_plus
            g.positive("trailing_liftoff", trailing[-1])

    def constraint_block(self, name: str) -> slice:
        for block, start, stop in self.g.names:
            if block == name:
                return slice(start, stop)
        raise KeyError(name)


def _check_structure(scheme: Any, intervals: Any, degree: Any) -> None:
    """A transcription request (the structural arguments of :class:`GaitProblem`), checked."""
    inputs.choice(scheme, "scheme", SCHEMES)
    if intervals is not None:
        inputs.integer(intervals, "intervals", inputs.INTERVALS)
    inputs.integer(degree, "degree", inputs.DEGREES)

"""Adaptive meshes: from a verified gait's per-interval errors to the next mesh, until it verifies.

Why adaptive: a fast, smooth step is resolved by ten intervals; a slow step near the step-time
bound, a minimum-time (bang-bang) step or a singular swing-angle step needs small intervals where
the motion is sharp and nowhere else. Uniform doubling pays for fine intervals everywhere.

The strategy is hp in the spirit of the LGR mesh methods of Patterson, Hager & Rao (2015) and Liu,
Hager & Rao (2015), driven by what :func:`gaitopt.results.verify.verify_gait` measures per interval (not by
a collocation residual estimate): the forward-simulated state error ``e_k`` and the worst path
violation between the points ``r_k`` (as a fraction of its margin). With ``need_k = max(e_k /
(s·tol), r_k / s)`` (``s`` = :data:`SAFETY`):

- **h (split)**: an interval with ``need_k > 1`` is cut into ``ceil(need_k^(1/(d+1)))`` parts
  (2 to 6), since the error inside an LGR interval of degree d falls as h^(d+1);
- **switches**: where the torque saturates at some of an interval's nodes and not at others, the
  cuts go at the estimated switching time and close around it, so the continuous control ramps
  from one bound to the other in a short interval (bang-bang gaits then verify within their
  torque limits);
- **p (degree)**: when most intervals need refinement and none switches, the solution is smooth
  and the error evenly spread: the degree is raised instead (up to :data:`MAX_DEGREE`);
- **coarsen**: adjacent intervals whose errors are far below the tolerance (``need < 2^-(d+2)``)
  are merged.

The number of intervals is NLP structure, the fractions are parameters: interval counts are rounded
up to :data:`LADDER` sizes (by splitting the largest intervals), so a worker builds a handful of
problems once and re-solves them with new meshes.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from gaitopt.problem.transcription import make_transcription
from gaitopt.results.verify import DEFAULT_TOLERANCE, Tolerance, margins
from gaitopt.solving.progress import RefinementRound, finished, listened, report

#: Interval counts a mesh may have: each one NLP structure, built once per worker and degree.
LADDER = (10, 12, 16, 20, 24, 32, 40, 48, 64, 80, 96, 128, 160, 200, 256, 320)
#: Aim below the tolerance: a refined interval's error is an estimate, not a promise.
SAFETY = 0.5
MAX_DEGREE = 6
#: |u| at least this fraction of the torque limit counts as saturated.
SATURATED = 0.98


@dataclass(frozen=True)
class Mesh:
    """Interval fractions (summing to 1) and the scheme's degree."""

    fractions: np.ndarray
    degree: int

    @property
    def intervals(self) -> int:
        return len(self.fractions)


@dataclass(frozen=True)
class Budget:
    """How far refinement may go for one gait before it is stored as not verified.

    Why rounds and intervals, not seconds, by default: whether a gait verifies must not depend on
    how loaded the machine is. A 120 s cap (the default until issue 23) left a cold ``constant``
    gait of a 3D robot unverified on a loaded machine that verified on an idle one; rounds and
    mesh sizes give the same gait on any machine. ``seconds`` is an option (``--budget``)."""

    #: Why 16: a cold start (10 intervals, state error ~2) of the singular swing-angle gait takes
    #: 8-9 rounds to reach the 64-96 intervals it needs (8 left two study-grid points unverified),
    #: and relaxing its smoothing takes up to RELAX_ROUNDS more.
    rounds: int = 16
    max_intervals: int = LADDER[-1]
    #: An optional wall-clock cap (s) on one gait's refinement; None: no cap.
    seconds: float | None = None

    def __post_init__(self) -> None:
        timed = self.seconds is None or (isinstance(self.seconds, int | float) and self.seconds > 0)
        if not (int(self.rounds) >= 1 and int(self.max_intervals) >= 1 and timed):
            raise ValueError(
                f"a refinement budget needs rounds >= 1, max_intervals >= 1 and seconds > 0 "
                f"(or None), got {self.rounds}, {self.max_intervals}, {self.seconds}"
            )

    def out_of_time(self, elapsed: float) -> bool:
        """Whether ``elapsed`` seconds are past the wall-clock cap (never without one)."""
        return self.seconds is not None and elapsed > self.seconds


def interval_needs(gait, robot, tolerance: Tolerance) -> np.ndarray:
    """``need_k`` of each interval (see the module docstring): > 1 means refine it."""
    report = gait.verification
    need = np.asarray(report["interval_state_errors"], dtype=float) / (SAFETY * tolerance.state)
    allowed = margins(gait.spec, robot, tolerance)
    for name, values in report.get("interval_violations", {}).items():
        need = np.maximum(need, np.asarray(values) / (SAFETY * allowed.get(name, math.inf)))
    return need


def propose(
    gait, robot, tolerance: Tolerance, budget: Budget = Budget(), coarsen: bool = True
) -> Mesh | None:
    """The next mesh for ``gait`` (verified already against ``tolerance``), or None if the gait
    needs none, or the next one would exceed ``budget.max_intervals``. ``coarsen=False`` only
    splits (see :meth:`_Run.propose`: a refinement that would return to a mesh it tried)."""
    spec = gait.spec
    tr = make_transcription(spec.scheme, spec.intervals, spec.degree or 4)
    degree = spec.degree or 4
    fractions = tr.mesh_of(gait.times)
    need = interval_needs(gait, robot, tolerance)
    if np.all(need <= 1.0):
        return None
    limits = spec.torque_limits_of(robot.description.actuated)
    saturated = np.any(np.abs(gait.u) >= SATURATED * limits, axis=1)
    switching = [
        _switch_split(gait, tr, k, saturated) if need[k] > 1.0 else None for k in range(len(need))
    ]
    if _raise_degree(spec.scheme, need, degree, bool(saturated.any())):
        return Mesh(fractions, degree + 2)  # p: smooth, evenly spread error
    breaks = _split(fractions, need, degree, switching)
    if coarsen:
        breaks = _coarsen(breaks, need, fractions, degree)
    size = next((n for n in LADDER if n >= len(breaks) - 1), None)
    if size is None or size > budget.max_intervals:
        return None
    return Mesh(np.diff(_pad(breaks, size)), degree)


def _raise_degree(scheme: str, need: np.ndarray, degree: int, saturates: bool) -> bool:
    """p-refinement: for a smooth gait (no saturated torque) whose error is spread evenly, when
    two more degrees are expected to suffice.

    Why the last condition (after Patterson, Hager & Rao): a degree-d interval's error falls
    roughly by a factor d+1 per added degree, so a need above (d+1)² asks for more than +2
    degrees can give: such a mesh is under-resolved, and splitting is the cure."""
    if scheme != "lgr" or saturates or degree >= MAX_DEGREE:
        return False
    return bool(np.mean(need > 1.0) > 0.8 and np.max(need) <= (degree + 1) ** 2)


def _switch_split(gait, tr, k: int, saturated: np.ndarray) -> float | None:
    """Normalized time between interval k's last saturated node (``saturated``: per point) and
    the first that is not (or the reverse): an estimate of a switching time inside it; None if
    the torque does not both saturate and not saturate there.

    Measured and left out: cutting likewise where a position or velocity arc at its bound begins
    or ends made the study's swing-angle line slower (meshes of 80–128 intervals instead of 64)
    and continuation fall onto other branches."""
    nodes = tr.nodes_of(k, control=True)
    saturated = saturated[nodes]
    if saturated.all() or not saturated.any():
        return None
    change = int(np.flatnonzero(saturated[1:] != saturated[:-1])[0])
    t = 0.5 * (gait.times[nodes[change]] + gait.times[nodes[change + 1]])
    return float(t / gait.step_time)


def _split(fractions, need, degree, switching) -> np.ndarray:
    """Breakpoints (normalized, from 0 to 1) after splitting each interval that needs it."""
    starts = np.concatenate([[0.0], np.cumsum(fractions)])
    breaks = [0.0]
    for k, f in enumerate(fractions):
        a, b = starts[k], starts[k + 1]
        if need[k] > 1.0 and switching[k] is not None:
            s, w = switching[k], 0.1 * f  # a short interval around the switch
            breaks += [max(a + w, s - w), min(b - w, s + w), b]
        elif need[k] > 1.0:
            n = int(np.clip(math.ceil(need[k] ** (1.0 / (degree + 1))), 2, 6))
            breaks += list(a + f * np.arange(1, n + 1) / n)
        else:
            breaks.append(b)
    breaks = np.unique(np.round(breaks, 14))
    breaks[-1] = 1.0
    return breaks


def _coarsen(breaks, need, fractions, degree) -> np.ndarray:
    """Merge pairs of adjacent old intervals whose errors are far below the tolerance: the
    quietest pairs, at most one interval in :data:`MERGE_SHARE` per round.

    Why a cap: errors are not local, and merging every quiet pair at once made a verified
    neighbour's mesh too coarse for the next step length (swing-angle, 160 -> 96 intervals and
    back up), a wasted round per point; meshes then ratcheted up to 200 intervals by TL 0.47."""
    starts = np.concatenate([[0.0], np.cumsum(fractions)])
    low = need < 2.0 ** -(degree + 2)
    pairs = []
    k = 0
    while k + 1 < len(fractions):
        if low[k] and low[k + 1]:
            pairs.append((max(need[k], need[k + 1]), k))
            k += 2
        else:
            k += 1
    pairs = sorted(pairs)[: max(1, len(fractions) // MERGE_SHARE)]
    drop = {round(float(starts[k + 1]), 12) for _, k in pairs}
    return np.array([b for b in breaks if round(float(b), 12) not in drop])


#: At most one interval in this many is merged away per round (see :func:`_coarsen`).
MERGE_SHARE = 8


def _pad(breaks, size: int) -> np.ndarray:
    """Split the largest intervals in half until there are ``size``."""
    breaks = list(breaks)
    while len(breaks) - 1 < size:
        k = int(np.argmax(np.diff(breaks)))
        breaks.insert(k + 1, 0.5 * (breaks[k] + breaks[k + 1]))
    return np.array(breaks)


# --- the refinement loop -------------------------------------------------------------------
@dataclass
class Refinement:
    """What refinement did to one gait: the meshes tried and why it stopped."""

    rounds: int = 0
    meshes: list[dict] = field(default_factory=list)
    stopped: str = ""

    def to_dict(self) -> dict:
        return {"rounds": self.rounds, "meshes": self.meshes, "stopped": self.stopped}


def refine_to(
    gait,
    robot,
    solver_for: Callable[[int, int], object],
    tolerance: Tolerance = DEFAULT_TOLERANCE,
    budget: Budget = Budget(),
    engine: str = "pinocchio",
    relax: bool = True,
):
    """Re-solve ``gait`` on adapted meshes until it verifies at ``tolerance`` or the budget ends.

    ``gait`` must carry its verification (marked against ``tolerance``); ``solver_for(intervals,
    degree)`` returns a :class:`~gaitopt.solving.solver.GaitSolver` of that structure (callers cache
    them). Each round warm-starts from the previous gait, resampled onto the new mesh.

    Gaits that do not converge in :data:`PLAIN_ROUNDS` rounds, or whose error a round of
    refinement does not cut by :data:`STALLED` (bang-bang and singular gaits chatter or
    spike between the points on any mesh) are smoothed: a small ∫|du/dt|² weight is switched on
    (:data:`SMOOTHING`), and once the gait verifies it is relaxed tenfold at a time, as long as the
    gait still verifies, so the gait returned is as close to the study's problem as verification
    allows (``relax=False`` keeps the gait's smoothing, e.g. one continued from a neighbour whose
    smoothing was relaxed already). The gait returned is the last verified one, else the last that solved; its
    ``verification["refinement"]`` says what was done (meshes, smoothing, why it stopped).

    A round that makes the worst need larger is backed off: the next mesh is the best round's,
    split only (see :meth:`_Run.back_off`); a proposal equal (or nearly, :func:`_same`) to a mesh
    tried already is made split-only, so refinement does not cycle.

    Rounds are verified with :data:`ROUND_ENGINE`; a gait it verifies is verified again with
    ``engine`` (refinement goes on with that engine if it does not), so the verdict is always
    ``engine``'s.

    Each round, once solved and verified, is reported to this thread's progress listeners as a
    :class:`~gaitopt.solving.progress.RefinementRound` (:func:`gaitopt.solving.progress.listening`):
    as many as ``verification["refinement"]["rounds"]`` counts."""
    run = _Run(
        gait, robot, solver_for, tolerance, budget, engine if gait.verified else ROUND_ENGINE
    )
    while True:
        _refine(run, robot, budget, relax)
        if run.engine == engine or not run.gait.verified or run.confirm(engine):
            break  # refined with the engine asked, out of budget, or confirmed by it
    return run.finish(engine)


#: The verification engine of the rounds in between: CVODES on the compiled dynamics, about 4×
#: faster than numeric Pinocchio in SciPy; a gait it verifies is confirmed with the engine asked.
ROUND_ENGINE = "casadi"


def _refine(run: _Run, robot, budget: Budget, relax: bool) -> None:
    """The rounds of :func:`refine_to` until the gait verifies (on ``run.engine``) or the
    budget ends: refine, smooth if it stalls, then relax the smoothing."""
    while not run.gait.verified and run.within_budget():
        if run.smoothing == 0.0 and (run.log.rounds >= PLAIN_ROUNDS or run.stalled()):
            run.chatters = run.stalled()
            run.smooth(SMOOTHING)
            continue
        proposal = run.propose(coarsen=not run.back_off())
        if proposal is None:
            if run.smoothing == 0.0:
                run.smooth(SMOOTHING)
                continue
            run.log.stopped = f"a finer mesh would exceed {budget.max_intervals} intervals"
            break
        if not run.step(proposal, run.smoothing):
            break
    while relax and run.gait.verified and run.smoothing > 0.0 and run.within_budget():
        if not run.relax():
            break


#: Refinement rounds without smoothing before it is switched on (sooner if a round stalls).
PLAIN_ROUNDS = 3
#: A refinement round that cuts the state error by less than this factor has stalled.
STALLED = 4.0
#: The smoothing weight switched on for gaits that do not converge, and the least one tried.
#: Why the least is 1e-8 (measured on the swing-angle line, TL 0.40-0.49, serial): relaxing to 1e-9
#: lowered the ten costs by 0.1 % in all but took 2.5x as long (meshes of 128-200 intervals, one
#: gait out of its time budget); stopping at 1e-7 left them 0.4 % higher than 1e-8 does.
SMOOTHING = 1e-7
SMOOTHING_MIN = 1e-8
#: Refinement rounds a relaxed smoothing gets to verify again. Why 6: at TL 0.5 the swing-angle
#: gait relaxed from 1e-7 to 1e-8 left state errors 3.4e-2, then 2.4e-2 after one round, 1.9e-3
#: after three; it verified on the fourth, at 96 intervals (cost -3.0158 -> -3.0298).
RELAX_ROUNDS = 6
#: Relaxing stops once a tenfold smaller smoothing changes the cost by less than this fraction.
RELAXED = 1e-3
#: A relaxed solve that does not verify on the current mesh is refined only if it changes the cost
#: by more than this fraction of it. Why: on an unresolved mesh the cost is lower than refinement
#: confirms, and refining for less ends on a large mesh for the same cost, which is not kept.
#: Measured on the swing-angle line's cold start at TL 0.40: 1e-8 -> 0 changed the cost by 0.18 %
#: on 80 intervals, 0.13 % after 6 rounds (80 -> 200 intervals, 20 s of the point's 56 s, most of
#: the rest building those sizes), and then did not verify; no swing-angle gait of the study grid
#: kept a smoothing of 0. Relative, not RELAXED's 1 + |cost|: the swing-velocity gait at TL 0.5
#: (cost 0.33) gains 0.5 % from 1e-7 -> 1e-8, which that scale counted as nothing.
RELAX_WORTH = 2 * RELAXED


class _Run:
    """One gait's refinement in progress: the current gait, smoothing and log."""

    def __init__(self, gait, robot, solver_for, tolerance, budget, engine) -> None:
        self.gait, self.robot, self.solver_for = gait, robot, solver_for
        self.tolerance, self.budget, self.engine = tolerance, budget, engine
        self.smoothing = verified_smoothing(gait)  # a continued gait may be smoothed already
        self.iterations, self.seconds = int(gait.iterations), float(gait.solve_seconds)
        self.first_wall = gait.solver_stats.get("wall_seconds")
        self.start = time.perf_counter()
        self.log = Refinement()
        self.log.meshes.append(_mesh_entry(gait, self.smoothing, self._need(gait)))
        self.tried: list[Mesh] = [self._here()]
        self.best = gait  # the round of least need at the current smoothing (see back_off)
        self.relaxed_from: set[float] = set()  # smoothings relax() has started from
        #: Whether smoothing was switched on because a plain round stalled (see :meth:`_relax`).
        self.chatters = False

    def _need(self, gait) -> float | None:
        """The worst interval need of ``gait`` (None when its report has no per-interval data)."""
        if "interval_state_errors" not in gait.verification:
            return None
        return float(np.max(interval_needs(gait, self.robot, self.tolerance)))

    def stalled(self) -> bool:
        """Whether the last refinement cut the state error by less than :data:`STALLED`: a mesh
        that converges at all (order ≥ 2) does better, so the gait chatters or spikes."""
        meshes = self.log.meshes
        if len(meshes) < 2 or meshes[-1]["degree"] != meshes[-2]["degree"]:
            return False  # a degree raise is no h-refinement: it need not cut the error 4x
        last, before = meshes[-1]["max_state_error"], meshes[-2]["max_state_error"]
        if last is None or before is None:
            return False  # a report without state errors says nothing of convergence
        return not last * STALLED < before

    def back_off(self) -> bool:
        """Go back to the best round at this smoothing if the last one made the need worse, and
        split it only (no coarsening); False if there is nothing to go back to, or if that
        split-only mesh was tried already (then the next mesh comes from the last round).

        Why: errors are not local; a split here and a merge there can make a mesh worse, and a
        proposal from the worse round tends to bring back the better one (measured on the
        swing-angle line, TL 0.43-0.49: 2-cycles between two nearly equal 80-interval meshes
        until the round budget ran out)."""
        need, best = self._need(self.gait), self._need(self.best)
        if need is None or best is None or self.best is self.gait or need <= best:
            return False
        if verified_smoothing(self.best) != self.smoothing:
            return False
        mesh = propose(self.best, self.robot, self.tolerance, self.budget, coarsen=False)
        if mesh is None or any(_same(mesh, tried) for tried in self.tried):
            return False
        self.gait = self.best
        self.log.meshes[-1]["backed_off"] = True
        return True

    def within_budget(self) -> bool:
        if self.log.rounds >= self.budget.rounds:
            self.log.stopped = self.log.stopped or f"{self.budget.rounds} refinement rounds"
            return False
        if self.budget.out_of_time(time.perf_counter() - self.start):
            self.log.stopped = self.log.stopped or f"time budget of {self.budget.seconds:g} s"
            return False
        return True

    def propose(self, coarsen: bool = True) -> Mesh | None:
        """The next mesh; split-only if coarsening would return to a mesh tried already (or
        ``coarsen`` is False).

        Why: errors are not local (moving one boundary changes the whole solution), so a split
        here and a merge there can bring back a mesh that failed, and the run would cycle."""
        mesh = propose(self.gait, self.robot, self.tolerance, self.budget, coarsen=coarsen)
        if coarsen and mesh is not None and any(_same(mesh, tried) for tried in self.tried):
            mesh = propose(self.gait, self.robot, self.tolerance, self.budget, coarsen=False)
        return mesh

    def _solve(self, mesh: Mesh, smoothing: float):
        spec = replace(self.gait.spec, intervals=mesh.intervals, degree=mesh.degree)
        solver = self.solver_for(mesh.intervals, mesh.degree)
        self.log.rounds += 1
        self.tried.append(mesh)
        trial = solver.solve_spec(
            spec,
            guess=self.gait,
            mesh=mesh.fractions,
            guess_problem=self.solver_for(self.gait.spec.intervals, self.gait.spec.degree).built,
            smoothing=smoothing,
            engine=self.engine,
            tolerance=self.tolerance,
            report_solve=False,  # the round reports itself, below
        )
        self.iterations += int(trial.iterations)
        self.seconds += float(trial.solve_seconds)
        if listened():
            report(self._round(trial, smoothing))
        return trial

    def _round(self, trial, smoothing: float) -> RefinementRound:
        """The progress event of the round that solved ``trial``."""
        elapsed = time.perf_counter() - self.start
        verified = bool(trial.verification.get("verified"))
        facts = finished(trial, verified=verified, smoothing=float(smoothing), elapsed=elapsed)
        return RefinementRound(round=self.log.rounds, **facts)

    def _here(self) -> Mesh:
        spec = self.gait.spec
        tr = make_transcription(spec.scheme, spec.intervals, spec.degree or 4)
        return Mesh(tr.mesh_of(self.gait.times), spec.degree)

    def step(self, mesh: Mesh, smoothing: float) -> bool:
        """Solve on ``mesh``; keep the result if it solved (False: it did not, stop)."""
        trial = self._solve(mesh, smoothing)
        if not trial.success:
            self.log.stopped = f"the solve on {mesh.intervals} intervals failed ({trial.status})"
            return False
        if smoothing != self.smoothing or _less_need(self._need(trial), self._need(self.best)):
            self.best = trial
        self.gait, self.smoothing = trial, smoothing
        self.log.meshes.append(_mesh_entry(trial, smoothing, self._need(trial)))
        return True

    def smooth(self, weight: float) -> None:
        """Switch smoothing on, re-solving on the current mesh."""
        if not self.step(self._here(), weight):
            self.smoothing = weight  # refine on with it regardless

    def relax(self) -> bool:
        """:meth:`_relax`, unless relaxing was tried from this smoothing already (then False).

        Why: where the engine asked does not confirm a gait the rounds' engine verified,
        :func:`refine_to` refines on with it, and would then repeat a relaxation that failed
        from the same smoothing already."""
        if self.smoothing in self.relaxed_from:
            return False
        self.relaxed_from.add(self.smoothing)
        return self._relax()

    def _relax(self) -> bool:
        """Try a tenfold smaller smoothing (then none) on the current mesh, refining up to
        :data:`RELAX_ROUNDS` times if needed; keep it if it then verifies, unless it is the same
        gait to :data:`RELAXED` on a larger mesh.

        A gait whose smoothing was switched on because a plain round stalled (it chatters) is
        not tried without smoothing: relaxing ends at :data:`SMOOTHING_MIN`. Why: of every
        smoothed gait in the study grid's library (181, swing-angle, swing-velocity and constant)
        and a core_biped palette's (33), none kept a smoothing of 0: each try was discarded,
        stalled or no cheaper, and cost the study grid's cold swing-angle seed (TL 0.10) three
        solves on 80-128 intervals and the builds of two mesh sizes, 7 of its 20 s CPU, on every
        sweep's critical path."""
        weight = self.smoothing / 10.0
        if weight < SMOOTHING_MIN and self.chatters:
            return False  # the chattering smoothing was switched on for comes back without it
        weight = weight if weight >= SMOOTHING_MIN else 0.0
        verified = self.gait
        if not self.step(self._here(), weight):
            self.gait, self.smoothing = verified, verified_smoothing(verified)
            return False
        worth = RELAX_WORTH * abs(verified.cost)  # relative: the study's costs span 0.01-60
        if not self.gait.verified and abs(self.gait.cost - verified.cost) <= worth:
            # Unresolved and within RELAX_WORTH of the verified cost: refining it would end, at
            # best, on a larger mesh for about the same cost (see RELAX_WORTH).
            self.gait, self.smoothing = verified, verified_smoothing(verified)
            self.log.meshes[-1]["discarded"] = "the same cost before refining"
            return False
        for refined in range(RELAX_ROUNDS):  # each one solved (else it breaks) and logged
            if self.gait.verified or not self.within_budget():
                break
            if weight == 0.0 and refined and self.stalled():
                # Without smoothing, a round that does not cut the error by STALLED means the
                # chattering smoothing was switched on for is back: give up relaxing. Measured,
                # solve(0.5, "swing-angle"): 9.2e-3 on 80 intervals, then 5.2e-3, 5.3e-3,
                # 2.4e-3, 1.5e-3 on 128, 128, 160, 256, never verified: those rounds and their
                # builds were 29 s of the solve's 52 s. A smoothed step (1e-7 -> 1e-8) keeps
                # every round: it may converge slowly at first (see RELAX_ROUNDS).
                self.log.meshes[-1]["discarded"] = "refining without smoothing stalled"
                break
            proposal = self.propose(coarsen=not self.back_off())
            if proposal is None or not self.step(proposal, weight):
                break
        if not self.gait.verified:
            self.gait = verified
            self.smoothing = verified_smoothing(verified)
            return False
        # relaxing further would change the cost by less than the tolerance resolves
        settled = abs(self.gait.cost - verified.cost) <= RELAXED * (1.0 + abs(verified.cost))
        if settled and self.gait.spec.intervals > verified.spec.intervals:
            # the same gait to the tolerance, on a larger mesh: keep the smaller one, which its
            # neighbours in a sweep continue from (measured: minimum-time meshes of 48 instead
            # of 20 intervals over the study grid, for costs equal to 1e-3)
            self.gait, self.smoothing = verified, verified_smoothing(verified)
            self.log.meshes[-1]["discarded"] = "the same cost on a larger mesh"
            return False
        return weight > 0.0 and not settled

    def confirm(self, engine: str) -> bool:
        """Verify the gait again with ``engine`` (the one asked for), which the rounds use from
        now on; whether it still verifies."""
        self.engine = engine
        self.solver_for(self.gait.spec.intervals, self.gait.spec.degree).verify(
            self.gait, engine, self.tolerance
        )
        return bool(self.gait.verified)

    def finish(self, engine: str):
        if self.engine != engine:  # the verdict is the asked engine's
            self.confirm(engine)
        if self.gait.verified:
            self.log.stopped = "verified"
        report = self.log.to_dict()
        report["smoothing"] = self.smoothing
        report["iterations"] = self.iterations  # IPOPT iterations of every solve, first included
        report["solve_seconds"] = self.seconds  # IPOPT's, every solve
        # the whole solve: the first one (its build and verification) and every round since
        first = float(self.first_wall or 0.0)
        report["wall_seconds"] = first + time.perf_counter() - self.start
        self.gait.verification["refinement"] = report
        return self.gait


def _less_need(a: float | None, b: float | None) -> bool:
    return a is not None and (b is None or a < b)


def _same(a: Mesh, b: Mesh) -> bool:
    """Whether two meshes are the same for refinement: equal sizes and degrees, and breakpoints
    within a tenth of the smallest interval of each other (a proposal from a nearly equal
    solution moves breakpoints by rounding noise only)."""
    if a.degree != b.degree or a.intervals != b.intervals:
        return False
    gap = 0.1 * min(a.fractions.min(), b.fractions.min())
    return bool(np.max(np.abs(np.cumsum(a.fractions) - np.cumsum(b.fractions))) <= gap)


def verified_smoothing(gait) -> float:
    """The smoothing weight ``gait`` was solved with (0 for the study's own problem)."""
    return float(gait.solver_stats.get("smoothing", 0.0))


def _mesh_entry(gait, smoothing: float, need: float | None = None) -> dict:
    ver = gait.verification
    return {
        "need": need,
        "smoothing": smoothing,
        "intervals": gait.spec.intervals,
        "degree": gait.spec.degree,
        "max_state_error": ver.get("max_state_error"),
        "max_violation": ver.get("max_violation"),
        "verified": bool(ver.get("verified")),
        "reasons": list(ver.get("verified_reasons") or []),  # why it did not verify
        "cost": float(gait.cost),
        "iterations": int(gait.iterations),
        "solve_seconds": float(gait.solve_seconds),
    }

"""Branches: a point's distinct local optima, kept after refinement, and lower branches followed back.

A grid point can have several local optima that look different (e.g. a fast single-swing step and
a slow one near the step-time bound). Each segment is run from several starts and the distinct
optima of a point are kept as distinct gaits (branches), lowest cost first, compared *after*
refinement (:func:`finish_segment`); where continuation meets a lower branch late, it is followed
back along the line (:func:`follow_back`).
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, field

from gaitopt.results.gait import Gait
from gaitopt.results.verify import DEFAULT_TOLERANCE, Tolerance
from gaitopt.solving.solver import as_tolerance
from gaitopt.sweeps.grid import Line
from gaitopt.sweeps.tasks import (
    budget_of,
    retry_point,
    solver_for,
    spec_of,
    strip,
    verify_many,
)


@dataclass
class FinishedSegment:
    """A refined segment: each point's kept branches (stripped, ready to store), the verified
    gaits of its last point with their solver state (``tail``: the next segment's start), and
    each point's lowest verified gait with its solver state (``lowest``, None where none
    verified), from which :func:`follow_back` follows lower branches back."""

    points: dict[float, list[Gait]]
    tail: list[Gait]
    lowest: dict[float, Gait | None] = field(default_factory=dict)


def finish_segment(
    line: Line,
    candidates: dict[float, list[Gait]],
    tolerance: Tolerance | float | None = None,
    refine: bool = True,
    seed: list[Gait] = (),
    predict: list[Gait] = (),
    descending: bool = False,
) -> FinishedSegment:
    """Retry the segment's unsolved points from their nearest solved neighbours, verify (and
    refine) every candidate, then keep each point's distinct optima *after* refinement.

    Why after: two coarse-mesh optima may refine to one gait, and a coarse optimum may be an
    artifact of its mesh that no refined mesh confirms. A point keeps its verified branches
    (distinct, lowest cost first); only if none verified does it keep its best unverified gait,
    marked as such. ``seed``: refined, verified gaits of the step length before the segment's
    first (the previous segment's ``tail``), which its first point continues from.
    ``predict``: refined, verified gaits of another point of the line, on whose meshes a point
    with nothing verified before it starts (the first point of a segment that starts on its own,
    see :func:`gaitopt.sweeps.tasks.start_on`). ``descending``: the points are refined from the
    last down to the first (``seed`` is then of the step length after the last, and ``tail``
    the first point's gaits). Lower branches are followed afterwards, in jobs of their own
    (:func:`follow_back`, :func:`reconcile`), so the next segment's refinement need not wait
    for them."""
    tolerance = as_tolerance(tolerance) if tolerance is not None else DEFAULT_TOLERANCE
    candidates = retry_unsolved(line, candidates)
    refined, previous = {}, list(seed)
    for s in sorted(candidates, reverse=descending):  # each point continues from the last
        guides = () if previous else predict
        refined[s] = verify_many(line, candidates[s], tolerance, refine, previous, guides)
        previous = [g for g in refined[s] if g.verified]
    out = {s: keep_branches([strip(g) for g in gaits]) for s, gaits in refined.items()}
    tail = [g for g in refined[min(refined) if descending else max(refined)] if g.verified]
    lowest = {s: _lowest(gaits) for s, gaits in refined.items()} if refine else {}
    return FinishedSegment(out, tail, lowest)


def retry_unsolved(line: Line, candidates: dict[float, list[Gait]]) -> dict[float, list[Gait]]:
    """``candidates`` (a point's coarse optima, by step length) with each point no start solved
    retried from its nearest solved neighbours (up to three) before it is called infeasible."""
    candidates = dict(candidates)
    solved = [s for s, g in candidates.items() if g[0].success]
    for s, kept in candidates.items():
        if kept[0].success or not solved:
            continue
        nearest = sorted(solved, key=lambda t: abs(t - s))[:3]
        candidates[s] = [retry_point(line, kept[0].spec, [candidates[t][0] for t in nearest])]
    return candidates


def follow_back(
    line: Line,
    lowest: dict[float, Gait | None],
    tolerance: Tolerance,
    behind: dict[float, float | None] | None = None,
) -> dict[float, Gait]:
    """The lower gaits :func:`extend_back` finds for a finished segment (``lowest``: its
    points' lowest verified gaits, with solver state) and for the segment before it
    (``behind``: that one's lowest verified costs), by step length, stripped, to be added to
    the stored branches (:func:`add_branch`).

    Why a job of its own: following back took an eighth of the swing-angle line's serial time
    (40 s of 317 s, measured), all of it on the line's critical path while it ran inside the
    segment's finish; as its own job it runs beside the next segment's refinement."""
    refined = {s: [g] if g is not None else [] for s, g in lowest.items()}
    found = extend_back(line, refined, tolerance, behind)
    for s, gaits in refined.items():
        if gaits and gaits[0] is not lowest[s]:  # extend_back inserts what it finds first
            found[s] = gaits[0]
    return {s: strip(g) for s, g in found.items()}


@dataclass
class Reconciled:
    """What :func:`reconcile` found: the lower gaits of each step length, lowest first, with
    their solver state (strip them to store them, :func:`add_branch`; the sweep walks on from
    them), and the ones at the far ends of its walks (``frontier``, by step length), from which
    a walk that crossed a whole segment goes on into the next one."""

    found: dict[float, list[Gait]] = field(default_factory=dict)
    frontier: dict[float, Gait] = field(default_factory=dict)


def reconcile(
    line: Line,
    tolerance: Tolerance,
    back_from: dict[float, Gait | None] | None = None,
    behind: dict[float, float | None] | None = None,
    forward_from: dict[float, Gait | None] | None = None,
    ahead: dict[float, float | None] | None = None,
) -> Reconciled:
    """Where two segments refined independently meet, follow the lower branch across: back
    from the gaits ``back_from`` (each point's lowest verified gait, with solver state) into
    ``behind`` (the lowest verified costs of the points before them), then forward from
    ``forward_from`` into ``ahead`` (:func:`extend_back`, :func:`extend_forward`).

    Why both ways: a serial sweep carries a branch up the line by continuation and follows a
    lower one back where it appears; segments that start on their own may each start on either
    branch, so the lower one is followed across their boundary in whichever direction it lies.
    A walk that reaches the far end of ``behind`` or ``ahead`` leaves its last gait in
    ``frontier``, from which the sweep goes on into the segment beyond."""
    out = Reconciled()
    back = _walk(extend_back, line, tolerance, back_from or {}, dict(behind or {}), out)
    ahead = dict(ahead or {})
    for s, gaits in out.found.items():  # the walk back may have lowered points ahead
        if s in ahead:
            ahead[s] = gaits[0].cost
    if behind and min(behind) in back:
        out.frontier[min(behind)] = back[min(behind)]
    starts = dict(forward_from or {})
    for s, gait in back.items():  # gaits found behind walk forward from where they are lowest
        if s in starts:
            starts[s] = gait
    forward = _walk(extend_forward, line, tolerance, starts, ahead, out)
    if ahead and max(ahead) in forward:
        out.frontier[max(ahead)] = forward[max(ahead)]
    return out


def _walk(extend, line, tolerance, starts: dict, known: dict, out: Reconciled) -> dict[float, Gait]:
    """One walk of :func:`reconcile` (``extend``: :func:`extend_back` or
    :func:`extend_forward`) from the gaits ``starts`` into the costs ``known``: every gait it
    finds is added to ``out.found``, lowest first; returns those for ``known``'s points."""
    refined = {s: [g] if g is not None else [] for s, g in starts.items()}
    found = extend(line, refined, tolerance, known)
    for s, gaits in refined.items():
        new = [g for g in gaits if g is not starts[s]]
        out.found[s] = sorted(new + out.found.get(s, []), key=lambda g: g.cost)
    for s, gait in found.items():
        out.found[s] = sorted([gait, *out.found.get(s, [])], key=lambda g: g.cost)
    out.found = {s: gaits for s, gaits in out.found.items() if gaits}
    return found


#: A cost that falls by more than this many times its fall at the step before (and by more than
#: :func:`_lower` asks) marks a new, lower branch that :func:`extend_back` follows back.
DROP = 2.0


def extend_back(
    line: Line,
    refined: dict[float, list[Gait]],
    tolerance: Tolerance,
    behind: dict[float, float | None] | None = None,
) -> dict[float, Gait]:
    """Follow a lower branch back along the line: where the lowest verified cost drops sharply
    from one step length to the next, that lower gait is continued to the step length before,
    and kept there if it verifies lower (by more than 0.1 %, :func:`_lower`) than what that point
    has, then on back — past the segment's first point into ``behind``, the lowest verified costs
    of the segment before it (None where a point has none). Returns the gaits so found for
    ``behind``'s step lengths (the caller adds them to that segment); those for the segment's own
    points are inserted into ``refined``.

    Why: continuation follows one branch up the line until it is worse than another, so the
    point where the lower branch takes over is the first the sweep finds it at, not the first
    it exists at. Measured on the study grid's swing-angle line: a branch that continuation
    reached at TL 0.50 (-3.030, where TL 0.49 had -2.569) was followed back to TL 0.37 (TL 0.45:
    -3.055 -> -3.316), another from TL 0.64 back to 0.58 (TL 0.63: -0.900 -> -2.125): 19 points
    got a lower gait. Why across the segment's start: where continuation happens to reach the
    lower branch at a segment's first point (TL 0.51, once the velocity margin changed which
    solves refine), a walk that stops there left TL 0.37-0.50 up to 20 % higher (TL 0.50: -2.389
    against -3.030). The sharp drop (more than :data:`DROP` times the drop before it) keeps the
    check to where a branch changes: along one branch, costs change smoothly and no solve is
    spent."""
    behind = behind or {}
    steps = sorted(behind) + sorted(refined)
    return _follow(line, steps, refined, behind, tolerance, "continued_back_from")


def extend_forward(
    line: Line,
    refined: dict[float, list[Gait]],
    tolerance: Tolerance,
    ahead: dict[float, float | None] | None = None,
) -> dict[float, Gait]:
    """:func:`extend_back` the other way: a lower branch followed *up* the line, from the
    points of ``refined`` on into ``ahead`` (the lowest verified costs of the segment after it),
    wherever the cost rises sharply from one step length to the next.

    Why: a sweep whose segments start independently (:mod:`gaitopt.sweeps.schedule`) may start
    a segment on a higher branch than the one the segment before it ends on, which a serial
    sweep would have carried across by continuation; following it forward is that
    continuation, spent only where the costs say a branch changes."""
    ahead = ahead or {}
    steps = sorted(ahead, reverse=True) + sorted(refined, reverse=True)
    return _follow(line, steps, refined, ahead, tolerance, "continued_forward_from")


def _follow(
    line: Line,
    steps: list[float],
    refined: dict[float, list[Gait]],
    known: dict[float, float | None],
    tolerance: Tolerance,
    mark: str,
) -> dict[float, Gait]:
    """The walk of :func:`extend_back` along ``steps``, from its end to its start: from each
    point of ``refined`` (and each gait found on the way), the lowest verified gait is continued
    to the step before it in ``steps`` where the cost falls sharply there. ``known`` gives the
    lowest costs of the points outside ``refined``; the gaits found for those are returned.
    Each gait found records where it was continued from (``verification[mark]``)."""
    solver = solver_for(line)
    found: dict[float, Gait] = {}

    def lowest(step: float) -> Gait | None:
        return _lowest(refined[step]) if step in refined else found.get(step)

    def lowest_cost(step: float) -> float | None:
        gait = lowest(step)
        return gait.cost if gait is not None else known.get(step)

    for k in range(len(steps) - 1, 0, -1):
        here, back = lowest(steps[k]), lowest_cost(steps[k - 1])
        if here is None or here.warm is None:
            continue
        earlier = lowest_cost(steps[k - 2]) if k >= 2 else None
        if back is not None and not _dropped(back, here.cost, earlier):
            continue
        spec = spec_of(line, steps[k - 1])
        gait = solver.continue_from(spec, here, tolerance, budget_of(line), engine="casadi")
        if gait is None or not gait.verified or (back is not None and not _lower(gait.cost, back)):
            continue
        gait.verification[mark] = steps[k]
        if steps[k - 1] in refined:
            point = refined[steps[k - 1]]
            # the point's first solve on the default mesh is still the sweep's pass
            gait.verification["first_mesh_error"] = point[0].verification.get("first_mesh_error")
            point.insert(0, gait)
        else:
            found[steps[k - 1]] = gait
    return found


def add_branch(kept: list[Gait], gait: Gait) -> list[Gait]:
    """A point's stored branches (``kept``, from :func:`keep_branches`) with a lower ``gait``
    found later (by the next segment's :func:`extend_back`); the dropped-branch count carries
    over to the new first branch."""
    dropped = 0
    if kept:
        dropped = int(kept[0].verification.pop("dropped_branches", 0) or 0)
        first = kept[0].verification.get("first_mesh_error")
        gait.verification.setdefault("first_mesh_error", first)
    out = keep_branches([gait, *kept])  # counts the branches it merges away now
    out[0].verification["dropped_branches"] += dropped
    return out


def _dropped(back: float, here: float, earlier: float | None) -> bool:
    """Whether the cost falls from ``back`` to ``here`` by more than DROP times its fall from
    ``earlier`` to ``back`` (a rise counts as no fall), and by more than :func:`_lower` asks."""
    before = max(0.0, earlier - back) if earlier is not None else 0.0
    return _lower(here, back) and back - here > DROP * before


def _lower(cost: float, than: float) -> bool:
    """Lower by more than 0.1 % of the cost: a branch of its own, not the same optimum solved
    on another mesh. Relative, because the study's costs span 0.01 (Bolt's effort) to 55."""
    return than - cost > 1e-3 * abs(than)


def _lowest(gaits: list[Gait]) -> Gait | None:
    verified = [g for g in gaits if g.verified]
    return min(verified, key=lambda g: g.cost) if verified else None


def lowest_cost(gaits) -> float | None:
    best = _lowest(list(gaits))
    return None if best is None else best.cost


def keep_branches(gaits: list[Gait]) -> list[Gait]:
    """A point's stored branches: its distinct verified optima; else its best unverified gait.

    Each dropped gait is an optimum that did not survive refinement (or a duplicate after it);
    the first kept branch records how many (``verification["dropped_branches"]``)."""
    verified = distinct([g for g in gaits if g.verified])
    kept = verified or (distinct(gaits) or gaits)[:1]
    kept[0].verification["dropped_branches"] = len(gaits) - len(kept)
    return kept


def distinct(gaits: list[Gait]) -> list[Gait]:
    """Distinct local optima of one point, lowest cost first (same T and cost = same optimum)."""
    solved = sorted((g for g in gaits if g.success), key=lambda g: g.cost)
    kept: list[Gait] = []
    for g in solved:
        if not any(
            abs(g.step_time - k.step_time) < 1e-3
            and abs(g.cost - k.cost) <= 1e-4 * (1 + abs(k.cost))
            for k in kept
        ):
            kept.append(g)
    return kept


def by_point(runs: list[list[Gait]]) -> dict[float, list[Gait]]:
    points: dict[float, list[Gait]] = defaultdict(list)
    for run in runs:
        for gait in run:
            points[gait.step_length].append(gait)
    return points

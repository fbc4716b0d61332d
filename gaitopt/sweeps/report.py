"""What a sweep left in its library: the report, the per-cost summary table, the progress bar."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from gaitopt.library.store import Library, point_flag, point_key
from gaitopt.sweeps.grid import Grid
from gaitopt.sweeps.progress import SweepProgress
from gaitopt.sweeps.tasks import spec_of


@dataclass
class SweepReport:
    """What a sweep left in its library. "Verified" counts points with at least one gait that
    met the tolerance; ``n_success`` counts points the solver converged at, verified or not."""

    n_total: int
    n_verified: int
    n_verified_by_cost: dict[str, int]
    n_success: int
    n_success_by_cost: dict[str, int]
    n_gaits: int
    n_verified_gaits: int
    n_dropped: int
    n_skipped: int
    wall_seconds: float
    library: str
    #: Gaits solved but not stored (a storage error), with the first error; 0 and None normally.
    n_unstored: int = 0
    store_error: str | None = None
    interrupted: bool = False

    def to_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


def sweep_report(
    store, grid: Grid, skipped: int, seconds: float, path, unstored: list[str] | None = None
) -> SweepReport:
    counts: dict[str, dict[str, int]] = {"success": {}, "verified": {}}
    n_gaits = n_verified_gaits = n_dropped = 0
    for line in grid.lines():
        name = spec_of(line, line.step_lengths[0]).cost_name  # a cost mix is a dict
        for s in line.step_lengths:
            entries = store.query(point=point_key(spec_of(line, s)))
            n_gaits += len(entries)
            n_verified_gaits += sum(point_flag(e.summary, "verified") for e in entries)
            n_dropped += sum(int(e.summary.get("dropped_branches") or 0) for e in entries)
            for kind in counts:
                ok = any(point_flag(e.summary, kind) for e in entries)
                counts[kind][name] = counts[kind].get(name, 0) + ok
    return SweepReport(
        n_total=len(grid),
        n_verified=sum(counts["verified"].values()),
        n_verified_by_cost=counts["verified"],
        n_success=sum(counts["success"].values()),
        n_success_by_cost=counts["success"],
        n_gaits=n_gaits,
        n_verified_gaits=n_verified_gaits,
        n_dropped=n_dropped,
        n_skipped=skipped,
        wall_seconds=seconds,
        library=str(Path(path)),
        n_unstored=len(unstored or ()),
        store_error=(unstored or [None])[0],
    )


def progress_bar(total: int, enabled: bool, verbose: bool = False, executor: str = "serial"):
    """The sweep's progress over ``total`` points (:class:`gaitopt.sweeps.progress.SweepProgress`:
    a bar of solves if ``enabled``, a line per point if ``verbose``)."""
    return SweepProgress(total, enabled, verbose, executor)


def summary_table(library: str | os.PathLike) -> str:
    """Per cost: points, verified points ("solved": solved *and* verified), gaits stored, verified
    gaits, and the range of step times of the verified gaits, as text."""
    rows: dict[str, dict[str, Any]] = {}
    with Library(library, readonly=True) as store:
        entries = store.query()
    for e in entries:
        if (e.summary.get("stride") or {}).get("step") == "B":
            continue  # a stride counts once, by its step A
        r = rows.setdefault(e.spec.cost_name, {"points": set(), "solved": set(), "n": 0, "T": []})
        r["points"].add(e.point)
        r["n"] += 1
        if point_flag(e.summary, "success") and point_flag(e.summary, "verified"):
            r["solved"].add(e.point)
            r["T"].append(e.summary["step_time"])
    head = f"{'cost':<16}{'points':>8}{'solved':>8}{'gaits':>8}{'verified':>10}   step time (s)"
    lines = [head]
    for name, r in sorted(rows.items()):
        span = f"{min(r['T']):.2f} .. {max(r['T']):.2f}" if r["T"] else "-"
        lines.append(
            f"{name:<16}{len(r['points']):>8}{len(r['solved']):>8}{r['n']:>8}"
            f"{len(r['T']):>10}   {span}"
        )
    lines.append(
        "solved = solved and verified at the tolerance asked (gaitopt.results.verify.Tolerance)"
    )
    return "\n".join(lines)

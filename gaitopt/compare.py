"""Comparing robot designs by the range of walking styles they admit (the study's closing question).

The study proposes finding the "functional advantages" of its core-actuated prototype "by comparing
the range of walking styles admissible" against simpler designs. Here that is read off a gait
library holding sweeps of each design over the same grid (step length × cost): for each design and
cost, the step lengths it can walk at, and the spread (min, max) of each style descriptor over those
gaits, plus lateral sway, which only a 3D body has. A design walks at a step length only with a
*verified* gait (a true motion of the robot, see :mod:`gaitopt.results.verify`): an unverified optimum is
often an artifact of its mesh, so its descriptors would describe the artifact. Step lengths solved
but never verified are listed apart.

    gaitopt sweep --robot core_biped --step-width 0.2 --library core.sqlite ...
    gaitopt sweep --robot core_biped_passive --step-width 0.2 --library core.sqlite ...
    print(comparison_table(design_comparison("core.sqlite")))
"""

from __future__ import annotations

import math
import os
from collections import defaultdict
from dataclasses import dataclass, field

#: The descriptors compared by default: timing, swing shape and effort.
DESCRIPTORS = ("step_time", "swing_peak_height", "swing_excursion", "rms_torque", "impact_loss")


@dataclass
class DesignRange:
    """What one design (robot) admits under one cost."""

    robot: str
    cost: str
    points: list[float] = field(default_factory=list)  # step lengths tried
    solved: list[float] = field(default_factory=list)  # step lengths with a verified gait
    #: step lengths with a successful gait but no verified one (not in ``solved`` or ``spread``)
    unverified: list[float] = field(default_factory=list)
    spread: dict[str, tuple[float, float]] = field(default_factory=dict)  # descriptor -> (lo, hi)

    @property
    def feasible_range(self) -> tuple[float, float] | None:
        return (min(self.solved), max(self.solved)) if self.solved else None


def design_comparison(
    library: str | os.PathLike,
    robots: list[str] | None = None,
    descriptors: tuple[str, ...] = DESCRIPTORS,
    sway: bool = True,
) -> list[DesignRange]:
    """One :class:`DesignRange` per (robot, cost) in ``library`` (all its robots by default)."""
    from gaitopt.library.store import Library
    from gaitopt.results.gait_robot import gait_robot
    from gaitopt.results.metrics import lateral_sway

    rows: dict[tuple[str, str], DesignRange] = {}
    values: dict[tuple[str, str], dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
    with Library(library, create=False) as lib:
        for entry in lib.query():
            spec = entry.spec
            if robots is not None and spec.robot not in robots:
                continue
            key = (spec.robot, spec.cost_name)
            row = rows.setdefault(key, DesignRange(spec.robot, spec.cost_name))
            if spec.step_length not in row.points:
                row.points.append(spec.step_length)
            if not entry.success:
                continue
            if not entry.verified:
                if spec.step_length not in row.unverified:
                    row.unverified.append(spec.step_length)
                continue
            if spec.step_length not in row.solved:
                row.solved.append(spec.step_length)
            for name in descriptors:
                value = entry.metrics.get(name, entry.summary.get(name))
                if value is not None and math.isfinite(value):
                    values[key][name].append(float(value))
            if sway:
                gait = entry.gait()  # its own robot (cached by its copy), shipped or not
                values[key]["lateral_sway"].append(lateral_sway(gait, gait_robot(gait)))
    for key, row in rows.items():
        row.points.sort()
        row.solved.sort()
        row.unverified = sorted(set(row.unverified) - set(row.solved))
        row.spread = {n: (min(v), max(v)) for n, v in values[key].items() if v}
    return sorted(rows.values(), key=lambda r: (r.cost, r.robot))


def comparison_table(rows: list[DesignRange]) -> str:
    """The comparison as text: one line per (cost, robot), descriptors as lo..hi."""
    names = sorted({n for r in rows for n in r.spread})
    head = f"{'cost':<15}{'robot':<20}{'verified':>8}  {'step lengths':<13}{'unverified':>11}"
    lines = [head + "".join(f"{n:>22}" for n in names)]
    for r in rows:
        span = "-" if r.feasible_range is None else _span(r.feasible_range, ".2f")
        cells = "".join(f"{_span(r.spread[n]) if n in r.spread else '-':>22}" for n in names)
        solved = f"{len(r.solved)}/{len(r.points)}"
        lines.append(
            f"{r.cost:<15}{r.robot:<20}{solved:>8}  {span:<13}{len(r.unverified):>11}{cells}"
        )
    return "\n".join(lines)


def _span(pair: tuple[float, float], fmt: str = ".3g") -> str:
    return f"{pair[0]:{fmt}}..{pair[1]:{fmt}}"

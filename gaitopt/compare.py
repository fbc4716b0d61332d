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

import numpy as np

#: The descriptors compared by default: timing, swing shape and effort.
DESCRIPTORS = ("step_time", "swing_peak_height", "swing_excursion", "rms_torque", "impact_loss")


@dataclass
class DesignRange:
    """What one design (robot) admits under one cost."""

    robot: str
    cost: str  # the knob: a study cost, or the style label of its recipe (knob_name)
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
    with Library(library, readonly=True) as lib:
        for entry in lib.query():
            spec = entry.spec
            if robots is not None and spec.robot not in robots:
                continue
            key = (spec.robot, knob_name(spec.cost))  # a study cost, or its recipe's label
            row = rows.setdefault(key, DesignRange(*key))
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


# --- the range of walking styles a design admits, over every knob -----------------------------
@dataclass
class DesignStyles:
    """What one design admits over all the knobs swept: which knobs and step lengths walk (with
    a verified gait), and how far apart its verified gaits are in style."""

    robot: str
    #: knob (a study cost, or a style label for its recipe) -> step lengths tried / walked
    tried: dict[str, list[float]] = field(default_factory=dict)
    walks: dict[str, list[float]] = field(default_factory=dict)
    gaits: int = 0  # verified gaits (every verified branch of every point)
    spread: dict[str, tuple[float, float]] = field(default_factory=dict)  # descriptor -> lo, hi
    #: Volume of the convex hull of its gaits in the principal components of the standardized
    #: descriptors (the space shared by every design compared), and their total variance there.
    volume: float = 0.0
    variance: float = 0.0
    #: Its gaits' first two principal-component coordinates (for the figure).
    coordinates: list[tuple[float, float]] = field(default_factory=list)

    @property
    def knobs_walked(self) -> list[str]:
        return [k for k, steps in self.walks.items() if steps]


def knob_name(cost: dict[str, float]) -> str:
    """A cost as a knob: the study's cost name, or the style label whose recipe it is."""
    from gaitopt.styles.synthesis import RECIPES

    active = {k: float(w) for k, w in cost.items() if w}
    for label, mix in RECIPES.items():
        if active == {k: float(w) for k, w in mix.items()}:
            return label
    if len(active) == 1 and next(iter(active.values())) == 1.0:
        return next(iter(active))
    return "+".join(f"{k}*{w:g}" for k, w in active.items())


def design_styles(
    library: str | os.PathLike,
    robots: list[str] | None = None,
    descriptors: tuple[str, ...] | None = None,
    components: int = 3,
) -> list[DesignStyles]:
    """One :class:`DesignStyles` per robot in ``library`` (all its robots by default).

    The style space: every verified gait's style descriptors
    (:data:`gaitopt.styles.descriptors.DESCRIPTORS` by default), standardized over all the
    designs' gaits together (so a spread means the same for every design), projected on their
    first ``components`` principal components. A design's *volume* is the convex hull of its gaits
    there (scipy's Qhull; 0 with too few or flat points); its *variance* the trace of their
    covariance in the standardized space. A descriptor that some gait has no value of (a planar
    robot's sway) or that no gait changes is left out of that space."""
    from gaitopt.library.store import Library
    from gaitopt.styles.descriptors import DESCRIPTORS as STYLE

    names = tuple(descriptors or STYLE)
    rows: dict[str, DesignStyles] = {}
    values: dict[str, list[list[float]]] = defaultdict(list)
    with Library(library, create=False) as lib:
        for entry in lib.query():
            spec = entry.spec
            if robots is not None and spec.robot not in robots:
                continue
            row = rows.setdefault(spec.robot, DesignStyles(spec.robot))
            knob = knob_name(spec.cost)
            _add(row.tried.setdefault(knob, []), spec.step_length)
            row.walks.setdefault(knob, [])
            if not (entry.success and entry.verified):
                continue
            _add(row.walks[knob], spec.step_length)
            # NaN stays: a planar robot's sway is a value ("no sideways motion to measure")
            values[spec.robot].append([entry.descriptors.get(n, math.nan) for n in names])
    for robot, row in rows.items():
        row.gaits = len(values[robot])
        for knob in row.tried:
            row.tried[knob].sort()
            row.walks[knob].sort()
        if values[robot]:
            block = np.array(values[robot], dtype=float)
            row.spread = {
                n: (float(np.min(column[ok])), float(np.max(column[ok])))
                for n, column in zip(names, block.T, strict=True)
                if (ok := np.isfinite(column)).any()
            }
    _style_space(rows, values, components)
    return sorted(rows.values(), key=lambda r: r.robot)


def _add(values: list[float], value: float) -> None:
    if value not in values:
        values.append(value)


def _style_space(rows: dict[str, DesignStyles], values: dict, components: int) -> None:
    """Each design's volume, variance and coordinates in the shared principal components."""
    from scipy.spatial import ConvexHull, QhullError

    everything = [v for robot in rows for v in values[robot]]
    if len(everything) < 2:
        return
    block = np.array(everything, dtype=float)
    scale, mean = block.std(axis=0), block.mean(axis=0)
    # a descriptor some gait has no value of (a planar robot's sway) cannot place every gait in
    # one shared space, and a constant (to rounding) says nothing of style: both are left out
    keep = np.isfinite(scale) & (scale > 1e-9 * (1.0 + np.abs(mean)))
    z = (block[:, keep] - mean[keep]) / scale[keep]
    _, _, vt = np.linalg.svd(z - z.mean(axis=0), full_matrices=False)
    axes = vt[: min(components, vt.shape[0])].T
    for robot, row in rows.items():
        if not values[robot]:
            continue
        mine = (np.array(values[robot])[:, keep] - mean[keep]) / scale[keep]
        projected = mine @ axes
        row.variance = float(np.trace(np.atleast_2d(np.cov(mine.T)))) if len(mine) > 1 else 0.0
        row.coordinates = [(float(a), float(b)) for a, b in projected[:, :2]]
        try:
            row.volume = float(ConvexHull(projected).volume) if len(mine) > axes.shape[1] else 0.0
        except QhullError:  # flat: fewer independent points than dimensions
            row.volume = 0.0


def styles_table(rows: list[DesignStyles]) -> str:
    """Per design: the knobs that walk and at which step lengths, the verified gaits, and the
    volume and variance of their styles (the shared space of :func:`design_styles`)."""
    knobs = sorted({k for r in rows for k in r.tried})
    lines = [
        f"{'design':<20}{'gaits':>6}{'volume':>10}{'variance':>10}  knobs walked (step lengths)"
    ]
    for r in rows:
        walked = ", ".join(
            f"{k} {len(r.walks[k])}/{len(r.tried[k])}"
            + (f" [{min(r.walks[k]):.2f}..{max(r.walks[k]):.2f}]" if r.walks[k] else "")
            for k in knobs
            if k in r.tried
        )
        lines.append(f"{r.robot:<20}{r.gaits:>6}{r.volume:>10.3g}{r.variance:>10.3g}  {walked}")
    return "\n".join(lines)

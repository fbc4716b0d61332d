"""Palette selection: the k mutually most distinct verified gaits of a library, each named.

The study picked its six gaits from ~360 by "extensive observation"; here the choice is a max-min
problem over a distance between gaits. The distance of gaits i and j is

    D_ij = D_desc_ij / median(D_desc) + D_traj_ij / median(D_traj)

- ``D_desc``: Euclidean distance of the descriptors (:mod:`gaitopt.styles.descriptors`), each
  standardised over the candidates (z-scores; a descriptor constant over them is left out), so no
  unit dominates;
- ``D_traj``: RMS distance of time-normalised trajectories: the swing and stance legs' virtual
  angles and the swing foot's (x, z) relative to the stance foot over the leg length, each sampled
  at ``PHASES`` equal phases of the step — what the eye compares when two gaits play side by side;
- each part is divided by its median off-diagonal value so both count alike.

Selection maximises the smallest pairwise distance of the chosen set (k-dispersion) by greedy
farthest-point traversal — start from the farthest pair, then repeatedly add the gait farthest
from those chosen (Gonzalez; within a factor 2 of optimal) — followed by single swaps that raise the
sorted pairwise distances (smallest first) until none does; for small libraries (at most
``EXACT`` k-subsets) every subset is tried instead, which is exactly optimal. Each chosen gait is
named by its own label (:func:`gaitopt.styles.rules.fit`: best by a margin) if no better-fitting
chosen gait has it, else left unnamed: names are unique, so a palette is a study's gait list.

One gait per requested label (``gaitopt palette --labels``) is :mod:`gaitopt.styles.assign`.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gaitopt.styles import rules
from gaitopt.styles.descriptors import DESCRIPTORS
from gaitopt.styles.ranking import StyleError, entry_robot, features, verified_entries

#: Phases of the step at which trajectories are compared.
PHASES = 50
#: Up to this many k-subsets, the selection enumerates them all (exactly optimal).
EXACT = 20000


@dataclass
class Palette:
    """The chosen gaits (library entries), what each is called, and how far apart they are.

    ``fits`` holds each gait's :class:`~gaitopt.styles.rules.Fit` (its scores, best label and
    margin); ``names`` the label each gait is given in this palette — unique, or None for a gait
    with no label of its own (a tie, a poor fit, or a label a better-fitting chosen gait has);
    ``missing`` the requested labels no verified gait was given, each with why."""

    entries: list
    fits: list[rules.Fit]
    names: list[str | None]
    min_pairwise_distance: float
    distances: np.ndarray = field(repr=False)
    missing: dict[str, str] = field(default_factory=dict)
    figure: str | None = None
    gallery: str | None = None

    @property
    def labels(self) -> list[rules.Score]:
        """Each gait's score for its name (for an unnamed gait: its top label's score)."""
        return [f.scores[n] if n else f.best for f, n in zip(self.fits, self.names, strict=True)]

    def gait_json(self, i: int) -> dict[str, Any]:
        """Gait ``i`` as ``--json`` prints it: its label's score, margin and reason (null
        score and margin without a label; the reason then says why)."""
        e, f, name = self.entries[i], self.fits[i], self.names[i]
        return {
            "id": e.id,
            "label": name,
            "score": f.scores[name].score if name else None,
            "margin": rules.margin(f.scores, name) if name else None,
            "reason": f.scores[name].reason if name else self._unnamed(i),
            "step_length": e.spec.step_length,
            "cost": e.spec.cost_name,
        }

    def _unnamed(self, i: int) -> str:
        """Why gait ``i`` has no name: its label is a better-fitting chosen gait's, or it has
        no label of its own (a tie, a poor fit)."""
        f = self.fits[i]
        if f.label and f.label in self.names:
            other = self.entries[self.names.index(f.label)].id
            return f"{f.label} is gait {other}'s, which fits it as well or better ({f.describe()})"
        return f.describe()

    def to_json(self) -> dict[str, Any]:
        """The palette as the CLI's ``--json`` prints it (and ``gaitopt study create`` reads)."""
        return {
            "gaits": [self.gait_json(i) for i in range(len(self.entries))],
            "missing": [{"label": k, "reason": v} for k, v in self.missing.items()],
            "min_pairwise_distance": self.min_pairwise_distance,
            "figure": self.figure,
            "gallery": self.gallery,
        }


def unique_names(fits: list[rules.Fit]) -> list[str | None]:
    """Each gait's own label (:attr:`Fit.label`), unique: where chosen gaits share a label, the
    one it fits best (score + margin) keeps it and the others are left unnamed."""
    names: list[str | None] = [f.label for f in fits]
    for i, name in enumerate(names):
        rivals = [j for j, n in enumerate(names) if n == name and j != i]
        if name and any(_fit_value(fits[j]) > _fit_value(fits[i]) for j in rivals):
            names[i] = None
    for i, name in enumerate(names):  # equal values: the first keeps the label
        if name and name in names[:i]:
            names[i] = None
    return names


def _fit_value(f: rules.Fit) -> float:
    return f.best.score + f.margin


# --- distances -----------------------------------------------------------------------------
def descriptor_matrix(rows: list[dict[str, float]]) -> np.ndarray:
    """Standardised descriptors (N × d'); descriptors constant or undefined over the rows dropped."""
    x = np.array([[r.get(n, np.nan) for n in DESCRIPTORS] for r in rows], dtype=float)
    x[~np.isfinite(x)] = np.nan
    keep = [j for j in range(x.shape[1]) if np.isfinite(x[:, j]).all() and np.ptp(x[:, j]) > 0]
    x = x[:, keep]
    return (x - x.mean(axis=0)) / x.std(axis=0) if keep else np.zeros((len(rows), 1))


def trajectory_features(gait, robot, phases: int = PHASES) -> np.ndarray:
    """The time-normalised trajectory of a gait (see the module docstring), as one vector."""
    from gaitopt.results import metrics
    from gaitopt.styles.descriptors import scales

    d = robot.description
    t = gait.times[0] + np.linspace(0.0, 1.0, phases) * (gait.times[-1] - gait.times[0])
    q = metrics.resample_q(robot, gait.times, gait.q, t, gait.v)
    pos = metrics.frame_positions(robot, q, [d.hip_frame, d.feet[0], d.feet[1]])
    hip, stance, swing = pos[:, 0], pos[:, 1], pos[:, 2]
    ell = scales(robot)["leg_length"]

    def angle(a, b):
        return np.arctan2(a[:, 0] - b[:, 0], a[:, 2] - b[:, 2])

    foot = (swing - stance)[:, [0, 2]] / ell
    return np.concatenate([angle(hip, swing), angle(hip, stance), foot.ravel()])


def pairwise(x: np.ndarray, rms: bool = False) -> np.ndarray:
    """Euclidean (or RMS over the columns) distances between the rows of ``x``."""
    from scipy.spatial.distance import pdist, squareform

    d = squareform(pdist(x))
    return d / np.sqrt(x.shape[1]) if rms else d


def combined_distance(desc: np.ndarray, traj: np.ndarray) -> np.ndarray:
    """D_desc / median + D_traj / median (see the module docstring)."""
    out = np.zeros((len(desc), len(desc)))
    for part in (pairwise(desc), pairwise(traj, rms=True)):
        off = part[~np.eye(len(part), dtype=bool)]
        scale = np.median(off) if off.size and np.median(off) > 0 else 1.0
        out += part / scale
    return out


# --- selection -----------------------------------------------------------------------------
def min_distance(d: np.ndarray, chosen: list[int]) -> float:
    """The smallest pairwise distance within ``chosen`` (inf for fewer than two)."""
    if len(chosen) < 2:
        return float("inf")
    sub = d[np.ix_(chosen, chosen)]
    return float(sub[~np.eye(len(chosen), dtype=bool)].min())


def farthest_point(d: np.ndarray, k: int, exact: bool | None = None) -> list[int]:
    """k indices with a large smallest pairwise distance (see the module docstring); ``exact``
    (default: when there are at most :data:`EXACT` k-subsets) enumerates them all instead."""
    n = len(d)
    check_k(k, n)
    if k == 1:
        return [int(np.argmax(d.sum(axis=1)))]
    if exact or (exact is None and math.comb(n, k) <= EXACT):
        return list(max(itertools.combinations(range(n), k), key=lambda c: _sorted(d, list(c))))
    i, j = np.unravel_index(np.argmax(d), d.shape)
    chosen = [int(i), int(j)]
    while len(chosen) < k:
        gap = d[:, chosen].min(axis=1)
        gap[chosen] = -np.inf
        chosen.append(int(np.argmax(gap)))
    return _swap(d, chosen)


def _swap(d: np.ndarray, chosen: list[int]) -> list[int]:
    """Single swaps (one chosen for one not chosen) while one improves the chosen set's sorted
    pairwise distances lexicographically: the smallest distance first, then (on a tie) the next,
    so a swap that removes one of two equally close pairs counts as progress."""

    def value(c: list[int]) -> tuple[float, ...]:
        return _sorted(d, c)

    best = value(chosen)
    improved = True
    while improved:
        improved = False
        for pos, cand in itertools.product(range(len(chosen)), range(len(d))):
            if cand in chosen:
                continue
            trial = chosen[:pos] + [cand] + chosen[pos + 1 :]
            if (v := value(trial)) > best:
                chosen, best, improved = trial, v, True
                break
    return chosen


def _sorted(d: np.ndarray, c: list[int]) -> tuple[float, ...]:
    """The pairwise distances within ``c``, smallest first (rounded: ties compare equal)."""
    sub = d[np.ix_(c, c)]
    return tuple(np.round(np.sort(sub[np.triu_indices(len(c), 1)]), 12))


def check_k(k: int, n: int) -> None:
    if not 1 <= int(k) <= n:
        raise StyleError(f"a palette needs 1 <= k <= {n} (the number of verified gaits), got k={k}")


def distances(entries: list, rows: list[dict[str, float]], robots: dict) -> np.ndarray:
    """The combined distance matrix of library entries (see the module docstring)."""
    traj = np.array([trajectory_features(e.gait(), entry_robot(e, robots)) for e in entries])
    return combined_distance(descriptor_matrix(rows), traj)


def select(library, k: int = 6) -> Palette:
    """The palette of ``k`` gaits of ``library`` (verified gaits only), each with a unique name
    or none (:func:`unique_names`)."""
    entries = verified_entries(library)
    check_k(k, len(entries))
    robots: dict = {}
    rows = [features(e, robots) for e in entries]
    d = distances(entries, rows, robots)
    chosen = farthest_point(d, k)
    fits = [rules.fit(rows[i]) for i in chosen]
    return Palette(
        entries=[entries[i] for i in chosen],
        fits=fits,
        names=unique_names(fits),
        min_pairwise_distance=min_distance(d, chosen) if k > 1 else 0.0,
        distances=d[np.ix_(chosen, chosen)],
    )

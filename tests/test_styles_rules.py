"""Label rules on hand-made descriptor sets, a gait's label by its margin, the palette's max-min
selection and the one-gait-per-label assignment on toy sets (against brute force)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from gaitopt.styles import rules
from gaitopt.styles.catalogue import CATALOGUE, Label
from gaitopt.styles.palette import (
    check_k,
    combined_distance,
    farthest_point,
    min_distance,
    pairwise,
)
from gaitopt.styles.ranking import StyleError

#: A plain, brisk, mid-length step that fits no label: every rule has a clause it fails.
PLAIN = {
    "tempo": 0.9,
    "froude": 0.3,
    "first_reversal_phase": 1.0,
    "pause_fraction": 0.1,
    "accel_peak_phase": 0.8,
    "torque_peak_phase": 0.0,
    "swing_range": 0.9,
    "lift": 0.3,
    "ground_fraction": 0.3,
    "excursion": 0.0,
    "step_ratio": 0.45,
    "hip_variation": 0.04,
    "strength": 1.6,
    "suddenness": 12.0,
    "smoothness": -13.0,
    "directness": 0.6,
    "swings": 1.0,
    "sway": math.nan,
    "swing_reversals": 1.0,
}

#: What the study says of each labelled gait, as descriptor changes from PLAIN.
TYPICAL = {
    "drag": {"tempo": 2.6, "lift": 0.02},
    "lope": {"step_ratio": 0.8},
    "saunter": {"excursion": 0.12, "tempo": 2.1},
    "shuffle": {"step_ratio": 0.15, "lift": 0.02},
    "skim": {"tempo": 0.6, "lift": 0.1, "smoothness": -6.0},
    "stagger": {"tempo": 2.6, "swings": 4.0},
}


def test_the_six_labels_have_rules():
    assert set(rules.RULES) >= set(CATALOGUE)


@pytest.mark.parametrize("name", list(TYPICAL))
def test_each_label_fits_its_typical_gait_and_not_a_plain_one(name):
    assert rules.score(name, PLAIN).score == 0.0
    typical = {**PLAIN, **TYPICAL[name]}
    s = rules.score(name, typical)
    assert s.score == 1.0
    assert ": no" not in s.reason and ": partly" not in s.reason  # every clause says "yes"
    fit = rules.fit(typical)
    assert (fit.label, fit.margin) == (name, 1.0)  # every other label fails a clause


def test_a_half_met_label_scores_the_geometric_mean_of_its_clauses():
    # shuffle: small steps (0.35 → 0, 0.2 → 1), minimal lift (0.1 → 0, 0.03 → 1), not slow.
    f = {**PLAIN, "step_ratio": 0.30, "lift": 0.03}
    s = rules.score("shuffle", f)
    assert s.score == pytest.approx((1 / 3) ** (1 / 3))
    assert "small steps: partly (step_ratio 0.3)" in s.reason
    assert "minimal lift: yes (lift 0.03)" in s.reason
    assert rules.score("shuffle", {**f, "lift": math.nan}).score == 0.0


# The pairs of labels that share a reason of the study's, and the contrast that parts them.
CONTRASTS = [
    # slow, small and low is drag; quick, small and low is shuffle
    ({"tempo": 2.6, "lift": 0.02, "step_ratio": 0.2}, "drag", {"tempo": 0.9}, "shuffle"),
    # slow with one swing is drag; slow with several is stagger
    ({"tempo": 2.6, "lift": 0.02}, "drag", {"swings": 4.0}, "stagger"),
    # unhurried, one swing past the landing point is saunter; several swings: stagger
    ({"tempo": 2.6, "excursion": 0.12}, "saunter", {"swings": 3.0}, "stagger"),
    # quick, small, feet on the ground is shuffle; feet clear of it and a longer step: skim
    (
        {"tempo": 0.6, "lift": 0.02, "step_ratio": 0.2, "smoothness": -6.0},
        "shuffle",
        {"lift": 0.1, "step_ratio": 0.4},
        "skim",
    ),
    # a long stride, not slow, is lope; slow with several swings is stagger
    ({"step_ratio": 0.8}, "lope", {"tempo": 2.6, "swings": 3.0}, "stagger"),
]


@pytest.mark.parametrize(("base", "first", "change", "second"), CONTRASTS)
def test_labels_sharing_a_reason_are_told_apart_by_their_contrast(base, first, change, second):
    one, other = {**PLAIN, **base}, {**PLAIN, **base, **change}
    assert rules.fit(one).label == first and rules.fit(one).margin == 1.0
    assert rules.fit(other).label == second and rules.fit(other).margin == 1.0


def test_a_tie_names_no_label_and_says_so():
    # half-way on shuffle's and skim's lift: both fit, within the margin of each other.
    f = {**PLAIN, "tempo": 0.6, "lift": 0.045, "step_ratio": 0.25, "smoothness": -6.0}
    s = rules.scores(f)
    assert abs(s["shuffle"].score - s["skim"].score) < rules.MARGIN
    fit = rules.fit(f)
    assert fit.label is None and fit.tie and fit.verdict == "tie"
    assert fit.margin == pytest.approx(abs(s["shuffle"].score - s["skim"].score))
    assert fit.describe().startswith("tie: ")
    assert rules.margin(s, "shuffle") == pytest.approx(s["shuffle"].score - s["skim"].score)
    # nothing fits the plain gait: no label, and not a tie either
    plain = rules.fit(PLAIN)
    assert (plain.label, plain.tie, plain.verdict) == (None, False, "none")


def test_stagger_asks_a_3d_robot_to_sway_and_a_planar_one_not():
    slow_swings = {**PLAIN, "tempo": 2.6, "swings": 4.0}
    assert rules.score("stagger", slow_swings).score == 1.0  # planar: sway is NaN, left out
    assert "sway" not in rules.score("stagger", slow_swings).reason
    upright = rules.score("stagger", {**slow_swings, "sway": 0.04})
    assert upright.score == 0.0 and "sways side to side: no (sway 0.04)" in upright.reason
    half = rules.score("stagger", {**slow_swings, "sway": 0.07})
    assert half.score == pytest.approx(0.5 ** (1 / 3))


def test_unknown_label_and_missing_descriptor_are_clear_errors():
    with pytest.raises(ValueError, match="unknown style label 'amble'; choose one of drag"):
        rules.score("amble", PLAIN)
    with pytest.raises(ValueError, match="needs the descriptor 'tempo'"):
        rules.score("drag", {"lift": 0.0})


def test_users_register_their_own_label_and_rule():
    amble = Label("amble", "Walk or move at a slow, relaxed pace.", "They ambled along.")
    rule = rules.Rule((rules.Clause("tempo", 1.0, 1.5, "relaxed pace"),))
    rules.register(amble, rule)
    try:
        assert rules.score("Amble", {**PLAIN, "tempo": 1.25}).score == pytest.approx(0.5)
        assert "amble" in rules.scores(PLAIN)
        with pytest.raises(ValueError, match="exists already"):
            rules.register(amble, rule)
        assert "amble" not in CATALOGUE  # the study's catalogue is left as it is
    finally:
        rules.RULES.pop("amble")
        rules.LABELS.pop("amble")


# --- palette selection ----------------------------------------------------------------------
def brute_force(d: np.ndarray, k: int) -> float:
    return max(min_distance(d, list(c)) for c in itertools.combinations(range(len(d)), k))


@pytest.mark.parametrize(
    ("points", "k"),
    [
        # a line 0..10: three points at best 5 apart (0, 5, 10)
        (np.arange(11.0)[:, None], 3),
        # a unit square's corners, its centre, and points near the corners: the corners
        (
            np.array(
                [[0, 0], [1, 0], [0, 1], [1, 1], [0.5, 0.5], [0.1, 0.1], [0.9, 0.8], [0.2, 0.9]],
                dtype=float,
            ),
            4,
        ),
        # clusters: one pick per cluster
        (
            np.array([[0, 0], [0.1, 0], [5, 0], [5.1, 0.1], [0, 5], [0.2, 5], [5, 5], [2.5, 2.5]]),
            4,
        ),
    ],
)
def test_selection_is_max_min_optimal_on_toy_sets(points, k):
    d = pairwise(points)
    chosen = farthest_point(d, k)
    assert len(set(chosen)) == k
    assert min_distance(d, chosen) == pytest.approx(brute_force(d, k))


@pytest.mark.parametrize("n", [11, 40])
def test_greedy_farthest_point_with_swaps_is_optimal_on_a_line(n):
    # Evenly spaced points on a line, and a square's corners among inner points.
    d = pairwise(np.linspace(0.0, 1.0, n)[:, None])
    chosen = farthest_point(d, 3, exact=False)
    assert min_distance(d, chosen) == pytest.approx(brute_force(d, 3))
    square = pairwise(np.array([[0, 0], [1, 0], [0, 1], [1, 1], [0.5, 0.5], [0.1, 0.1]]))
    assert sorted(farthest_point(square, 4, exact=False)) == [0, 1, 2, 3]


def test_the_square_palette_is_its_corners():
    square = np.array([[0, 0], [1, 0], [0, 1], [1, 1], [0.5, 0.5], [0.1, 0.1]], dtype=float)
    assert sorted(farthest_point(pairwise(square), 4)) == [0, 1, 2, 3]


def test_combined_distance_weighs_both_parts_alike():
    desc = np.array([[0.0], [1.0], [3.0]])
    traj = np.array([[0.0, 0.0], [10.0, 10.0], [10.0, 10.0]])
    d = combined_distance(desc, traj)
    assert np.allclose(d, d.T) and np.allclose(np.diag(d), 0)
    # descriptor distances 1, 3, 2 (median 2); trajectory RMS distances 10, 10, 0 (median 10)
    assert d[0, 1] == pytest.approx(1 / 2 + 10 / 10)
    assert d[1, 2] == pytest.approx(2 / 2 + 0)


@pytest.mark.parametrize("k", [0, 9])
def test_k_outside_one_to_the_number_of_gaits_is_an_error(k):
    with pytest.raises(StyleError, match=f"1 <= k <= 8 .*got k={k}"):
        check_k(k, 8)


# --- swings: forward strokes with hysteresis -------------------------------------------------
@pytest.mark.parametrize(
    ("x", "back", "strokes"),
    [
        (np.linspace(-0.3, 0.3, 50), 0.05, 1),  # a plain step
        (np.r_[np.linspace(-0.3, 0.45, 30), np.linspace(0.45, 0.3, 10)], 0.05, 1),  # past and back
        (np.r_[np.linspace(-0.3, -0.4, 10), np.linspace(-0.4, 0.3, 30)], 0.05, 1),  # back first
        (0.3 * np.sin(np.linspace(-np.pi / 2, 6.5 * np.pi, 400)), 0.05, 4),  # several swings
        (np.linspace(-0.3, 0.3, 50) + 0.02 * np.sin(np.linspace(0, 40, 50)), 0.05, 1),  # tremor
    ],
)
def test_forward_strokes_count_swings_not_tremors(x, back, strokes):
    from gaitopt.styles.descriptors import forward_strokes

    assert forward_strokes(x, back) == strokes


# --- names and the assignment ------------------------------------------------------------------
def _fit(**scores: float) -> rules.Fit:
    """A Fit from label scores (the rest 0), as :func:`rules.fit` would make it."""
    all_scores = {n: rules.Score(n, scores.get(n, 0.0), "") for n in rules.RULES}
    ranked = sorted(all_scores.values(), key=lambda s: -s.score)
    gap = ranked[0].score - ranked[1].score
    own = ranked[0].label if ranked[0].score >= rules.GOOD_FIT and gap >= rules.MARGIN else None
    return rules.Fit(own, ranked[0], ranked[1], gap, all_scores)


def test_palette_names_are_unique_the_better_fit_keeps_a_shared_label():
    from gaitopt.styles.palette import unique_names

    fits = [_fit(drag=0.7), _fit(drag=0.9), _fit(drag=0.8, shuffle=0.75), _fit(lope=1.0)]
    assert unique_names(fits) == [None, "drag", None, "lope"]
    assert unique_names([_fit(skim=0.8), _fit(skim=0.8)]) == ["skim", None]


def test_the_assignment_fits_best_and_no_single_replacement_spreads_it_more():
    """On random eligible sets, fits and distances: as many labels and as good a total fit as
    brute force over every injective assignment finds, and a local optimum of the distance."""
    from gaitopt.styles.assign import _hungarian, _improve, objective, replacements

    rng = np.random.default_rng(7)
    for _ in range(30):
        n, k = 7, 3
        value = rng.choice([1.0, 1.5, 2.0], (n, k))  # few levels: many fit alike
        eligible = rng.random((n, k)) < 0.5
        points = rng.random((n, 2))
        d = pairwise(points)
        pairs = _improve(_hungarian(value, eligible), value, eligible, d)
        best_count, best_fit = 0, -np.inf
        for perm in itertools.permutations(range(n), k):
            trial = {j: g for j, g in enumerate(perm) if eligible[g, j]}
            fit = sum(value[g, j] for j, g in trial.items())
            if (len(trial), fit) > (best_count, best_fit):
                best_count, best_fit = len(trial), fit
        assert len(pairs) == best_count and len(set(pairs.values())) == len(pairs)
        assert all(eligible[g, j] for j, g in pairs.items())
        got = objective(pairs, value, d)
        assert got[0] == pytest.approx(best_fit)
        assert all(objective(t, value, d) <= got for t in replacements(pairs, eligible))


@pytest.mark.parametrize(
    ("labels", "message"),
    [
        ("drag,amble", "unknown style label 'amble'; choose one of drag"),
        ("drag,lope,drag", "label 'drag' given twice"),
        (",", "names no label"),
    ],
)
def test_bad_label_lists_are_refused(labels, message):
    from gaitopt.styles.assign import parse_labels

    with pytest.raises(ValueError, match=message):
        parse_labels(labels)

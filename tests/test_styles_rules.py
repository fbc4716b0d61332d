"""Label rules on hand-made descriptor sets, and the palette's max-min selection on toy sets."""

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

#: A plain, brisk, mid-length step that fits no label: every clause of every rule fails.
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
    "swing_reversals": 1.0,
}

#: What the study says of each labelled gait, as descriptor changes from PLAIN.
TYPICAL = {
    "drag": {"tempo": 2.2, "lift": 0.02},
    "lope": {"step_ratio": 0.8, "swing_range": 1.7},
    "saunter": {"excursion": 0.08, "tempo": 1.6},
    "shuffle": {"step_ratio": 0.2, "lift": 0.02},
    "skim": {"strength": 0.6, "tempo": 0.6, "lift": 0.04, "smoothness": -6.0},
    "stagger": {"tempo": 2.2, "swing_reversals": 4.0},
}


def test_the_six_labels_have_rules():
    assert set(rules.RULES) >= set(CATALOGUE)


@pytest.mark.parametrize("name", list(TYPICAL))
def test_each_label_fits_its_typical_gait_and_not_a_plain_one(name):
    assert rules.score(name, PLAIN).score == 0.0
    typical = {**PLAIN, **TYPICAL[name]}
    s = rules.score(name, typical)
    assert s.score == 1.0
    assert "no" not in s.reason.replace("no ", "").split()  # every clause met says "yes"
    assert rules.best(typical).label == name


def test_a_half_met_label_scores_the_geometric_mean_of_its_clauses():
    # shuffle: small step (0.45 → 0, 0.25 → 1) and minimal lift (0.15 → 0, 0.03 → 1).
    f = {**PLAIN, "step_ratio": 0.40, "lift": 0.03}
    s = rules.score("shuffle", f)
    assert s.score == pytest.approx(math.sqrt(0.25 * 1.0))
    assert "small step: no (step_ratio 0.4)" in s.reason
    assert "minimal lift: yes (lift 0.03)" in s.reason
    assert rules.score("shuffle", {**f, "lift": math.nan}).score == 0.0


def test_drag_and_shuffle_differ_by_speed_and_step():
    slow_small = {**PLAIN, "tempo": 2.2, "lift": 0.02, "step_ratio": 0.2}
    assert rules.score("drag", slow_small).score == 1.0
    assert rules.score("shuffle", slow_small).score == 1.0
    fast_small = {**slow_small, "tempo": 0.9}
    assert rules.score("drag", fast_small).score == 0.0
    assert rules.score("shuffle", fast_small).score == 1.0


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

"""Style descriptors against closed forms, on hand-made compass gaits (no solver involved)."""

from __future__ import annotations

import math
import sqlite3
from types import SimpleNamespace

import numpy as np
import pytest
from library_fixtures import M_LEG, G, compass_gait, foot_path_gait, half_angle
from scipy.integrate import quad

from gaitopt.library.store import Library
from gaitopt.model.robot import load_robot
from gaitopt.results.metrics import gait_metrics
from gaitopt.styles.descriptors import (
    DESCRIPTORS,
    DescriptorError,
    gait_descriptors,
    scales,
)
from gaitopt.styles.ranking import features

L, T = 0.5, 0.6
ALPHA = half_angle(L)


@pytest.fixture(scope="module")
def compass():
    return load_robot("compass")


def cosine_swing(k: int, **kwargs):
    """Swing leg θ_b = α cos(kπs): k half-periods, k - 1 reversals at s = 1/k, 2/k, ..."""
    return compass_gait(theta_b=lambda s: ALPHA * np.cos(k * np.pi * s), step_time=T, **kwargs)


@pytest.mark.parametrize("k", [1, 3])
def test_cosine_swing_phrasing_and_effort_in_closed_form(compass, k):
    d = gait_descriptors(cosine_swing(k), compass)
    # The compass's virtual swing leg is its swing leg: θ = α cos(kπs) over a range 2α.
    assert d["swing_range"] == pytest.approx(2 * ALPHA, rel=1e-9)
    # RMS(θ̈) T_p² / range = α (kπ / T)² / √2 · T_p² / (2α), T_p = 2 sqrt(ℓ / g).
    assert d["suddenness"] == pytest.approx((k * np.pi / T) ** 2 * 4 / G / 2**1.5, rel=1e-4)
    # LDLJ: T⁵/range² ∫ (α (kπ/T)³ sin)² dt = (kπ)⁶ / 8.
    assert d["smoothness"] == pytest.approx(-math.log((k * np.pi) ** 6 / 8), abs=1e-4)
    # |sin(kπs)| < 0.1 on a fraction 2 asin(0.1) / π of the step, whatever k.
    assert d["pause_fraction"] == pytest.approx(2 * math.asin(0.1) / math.pi, abs=2e-4)
    assert d["first_reversal_phase"] == pytest.approx(1.0 if k == 1 else 1 / k, abs=1e-3)
    assert gait_metrics(cosine_swing(k), compass)["swing_reversals"] == k - 1


@pytest.mark.parametrize("k", [1, 3, 5, 7])
def test_swings_count_the_forward_strokes_of_the_swing_leg(compass, k):
    """θ_b = α cos(kπs) swings the leg forward on (k + 1) / 2 of its k half-periods and back on
    the others; each back-swing is a whole 2α, so each counts. A planar robot has no sway."""
    d = gait_descriptors(cosine_swing(k), compass)
    assert d["swings"] == (k + 1) // 2
    assert math.isnan(d["sway"])


def test_timing_and_size_are_normalised(compass):
    d = gait_descriptors(cosine_swing(1), compass)
    assert d["tempo"] == pytest.approx(T / (2 * math.sqrt(1.0 / G)))
    assert d["froude"] == pytest.approx(L / T / math.sqrt(G * 1.0))
    assert d["step_ratio"] == pytest.approx(L)
    # The stance leg turns from -α to α: the hip (height cos θa) varies by 1 - cos α.
    assert d["hip_variation"] == pytest.approx(1 - math.cos(ALPHA), rel=1e-6)
    assert list(d) == list(DESCRIPTORS)
    assert scales(load_robot("compass", leg_length=1.2))["leg_length"] == pytest.approx(1.2)


def test_lift_and_time_near_the_ground(compass):
    # Foot z = h sin(2πs), h = 0.1: peak h; below 0.05 ℓ where sin(2πs) < 1/2, 2/3 of the step.
    h = 0.1
    gait = foot_path_gait(
        lambda s: -L * np.cos(np.pi * s), lambda s: h * np.sin(2 * np.pi * s), points=60
    )
    d = gait_descriptors(gait, compass)
    assert d["lift"] == pytest.approx(h, abs=1e-6)
    assert d["ground_fraction"] == pytest.approx(2 / 3, abs=1e-4)


def test_a_straight_foot_path_is_direct_and_an_arc_is_not(compass):
    straight = foot_path_gait(lambda s: -L * np.cos(np.pi * s), lambda s: 0 * s, points=60)
    assert gait_descriptors(straight, compass)["directness"] == pytest.approx(1.0, abs=1e-6)
    # Foot path x = -L cos(πs), z = h sin(2πs) (it crosses x = 0 on the ground, where the
    # inverse kinematics is regular): directness = 2L / its length, the length by quadrature.
    h = 0.2
    arc = foot_path_gait(
        lambda s: -L * np.cos(np.pi * s), lambda s: h * np.sin(2 * np.pi * s), points=60
    )
    length = quad(
        lambda s: np.hypot(L * np.pi * np.sin(np.pi * s), 2 * np.pi * h * np.cos(2 * np.pi * s)),
        0,
        1,
    )[0]
    assert gait_descriptors(arc, compass)["directness"] == pytest.approx(2 * L / length, rel=1e-4)


def test_emphasis_and_strength(compass):
    # u peaks at s = 0.3 (a point); λ_N = 2 m g exactly: strength = ½ (max|u| / (m g ℓ) + 1).
    weight = 2 * M_LEG * G
    gait = compass_gait(
        u=lambda s: 3.0 * np.exp(-(((s - 0.3) / 0.1) ** 2)),
        lam=lambda s: (0 * s, weight + 0 * s),
    )
    d = gait_descriptors(gait, compass)
    assert d["torque_peak_phase"] == pytest.approx(0.3)
    assert d["strength"] == pytest.approx(0.5 * (3.0 / weight + 1.0))


def test_a_robot_lacking_a_frame_is_named(compass):
    stub = SimpleNamespace(
        name="stub",
        model=compass.model,
        description=SimpleNamespace(feet=("foot_a", "toe"), hip_frame="hip"),
    )
    with pytest.raises(DescriptorError, match="no frame 'toe' \\(its swing foot\\)"):
        gait_descriptors(compass_gait(), stub)


def test_library_stores_descriptors_and_an_old_library_gets_them(tmp_path, compass):
    gait = cosine_swing(3)
    path = tmp_path / "lib.sqlite"
    # the writer derives the descriptors (a sweep passes gait_descriptors): stored as columns
    with Library(path, create=True, derive=gait_descriptors) as lib:
        entry = lib.get(lib.add(gait, compass))
        assert "tempo" in lib.to_dataframe().columns
    expected = gait_descriptors(gait, compass)
    assert entry.descriptors == pytest.approx(expected, nan_ok=True)  # sway: NaN, planar
    # A library made before descriptors: the columns are missing, added empty on opening, and
    # the styles code computes the values from the stored trajectories.
    conn = sqlite3.connect(path)
    for name in DESCRIPTORS:
        conn.execute(f"ALTER TABLE gaits DROP COLUMN {name}")
    conn.commit()
    conn.close()
    with Library(path) as lib:
        old = lib.get(entry.id)
        assert all(math.isnan(v) for v in old.descriptors.values())
        f = features(old)
    assert {k: f[k] for k in DESCRIPTORS} == pytest.approx(expected, nan_ok=True)
    assert f["swing_reversals"] == 2
    # A library written with every descriptor is read as stored (a planar NaN sway included):
    # nothing is recomputed.
    with Library(tmp_path / "new.sqlite", create=True, derive=gait_descriptors) as lib:
        stored = lib.get(lib.add(gait, compass))
    gaitopt_descriptors = "gaitopt.styles.descriptors.gait_descriptors"
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(gaitopt_descriptors, lambda *a: pytest.fail("recomputed"))
        assert features(stored)["swings"] == expected["swings"]


def test_a_scaled_robot_walking_the_same_angles_has_the_same_shape():
    """Normalised by leg length: a compass twice as long, same leg angles and step time, has the
    same shape and flow descriptors; its tempo is 1/√2 of the short one's (pendulum time ∝ √ℓ)."""
    from synthetic_gaits import compass_gait as scaled_gait

    short, tall = (
        gait_descriptors(scaled_gait(leg_length=r), load_robot("compass", leg_length=r))
        for r in (1.0, 2.0)
    )
    same = (
        "swing_range",
        "lift",
        "ground_fraction",
        "excursion",
        "step_ratio",
        "hip_variation",
        "smoothness",
        "directness",
        "first_reversal_phase",
        "pause_fraction",
    )
    assert {k: tall[k] for k in same} == pytest.approx({k: short[k] for k in same}, abs=1e-9)
    assert tall["tempo"] == pytest.approx(short["tempo"] / math.sqrt(2))

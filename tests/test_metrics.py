"""Gait metrics against values known in closed form for hand-made compass gaits."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from library_fixtures import (
    M_LEG,
    G,
    R,
    compass_gait,
    foot_path_gait,
    half_angle,
    pinned_v,
)

from gaitopt.model.robot import load_robot
from gaitopt.results.gait import Gait, GaitSpec
from gaitopt.results.metrics import (
    METRICS,
    count_reversals,
    gait_metrics,
    kinetic_energy,
    time_below,
)

L, T = 0.5, 0.6
ALPHA = half_angle(L)
WEIGHT = 2 * M_LEG * G


@pytest.fixture(scope="module")
def compass():
    return load_robot("compass")


def test_timing(compass):
    m = gait_metrics(compass_gait(step_length=L, step_time=T), compass)
    assert m["step_time"] == pytest.approx(T)
    assert m["speed"] == pytest.approx(L / T)
    assert m["cadence"] == pytest.approx(60 / T)
    assert list(m) == list(METRICS)
    assert all(isinstance(value, float) for value in m.values())


def test_robot_may_be_named(compass):
    gait = compass_gait()
    assert gait_metrics(gait, "compass") == gait_metrics(gait, compass)


def test_plain_swing_neither_reverses_nor_overshoots_nor_dips(compass):
    m = gait_metrics(compass_gait(), compass)
    assert m["swing_reversals"] == 0
    assert m["swing_excursion"] == pytest.approx(0.0, abs=1e-9)
    assert m["swing_time_below_ground"] == pytest.approx(0.0, abs=1e-9)


def test_swing_foot_peak_height_and_time_below_ground(compass):
    # Foot path x = -L cos(πs), z = h sin(2πs): peak h at s = 1/4, below ground for s in (1/2, 1).
    h = 0.1
    gait = foot_path_gait(
        lambda s: -L * np.cos(np.pi * s),
        lambda s: h * np.sin(2 * np.pi * s),
        points=60,  # s = 1/2, where both feet meet, is not a point (the IK is singular there)
        step_time=T,
    )
    m = gait_metrics(gait, compass)
    assert m["swing_peak_height"] == pytest.approx(h, abs=1e-6)
    assert m["swing_time_below_ground"] == pytest.approx(T / 2, abs=1e-6)


def test_swing_excursion_past_landing(compass):
    # x = c0 - c1 cos(ωs), ω = 5π/4, from -L to L, peaking at s = π/ω = 0.8 at c0 + c1.
    w = 5 * np.pi / 4
    c1 = 2 * L / (1 - np.cos(w))
    c0 = c1 - L

    def x(s):
        return c0 - c1 * np.cos(w * s)

    gait = foot_path_gait(x, lambda s: -0.3 * x(s) * np.sin(np.pi * s))
    assert gait.q[-1, 0] - R * np.sin(gait.q[-1, 3]) == pytest.approx(L)  # lands at L
    m = gait_metrics(gait, compass)
    assert m["swing_excursion"] == pytest.approx(c0 + c1 - L, abs=1e-6)


@pytest.mark.parametrize("n", [1, 3, 5])
def test_swing_reversals(compass, n):
    # θb = α cos(nπs) goes from α to -α with rate zeros at s = k/n: n - 1 interior reversals.
    gait = compass_gait(theta_b=lambda s: ALPHA * np.cos(n * np.pi * s), points=91)
    assert gait_metrics(gait, compass)["swing_reversals"] == n - 1


def test_constant_torque(compass):
    m = gait_metrics(compass_gait(u=lambda s: -3.0 + 0 * s), compass)
    assert m["peak_torque"] == pytest.approx(3.0)
    assert m["rms_torque"] == pytest.approx(3.0)


def test_sinusoidal_torque_rms(compass):
    # The trapezoidal rule is exact for sin² over a whole period.
    m = gait_metrics(compass_gait(u=lambda s: 4.0 * np.sin(2 * np.pi * s)), compass)
    assert m["peak_torque"] == pytest.approx(4.0)
    assert m["rms_torque"] == pytest.approx(4.0 / np.sqrt(2))


def test_cost_of_transport_constant_power(compass):
    # θb = α(1 - 2s): rate -2α/T; with u = c the work is |c| 2α.
    gait = compass_gait(theta_b=lambda s: ALPHA * (1 - 2 * s), u=lambda s: 2.0 + 0 * s)
    m = gait_metrics(gait, compass)
    assert m["cost_of_transport"] == pytest.approx(2.0 * 2 * ALPHA / (WEIGHT * L))


def test_cost_of_transport_counts_negative_work(compass):
    # u = c sin(2πs) brakes half the step: ∫|u q̇| dt = |c| 2α · 2/π, not 0.
    gait = compass_gait(
        theta_b=lambda s: ALPHA * (1 - 2 * s), u=lambda s: 2.0 * np.sin(2 * np.pi * s)
    )
    m = gait_metrics(gait, compass)
    assert m["cost_of_transport"] == pytest.approx(2.0 * 2 * ALPHA * 2 / np.pi / (WEIGHT * L), 1e-3)


def test_contact_forces(compass):
    def lam(s):
        fz = 98.1 * (1 + 0.5 * np.sin(np.pi * s))
        return 0.3 * fz * np.cos(np.pi * s), fz

    m = gait_metrics(compass_gait(lam=lam), compass)
    assert m["peak_normal_force"] == pytest.approx(98.1 * 1.5)
    assert m["peak_friction_usage"] == pytest.approx(0.3)


def test_friction_usage_ignores_points_without_push(compass):
    def lam(s):
        fz = np.where(s < 0.5, 100.0, 0.0)
        return np.where(s < 0.5, 20.0, 0.0), fz

    assert gait_metrics(compass_gait(lam=lam), compass)["peak_friction_usage"] == pytest.approx(0.2)


def pinned_mass_matrix(theta_st: float, theta_sw: float) -> np.ndarray:
    """The study's D(q) for the compass pinned at its stance foot (point masses at mid-leg)."""
    c = np.cos(theta_st - theta_sw)
    m, r = M_LEG, R
    return np.array([[5 / 4 * m * r**2, -m / 2 * r**2 * c], [-m / 2 * r**2 * c, m / 4 * r**2]])


def point_mass_energy(q: np.ndarray, v: np.ndarray) -> float:
    """Σ ½ m |ṗ_i|², p_i = hip - (r/2)(sin θ_i, cos θ_i) the mid-leg points, for any base motion."""
    x_dot, z_dot = v[0], v[1]
    energy = 0.0
    for theta, rate in ((q[2], v[2]), (q[3], v[3])):
        p_dot = np.array(
            [x_dot - R / 2 * np.cos(theta) * rate, z_dot + R / 2 * np.sin(theta) * rate]
        )
        energy += 0.5 * M_LEG * p_dot @ p_dot
    return float(energy)


def test_impact_loss_pinned_matches_study_mass_matrix(compass):
    gait = compass_gait()
    theta_a, theta_b = gait.q[-1, 2], gait.q[-1, 3]
    rates_minus = gait.v[-1, 2:]
    rates_plus = np.array([0.4, -0.9])
    gait.v_plus = pinned_v(theta_a, *rates_plus)
    d = pinned_mass_matrix(theta_a, theta_b)
    expected = 0.5 * rates_minus @ d @ rates_minus - 0.5 * rates_plus @ d @ rates_plus
    assert expected > 0.1
    assert gait_metrics(gait, compass)["impact_loss"] == pytest.approx(expected, rel=1e-9)


def test_impact_loss_floating_matches_point_masses(compass):
    rng = np.random.default_rng(3)
    gait = compass_gait()
    gait.v[-1] = rng.normal(size=4)
    gait.v_plus = rng.normal(size=4)
    q = gait.q[-1]
    expected = point_mass_energy(q, gait.v[-1]) - point_mass_energy(q, gait.v_plus)
    assert gait_metrics(gait, compass)["impact_loss"] == pytest.approx(expected, rel=1e-9)


def test_crba_kinetic_energy_matches_point_masses(compass):
    rng = np.random.default_rng(7)
    for _ in range(5):
        q = np.concatenate([rng.normal(size=2), rng.uniform(-1, 1, size=2)])
        v = rng.normal(size=4)
        assert kinetic_energy(compass, q, v) == pytest.approx(point_mass_energy(q, v), rel=1e-12)


def test_time_below_exact_crossings():
    t = np.array([0.0, 1.0, 2.0, 3.0])
    z = np.array([1.0, -1.0, -3.0, 1.0])  # below from 0.5 to 2.75
    assert time_below(t, z) == pytest.approx(2.25)
    assert time_below(t, np.abs(z)) == 0.0


def test_count_reversals_ignores_rest_and_noise():
    assert count_reversals(np.array([1.0, 0.0, -1.0, -1.0, 1.0])) == 2
    assert count_reversals(np.array([1.0, 1e-9, -1e-9, 1.0])) == 0
    assert count_reversals(np.zeros(5)) == 0


def test_metrics_are_generic_five_link():
    robot = load_robot("five_link")
    points = 31
    s = np.linspace(0, 1, points)
    q = np.tile(pin.neutral(robot.model), (points, 1))
    q[:, robot.index("base_z")] = 0.75
    q[:, robot.index("base_x")] = 0.4 * s
    q[:, robot.index("hip_b")] = -0.3 + 0.6 * s
    q[:, robot.index("knee_b")] = 0.3
    v = np.gradient(q, s * 0.5, axis=0)
    gait = Gait(
        spec=GaitSpec(robot="five_link", step_length=0.4),
        times=s * 0.5,
        q=q,
        v=v,
        a=np.zeros_like(v),
        u=np.ones((points, robot.nu)),
        lam=np.column_stack([np.zeros(points), np.full(points, 300.0)]),
        v_plus=v[-1] * 0.5,
        impulse=np.zeros(2),
        success=True,
        status="Solve_Succeeded",
        cost=1.0,
        iterations=1,
        solve_seconds=0.0,
        coordinate_names=robot.coordinate_names,
    )
    m = gait_metrics(gait, robot)
    assert list(m) == list(METRICS)
    assert all(np.isfinite(value) for value in m.values())
    assert m["rms_torque"] == pytest.approx(1.0)
    assert m["peak_normal_force"] == pytest.approx(300.0)
    assert m["swing_reversals"] == 0

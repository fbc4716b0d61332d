"""Collocation schemes against exact polynomial facts: each scheme's defects vanish on the
polynomials it integrates exactly, and its quadrature integrates them exactly."""

import casadi as ca
import numpy as np
import pytest

from gaitopt.problem.transcription import HermiteSimpson, Radau, Trapezoidal, make_transcription

# (scheme, degree of polynomial states its defects are exact for, quadrature exactness degree)
CASES = [
    (Trapezoidal(5), 2, 1),
    (HermiteSimpson(5), 3, 3),
    (Radau(5, 3), 3, 4),
    (Radau(4, 5), 5, 8),
]


def _defect_residual(tr, coeffs, T=1.7):
    """Max defect residual for the state x(t) = polyval(coeffs, t) on [0, T]."""
    t = tr.points() * T
    x = np.polyval(coeffs, t)[None, :]
    xdot = np.polyval(np.polyder(coeffs), t)[None, :]
    res = tr.defects(ca.DM(x), ca.DM(xdot), T / tr.intervals)
    return max(float(np.max(np.abs(np.array(ca.evalf(r))))) for r in res)


@pytest.mark.parametrize(("tr", "exact", "_"), CASES)
def test_defects_vanish_on_exact_polynomials(tr, exact, _):
    rng = np.random.default_rng(0)
    assert _defect_residual(tr, rng.normal(size=exact + 1)) < 1e-10


@pytest.mark.parametrize(("tr", "exact", "_"), CASES)
def test_defects_do_not_vanish_one_degree_higher(tr, exact, _):
    """The exactness above is not vacuous: one degree more leaves a residual."""
    coeffs = np.zeros(exact + 2)
    coeffs[0] = 1.0
    assert _defect_residual(tr, coeffs) > 1e-8


@pytest.mark.parametrize(("tr", "_", "quad"), CASES)
def test_quadrature_is_exact_to_its_degree(tr, _, quad):
    T = 2.3
    t = tr.points() * T
    for degree in range(quad + 1):
        exact = T ** (degree + 1) / (degree + 1)
        assert T * tr.quadrature() @ t**degree == pytest.approx(exact, rel=1e-12)


def test_points_are_shared_between_intervals():
    tr = Radau(3, 4)
    assert tr.n_points == 3 * 4 + 1
    p = tr.points()
    assert p[0] == 0.0 and p[-1] == pytest.approx(1.0)
    assert np.all(np.diff(p) > 0)


def test_lgr_control_is_extrapolated_to_the_start():
    tr = Radau(2, 3)
    w = tr.start_control_weights()
    tau = tr.tau[tr.control_nodes]
    # a quadratic control through the collocation points, evaluated at 0
    u = 1.0 + 2.0 * tau - 3.0 * tau**2
    assert w @ u == pytest.approx(1.0)
    assert Trapezoidal(3).start_control_weights() is None


def test_interpolation_reproduces_node_values_and_polynomials():
    tr = HermiteSimpson(4)
    times = tr.points() * 2.0
    values = (times**2)[:, None]
    mid = np.array([0.3, 1.1, 1.9])
    np.testing.assert_allclose(tr.interpolate(mid, times, values)[:, 0], mid**2, rtol=1e-12)


def test_unknown_scheme_names_the_choices():
    with pytest.raises(ValueError, match="lgr"):
        make_transcription("euler", 10)
    with pytest.raises(ValueError, match="positive"):
        make_transcription("trapezoidal", 0)

"""Piecewise cubic interpolation (paths/splines.py): SciPy's answer on the same knots (an independent
implementation of the same formulas), and the closed forms a spline must reproduce."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import CubicSpline, PchipInterpolator
from scipy.optimize import brentq

from omniwmr_opt.paths.splines import cubic_spline, monotone_root, pchip


def knots(rng, n: int) -> np.ndarray:
    """n uneven, strictly increasing knots (s): gaps from 0.2 to 2."""
    return np.cumsum(rng.uniform(0.2, 2.0, n)) - 1.0


@pytest.mark.parametrize("bc", ["not-a-knot", "clamped", "natural"])
@pytest.mark.parametrize("n", [2, 3, 4, 5, 12, 200])
def test_cubic_spline_is_scipys(rng, bc, n):
    """Values and first and second derivatives, at the knots, between them and beyond both ends, for a
    2-D array along either axis: SciPy's CubicSpline to 1e-12 of the data's scale."""
    x = knots(rng, n)
    y = rng.normal(size=(n, 3))
    t = np.concatenate([np.linspace(x[0] - 0.5, x[-1] + 0.5, 3 * n), x])
    for axis, data in ((0, y), (1, y.T)):
        ours, ref = cubic_spline(x, data, axis=axis, bc_type=bc), CubicSpline(x, data, axis=axis, bc_type=bc)
        for nu in (0, 1, 2):
            want = ref(t, nu)
            assert ours(t, nu).shape == want.shape
            np.testing.assert_allclose(ours(t, nu), want, rtol=1e-12, atol=1e-12 * max(np.abs(want).max(), 1.0))
    scalar = cubic_spline(x, y[:, 0], bc_type=bc)
    assert np.shape(scalar(x[1])) == () and scalar(x[1]) == pytest.approx(y[1, 0], abs=1e-13)


def test_cubic_spline_closed_forms(rng):
    """Not-a-knot reproduces any cubic (through 3 knots the parabola, through 2 the line); a clamped
    spline has zero end slopes and passes through its knots; a natural one has zero end curvature; two
    knots clamped are the smooth step 3u² - 2u³."""
    x = knots(rng, 9)
    cubic = lambda t: 0.3 - 1.2 * t + 0.7 * t ** 2 + 0.25 * t ** 3  # noqa: E731
    t = np.linspace(x[0] - 1, x[-1] + 1, 101)
    s = cubic_spline(x, cubic(x))
    np.testing.assert_allclose(s(t), cubic(t), atol=1e-10)
    np.testing.assert_allclose(s(t, 2), 1.4 + 1.5 * t, atol=1e-9)
    y = rng.normal(size=9)
    clamped = cubic_spline(x, y, bc_type="clamped")
    np.testing.assert_allclose(clamped(x), y, atol=1e-14)
    np.testing.assert_allclose(clamped(x[[0, -1]], 1), 0.0, atol=1e-13)
    np.testing.assert_allclose(cubic_spline(x, y, bc_type="natural")(x[[0, -1]], 2), 0.0, atol=1e-12)
    parabola = lambda t: 2.0 - 0.5 * t + 0.8 * t ** 2  # noqa: E731
    np.testing.assert_allclose(cubic_spline(x[:3], parabola(x[:3]))(t), parabola(t), atol=1e-10)
    np.testing.assert_allclose(cubic_spline(x[:2], [1.0, 4.0])(t, 1), 3.0 / (x[1] - x[0]), rtol=1e-12)
    u = np.linspace(0, 1, 11)
    np.testing.assert_allclose(cubic_spline([0.0, 2.0], [1.0, 3.0], bc_type="clamped")(2 * u), 1 + 2 * (3 * u ** 2 - 2 * u ** 3),
                               atol=1e-14)


def test_pchip_is_scipys_and_keeps_the_data_monotone(rng):
    """PCHIP on monotone, flat-stretch and sign-changing data: SciPy's PchipInterpolator to 1e-12; on
    monotone data it never leaves the knots' range between them (no overshoot)."""
    x = knots(rng, 30)
    cases = [np.cumsum(rng.uniform(0, 1, 30)),                       # monotone
             np.repeat(rng.normal(size=10), 3),                     # flat stretches
             rng.normal(size=30), np.array([0.0, 1.0] * 15)]        # sign changes
    t = np.linspace(x[0] - 0.5, x[-1] + 0.5, 400)
    for y in cases:
        np.testing.assert_allclose(pchip(x, y)(t), PchipInterpolator(x, y)(t), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(pchip(x[:2], cases[0][:2])(t[:5]), PchipInterpolator(x[:2], cases[0][:2])(t[:5]),
                               rtol=1e-13)
    inside = np.linspace(x[0], x[-1], 2000)
    values = pchip(x, cases[0])(inside)
    assert np.all(np.diff(values) >= -1e-12) and values.min() >= cases[0][0] - 1e-12


def test_bad_knots_and_orders_raise():
    with pytest.raises(ValueError, match="strictly increasing"):
        cubic_spline([0.0, 1.0, 1.0, 2.0], [0.0, 1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="finite"):
        cubic_spline([0.0, 1.0, 2.0], [0.0, np.nan, 0.0], bc_type="clamped")
    with pytest.raises(ValueError, match="axis 2"):
        cubic_spline([0.0, 1.0], np.zeros((2, 3)), axis=2)
    with pytest.raises(ValueError, match="3 knots but 4"):
        cubic_spline([0.0, 1.0, 2.0], np.zeros(4), bc_type="clamped")
    with pytest.raises(ValueError, match="bc_type"):
        cubic_spline([0.0, 1.0], [0.0, 1.0], bc_type="periodic")
    with pytest.raises(ValueError, match="nu"):
        cubic_spline([0.0, 1.0], [0.0, 1.0], bc_type="clamped")(0.5, 3)


def test_monotone_root_is_brents_to_the_last_bits():
    """A bracketed root of monotone functions: within a few ulps of SciPy's brentq at its tightest."""
    for f, lo, hi in ((lambda v: v ** 3 - 2.0, 0.0, 2.0), (lambda v: np.exp(v) - 5.0, -1.0, 3.0),
                      (lambda v: 1.0 / v - 0.3, 0.1, 10.0)):
        want = brentq(f, lo, hi, xtol=1e-15, rtol=4 * np.finfo(float).eps, maxiter=500)
        assert monotone_root(f, lo, hi, xtol=1e-15) == pytest.approx(want, rel=1e-14)
    with pytest.raises(ValueError, match="same sign"):
        monotone_root(lambda v: v + 1.0, 0.0, 1.0)
    with pytest.raises(RuntimeError, match="within 5 bisections"):
        monotone_root(lambda v: v - 0.3, 0.0, 1.0, maxiter=5)


def test_a_spline_keeps_its_own_copy_of_the_knots_and_values():
    """A caller's later change to its arrays does not reach a spline made from them."""
    x, y = np.array([0.0, 1.0, 2.0, 3.0]), np.array([0.0, 1.0, 0.0, 1.0])
    s = cubic_spline(x, y)
    before = s(np.linspace(0, 3, 7))
    x[:] += 1.0
    y[:] = 5.0
    np.testing.assert_array_equal(s(np.linspace(0, 3, 7)), before)

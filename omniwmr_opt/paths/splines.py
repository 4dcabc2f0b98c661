"""Piecewise cubic interpolation in one coordinate (time, s; or arc length, m): the C² cubic spline with
clamped, natural or not-a-knot ends, and the shape-preserving PCHIP; both as the cubic Hermite
interpolant of their knot slopes, evaluated with its first and second derivatives.

The formulas are SciPy's (``scipy.interpolate.CubicSpline``, ``PchipInterpolator``), and
``tests/test_splines.py`` checks them against it. Written here because importing ``scipy.interpolate``
costs every process of the command about 0.6 s, more than the rest of the seam planning
(docs/decisions/0031-background-compile-priority-first.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

BOUNDARY_CONDITIONS = ("not-a-knot", "clamped", "natural")


@dataclass(frozen=True, eq=False)
class PiecewiseCubic:
    """The cubic Hermite interpolant of ``y`` (n, ...) with slopes ``slopes`` (n, ...) at the increasing
    knots ``x`` (n,), the interpolated axis of the caller's array being ``axis``. Beyond the knots it
    extends the end cubics."""

    x: np.ndarray
    y: np.ndarray
    slopes: np.ndarray
    axis: int = 0

    def __call__(self, t, nu: int = 0) -> np.ndarray:
        """The ``nu``-th derivative (0, 1 or 2) at ``t`` (any shape); the result has ``t``'s shape where the
        caller's array had the interpolated axis."""
        if nu not in (0, 1, 2):
            raise ValueError(f"derivative order nu must be 0, 1 or 2, got {nu}")
        t = np.asarray(t, dtype=float)
        flat = t.ravel()
        i = np.clip(np.searchsorted(self.x, flat, side="right") - 1, 0, len(self.x) - 2)
        h = (self.x[i + 1] - self.x[i]).reshape((-1,) + (1,) * (self.y.ndim - 1))
        u = (flat - self.x[i]).reshape(h.shape)
        y0, y1, s0, s1 = self.y[i], self.y[i + 1], self.slopes[i], self.slopes[i + 1]
        m = (y1 - y0) / h
        c2 = (3 * m - 2 * s0 - s1) / h
        c3 = (s0 + s1 - 2 * m) / h ** 2
        if nu == 0:
            out = y0 + u * (s0 + u * (c2 + u * c3))
        elif nu == 1:
            out = s0 + u * (2 * c2 + 3 * c3 * u)
        else:
            out = 2 * c2 + 6 * c3 * u
        out = out.reshape(t.shape + self.y.shape[1:])
        if self.axis:
            order = list(range(out.ndim))
            order = order[t.ndim:t.ndim + self.axis] + order[:t.ndim] + order[t.ndim + self.axis:]
            out = out.transpose(order)
        return out


def _knots(x, y, axis: int) -> tuple[np.ndarray, np.ndarray, int]:
    """Copies of the knots and of the values with the interpolated axis first (a caller's later change to
    its arrays does not reach the spline), checked."""
    x = np.array(x, dtype=float)
    y = np.array(y, dtype=float)
    if not -y.ndim <= axis < y.ndim:
        raise ValueError(f"axis {axis} is out of range for values of {y.ndim} dimension(s)")
    axis = axis % y.ndim
    if x.ndim != 1 or len(x) < 2:
        raise ValueError(f"the knots must be a 1-D sequence of at least 2 values, got shape {x.shape}")
    if y.shape[axis] != len(x):
        raise ValueError(f"{len(x)} knots but {y.shape[axis]} values along axis {axis}")
    if not np.all(np.isfinite(x)) or np.any(np.diff(x) <= 0):
        raise ValueError("the knots must be finite and strictly increasing")
    if not np.all(np.isfinite(y)):
        raise ValueError("the values must be finite")
    return x, np.moveaxis(y, axis, 0), axis


def _tridiagonal(lower: np.ndarray, diag: np.ndarray, upper: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """The solution of the tridiagonal system (row i: lower[i] x[i-1] + diag[i] x[i] + upper[i] x[i+1]),
    ``rhs`` (n, ...), by elimination without pivoting (the spline systems' pivots stay positive)."""
    n = len(diag)
    diag, rhs = diag.astype(float), rhs.astype(float)
    for i in range(1, n):
        w = lower[i] / diag[i - 1]
        diag[i] -= w * upper[i - 1]
        rhs[i] -= w * rhs[i - 1]
    out = np.empty_like(rhs)
    out[-1] = rhs[-1] / diag[-1]
    for i in range(n - 2, -1, -1):
        out[i] = (rhs[i] - upper[i] * out[i + 1]) / diag[i]
    return out


def cubic_spline(x, y, axis: int = 0, bc_type: str = "not-a-knot") -> PiecewiseCubic:
    """The C² cubic spline through ``y`` at the knots ``x`` along ``axis``. Ends: ``clamped`` (zero
    slope: at rest), ``natural`` (zero second derivative) or ``not-a-knot`` (the first two and the last
    two intervals one cubic each; through 3 knots the parabola, through 2 the line, as SciPy's)."""
    if bc_type not in BOUNDARY_CONDITIONS:
        raise ValueError(f"bc_type must be one of {BOUNDARY_CONDITIONS}, got {bc_type!r}")
    x, y, axis = _knots(x, y, axis)
    n = len(x)
    dx = np.diff(x)
    dxr = dx.reshape((-1,) + (1,) * (y.ndim - 1))
    slope = np.diff(y, axis=0) / dxr
    if bc_type == "not-a-knot" and n == 2:
        return PiecewiseCubic(x, y, np.concatenate([slope, slope]), axis)
    if bc_type == "not-a-knot" and n == 3:  # the parabola's slopes at its three knots
        curvature = (slope[1] - slope[0]) / (x[2] - x[0])
        slopes = np.stack([slope[0] - curvature * dx[0], slope[0] + curvature * dx[0], slope[1] + curvature * dx[1]])
        return PiecewiseCubic(x, y, slopes, axis)
    lower, diag, upper = np.zeros(n), np.zeros(n), np.zeros(n)
    rhs = np.empty_like(y)
    # interior rows: continuity of the second derivative at each inner knot
    lower[1:-1], diag[1:-1], upper[1:-1] = dx[1:], 2 * (dx[:-1] + dx[1:]), dx[:-1]
    rhs[1:-1] = 3 * (dxr[1:] * slope[:-1] + dxr[:-1] * slope[1:])
    if bc_type == "clamped":
        diag[0] = diag[-1] = 1.0
        rhs[0] = rhs[-1] = 0.0
    elif bc_type == "natural":
        diag[0], upper[0], rhs[0] = 2 * dx[0], dx[0], 3 * (y[1] - y[0])
        diag[-1], lower[-1], rhs[-1] = 2 * dx[-1], dx[-1], 3 * (y[-1] - y[-2])
    else:
        d = x[2] - x[0]
        diag[0], upper[0] = dx[1], d
        rhs[0] = ((dxr[0] + 2 * d) * dxr[1] * slope[0] + dxr[0] ** 2 * slope[1]) / d
        d = x[-1] - x[-3]
        diag[-1], lower[-1] = dx[-2], d
        rhs[-1] = (dxr[-1] ** 2 * slope[-2] + (2 * d + dxr[-1]) * dxr[-2] * slope[-1]) / d
    return PiecewiseCubic(x, y, _tridiagonal(lower, diag, upper, rhs), axis)


def pchip(x, y, axis: int = 0) -> PiecewiseCubic:
    """The monotone piecewise cubic (Fritsch–Carlson slopes, SciPy's ``PchipInterpolator``) through ``y``
    at the knots ``x``: no overshoot between knots, C¹."""
    x, y, axis = _knots(x, y, axis)
    h = np.diff(x).reshape((-1,) + (1,) * (y.ndim - 1))
    m = np.diff(y, axis=0) / h
    if len(x) == 2:
        return PiecewiseCubic(x, y, np.concatenate([m, m]), axis)
    sign = np.sign(m)
    flat = (sign[1:] != sign[:-1]) | (m[1:] == 0) | (m[:-1] == 0)
    w1, w2 = 2 * h[1:] + h[:-1], h[1:] + 2 * h[:-1]
    with np.errstate(divide="ignore", invalid="ignore"):
        mean = (w1 / m[:-1] + w2 / m[1:]) / (w1 + w2)  # weighted harmonic mean of the two slopes, inverted
        inner = np.where(flat, 0.0, 1.0 / mean)
    slopes = np.concatenate([_pchip_end(h[0], h[1], m[0], m[1])[None], inner,
                             _pchip_end(h[-1], h[-2], m[-1], m[-2])[None]])
    return PiecewiseCubic(x, y, slopes, axis)


def _pchip_end(h0, h1, m0, m1) -> np.ndarray:
    """An end slope: the three-point estimate, kept to the end interval's sign and to 3× its slope."""
    d = ((2 * h0 + h1) * m0 - h0 * m1) / (h0 + h1)
    d = np.where(np.sign(d) != np.sign(m0), 0.0, d)
    return np.where((np.sign(m0) != np.sign(m1)) & (np.abs(d) > 3 * np.abs(m0)), 3 * m0, d)


def monotone_root(f, lo: float, hi: float, xtol: float = 0.0, rtol: float = 4 * np.finfo(float).eps,
                  maxiter: int = 200) -> float:
    """The root of ``f`` in [lo, hi] where f(lo) and f(hi) differ in sign, by bisection to
    ``xtol + rtol·|x|``."""
    f_lo, f_hi = f(lo), f(hi)
    if f_lo == 0:
        return float(lo)
    if f_hi == 0:
        return float(hi)
    if np.sign(f_lo) == np.sign(f_hi):
        raise ValueError(f"f({lo:g}) = {f_lo:g} and f({hi:g}) = {f_hi:g} have the same sign: no bracketed root")
    for _ in range(maxiter):
        mid = 0.5 * (lo + hi)
        if hi - lo <= xtol + rtol * abs(mid) or mid in (lo, hi):
            return float(mid)
        f_mid = f(mid)
        if f_mid == 0:
            return float(mid)
        if np.sign(f_mid) == np.sign(f_lo):
            lo, f_lo = mid, f_mid
        else:
            hi = mid
    raise RuntimeError(f"no root to {rtol:g} relative within {maxiter} bisections in [{lo:g}, {hi:g}]")

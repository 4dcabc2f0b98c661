"""Direct-collocation transcriptions of the double integrator q̇ = v, v̇ = a over a fixed time grid.

The robot's motion is planned kinematically: positions q, velocities v and accelerations a (the
controls) at collocation points, the torques following from inverse dynamics at the same points.
A transcription says which points carry variables, which defect constraints tie them together, and
how the motion is interpolated between them (the verification grid uses exactly that interpolant).

* :class:`Trapezoidal`: points = the N+1 nodes; a piecewise linear, v piecewise quadratic, q cubic.
* :class:`HermiteSimpson` (separated form): nodes and interval midpoints (2N+1 points); a is
  quadratic on each interval through its three points, v is the integral of that quadratic and q the
  integral of v, which is what Simpson's rule on the defects integrates exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np


@dataclass(frozen=True)
class Trapezoidal:
    """Trapezoidal collocation (second order)."""

    name: str = "trapezoidal"

    def point_times(self, nodes: np.ndarray) -> np.ndarray:
        """Times of the collocation points for node times ``nodes`` (N+1,)."""
        return np.asarray(nodes, float)

    def node_index(self, n_nodes: int) -> np.ndarray:
        """Indices of the nodes among the points."""
        return np.arange(n_nodes)

    def defects(self, h, q, v, a):
        """Defect expressions (each row a constraint = 0). q, v, a are (3 + n, points) matrices, h (1, N)."""
        q0, q1, v0, v1, a0, a1 = q[:, :-1], q[:, 1:], v[:, :-1], v[:, 1:], a[:, :-1], a[:, 1:]
        hh = ca.repmat(h, q.shape[0], 1)
        # q: exact integral of the piecewise-quadratic v (the trapezoid rule on v plus its curvature term)
        return [q1 - q0 - hh / 2 * (v0 + v1) + hh**2 / 12 * (a1 - a0), v1 - v0 - hh / 2 * (a0 + a1)]

    def interpolate(self, nodes, q, v, a, t):
        """Evaluate the transcription's own interpolant at times t: arrays (len(t), 3 + n)."""
        k, tau, h = _locate(nodes, t)
        a0, a1 = a[k], a[k + 1]
        acc = a0 + (a1 - a0) * (tau / h)[:, None]
        vel = v[k] + a0 * tau[:, None] + (a1 - a0) * (tau**2 / (2 * h))[:, None]
        pos = q[k] + v[k] * tau[:, None] + a0 * (tau**2 / 2)[:, None] + (a1 - a0) * (tau**3 / (6 * h))[:, None]
        return pos, vel, acc


@dataclass(frozen=True)
class HermiteSimpson:
    """Hermite–Simpson collocation, separated form (fourth order in q)."""

    name: str = "hermite_simpson"

    def point_times(self, nodes: np.ndarray) -> np.ndarray:
        nodes = np.asarray(nodes, float)
        out = np.empty(2 * len(nodes) - 1)
        out[0::2] = nodes
        out[1::2] = 0.5 * (nodes[:-1] + nodes[1:])
        return out

    def node_index(self, n_nodes: int) -> np.ndarray:
        return np.arange(0, 2 * n_nodes - 1, 2)

    def defects(self, h, q, v, a):
        q0, qm, q1 = q[:, 0:-2:2], q[:, 1::2], q[:, 2::2]
        v0, vm, v1 = v[:, 0:-2:2], v[:, 1::2], v[:, 2::2]
        a0, am, a1 = a[:, 0:-2:2], a[:, 1::2], a[:, 2::2]
        hh = ca.repmat(h, q.shape[0], 1)
        return [
            # Simpson on q̇ = v and v̇ = a over each interval
            q1 - q0 - hh / 6 * (v0 + 4 * vm + v1),
            v1 - v0 - hh / 6 * (a0 + 4 * am + a1),
            # the midpoint values of the Hermite interpolants (separated form)
            qm - (q0 + q1) / 2 - hh / 8 * (v0 - v1),
            vm - (v0 + v1) / 2 - hh / 8 * (a0 - a1),
        ]

    def interpolate(self, nodes, q, v, a, t):
        """q and v: cubic Hermite on each interval (q from q, v at its ends; v from v, a); a: quadratic
        through the interval's three points. Arrays (len(t), 3 + n)."""
        k, tau, h = _locate(nodes, t)
        i0, im, i1 = 2 * k, 2 * k + 1, 2 * k + 2
        s = (tau / h)[:, None]
        hc = h[:, None]
        a0, am, a1 = a[i0], a[im], a[i1]
        # Lagrange quadratic through s = 0, 1/2, 1
        acc = a0 * (2 * s - 1) * (s - 1) + am * 4 * s * (1 - s) + a1 * s * (2 * s - 1)
        h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
        pos = h00 * q[i0] + h10 * hc * v[i0] + h01 * q[i1] + h11 * hc * v[i1]
        vel = h00 * v[i0] + h10 * hc * a[i0] + h01 * v[i1] + h11 * hc * a[i1]
        return pos, vel, acc


def _locate(nodes, t):
    """Interval index k, time into the interval and interval length for each t."""
    nodes = np.asarray(nodes, float)
    t = np.clip(np.asarray(t, float), nodes[0], nodes[-1])
    k = np.clip(np.searchsorted(nodes, t, side="right") - 1, 0, len(nodes) - 2)
    return k, t - nodes[k], nodes[k + 1] - nodes[k]


TRANSCRIPTIONS = {"hermite_simpson": HermiteSimpson(), "trapezoidal": Trapezoidal()}


def transcription(name: str):
    """The transcription called ``name`` (``hermite_simpson`` or ``trapezoidal``)."""
    try:
        return TRANSCRIPTIONS[name]
    except KeyError:
        raise ValueError(f"unknown transcription {name!r}; choose from {sorted(TRANSCRIPTIONS)}") from None

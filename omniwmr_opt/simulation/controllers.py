"""The controllers a cell would run, each a function of the measured state at one control tick.

Every controller returns the 3 + n generalized forces it asks for (n the arm's joints) (x, y rows in world axes, then yaw and the
arm joints); the actuators (:mod:`.run`) saturate them. The reference (q_r, q̇_r, q̈_r) is the plan's
motion on the control grid, e = q_r − q.

``fixed-base``
    Arm: independent joint PD + gravity compensation from a *fixed-base* model of the arm (the arm on a
    still, level base: what a stock arm controller knows). Platform: its own PD + the feedforward of the
    *bare* platform's inverse dynamics along the plan (a stock base controller knows its own mass, not
    the arm's). Neither knows the coupling.
``feedforward``
    The same PDs, the feedforward replaced by the plan's coupled inverse dynamics: the plan's
    ``tau1..taun`` (which contain gravity) and ``Fx, Fy, Mz``, interpolated to the tick.
``computed-torque``
    Q = M(q)(q̈_r + K_d ė + K_p e) + h(q, q̇) on the full coupled model, all 3 + n coordinates: one inverse
    dynamics call (the tool's RNEA) at the measured state with the commanded acceleration.

Gains follow the rule in ``defaults.yaml`` (bandwidth ω_j, damping ζ): PD gains ω_j² m_j and
2ζω_j m_j with m_j = 1/(M⁻¹)_jj at the plan's first sample, computed-torque gains ω_j² and 2ζω_j.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..dynamics import bare_platform, dynamics_functions, n_dof
from ..dynamics.rigid_body import ARM, generalized_forces
from ..errors import ProblemError
from ..model import RobotModel
from ..paths.splines import cubic_spline

CONTROLLERS = ("fixed-base", "feedforward", "computed-torque")


class FastFunction:
    """A CasADi function evaluated on preallocated numpy buffers (a few µs a call instead of ~50 µs)."""

    def __init__(self, f: ca.Function):
        self.f = f
        self.inputs = [np.zeros(f.size1_in(i)) for i in range(f.n_in())]
        self.outputs = [np.zeros(f.size1_out(i)) for i in range(f.n_out())]
        self._buf, self._eval = f.buffer()
        for i, a in enumerate(self.inputs):
            self._buf.set_arg(i, memoryview(a))
        for i, a in enumerate(self.outputs):
            self._buf.set_res(i, memoryview(a))

    def __call__(self, *args) -> np.ndarray:
        for dst, src in zip(self.inputs, args):
            dst[:] = src
        self._eval()
        return self.outputs[0]


def _world_rows(yaw, planar) -> np.ndarray:
    """Planar wrenches (N, 3) in the platform frame as generalized forces of world x, y and yaw."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.column_stack([c * planar[:, 0] - s * planar[:, 1], s * planar[:, 0] + c * planar[:, 1], planar[:, 2]])



def gravity_function(model: RobotModel) -> ca.Function:
    """q_arm (n) -> the arm's gravity torques on a still, level base (the fixed-base model)."""
    n = model.arm.n_joints
    q_arm = ca.SX.sym("q_arm", n)
    zero = ca.SX.zeros(n_dof(model))
    q = ca.vertcat(ca.SX.zeros(3), q_arm)
    # on a level base the arm's gravity torques depend neither on the base pose nor on the mount offset
    g = generalized_forces(model, q, zero, zero, ca.DM.zeros(2))[ARM]
    return ca.Function("fixed_base_gravity", [q_arm], [g], ["q_arm"], ["tau"])


def inverse_dynamics_function(model: RobotModel) -> ca.Function:
    """(q, qd, qdd, mount) -> the 3 + n generalized forces of the coupled model (world x, y rows)."""
    return dynamics_functions(model).generalized_forces


@dataclass(frozen=True, eq=False)
class Gains:
    """Diagonal gains of the 3 + n coordinates: ``kp``, ``kd`` (PD: N/m, N·m/rad, ...; computed torque: 1/s², 1/s)."""

    kp: np.ndarray
    kd: np.ndarray


def gains(controller: str, model: RobotModel, q0, mount, bandwidths, zeta: float) -> Gains:
    """The gains rule of ``defaults.yaml`` at the plan's first sample ``q0``."""
    w = np.asarray(bandwidths, float)
    if controller == "computed-torque":
        return Gains(w**2, 2 * zeta * w)
    return _pd_gains(model, q0, mount, w, zeta)


def effective_inertias(model: RobotModel, q0, mount) -> np.ndarray:
    """1 / (M⁻¹)_jj at ``q0``: the inertia coordinate j has to move with every other coordinate free."""
    mass = np.asarray(dynamics_functions(model).mass_matrix(q0, mount))
    return 1.0 / np.diag(np.linalg.inv(mass))


def _pd_gains(model: RobotModel, q0, mount, w, zeta) -> Gains:
    # not M_jj (the inertia with the other joints locked): the wrist and shoulder are 7-8x lighter with the
    # others free, and a PD scaled on M_jj makes T M⁻¹ K_d exceed 2 on the case 2 baseline at 1 kHz (unstable)
    m_eff = effective_inertias(model, q0, mount)
    return Gains(w**2 * m_eff, 2 * zeta * w * m_eff)


class Controller:
    """One controller on one reference. ``__call__(k, q, qd)`` -> desired generalized forces (3 + n,) at tick k."""

    def __init__(self, kind: str, model: RobotModel, mount, t, q_ref, qd_ref, qdd_ref, gains_: Gains,
                 plan_t=None, plan_tau=None, plan_wrench=None):
        if kind not in CONTROLLERS:
            raise ProblemError(f"unknown controller {kind!r}; choose from {', '.join(CONTROLLERS)}")
        self.kind, self.gains = kind, gains_
        self.q_ref, self.qd_ref, self.qdd_ref = q_ref, qd_ref, qdd_ref
        self.mount = np.asarray(mount, float)
        self.feedforward = np.zeros_like(q_ref)
        if kind == "fixed-base":
            self._gravity = FastFunction(gravity_function(model))
            bare = bare_platform(model, q_ref, qd_ref, qdd_ref)["planar_wrench"]
            self.feedforward[:, :3] = _world_rows(q_ref[:, 2], bare)
        elif kind == "feedforward":
            if plan_tau is None or plan_wrench is None:
                raise ProblemError("the feedforward controller needs the plan's torques (tau1..taun, Fx, Fy, Mz): "
                                   "the plan file has none (compute them with `omniwmr-opt torques`)")
            tau = cubic_spline(plan_t, plan_tau, axis=0)(t)
            wrench = cubic_spline(plan_t, plan_wrench, axis=0)(t)
            self.feedforward[:, :3] = _world_rows(q_ref[:, 2], wrench)
            self.feedforward[:, 3:] = tau
        else:
            self._inverse = FastFunction(inverse_dynamics_function(model))

    def __call__(self, k: int, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        e = self.q_ref[k] - q
        ed = self.qd_ref[k] - qd
        if self.kind == "computed-torque":
            return self._inverse(q, qd, self.qdd_ref[k] + self.gains.kd * ed + self.gains.kp * e, self.mount).copy()
        out = self.gains.kp * e + self.gains.kd * ed + self.feedforward[k]
        if self.kind == "fixed-base":
            out[3:] += self._gravity(q[3:])
        return out

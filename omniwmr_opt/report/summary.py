"""Plan metrics: torque peaks per actuator, RMS, energy, seam error, normal loads, limit violations.

All numbers in SI; ``*_normalized`` is |τ| / τ_limit. Energy is the absolute mechanical work
∫ Σ |τ·ω| dt (J), the usual proxy for what the drives must deliver (no regeneration).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..plan import WHEELS, Plan
from ..problem import Limits, Problem

JOINTS = ("q1", "q2", "q3", "q4", "q5")


def _trapz(y: np.ndarray, t: np.ndarray) -> float:
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t)))


def _rms(y: np.ndarray, t: np.ndarray) -> float:
    return float(np.sqrt(_trapz(y**2, t) / max(t[-1] - t[0], 1e-12)))


@dataclass(frozen=True)
class Violation:
    """One limit exceeded: which limit, where, the worst value, the limit, when (s)."""

    limit: str
    where: str
    value: float
    bound: float
    time: float
    unit: str

    def describe(self) -> str:
        return (f"{self.limit} {self.where}: {self.value:.4g} {self.unit} vs limit {self.bound:.4g} {self.unit} "
                f"at t = {self.time:.2f} s")


def _worst(limit, names, values, bounds, t, unit, upper=True) -> list[Violation]:
    """Violations of values (N, k) against bounds (k,): upper bounds (|v| <= b) or lower (v >= b)."""
    out = []
    bounds = np.broadcast_to(np.asarray(bounds, float), (values.shape[1],))
    excess = (np.abs(values) - bounds) if upper else (bounds - values)
    for j, name in enumerate(names):
        k = int(np.argmax(excess[:, j]))
        if excess[k, j] > 1e-9 * max(1.0, abs(bounds[j])):
            out.append(Violation(limit, name, float(values[k, j]), float(bounds[j]), float(t[k]), unit))
    return out


def limit_violations(plan: Plan, limits: Limits) -> list[Violation]:
    """Every limit the plan exceeds, with its worst value and time."""
    t = plan.t
    q_arm = plan.q[:, 3:]
    v = []
    lo, hi = limits.joint_position[:, 0], limits.joint_position[:, 1]
    for j, name in enumerate(JOINTS):
        k_hi, k_lo = int(np.argmax(q_arm[:, j] - hi[j])), int(np.argmax(lo[j] - q_arm[:, j]))
        if q_arm[k_hi, j] > hi[j] + 1e-9:
            v.append(Violation("joint position", name, np.rad2deg(q_arm[k_hi, j]), np.rad2deg(hi[j]), t[k_hi], "deg"))
        if q_arm[k_lo, j] < lo[j] - 1e-9:
            v.append(Violation("joint position", name, np.rad2deg(q_arm[k_lo, j]), np.rad2deg(lo[j]), t[k_lo], "deg"))
    v += _worst("joint speed", JOINTS, plan.qd[:, 3:], limits.joint_speed, t, "rad/s")
    v += _worst("joint torque", JOINTS, plan.tau_arm, limits.joint_torque, t, "N·m")
    v += _worst("wheel speed", WHEELS, plan.omega_wheel, limits.wheel_speed, t, "rad/s")
    v += _worst("wheel torque", WHEELS, plan.tau_wheel, limits.wheel_torque, t, "N·m")
    v += _worst("normal load", WHEELS, plan.normal_loads, limits.min_normal_load, t, "N", upper=False)
    if "reach_margin" in plan.extras:
        v += _worst("reach margin", ("wrist",), plan.extras["reach_margin"][:, None], limits.reach_margin,
                    t, "m", upper=False)
    if "keepout_clearance" in plan.extras:
        v += _worst("keep-out clearance", ("platform",), plan.extras["keepout_clearance"][:, None],
                    limits.keepout_clearance, t, "m", upper=False)
    return v


def plan_summary(plan: Plan, problem: Problem, planner: str, info: dict | None = None) -> dict:
    """Metrics of a plan as a JSON-ready dict (see module doc)."""
    t, lim = plan.t, problem.limits
    joints = {}
    for j, name in enumerate(JOINTS):
        tau = plan.tau_arm[:, j]
        joints[name] = {
            "peak_torque_Nm": float(np.abs(tau).max()),
            "peak_torque_normalized": float(np.abs(tau).max() / lim.joint_torque[j]),
            "rms_torque_Nm": _rms(tau, t),
            "peak_speed_rad_s": float(np.abs(plan.qd[:, 3 + j]).max()),
            "torque_limit_Nm": float(lim.joint_torque[j]),
        }
    wheels = {}
    for w, name in enumerate(WHEELS):
        tau = plan.tau_wheel[:, w]
        wheels[name] = {
            "peak_torque_Nm": float(np.abs(tau).max()),
            "peak_torque_normalized": float(np.abs(tau).max() / lim.wheel_torque),
            "rms_torque_Nm": _rms(tau, t),
            "peak_speed_rad_s": float(np.abs(plan.omega_wheel[:, w]).max()),
            "min_normal_load_N": float(plan.normal_loads[:, w].min()),
        }
    loads = plan.normal_loads
    k_min = np.unravel_index(np.argmin(loads), loads.shape)
    ex = plan.extras
    summary = {
        "problem": problem.name,
        "planner": planner,
        "duration_s": plan.duration,
        "samples": len(t),
        "mount_offset_m": [float(m) for m in plan.mount_offset],
        "joints": joints,
        "wheels": wheels,
        "peak_joint_torque_normalized": max(j["peak_torque_normalized"] for j in joints.values()),
        "peak_wheel_torque_normalized": max(w["peak_torque_normalized"] for w in wheels.values()),
        "energy_J": {
            "joints": _trapz(np.abs(plan.tau_arm * plan.qd[:, 3:]).sum(1), t),
            "wheels": _trapz(np.abs(plan.tau_wheel * plan.omega_wheel).sum(1), t),
        },
        "min_normal_load": {"N": float(loads[k_min]), "wheel": WHEELS[k_min[1]], "time_s": float(t[k_min[0]])},
    }
    if "seam_error" in ex:
        summary["seam_error_m"] = {"max": float(ex["seam_error"].max()), "rms": _rms(ex["seam_error"], t)}
        summary["tracking_error_m"] = {"max": float(ex["tracking_error"].max())}
        work_err = np.abs(ex["work_angle_deg"] - np.rad2deg(problem.torch.work_angle))
        travel_err = np.abs(ex["travel_angle_deg"] - np.rad2deg(problem.torch.travel_angle))
        summary["torch_angle_error_deg"] = {"work": float(work_err.max()), "travel": float(travel_err.max())}
        summary["min_reach_margin_m"] = float(ex["reach_margin"].min())
        summary["min_keepout_clearance_m"] = float(ex["keepout_clearance"].min())
    violations = limit_violations(plan, lim)
    summary["limit_violations"] = [vars(v) | {"text": v.describe()} for v in violations]
    summary.update(info or {})
    return summary

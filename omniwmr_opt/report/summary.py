"""Plan metrics: torque peaks per actuator, RMS, energy, seam error, normal loads, limit violations.

All numbers in SI; ``*_normalized`` is |τ| / τ_limit. Energy is the absolute mechanical work
∫ Σ |τ·ω| dt (J), the usual proxy for what the drives must deliver (no regeneration).
"""

from __future__ import annotations

import numpy as np

from ..plan import WHEELS, Plan
from ..planners.evaluation import JOINTS, Violation, limit_violations, worst_violations  # noqa: F401 (the API)
from ..problem import Problem

def time_integral(y: np.ndarray, t: np.ndarray) -> float:
    """∫ y dt over the samples ``t`` (trapezoids)."""
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t)))


def time_rms(y: np.ndarray, t: np.ndarray) -> float:
    """The root mean square of y over the time span of ``t`` (trapezoids)."""
    return float(np.sqrt(time_integral(y**2, t) / max(t[-1] - t[0], 1e-12)))


def plan_summary(plan: Plan, problem: Problem, planner: str, info: dict | None = None) -> dict:
    """Metrics of a plan as a JSON-ready dict (see module doc); one ``joints`` entry per joint of the plan's
    arm (``q1..qn``, the problem's limits of n joints)."""
    t, lim = plan.t, problem.limits
    joints = {}
    for j, name in enumerate(plan.joint_names):
        tau = plan.tau_arm[:, j]
        joints[name] = {
            "peak_torque_Nm": float(np.abs(tau).max()),
            "peak_torque_normalized": float(np.abs(tau).max() / lim.joint_torque[j]),
            "rms_torque_Nm": time_rms(tau, t),
            "peak_speed_rad_s": float(np.abs(plan.qd[:, 3 + j]).max()),
            "torque_limit_Nm": float(lim.joint_torque[j]),
        }
    wheels = {}
    for w, name in enumerate(WHEELS):
        tau = plan.tau_wheel[:, w]
        wheels[name] = {
            "peak_torque_Nm": float(np.abs(tau).max()),
            "peak_torque_normalized": float(np.abs(tau).max() / lim.wheel_torque),
            "rms_torque_Nm": time_rms(tau, t),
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
            "joints": time_integral(np.abs(plan.tau_arm * plan.qd[:, 3:]).sum(1), t),
            "wheels": time_integral(np.abs(plan.tau_wheel * plan.omega_wheel).sum(1), t),
        },
        "min_normal_load": {"N": float(loads[k_min]), "wheel": WHEELS[k_min[1]], "time_s": float(t[k_min[0]])},
    }
    if "seam_error" in ex:
        summary["seam_error_m"] = {"max": float(ex["seam_error"].max()), "rms": time_rms(ex["seam_error"], t)}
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

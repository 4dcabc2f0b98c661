"""Evaluate a planned motion against its problem: dynamics plus the seam/torch/reach/keep-out columns.

Shared by every planner so that baseline and optimized plans are judged by the same code.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..dynamics import evaluate_coupled, reach_margin, tool_poses, world_to_mount, wrist_reach
from ..dynamics.kinematics import torch_pitch
from ..paths import seam_distance, torch_angles
from ..paths.keepout import keepout_clearance
from ..model import UrdfArm
from ..plan import SAMPLED, STAGES, WHEELS, PhasedPlan, PhaseSpan, Plan, joint_names, plan_from_motion
from ..problem import Limits, Problem

JOINTS = joint_names(5)  # the SCORBOT's; a plan's own: plan.joint_names


def static_joint_share(problem: Problem, q, mount) -> np.ndarray:
    """(N,) the largest |joint torque| holding postures ``q`` (N, 3 + n) at rest (gravity alone) as a share of
    its limit, the arm bolted at ``mount`` (2, m, platform frame): the screen's static cost."""
    q = np.asarray(q, float)
    zero = np.zeros_like(q)
    tau = evaluate_coupled(problem.model, q, zero, zero, mount)["tau_arm"]
    return np.max(np.abs(tau) / problem.limits.joint_torque, axis=1)


def reach_column(model, q, mount, tip, axis) -> np.ndarray:
    """The ``reach_margin`` column: the DH arm's wrist centre inside its annulus (m, :func:`wrist_reach`); a
    URDF arm's reach measure (m/rad, :func:`~omniwmr_opt.dynamics.reach_margin`: the smallest singular value
    of its tip Jacobian), which the problem's ``limits.reach_margin`` bounds in the same unit."""
    if isinstance(model.arm, UrdfArm):
        return reach_margin(model, np.asarray(q, float)[:, 3:])
    return wrist_reach(model, world_to_mount(model, q[:, :3], mount, tip), torch_pitch(axis))


def evaluate_motion(problem: Problem, t, q, qd, qdd, mount_offset, extras: dict | None = None) -> Plan:
    """A :class:`Plan` with the plan-table columns and these extras (SI):

    ``seam_error`` (m, torch tip to the nearest seam point), ``tracking_error`` (m, to the point the
    time law schedules), ``work_angle_deg`` / ``travel_angle_deg`` (achieved), ``reach_margin`` (m, wrist
    centre inside the arm's annulus; a URDF arm: its reach measure, m/rad, :func:`reach_column`),
    ``keepout_clearance`` (m, platform footprint to the workpiece).
    """
    model = problem.model
    mount = np.asarray(mount_offset, float)
    tip, axis = tool_poses(model, q, mount)
    s, _, _ = problem.seam_law.sample(t)
    tangent = problem.seam.tangent(s)
    work, travel = torch_angles(axis, tangent, problem.surface_normal)
    wp = problem.workpiece
    columns = {
        "seam_error": seam_distance(tip, problem.seam),
        "tracking_error": np.linalg.norm(tip - problem.seam.point(s), axis=1),
        "work_angle_deg": np.rad2deg(work),
        "travel_angle_deg": np.rad2deg(travel),
        "reach_margin": reach_column(model, q, mount, tip, axis),
        "keepout_clearance": keepout_clearance(q[:, :3], model.platform.footprint, wp.x, wp.y),
    }
    columns.update(extras or {})
    return plan_from_motion(model, t, q, qd, qdd, mount, extras=columns)


def evaluate_transit_motion(problem: Problem, t, q, qd, qdd, mount_offset) -> Plan:
    """A :class:`Plan` of a torch-off move with the columns of :func:`evaluate_motion`: the seam and torch
    angle columns are NaN (no seam is welded), reach margin and keep-out clearance as there."""
    model = problem.model
    mount = np.asarray(mount_offset, float)
    tip, axis = tool_poses(model, q, mount)
    wp = problem.workpiece
    off = np.full(len(np.atleast_1d(t)), np.nan)
    columns = {
        "seam_error": off, "tracking_error": off.copy(), "work_angle_deg": off.copy(), "travel_angle_deg": off.copy(),
        "reach_margin": reach_column(model, q, mount, tip, axis),
        "keepout_clearance": keepout_clearance(q[:, :3], model.platform.footprint, wp.x, wp.y),
    }
    return plan_from_motion(model, t, q, qd, qdd, mount, extras=columns)


def join_phases(pieces: list[tuple[PhaseSpan, Plan]], workpiece_height: float) -> PhasedPlan:
    """One :class:`PhasedPlan` from consecutive phases, each (span, plan sampled over span.t0..t1 in job
    time). A sample on a boundary is kept once, in the later phase. Extras every piece has are kept;
    ``phase``, ``stage`` and ``torch_height`` (m above ``workpiece_height``) are added."""
    keep = []
    for k, (_, plan) in enumerate(pieces):
        mask = np.ones(len(plan.t), bool)
        if k + 1 < len(pieces):
            mask &= plan.t < pieces[k + 1][0].t0 - 1e-9
        keep.append(mask)
    common = set.intersection(*(set(p.extras) for _, p in pieces))
    joined = {f: np.concatenate([getattr(p, f)[m] for (_, p), m in zip(pieces, keep)]) for f in SAMPLED}
    extras = {k: np.concatenate([p.extras[k][m] for (_, p), m in zip(pieces, keep)])
              for k in pieces[0][1].extras if k in common}
    extras["phase"] = np.concatenate([np.full(m.sum(), s.label) for (s, _), m in zip(pieces, keep)])
    extras["stage"] = np.concatenate([np.full(m.sum(), float(STAGES.index(s.stage))) for (s, _), m in zip(pieces, keep)])
    extras["torch_height"] = joined["ee"][:, 2] - workpiece_height
    plan = Plan(**joined, mount_offset=pieces[0][1].mount_offset, extras=extras)
    return PhasedPlan(plan, tuple(s for s, _ in pieces))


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


def worst_violations(limit, names, values, bounds, t, unit, upper=True) -> list[Violation]:
    """Violations of values (N, k) against bounds (k,): upper bounds (|v| <= b) or lower (v >= b); ``unit``
    one for all columns or one per column."""
    out = []
    bounds = np.broadcast_to(np.asarray(bounds, float), (values.shape[1],))
    units = (unit,) * len(names) if isinstance(unit, str) else tuple(unit)
    excess = (np.abs(values) - bounds) if upper else (bounds - values)
    for j, name in enumerate(names):
        k = int(np.argmax(excess[:, j]))
        if excess[k, j] > 1e-9 * max(1.0, abs(bounds[j])):
            out.append(Violation(limit, name, float(values[k, j]), float(bounds[j]), float(t[k]), units[j]))
    return out


def joint_units(kinds, n: int, power: int) -> tuple[str, ...]:
    """Units (n,) of the arm joints' SI ``power``-th time derivative (0: position, 1: speed; -1: effort):
    rad / rad/s / N·m for a revolute or continuous joint, m / m/s / N for a prismatic one; ``kinds`` the
    arm's joint kinds (() or None: all revolute)."""
    kinds = tuple(kinds or ()) or ("revolute",) * n
    rotary, linear = {0: ("rad", "m"), 1: ("rad/s", "m/s"), 2: ("rad/s^2", "m/s^2"), -1: ("N·m", "N")}[power]
    return tuple(linear if k == "prismatic" else rotary for k in kinds)


def limit_violations(plan: Plan, limits: Limits) -> list[Violation]:
    """Every limit the plan exceeds, with its worst value and time; the joints named by the plan's own
    ``q1..qn`` (the limits must be of n joints)."""
    t = plan.t
    q_arm = plan.q[:, 3:]
    joints = plan.joint_names
    v = []
    kinds = limits.joint_kinds
    lo, hi = limits.joint_position[:, 0], limits.joint_position[:, 1]
    for j, (name, si) in enumerate(zip(joints, joint_units(kinds, len(joints), 0))):
        # an angle shown in degrees, a prismatic joint's position in m
        shown, unit = (float, "m") if si == "m" else (np.rad2deg, "deg")
        k_hi, k_lo = int(np.argmax(q_arm[:, j] - hi[j])), int(np.argmax(lo[j] - q_arm[:, j]))
        if q_arm[k_hi, j] > hi[j] + 1e-9:
            v.append(Violation("joint position", name, shown(q_arm[k_hi, j]), shown(hi[j]), t[k_hi], unit))
        if q_arm[k_lo, j] < lo[j] - 1e-9:
            v.append(Violation("joint position", name, shown(q_arm[k_lo, j]), shown(lo[j]), t[k_lo], unit))
    v += worst_violations("joint speed", joints, plan.qd[:, 3:], limits.joint_speed, t, joint_units(kinds, len(joints), 1))
    v += worst_violations("joint torque", joints, plan.tau_arm, limits.joint_torque, t, joint_units(kinds, len(joints), -1))
    v += worst_violations("wheel speed", WHEELS, plan.omega_wheel, limits.wheel_speed, t, "rad/s")
    v += worst_violations("wheel torque", WHEELS, plan.tau_wheel, limits.wheel_torque, t, "N·m")
    v += worst_violations("normal load", WHEELS, plan.normal_loads, limits.min_normal_load, t, "N", upper=False)
    if "reach_margin" in plan.extras:
        v += worst_violations("reach margin", ("wrist",), plan.extras["reach_margin"][:, None], limits.reach_margin,
                    t, "m", upper=False)
    if "keepout_clearance" in plan.extras:
        v += worst_violations("keep-out clearance", ("platform",), plan.extras["keepout_clearance"][:, None],
                    limits.keepout_clearance, t, "m", upper=False)
    return v

"""Evaluate a planned motion against its problem: dynamics plus the seam/torch/reach/keep-out columns.

Shared by every planner so that baseline and optimized plans are judged by the same code.
"""

from __future__ import annotations

import numpy as np

from ..dynamics import tool_poses, world_to_mount, wrist_reach
from ..dynamics.kinematics import torch_pitch
from ..paths import seam_distance, torch_angles
from ..paths.keepout import keepout_clearance
from ..plan import SAMPLED, STAGES, JobPlan, PhaseSpan, Plan, plan_from_motion
from ..problem import Problem


def evaluate_motion(problem: Problem, t, q, qd, qdd, mount_offset, extras: dict | None = None) -> Plan:
    """A :class:`Plan` with the plan-table columns and these extras (SI):

    ``seam_error`` (m, torch tip to the nearest seam point), ``tracking_error`` (m, to the point the
    time law schedules), ``work_angle_deg`` / ``travel_angle_deg`` (achieved), ``reach_margin`` (m, wrist
    centre inside the arm's annulus), ``keepout_clearance`` (m, platform footprint to the workpiece).
    """
    model = problem.model
    mount = np.asarray(mount_offset, float)
    tip, axis = tool_poses(model, q, mount)
    s, _, _ = problem.seam_law.sample(t)
    tangent = problem.seam.tangent(s)
    work, travel = torch_angles(axis, tangent, problem.surface_normal)
    tip_m = world_to_mount(model, q[:, :3], mount, tip)
    wp = problem.workpiece
    columns = {
        "seam_error": seam_distance(tip, problem.seam),
        "tracking_error": np.linalg.norm(tip - problem.seam.point(s), axis=1),
        "work_angle_deg": np.rad2deg(work),
        "travel_angle_deg": np.rad2deg(travel),
        "reach_margin": wrist_reach(model, tip_m, torch_pitch(axis)),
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
        "reach_margin": wrist_reach(model, world_to_mount(model, q[:, :3], mount, tip), torch_pitch(axis)),
        "keepout_clearance": keepout_clearance(q[:, :3], model.platform.footprint, wp.x, wp.y),
    }
    return plan_from_motion(model, t, q, qd, qdd, mount, extras=columns)


def join_phases(pieces: list[tuple[PhaseSpan, Plan]], workpiece_height: float) -> JobPlan:
    """One :class:`JobPlan` from consecutive phases, each (span, plan sampled over span.t0..t1 in job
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
    return JobPlan(plan, tuple(s for s, _ in pieces))

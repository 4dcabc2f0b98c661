"""Evaluate a planned motion against its problem: dynamics plus the seam/torch/reach/keep-out columns.

Shared by every planner so that baseline and optimized plans are judged by the same code.
"""

from __future__ import annotations

import numpy as np

from ..dynamics import tool_poses, world_to_mount, wrist_reach
from ..dynamics.kinematics import torch_pitch
from ..paths import seam_distance, torch_angles
from ..paths.keepout import keepout_clearance
from ..plan import Plan, plan_from_motion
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

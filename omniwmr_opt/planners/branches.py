"""An arm's IK branches as starts of their own (an arm from its URDF, ``solver.branches`` > 1).

At the first knot of an automatic placement, the torch target has several IK solutions (shoulder left /
right, elbow up / down, wrist flip; a 7-axis arm's self-motion besides). Each distinct one, continued knot
by knot along the seam (every posture from the one before) and splined as the baseline does, is a start
that can end in a separate optimum. The screen's static peak does not rank them, so the ones asked for
are all solved (docs/decisions/0026-urdf-arm-placement.md). Frames: world (targets), mount M (the IK).
"""

from __future__ import annotations

import numpy as np

from ..dynamics.kinematics import world_to_mount, world_to_mount_directions, wrapped_angle
from ..dynamics.numerical_ik import ik_seeds, refine_torch_ik, task_pose, torch_ik
from ..plan import Plan
from ..problem import Problem
from .baseline import knot_plan, knot_times, seam_targets
from .evaluation import static_joint_share

BRANCH_SEEDS = 256  # cold LM starts at the first knot: every branch of a 6- or 7-axis arm is hit many times
DISTINCT = 0.3  # rad (joint space, wrapped, the last joint's free roll left out): farther apart is another branch
REACHED = 1e-9  # m and unit-vector components: a target the IK reached


def ik_branches(problem: Problem, pose, mount, tip, axis) -> np.ndarray:
    """The distinct IK postures (B, n) rad (m if prismatic) that put the torch tip on ``tip`` (3, m, world)
    with its axis on ``axis`` (3, world), the platform at ``pose`` (x, y, yaw) and the arm bolted at
    ``mount`` (2, m, platform frame), within the joint limits; the one nearest the default reference first."""
    model = problem.model
    tip_m = world_to_mount(model, np.asarray(pose, float)[None], mount, np.asarray(tip, float)[None])
    axis_m = world_to_mount_directions(np.asarray(pose, float)[None], np.asarray(axis, float)[None])
    seeds = ik_seeds(model, torch_ik(model, tip_m, axis_m).q[0], BRANCH_SEEDS)
    sol = refine_torch_ik(model, np.repeat(tip_m, BRANCH_SEEDS, 0), np.repeat(axis_m, BRANCH_SEEDS, 0), seeds,
                          null_gain=0.0)
    good = sol.q[(sol.tip_error < REACHED) & (sol.axis_error < REACHED)]
    found: list[int] = []
    for i in range(len(good)):
        if all(other_branch(good[i], good[j]) for j in found):
            found.append(i)
    return good[found]


def continued_postures(problem: Problem, poses, mount, tips, axes, q0) -> np.ndarray | None:
    """Knot postures (K, n) from ``q0`` at the first of the targets (tips, axes (K, 3) world; platform
    ``poses`` (K, 3)), each solved from the one before; None where the IK loses a target or the reach measure
    falls below ``limits.reach_margin`` (m/rad)."""
    model = problem.model
    tip_m = world_to_mount(model, poses, mount, tips)
    axis_m = world_to_mount_directions(poses, axes)
    q = [np.asarray(q0, float)]
    for k in range(1, len(tips)):
        sol = refine_torch_ik(model, tip_m[k:k + 1], axis_m[k:k + 1], q[-1][None], null_gain=0.0)
        if sol.tip_error[0] > REACHED or sol.axis_error[0] > REACHED:
            return None
        q.append(sol.q[0])
    q = np.array(q)
    return q if np.all(task_pose(model, q)[2] >= problem.limits.reach_margin) else None


def other_branch(q: np.ndarray, own: np.ndarray) -> bool:
    """Whether posture ``q`` (n,) is on another branch than ``own`` (n,): farther than :data:`DISTINCT` (rad,
    wrapped, the last joint's free roll left out)."""
    return bool(np.linalg.norm(wrapped_angle(np.asarray(q)[:-1] - np.asarray(own)[:-1])) > DISTINCT)


def branch_plans(problem: Problem, count: int, own: np.ndarray) -> list[tuple[np.ndarray, Plan, float]]:
    """Up to ``count`` other branches than ``own`` (n,), the posture a start of ``problem`` (with its platform
    path) has at the first knot: per branch its first-knot posture (n,), its plan (the baseline's splines
    through its continued knot postures) and its static peak (the largest gravity joint torque at the
    knots, share of the limit)."""
    knots = knot_times(problem)
    tips, axes, _ = seam_targets(problem, knots)
    poses, _, _ = problem.platform.pose(knots)
    mount = problem.mount_offset
    found = [q for q in ik_branches(problem, poses[0], mount, tips[0], axes[0]) if other_branch(q, own)]
    out = []
    for q0 in found:
        if len(out) >= count:
            break
        q_knots = continued_postures(problem, poses, mount, tips, axes, q0)
        if q_knots is None:
            continue
        peak = float(static_joint_share(problem, np.column_stack([poses, q_knots]), mount).max())
        out.append((q0, knot_plan(problem, knots, q_knots), peak))
    return out


__all__ = ["BRANCH_SEEDS", "DISTINCT", "branch_plans", "continued_postures", "ik_branches",
           "other_branch"]

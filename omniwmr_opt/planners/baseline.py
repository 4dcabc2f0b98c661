"""The paper's method: inverse kinematics at knots along the seam, a cubic spline per arm joint through
the IK values (its Eq. 8, piecewise), torques from the coupled dynamics.

The platform follows the problem's own path with its ruckig time law (exact derivatives). Between
knots the splined joints take the torch off the seam; the plan reports that *seam error* honestly on
an output grid ten times finer than the knots.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline

from ..dynamics import torch_pitch, world_ik
from ..errors import ReachError
from ..paths import torch_axis
from ..plan import Plan
from ..problem import Problem
from .evaluation import evaluate_motion

FINE_FACTOR = 10  # output/verification grid points per knot interval


def knot_times(problem: Problem) -> np.ndarray:
    """Uniform knots in time plus every segment boundary (the torch stops at each corner), s."""
    law = problem.seam_law
    uniform = np.linspace(0.0, law.duration, problem.baseline_knots)
    boundaries = np.append(law.segment_times, law.duration)
    t = np.union1d(uniform, boundaries)
    keep = np.concatenate([[True], np.diff(t) > 1e-6 * law.duration])
    t = t[keep]
    t[-1] = law.duration
    return t


def seam_targets(problem: Problem, t: np.ndarray):
    """Torch-tip targets (N, 3), requested torch axes (N, 3) and arclengths (N,) at times t."""
    s, _, _ = problem.seam_law.sample(t)
    tip = problem.seam.point(s)
    axis = torch_axis(problem.seam.tangent(s), problem.surface_normal, problem.torch.work_angle,
                      problem.torch.travel_angle)
    return tip, axis, s


def knot_ik(problem: Problem, t: np.ndarray) -> np.ndarray:
    """Arm joints (N, 5) at the knot times; a :class:`ReachError` names the seam point and distance."""
    tip, axis, s = seam_targets(problem, t)
    pose, _, _ = problem.platform.pose(t)
    try:
        q_arm = world_ik(problem.model, pose, problem.mount_offset, tip, torch_pitch(axis), problem.torch.roll,
                         problem.torch.elbow, margin=problem.limits.reach_margin, check_limits=False)
    except ReachError as exc:
        i = exc.index
        raise ReachError(f"{problem.source or problem.name}: seam point at s = {s[i]:.3f} m "
                         f"(t = {t[i]:.2f} s, world {np.round(tip[i], 3).tolist()} m) with the platform at "
                         f"{np.round(pose[i], 3).tolist()}: {str(exc).split(': ', 1)[1]}", i, exc.distance) from None
    # keep the base angle continuous in time (atan2 wraps at ±π)
    q_arm[:, 0] = np.unwrap(q_arm[:, 0])
    return q_arm


def output_grid(knots: np.ndarray, factor: int = FINE_FACTOR) -> np.ndarray:
    """A grid ``factor`` times finer than the knots, containing every knot."""
    parts = [np.linspace(a, b, factor, endpoint=False) for a, b in zip(knots[:-1], knots[1:])]
    return np.concatenate(parts + [knots[-1:]])


def baseline_plan(problem: Problem) -> Plan:
    """Plan ``problem`` the paper's way; the returned plan is sampled 10× finer than the knots."""
    knots = knot_times(problem)
    q_knots = knot_ik(problem, knots)
    # clamped: the arm starts and ends at rest, as the weld does
    spline = CubicSpline(knots, q_knots, axis=0, bc_type="clamped")
    t = output_grid(knots)
    pose, pose_d, pose_dd = problem.platform.pose(t)
    q = np.column_stack([pose, spline(t)])
    qd = np.column_stack([pose_d, spline(t, 1)])
    qdd = np.column_stack([pose_dd, spline(t, 2)])
    return evaluate_motion(problem, t, q, qd, qdd, problem.mount_offset, extras={"is_knot": np.isin(t, knots) * 1.0})

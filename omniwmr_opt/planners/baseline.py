"""The paper's method: inverse kinematics at knots along the seam, a cubic spline per arm joint through
the IK values (its Eq. 8, piecewise), torques from the coupled dynamics.

The platform follows the problem's own path with its ruckig time law (exact derivatives). Between
knots the splined joints take the torch off the seam; the plan reports that *seam error* honestly on
an output grid ten times finer than the knots.
"""

from __future__ import annotations

import numpy as np

from ..dynamics import reach_margin, torch_pitch, world_ik, world_torch_ik
from ..errors import ReachError
from ..model import UrdfArm
from ..paths import torch_axis
from ..paths.splines import cubic_spline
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


def torch_postures(problem: Problem, pose, tip, axis, mount=None, q_ref=None, margin: float | None = None,
                   check_limits: bool = False, continuous: bool = False) -> np.ndarray:
    """Arm joints (N, n) putting the torch tip on ``tip`` (N, 3, world, m) with its axis on ``axis`` (N, 3) from
    platform poses ``pose`` (N, 3), the arm at ``mount`` (m; default the problem's). The SCORBOT: its closed
    form (the axis's pitch, the problem's roll and elbow; ``margin`` its annulus reach margin, m;
    ``check_limits`` its joint limits). Any other arm: the numerical torch IK within its joint limits, the
    posture nearest ``q_ref`` ((n,) or (N, n); with ``continuous``, each target's nearest the one before,
    the first's nearest ``q_ref``: a seam's postures in time order), ``margin`` its reach measure (m/rad).
    A :class:`ReachError` names the first target out of reach (its ``index``)."""
    model = problem.model
    mount = problem.mount_offset if mount is None else np.asarray(mount, float)
    if not isinstance(model.arm, UrdfArm):
        return world_ik(model, pose, mount, tip, torch_pitch(axis), problem.torch.roll, problem.torch.elbow,
                        margin=margin, check_limits=check_limits)
    pose, tip = np.atleast_2d(pose), np.atleast_2d(tip)
    pose, axis = np.broadcast_to(pose, (len(tip), 3)), np.broadcast_to(np.atleast_2d(axis), (len(tip), 3))
    if continuous:
        q, previous = [], q_ref
        for k in range(len(tip)):
            try:
                previous = world_torch_ik(model, pose[k], mount, tip[k], axis[k], previous).q[0]
            except ReachError as exc:
                raise ReachError(str(exc).replace("target 0", f"target {k}"), k, exc.distance) from None
            q.append(previous)
        q = np.array(q)
    else:
        q = world_torch_ik(model, pose, mount, tip, axis, q_ref).q
    if margin:
        reach = reach_margin(model, q)
        short = np.flatnonzero(reach < margin)
        if short.size:
            i = int(short[0])
            raise ReachError(f"target {i}: the posture that reaches it has a reach measure {reach[i]:.4g} m/rad, below "
                             f"the reach margin {margin:g} m/rad (too near full stretch)", i, 0.0)
    return q


def knot_ik(problem: Problem, t: np.ndarray) -> np.ndarray:
    """Arm joints (N, n) at the knot times; a :class:`ReachError` names the seam point and distance."""
    tip, axis, s = seam_targets(problem, t)
    pose, _, _ = problem.platform.pose(t)
    try:
        q_arm = torch_postures(problem, pose, tip, axis, margin=problem.limits.reach_margin, continuous=True)
    except ReachError as exc:
        i = exc.index
        raise ReachError(f"{problem.source or problem.name}: seam point at s = {s[i]:.3f} m "
                         f"(t = {t[i]:.2f} s, world {np.round(tip[i], 3).tolist()} m) with the platform at "
                         f"{np.round(pose[i], 3).tolist()}: {str(exc).split(': ', 1)[1]}", i, exc.distance) from None
    # keep the base angle continuous in time (atan2 wraps at ±π)
    if not isinstance(problem.model.arm, UrdfArm):
        q_arm[:, 0] = np.unwrap(q_arm[:, 0])
    return q_arm


def output_grid(knots: np.ndarray, factor: int = FINE_FACTOR) -> np.ndarray:
    """A grid ``factor`` times finer than the knots, containing every knot."""
    parts = [np.linspace(a, b, factor, endpoint=False) for a, b in zip(knots[:-1], knots[1:])]
    return np.concatenate(parts + [knots[-1:]])


def baseline_plan(problem: Problem) -> Plan:
    """Plan ``problem`` the paper's way; the returned plan is sampled 10× finer than the knots."""
    knots = knot_times(problem)
    return knot_plan(problem, knots, knot_ik(problem, knots))


def knot_plan(problem: Problem, knots: np.ndarray, q_knots: np.ndarray) -> Plan:
    """The baseline's plan from arm postures ``q_knots`` (K, n) at the ``knots`` (K,) s: a clamped cubic
    spline per joint through them on the problem's platform path, sampled 10× finer than the knots."""
    # clamped: the arm starts and ends at rest, as the weld does
    spline = cubic_spline(knots, q_knots, axis=0, bc_type="clamped")
    t = output_grid(knots)
    pose, pose_d, pose_dd = problem.platform.pose(t)
    q = np.column_stack([pose, spline(t)])
    qd = np.column_stack([pose_d, spline(t, 1)])
    qdd = np.column_stack([pose_dd, spline(t, 2)])
    return evaluate_motion(problem, t, q, qd, qdd, problem.mount_offset, extras={"is_knot": np.isin(t, knots) * 1.0})

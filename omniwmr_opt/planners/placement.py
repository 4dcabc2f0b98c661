"""Automatic platform placement: where the platform stands and drives while the arm welds.

Stage one of two (stage two is the optimizer, a continuous refinement from here). For each side of the
workpiece the platform may stand beyond and each *heading* (which side of the platform faces the
work), the arm base follows the seam along that workpiece edge (its along-edge coordinate is the
torch's, so the arm mostly reaches straight ahead) at a standoff from the edge chosen by dynamic
programming over a grid of standoffs, knot by knot along the seam: a standoff costs the largest static
(gravity) joint torque of the IK posture there, as a share of its limit; changing the standoff between
knots costs a little; standoffs that leave the wrist out of reach or bring the footprint inside the
keep-out clearance are excluded. Peers place mobile-manipulator bases the same way (an
inverse-reachability graph searched by DP along the path, arXiv 2603.07003), with reachability where we
use torque.

Frames: world x-y (m); the standoff ``w`` is the arm base's coordinate along the edge's outward normal.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline, PchipInterpolator

from ..dynamics import evaluate_coupled, reach_margin, torch_pitch, world_to_mount, wrist_reach
from ..errors import ReachError
from ..model import UrdfArm
from ..dynamics.kinematics import arm_ik, joint_limit_excess
from ..paths.keepout import WorkpieceEdge, keepout_clearance, platform_corners, workpiece_edges
from ..problem import Problem
from .baseline import knot_times, output_grid, seam_targets, torch_postures

# heading -> platform yaw relative to the direction from the platform to the work (rad)
HEADINGS = {"front": 0.0, "left": -np.pi / 2, "right": np.pi / 2, "rear": np.pi}
STANDOFF_STEP = 0.02  # m between standoff levels
STANDOFF_LEVELS = 30  # levels searched beyond the nearest standoff the keep-out allows (0.6 m)
MAX_LEVEL_CHANGE = 2  # levels the standoff may change between neighbouring knots
LEVEL_CHANGE_COST = 0.005  # per level changed, in shares of a torque limit: move only where it pays
PLACEMENT_CLEARANCE = 0.01  # m beyond the keep-out clearance, so that the start is strictly feasible
JOINT_LIMIT_COST = 1.0  # per rad outside a joint's travel: such a start is allowed but ranked down
# yaw tilts tried about each heading: facing the work squarely can put the base joint past its travel
# (rear: q1 = 180 deg, limit 155 deg), a tilted platform brings it back in
HEADING_TILTS = np.deg2rad([0.0, 15.0, -15.0, 30.0, -30.0])


@dataclass(frozen=True, eq=False)
class PlacedPlatformMotion:
    """A platform motion from automatic placement: constant heading ``yaw`` (rad), the pose a clamped
    cubic spline through the placed poses on a grid 10x finer than the baseline's knots (at rest at both
    ends, as the weld is). Same interface as the problem's own platform motion."""

    edge: WorkpieceEdge
    heading: str
    yaw: float
    mount_offset: np.ndarray  # (2,) m, platform frame, for which the placement was made
    spline: CubicSpline  # t -> (x, y, yaw)

    @property
    def start(self) -> np.ndarray:
        return np.asarray(self.spline(self.spline.x[0])[:2])

    def pose(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Pose (x, y, yaw) and its first/second derivatives at times t: three (N, 3) arrays."""
        t = np.atleast_1d(np.asarray(t, float))
        return self.spline(t), self.spline(t, 1), self.spline(t, 2)

    def describe(self) -> str:
        t = self.spline.x
        xy = self.spline(t)[:, :2]
        length = float(np.sum(np.linalg.norm(np.diff(xy, axis=0), axis=1)))
        return (f"automatic: beyond the workpiece's {self.edge.name} side, heading {self.heading} "
                f"(yaw {np.rad2deg(self.yaw):.1f} deg), path of {length * 1e3:.1f} mm from "
                f"{np.round(xy[0], 3).tolist()} to {np.round(xy[-1], 3).tolist()} m")


@dataclass(frozen=True, eq=False)
class Placement:
    """The result of placing the platform for one (side, heading, mount): feasible or why not."""

    edge: WorkpieceEdge
    heading: str
    mount_offset: np.ndarray
    feasible: bool
    static_peak: float  # largest static joint torque along the seam, share of its limit (inf if infeasible)
    reason: str = ""  # why not, naming the closest miss
    miss: float = 0.0  # m the wrist is out of reach at the worst knot of the best standoff (infeasible)
    motion: PlacedPlatformMotion | None = None
    path_cost: float = np.inf  # the DP's total: static costs summed over knots plus standoff changes

    @property
    def name(self) -> str:
        return f"{self.edge.name} {self.heading}"


def _rotation(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s], [s, c]])


def axis_error(problem: Problem, poses, mount, tip, axis) -> np.ndarray:
    """Angle (N,) rad between the requested torch axes (N, 3) and the best the arm can hold at ``tip``
    from platform ``poses``: a 5-axis arm keeps its torch in the vertical plane through its base axis,
    pointing away from the base, so only the axis's pitch is free (the IK matches it) and its azimuth is
    the direction from the arm's base to the tip. A torch leaning toward the base cannot be held."""
    poses = np.atleast_2d(poses)
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    base = poses[:, :2] + np.column_stack([c * mount[0] - s * mount[1], s * mount[0] + c * mount[1]])
    reach_dir = tip[:, :2] - base
    reach_dir /= np.maximum(np.linalg.norm(reach_dir, axis=1, keepdims=True), 1e-12)
    pitch = torch_pitch(axis)
    held = np.column_stack([np.cos(pitch)[:, None] * reach_dir, np.sin(pitch)])
    return np.arccos(np.clip(np.sum(held * axis, axis=1), -1.0, 1.0))


def static_postures(problem: Problem, poses, mount, tip, pitch, axis=None) -> tuple[np.ndarray, np.ndarray]:
    """For platform poses (N, 3) and torch targets (tip (N, 3), pitch (N,) rad): the wrist's reach
    margin (N,) m and the static cost (N,): the largest gravity joint torque as a share of its limit,
    plus ``JOINT_LIMIT_COST`` per rad outside the joints' travel; inf where the wrist is out of reach
    or, given the requested ``axis`` (N, 3), where the arm cannot hold it within the angle tolerance.
    An arm from its URDF (``axis`` required): its numerical IK, continuous along the targets, and its reach
    measure (m/rad); inf from the first target it cannot reach."""
    model, lim = problem.model, problem.limits
    mount = np.asarray(mount, float)
    if isinstance(model.arm, UrdfArm):
        return _urdf_static_postures(problem, poses, mount, tip, axis)
    tcp_m = world_to_mount(model, poses, mount, tip)
    reach = wrist_reach(model, tcp_m, pitch)
    cost = np.full(len(poses), np.inf)
    ok = reach >= lim.reach_margin
    if axis is not None:
        ok &= axis_error(problem, poses, mount, tip, axis) <= np.deg2rad(problem.solver.angle_tolerance_deg)
    if ok.any():
        q_arm = arm_ik(model, tcp_m[ok], pitch[ok], problem.torch.roll, problem.torch.elbow, margin=0.0,
                       check_limits=False)
        q = np.column_stack([poses[ok], q_arm])
        zero = np.zeros_like(q)
        tau = evaluate_coupled(model, q, zero, zero, mount)["tau_arm"]
        excess = np.maximum(joint_limit_excess(model, q_arm), 0.0).sum(1)
        cost[ok] = np.max(np.abs(tau) / lim.joint_torque, axis=1) + JOINT_LIMIT_COST * excess
    return reach, cost


def _urdf_static_postures(problem: Problem, poses, mount, tip, axis) -> tuple[np.ndarray, np.ndarray]:
    model, lim = problem.model, problem.limits
    reach, cost = np.zeros(len(poses)), np.full(len(poses), np.inf)
    try:
        q_arm = torch_postures(problem, poses, tip, axis, mount, continuous=True)
    except ReachError as exc:
        reach[exc.index:] = -abs(exc.distance) if np.isfinite(exc.distance) else -np.inf
        return reach, cost
    reach[:] = reach_margin(model, q_arm)
    q = np.column_stack([poses, q_arm])
    zero = np.zeros_like(q)
    tau = evaluate_coupled(model, q, zero, zero, mount)["tau_arm"]
    ok = reach >= lim.reach_margin
    cost[ok] = np.max(np.abs(tau[ok]) / lim.joint_torque, axis=1)
    return reach, cost


@dataclass(frozen=True, eq=False)
class _Targets:
    """The torch targets every placement of one problem is searched against: at the baseline knots
    (tip (K, 3) m, pitch (K,) rad, arclength (K,) m) and the tips on the fine output grid ``t`` (s)."""

    knots: np.ndarray
    tip: np.ndarray
    pitch: np.ndarray
    s: np.ndarray
    t: np.ndarray
    tip_fine: np.ndarray
    axis: np.ndarray  # (K, 3) requested torch axes at the knots

    @classmethod
    def of(cls, problem: Problem) -> _Targets:
        knots = knot_times(problem)
        tip, axis, s = seam_targets(problem, knots)
        t = output_grid(knots)
        return cls(knots, tip, torch_pitch(axis), s, t, seam_targets(problem, t)[0], axis)


def place_platform(problem: Problem, edge: WorkpieceEdge, heading: str, mount, targets: _Targets | None = None
                   ) -> Placement:
    """Place the platform beyond ``edge`` with ``heading`` for an arm bolted at ``mount`` (m, platform
    frame): the standoff per baseline knot by dynamic programming (module doc), at the best of the
    ``HEADING_TILTS`` about the heading."""
    mount = np.asarray(mount, float)
    targets = targets or _Targets.of(problem)
    facing = float(np.arctan2(-edge.normal[1], -edge.normal[0]) + HEADINGS[heading])
    grids = [_standoff_grid(problem, edge, facing + tilt, mount, targets) for tilt in HEADING_TILTS]
    # every tilt's postures in one batch: the static costs are per posture, and one call in place of
    # one per tilt halves the screen of a study point (it is mostly per-call overhead)
    n_tilts, n_lv = len(grids), STANDOFF_LEVELS
    reach, cost = static_postures(problem, np.concatenate([g[1] for g in grids]), mount,
                                  np.tile(np.repeat(targets.tip, n_lv, axis=0), (n_tilts, 1)),
                                  np.tile(np.repeat(targets.pitch, n_lv), n_tilts),
                                  np.tile(np.repeat(targets.axis, n_lv, axis=0), (n_tilts, 1)))
    tried = [_place_on_grid(problem, edge, heading, facing + tilt, mount, targets, levels, r.reshape(-1, n_lv),
                            c.reshape(-1, n_lv))
             for tilt, (levels, _), r, c in zip(HEADING_TILTS, grids, np.split(reach, n_tilts), np.split(cost, n_tilts))]
    return min(tried, key=lambda p: (not p.feasible, p.path_cost, p.miss))


def _standoff_grid(problem: Problem, edge: WorkpieceEdge, yaw: float, mount: np.ndarray, targets: _Targets
                   ) -> tuple[np.ndarray, np.ndarray]:
    """The standoff levels (L,) m searched beyond ``edge`` at heading ``yaw`` and the platform poses
    (K·L, 3) that put the arm base at each knot's along-edge coordinate and each level (knot-major)."""
    n = edge.normal
    e = np.array([-n[1], n[0]])
    r_mount = _rotation(yaw) @ mount
    corners = platform_corners([0.0, 0.0, yaw], problem.model.platform.footprint)[0]
    # the footprint's corners stay beyond the edge by the clearance: n·b >= w_min for the arm base b
    w_min = edge.offset + problem.limits.keepout_clearance + PLACEMENT_CLEARANCE + n @ r_mount - np.min(corners @ n)
    levels = w_min + STANDOFF_STEP * np.arange(STANDOFF_LEVELS)
    u = targets.tip[:, :2] @ e
    base = u[:, None, None] * e + levels[None, :, None] * n  # (K, L, 2)
    poses = np.column_stack([(base - r_mount).reshape(-1, 2), np.full(base.shape[0] * base.shape[1], yaw)])
    return levels, poses


def _place_on_grid(problem: Problem, edge: WorkpieceEdge, heading: str, yaw: float, mount: np.ndarray,
                   targets: _Targets, levels: np.ndarray, reach: np.ndarray, cost: np.ndarray) -> Placement:
    """The placement at heading ``yaw`` from the reach margins and static costs (K, L) on its standoff
    grid (:func:`_standoff_grid`)."""
    knots, tip, s = targets.knots, targets.tip, targets.s
    n = edge.normal
    e = np.array([-n[1], n[0]])
    r_mount = _rotation(yaw) @ mount
    k, n_lv = cost.shape

    blocked = ~np.isfinite(cost).any(axis=1)
    if blocked.any():
        i = int(np.argmax(blocked))
        if reach[i].max() >= problem.limits.reach_margin:
            return Placement(edge, heading, mount, False, np.inf,
                             f"beyond the {edge.name} side with heading {heading}, the arm cannot hold the torch axis "
                             f"at the seam point at s = {s[i] * 1e3:.1f} mm (world {np.round(tip[i], 3).tolist()} m): "
                             f"the torch leans toward the arm's base", 0.0)
        miss = float(problem.limits.reach_margin - reach[i].max())
        return Placement(edge, heading, mount, False, np.inf,
                         f"beyond the {edge.name} side with heading {heading}, the seam point at s = {s[i] * 1e3:.1f} mm "
                         f"(world {np.round(tip[i], 3).tolist()} m) is out of reach by {miss * 1e3:.1f} mm at the "
                         f"nearest standoff the keep-out allows", miss)

    # dynamic programming over levels, knot by knot: value = path cost so far, choice = previous level
    # (level change d, level l) -> the previous level l - d, its validity and the cost of the change
    shifts = np.arange(-MAX_LEVEL_CHANGE, MAX_LEVEL_CHANGE + 1)
    source = np.arange(n_lv)[None, :] - shifts[:, None]
    valid = (source >= 0) & (source < n_lv)
    source = np.clip(source, 0, n_lv - 1)
    change_cost = LEVEL_CHANGE_COST * np.abs(shifts)[:, None]
    columns = np.arange(n_lv)
    value = cost[0].copy()
    choice = np.zeros((k, n_lv), int)
    for i in range(1, k):
        candidates = np.where(valid, value[source] + change_cost, np.inf)
        d = np.argmin(candidates, axis=0)  # ties: the first (most negative) change, as a scan would keep
        choice[i] = source[d, columns]
        value = candidates[d, columns] + cost[i]
    if not np.isfinite(value).any():
        return Placement(edge, heading, mount, False, np.inf,
                         f"beyond the {edge.name} side with heading {heading}, no standoff path reaches every "
                         f"seam point (the reach changes faster along the seam than the standoff may)", 0.0)
    path = np.zeros(k, int)
    path[-1] = int(np.argmin(value))
    for i in range(k - 1, 0, -1):
        path[i - 1] = choice[i, path[i]]
    standoff = levels[path]
    static_peak = float(cost[np.arange(k), path].max())

    # the pose on a fine grid: along-edge coordinate of the torch exactly, the standoff interpolated
    # monotonically between knots (no overshoot into the keep-out)
    t, tip_f = targets.t, targets.tip_fine
    w = PchipInterpolator(knots, standoff)(t) if k > 1 else np.full(len(t), standoff[0])
    xy = (tip_f[:, :2] @ e)[:, None] * e + w[:, None] * n - r_mount
    pose = np.column_stack([xy, np.full(len(t), yaw)])
    motion = PlacedPlatformMotion(edge, heading, yaw, mount, CubicSpline(t, pose, axis=0, bc_type="clamped"))
    return Placement(edge, heading, mount, True, static_peak, motion=motion, path_cost=float(value.min()))


def placements(problem: Problem, mount, headings=tuple(HEADINGS)) -> list[Placement]:
    """Every (side, heading) placement for an arm bolted at ``mount``, feasible ones first by static
    peak; infeasible ones keep the reason."""
    targets = _Targets.of(problem)  # the same for every side and heading: computed once
    found = [place_platform(problem, edge, h, mount, targets) for edge in workpiece_edges(problem.workpiece)
             for h in headings]
    return sorted(found, key=lambda p: (not p.feasible, p.static_peak, p.miss))


def placement_clearance(problem: Problem, motion) -> float:
    """Smallest keep-out clearance (m) of a platform motion over the seam's duration."""
    pose, _, _ = motion.pose(np.linspace(0.0, problem.duration, 201))
    wp = problem.workpiece
    return float(keepout_clearance(pose, problem.model.platform.footprint, wp.x, wp.y).min())


__all__ = ["HEADINGS", "PlacedPlatformMotion", "Placement", "place_platform", "placement_clearance", "placements",
           "axis_error", "static_postures"]

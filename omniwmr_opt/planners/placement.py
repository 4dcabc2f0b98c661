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

An arm from its URDF has no closed-form IK: its grid's postures come from the numerical torch IK by
continuation over the whole grid at once (:func:`urdf_grid_postures`); a posture counts where the tip is
reached, the torch axis held within the angle tolerance and the reach measure (m/rad) above its margin;
the static cost is defined as the SCORBOT's (docs/decisions/0026-urdf-arm-placement.md).

Frames: world x-y (m); the standoff ``w`` is the arm base's coordinate along the edge's outward normal.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from ..dynamics import torch_pitch, world_to_mount, wrist_reach
from ..model import UrdfArm
from ..dynamics.kinematics import arm_ik, joint_limit_excess, world_to_mount_directions
from ..dynamics.numerical_ik import MAX_ITER, default_reference, ik_seeds, reach_bound, refine_torch_ik, task_pose
from ..paths.keepout import WorkpieceEdge, keepout_clearance, platform_corners, workpiece_edges
from ..paths.splines import PiecewiseCubic, cubic_spline, pchip
from ..problem import Problem
from .baseline import knot_times, output_grid, seam_targets
from .evaluation import static_joint_share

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
    spline: PiecewiseCubic  # t -> (x, y, yaw)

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
    postures: np.ndarray | None = None  # (K, n) an arm from its URDF: the IK postures at the knots the DP chose

    @property
    def name(self) -> str:
        return f"{self.edge.name} {self.heading}"


def heading_yaw(edge: WorkpieceEdge, heading: str) -> float:
    """The platform yaw (rad) with ``heading`` (:data:`HEADINGS`) toward the work beyond ``edge``."""
    return float(np.arctan2(-edge.normal[1], -edge.normal[0]) + HEADINGS[heading])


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
    An arm from its URDF (``axis`` required): its numerical IK continued along the targets
    (:func:`path_postures`: every target is solved, past any it cannot reach), its reach measure (m/rad;
    minus the tip's miss, m, where the tip or the axis is not reached) and the torque share; inf only where
    that target is not reached (tip or axis) or its reach measure is below ``limits.reach_margin``."""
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
        excess = np.maximum(joint_limit_excess(model, q_arm), 0.0).sum(1)
        cost[ok] = static_joint_share(problem, np.column_stack([poses[ok], q_arm]), mount) + JOINT_LIMIT_COST * excess
    return reach, cost


@dataclass(frozen=True, eq=False)
class GridPostures:
    """IK postures of an arm from its URDF on a grid of platform poses and torch targets (shape S, any):
    ``q`` (S + (n,)) rad or m, the tip's residual ``tip_miss`` (S) m, the axis's ``axis_angle`` (S) rad
    off the requested one, the reach measure ``reach`` (S) m/rad (NaN where the tip is not reached) and
    ``reached`` (S): tip within ``GRID_TIP_TOL`` and axis within the angle tolerance."""

    q: np.ndarray
    tip_miss: np.ndarray
    axis_angle: np.ndarray
    reach: np.ndarray
    reached: np.ndarray

    def at(self, index) -> GridPostures:
        """The postures of the cells ``index`` selects (an index into the grid's shape S, as numpy takes it)."""
        return GridPostures(*(getattr(self, f.name)[index] for f in fields(self)))


GRID_TIP_TOL = 1e-9  # m: the tip residual a grid posture must reach (the IK's own tolerance)
GRID_WARM_ITER = 8  # LM steps from a neighbouring cell's posture: it converges in a few, or the cell is out of reach
# a warm start still 1 mm (or 1e-3 in the axis's components) off after 3 steps is not converging: from a
# neighbour 2 cm away a reachable cell is within 1e-6 by then (quadratic convergence)
GRID_GIVE_UP = (3, 1e-3)
RESCUE_SEEDS = 6  # cold seeds per cell at a knot the continuation left blocked (a branch no neighbour is on)
RESCUE_ITER = 40  # LM steps of a rescue: a cold seed that converges does so within them
RESCUES = 3  # rounds of rescue per grid (each: every tilt's first blocked knot not yet rescued)


def urdf_grid_postures(problem: Problem, poses, mount, tip, axis, groups=None, every_knot: bool = False) -> GridPostures:
    """The torch IK of an arm from its URDF at every cell of a grid (G, K, L): platform poses (G, K, L, 3),
    world tips (G, K, L, 3, m) and torch axes (G, K, L, 3), the arm at ``mount`` (m, platform frame); K is
    the direction of continuation (knots along the seam), G independent (tilts), L a second neighbourhood
    (standoffs).

    Continuation, batched: the first knot's cells from the default reference posture (as the baseline's
    first knot, :func:`.baseline.knot_ik`), each next knot from the last reached posture before it (nearest
    it: the baseline's continuity rule; with ``every_knot``, a tilt with no earlier knot reached at any
    standoff: cold from the reference, as the first, so that one unreachable knot leaves none after it
    unsolved), then unreached cells from a reached neighbour along K or L, until
    no more are reached. A warm start converges in a few LM steps; 16 cold seeds per cell would cost about
    16 x the rows and 5 x the steps. Where a knot stays blocked for a tilt (no standoff reached: e.g. the
    seam starts at its far end, out of the reference's basin), that knot's cells are *rescued* from
    ``RESCUE_SEEDS`` cold seeds and the continuation carried on from what they reach (only in a group,
    ``groups`` (G,) labels, default one: the tilts of one placement, where no tilt serves every knot: the
    screen ranks feasible placements, and a rescue costs a cold solve of a whole knot). A target outside the
    ball of :func:`.numerical_ik.reach_bound` is not solved (its miss is its distance beyond it). A cell no
    neighbour's posture and no rescue reaches is unreached, never an error.

    ``every_knot`` is for a path, where every target's result is reported (:func:`path_postures`). A
    placement's grid goes without: a knot no standoff reaches makes the placement infeasible whatever the
    knots after it (it names that knot), and cold solves of the knots after it at every standoff tripled
    the screen of ``problems/ur5_placed.yaml`` (41 knots: 10 s to 32 s), its placements unchanged.
    """
    model = problem.model
    tol_axis = np.deg2rad(problem.solver.angle_tolerance_deg)
    shape = np.shape(poses)[:-1]
    n = model.arm.n_joints
    flat = lambda a: np.reshape(np.broadcast_to(a, shape + (3,)), (-1, 3))  # noqa: E731
    tip_m = world_to_mount(model, flat(poses), mount, flat(tip)).reshape(shape + (3,))
    axis_m = world_to_mount_directions(flat(poses), flat(axis)).reshape(shape + (3,))
    ref = default_reference(model)
    q = np.broadcast_to(ref, shape + (n,)).copy()
    angle = np.full(shape, np.pi)
    reached = np.zeros(shape, bool)
    # cells outside the ball no tip leaves are never solved: out of reach by at least their distance beyond it
    centre, radius = reach_bound(model)
    beyond = np.linalg.norm(tip_m - centre, axis=-1) - radius
    possible = beyond <= 0.0
    miss = np.where(possible, np.inf, beyond)

    # no null-space pull toward the reference but at the first knot: it costs an SVD per row and step (it
    # took a third of the screen), and damped steps from a neighbour stay near it without it
    def solve(cells, q0, max_iter=GRID_WARM_ITER, null_gain=0.0, seeds=1, give_up=GRID_GIVE_UP):
        """Solve the cells (a boolean mask) from q0 (one row per cell and seed, seed-minor); keep per cell
        the reached solution nearest the reference (else the closest miss); the mask of cells reached."""
        keep = possible[cells]
        if not keep.all():
            q0, cells = q0[np.repeat(keep, seeds)], cells & possible
        count = int(cells.sum())
        if count == 0:
            return np.zeros(shape, bool)
        rep = lambda a: np.repeat(a, seeds, axis=0)  # noqa: E731
        sol = refine_torch_ik(model, rep(tip_m[cells]), rep(axis_m[cells]), q0, ref if seeds > 1 else None,
                              max_iter=max_iter, null_gain=null_gain,
                              give_up=give_up, tol=0.1 * GRID_TIP_TOL)
        ang = (2.0 * np.arcsin(np.clip(sol.axis_error / 2.0, 0.0, 1.0))).reshape(count, seeds)  # chord -> angle
        e_tip = sol.tip_error.reshape(count, seeds)
        ok = (e_tip <= GRID_TIP_TOL) & (ang <= tol_axis)
        dist = np.linalg.norm(sol.q.reshape(count, seeds, n) - ref, axis=2)
        pick = np.where(ok.any(axis=1), np.argmin(np.where(ok, dist, np.inf), axis=1), np.argmin(e_tip, axis=1))
        rows = np.arange(count)
        ok, e_tip, ang = ok[rows, pick], e_tip[rows, pick], ang[rows, pick]
        better = ok | (e_tip < miss[cells])
        idx = tuple(c[better] for c in np.nonzero(cells))
        q[idx], miss[idx], angle[idx] = sol.q.reshape(count, seeds, n)[rows, pick][better], e_tip[better], ang[better]
        reached[idx] |= ok[better]
        out = np.zeros(shape, bool)
        out[tuple(c[ok] for c in np.nonzero(cells))] = True
        return out

    def fill(fresh, skip=()):
        """Carry postures from the ``fresh`` cells into unreached neighbours along K and L, pass by pass."""
        for _ in range(shape[1] + shape[2]):
            new = np.zeros(shape, bool)
            for ax, step in ((1, 1), (1, -1), (2, 1), (2, -1)):
                if (ax, step) in skip:
                    continue
                src = np.roll(fresh, step, axis=ax)
                first_row = [slice(None)] * 3
                first_row[ax] = slice(0, 1) if step == 1 else slice(-1, None)
                src[tuple(first_row)] = False  # no wrap-around
                cells = src & ~reached
                if cells.any():
                    idx = list(np.nonzero(cells))
                    idx[ax] = idx[ax] - step  # each cell's fresh neighbour
                    new |= solve(cells, q[tuple(idx)])
            if not new.any():
                return
            fresh, skip = new, ()

    first = np.zeros(shape, bool)
    first[:, 0] = True
    # cold from the reference and pulled toward it, as torch_ik: which branch the whole grid continues on
    solve(first, np.tile(ref, (shape[0] * shape[2], 1)), MAX_ITER, 0.2, give_up=None)
    carry = np.where(reached[:, 0, :, None], q[:, 0], np.nan)  # (G, L, n): the last reached posture so far
    for k in range(1, shape[1]):
        # a standoff no earlier knot reached waits for the fill from a neighbouring standoff (from the
        # reference a later knot seldom converges); a tilt no earlier knot reached at any standoff has no
        # neighbour to wait for: with every_knot its knot starts cold from the reference, as the first (else
        # one unreachable first knot would leave every later one unsolved)
        cells = np.zeros(shape, bool)
        cells[:, k] = np.isfinite(carry[..., 0])
        if cells.any():
            solve(cells, carry[cells[:, k]])
        cold = np.zeros(shape, bool)
        cold[:, k] = every_knot & ~cells[:, k].any(axis=1, keepdims=True)
        if cold.any():
            solve(cold, np.tile(ref, (int(cold.sum()), 1)), MAX_ITER, 0.2, give_up=None)
        carry = np.where(reached[:, k, :, None], q[:, k], carry)
    fill(reached.copy(), skip=((1, 1),))  # the sweep tried every cell from its reached predecessor already
    rescued = np.zeros(shape[:2], bool)
    groups = np.zeros(shape[0], int) if groups is None else np.asarray(groups)
    reach = np.full(shape, np.nan)  # the reach measure of the reached cells (a reached cell's posture stays)

    def measure():
        new = reached & np.isnan(reach)
        if new.any():
            reach[new] = task_pose(model, q[new])[2]

    for _ in range(RESCUES):
        blocked = ~reached.any(axis=2)  # (G, K)
        # a group with a tilt that serves every knot (a cell reached with the reach margin, as
        # grid_static_cost counts it feasible) is feasible without (a rescue costs a cold solve)
        measure()
        served = np.isin(groups, groups[(reach >= problem.limits.reach_margin).any(axis=2).all(axis=1)])
        blocked &= ~rescued & ~served[:, None]
        tilts = np.flatnonzero(blocked.any(axis=1))
        if tilts.size == 0:
            break
        cells = np.zeros(shape, bool)
        cells[tilts, np.argmax(blocked[tilts], axis=1)] = True
        rescued |= cells.any(axis=2)
        cells &= ~reached
        seeds = np.tile(ik_seeds(model, ref, RESCUE_SEEDS), (int(cells.sum()), 1))  # torch_ik's own spread
        new = solve(cells, seeds, RESCUE_ITER, 0.0, RESCUE_SEEDS, give_up=None)
        if not new.any():
            break  # nothing there is reachable: the knot is out of reach at every standoff and tilt
        fill(new)
    measure()
    return GridPostures(q, miss, angle, reach, reached)


def path_postures(problem: Problem, poses, mount, tip, axis) -> GridPostures:
    """:func:`urdf_grid_postures` on targets (N) along a path: platform poses (N, 3), tips (N, 3), torch axes
    (N, 3); its fields of shape (N) (``q`` (N, n)), continued along the path."""
    grid = urdf_grid_postures(problem, np.asarray(poses, float)[None, :, None], mount, np.asarray(tip, float)[None, :, None],
                              np.asarray(axis, float)[None, :, None], every_knot=True)
    return grid.at((0, slice(None), 0))


def unserved_reason(problem: Problem, reached, reach, tip_miss, axis_angle, standoffs: bool = False) -> tuple[str, float]:
    """Why a seam point that none of the postures tried serves (arrays, one entry per posture: the one on a
    given path, or one per standoff a placement tried, ``standoffs``), completing "the seam point ... ", and
    the tip's miss (m; 0 where the tip is reached): reached only too near full stretch (the best reach
    measure), the torch axis not held (the best angle), or out of reach (the least miss)."""
    reached, reach = np.atleast_1d(reached), np.atleast_1d(reach)
    tip_miss, axis_angle = np.atleast_1d(tip_miss), np.atleast_1d(axis_angle)
    best = "at most " if standoffs else ""
    if reached.any():
        return (f"is reached only too near full stretch (reach measure {best}{np.nanmax(reach[reached]):.3g} m/rad, "
                f"margin {problem.limits.reach_margin:g} m/rad)", 0.0)
    tip_ok = tip_miss <= GRID_TIP_TOL
    if tip_ok.any():
        return (f"is reached, but the arm cannot hold the torch axis there ({'at best ' if standoffs else ''}"
                f"{np.rad2deg(axis_angle[tip_ok].min()):.1f} deg off, tolerance {problem.solver.angle_tolerance_deg:g} "
                f"deg)", 0.0)
    miss = float(tip_miss.min())
    if standoffs:
        return (f"is out of reach at every standoff the keep-out allows (the closest the torch came: "
                f"{miss * 1e3:.1f} mm)", miss)
    return f"is out of reach by {miss * 1e3:.1f} mm", miss


def path_miss(problem: Problem, grid: GridPostures, i: int) -> tuple[str, float]:
    """:func:`unserved_reason` of target ``i`` of :func:`path_postures` (one posture per target)."""
    return unserved_reason(problem, grid.reached[i], grid.reach[i], grid.tip_miss[i], grid.axis_angle[i])


def _urdf_static_postures(problem: Problem, poses, mount, tip, axis) -> tuple[np.ndarray, np.ndarray]:
    """:func:`static_postures` of an arm from its URDF on targets (N) along a path: the reach measure (N,
    m/rad; minus the tip's miss, m, where its IK does not reach it) and the static cost (N,)."""
    return grid_static_cost(problem, path_postures(problem, poses, mount, tip, axis), poses=np.asarray(poses, float),
                            mount=mount)


def grid_static_cost(problem: Problem, grid: GridPostures, poses, mount) -> tuple[np.ndarray, np.ndarray]:
    """Reach (shape S: the reach measure, m/rad, where the IK reached the tip with the axis held; minus the
    tip's miss, m, where it did not) and static cost (S): the largest |gravity joint torque| as a share of
    its limit (the SCORBOT's definition; the IK keeps the joints within their travel), inf where the tip or
    the axis is not reached or the reach measure is below ``limits.reach_margin``."""
    lim = problem.limits
    reach = np.where(grid.reached, grid.reach, -grid.tip_miss)
    cost = np.full(grid.reached.shape, np.inf)
    ok = grid.reached & (grid.reach >= lim.reach_margin)
    if ok.any():
        q = np.column_stack([np.reshape(np.broadcast_to(poses, grid.reached.shape + (3,)), (-1, 3))[ok.ravel()],
                             grid.q[ok]])
        cost[ok] = static_joint_share(problem, q, mount)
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
    if isinstance(problem.model.arm, UrdfArm):
        return _place_urdf(problem, [(edge, heading)], mount, targets)[0]
    facing = heading_yaw(edge, heading)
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


def _place_urdf(problem: Problem, pairs, mount: np.ndarray, targets: _Targets) -> list[Placement]:
    """:func:`place_platform` for an arm from its URDF, for every (edge, heading) of ``pairs`` at once: all
    their tilts' (knot, standoff) grids solved by :func:`urdf_grid_postures` in one batch (pairs x tilts x
    knots x levels, continued along the knots; one batch in place of one per pair divides the LM's
    per-step overhead by the pairs)."""
    k, n_lv, n_t = len(targets.knots), STANDOFF_LEVELS, len(HEADING_TILTS)
    facings = [heading_yaw(edge, heading) for edge, heading in pairs]
    grids = [_standoff_grid(problem, edge, facing + tilt, mount, targets)
             for (edge, _), facing in zip(pairs, facings) for tilt in HEADING_TILTS]
    poses = np.stack([g[1].reshape(k, n_lv, 3) for g in grids])  # (P·T, K, L, 3)
    tip = np.broadcast_to(targets.tip[None, :, None], poses.shape)
    axis = np.broadcast_to(targets.axis[None, :, None], poses.shape)
    grid = urdf_grid_postures(problem, poses, mount, tip, axis, groups=np.repeat(np.arange(len(pairs)), n_t))
    reach, cost = grid_static_cost(problem, grid, poses, mount)
    found = []
    for i, ((edge, heading), facing) in enumerate(zip(pairs, facings)):
        rows = range(i * n_t, (i + 1) * n_t)
        tried = [_place_on_grid(problem, edge, heading, facing + tilt, mount, targets, grids[g][0], reach[g], cost[g],
                                grid.at(g))
                 for g, tilt in zip(rows, HEADING_TILTS)]
        found.append(min(tried, key=lambda p: (not p.feasible, p.path_cost, p.miss)))
    return found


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
                   targets: _Targets, levels: np.ndarray, reach: np.ndarray, cost: np.ndarray,
                   urdf: GridPostures | None = None) -> Placement:
    """The placement at heading ``yaw`` from the reach margins and static costs (K, L) on its standoff
    grid (:func:`_standoff_grid`); for an arm from its URDF, ``urdf`` its IK postures there (K, L)."""
    knots, tip, s = targets.knots, targets.tip, targets.s
    n = edge.normal
    e = np.array([-n[1], n[0]])
    r_mount = _rotation(yaw) @ mount
    k, n_lv = cost.shape

    blocked = ~np.isfinite(cost).any(axis=1)
    if blocked.any():
        i = int(np.argmax(blocked))
        if urdf is not None:
            return _urdf_blocked(problem, edge, heading, mount, targets, i, urdf)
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
    w = pchip(knots, standoff)(t) if k > 1 else np.full(len(t), standoff[0])
    xy = (tip_f[:, :2] @ e)[:, None] * e + w[:, None] * n - r_mount
    pose = np.column_stack([xy, np.full(len(t), yaw)])
    motion = PlacedPlatformMotion(edge, heading, yaw, mount, cubic_spline(t, pose, axis=0, bc_type="clamped"))
    postures = None if urdf is None else urdf.q[np.arange(k), path]
    return Placement(edge, heading, mount, True, static_peak, motion=motion, path_cost=float(value.min()),
                     postures=postures)


def _urdf_blocked(problem: Problem, edge: WorkpieceEdge, heading: str, mount: np.ndarray, targets: _Targets,
                  i: int, urdf: GridPostures) -> Placement:
    """The infeasible placement of an arm from its URDF whose knot ``i`` no standoff serves, naming why at
    the standoff that came closest: the tip out of reach (its miss, m, is the placement's ``miss``), the
    torch axis not held, or the posture too near a singularity (reach measure below the margin)."""
    s, tip = targets.s[i], targets.tip[i]
    reason, miss = unserved_reason(problem, urdf.reached[i], urdf.reach[i], urdf.tip_miss[i], urdf.axis_angle[i],
                                   standoffs=True)
    return Placement(edge, heading, mount, False, np.inf,
                     f"beyond the {edge.name} side with heading {heading}, the seam point at s = {s * 1e3:.1f} mm "
                     f"(world {np.round(tip, 3).tolist()} m) {reason}", miss)


def placements(problem: Problem, mount, headings=tuple(HEADINGS)) -> list[Placement]:
    """Every (side, heading) placement for an arm bolted at ``mount``, feasible ones first by static
    peak; infeasible ones keep the reason."""
    targets = _Targets.of(problem)  # the same for every side and heading: computed once
    pairs = [(edge, h) for edge in workpiece_edges(problem.workpiece) for h in headings]
    if isinstance(problem.model.arm, UrdfArm):
        found = _place_urdf(problem, pairs, np.asarray(mount, float), targets)
    else:
        found = [place_platform(problem, edge, h, mount, targets) for edge, h in pairs]
    return sorted(found, key=lambda p: (not p.feasible, p.static_peak, p.miss))


def placement_clearance(problem: Problem, motion) -> float:
    """Smallest keep-out clearance (m) of a platform motion over the seam's duration."""
    pose, _, _ = motion.pose(np.linspace(0.0, problem.duration, 201))
    wp = problem.workpiece
    return float(keepout_clearance(pose, problem.model.platform.footprint, wp.x, wp.y).min())


__all__ = ["HEADINGS", "heading_yaw", "GridPostures", "PlacedPlatformMotion", "Placement", "axis_error", "grid_static_cost",
           "path_miss", "path_postures", "place_platform", "placement_clearance", "placements", "static_postures",
           "unserved_reason", "urdf_grid_postures"]

"""Basins of the optimizer and the multi-start over them.

The collocation NLP has several local optima, one per discrete choice that IPOPT cannot cross by small
steps: the **side** of the workpiece the platform stands beyond (the keep-out constraint holds it
there) and the platform's **heading** relative to the work (front, left, right or rear facing it: to
swap them the platform would have to turn through the workpiece's clearance, and the arm's base joint
through its stops). The elbow branch is a third such choice; it is the problem's ``torch.elbow``
setting (an elbow-down SCORBOT cannot weld a plate below its shoulder, so it is not explored). An arm
from its URDF keeps the IK branch nearest the middle of its joint limits: its other branches are separate
optima, but none measured better than by 1 %, and no screen on the start ranks them
(docs/decisions/0026-urdf-arm-placement.md).

A *start* is one basin's initial plan: the user's own platform path (``given``) or an automatic
placement (:mod:`.placement`) for a side and heading. Starts are screened cheaply before IPOPT runs —
a start whose wrist cannot reach the seam or whose footprint cannot clear the workpiece is infeasible,
and one whose static joint torques exceed ``SCREEN_RATIO`` times the best start's is pruned as
hopeless — then every remaining one is solved and the best verified solution kept. Every start is
reported (name, static peak, status, objective), solved or not.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..dynamics import torch_pitch
from ..dynamics.kinematics import wrapped_angle
from ..errors import ReachError
from ..model import UrdfArm
from ..paths.keepout import furthest_edge, keepout_clearance
from ..plan import Plan
from ..problem import Problem
from .baseline import baseline_plan, knot_plan, knot_times, seam_targets
from .branches import branch_plans
from .placement import HEADINGS, Placement, heading_yaw, grid_static_cost, path_miss, path_postures, placements, static_postures

# a placement whose static joint peak exceeds this times the best start's is not solved (the given
# path always is); why: docs/decisions/0009-multi-start-screen.md
SCREEN_RATIO = 1.25
SELECTIONS = ("auto", "single")  # or a list of start names: "given" and any of HEADINGS
TWIN_REASON = "the given platform path starts in this basin"  # a placement not solved: one_start_per_basin


@dataclass(frozen=True, eq=False)
class Start:
    """One candidate start: a basin (side, heading) and the plan the optimizer begins from there."""

    name: str  # "given" or "<side> <heading>", e.g. "x- front"
    mount_offset: np.ndarray  # (2,) m, platform frame: the arm's mount at the start
    static_peak: float  # largest static joint torque along the start, share of its limit
    plan: Plan | None = None
    feasible: bool = True
    reason: str = ""  # why it is not solved (infeasible or pruned)
    placement: Placement | None = None

    def report(self) -> dict:
        """The start's row in ``summary.json``'s ``starts`` list (before any solve)."""
        return {"start": self.name, "static_joint_peak": None if not np.isfinite(self.static_peak) else self.static_peak,
                "status": "solved" if self.feasible else "skipped", "reason": self.reason or None}


def rotation(yaw) -> np.ndarray:
    """World vectors of platform-frame vectors: R(yaw) (2, 2), or (N, 2, 2) for yaw (N,)."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.moveaxis(np.array([[c, -s], [s, c]]), [0, 1], [-2, -1])


def arm_base_path(plan: Plan) -> np.ndarray:
    """World x-y of the arm's base (the mount point) along a plan (N, 2)."""
    return plan.q[:, :2] + np.einsum("nij,j->ni", rotation(plan.q[:, 2]), plan.mount_offset)


def given_start(problem: Problem, given: Plan, mount=None) -> Start:
    """The user's platform path as a start, for an arm bolted at ``mount`` (default: the plan's): the arm
    base keeps the path it has in ``given`` (so the arm keeps its motion) and the platform, at the
    given heading, is shifted under it. Infeasible when the shifted footprint enters the keep-out."""
    mount = given.mount_offset if mount is None else np.asarray(mount, float)
    q = given.q.copy()
    q[:, :2] = arm_base_path(given) - np.einsum("nij,j->ni", rotation(q[:, 2]), mount)
    plan = replace(given, q=q, mount_offset=mount)
    wp, lim = problem.workpiece, problem.limits
    clearance = keepout_clearance(q[:, :3], problem.model.platform.footprint, wp.x, wp.y).min()
    if clearance < lim.keepout_clearance:
        return Start("given", mount, np.inf, plan, False,
                     f"the given platform path comes {clearance * 1e3:.1f} mm from the workpiece with the arm at "
                     f"{np.round(mount, 3).tolist()} m (keep-out {lim.keepout_clearance * 1e3:.1f} mm)")
    t = knot_times(problem)
    tip, axis, _ = seam_targets(problem, t)
    poses = np.column_stack([np.interp(t, plan.t, q[:, j]) for j in range(3)])
    # the axis: an arm from its URDF solves its IK for it; the SCORBOT's given path is not screened on it (its
    # IK holds only the axis's pitch, and IPOPT brings the rest within the angle tolerance)
    if isinstance(problem.model.arm, UrdfArm):
        # every knot solved (past any unreachable one); the first not served named, with why
        grid = path_postures(problem, poses, mount, tip, axis)
        _, cost = grid_static_cost(problem, grid, poses, mount)
        if not np.isfinite(cost).all():
            i = int(np.argmax(~np.isfinite(cost)))
            return Start("given", mount, np.inf, plan, False, f"from the given platform path the seam point at "
                                                              f"t = {t[i]:.2f} s {path_miss(problem, grid, i)[0]}")
        return Start("given", mount, float(cost.max()), plan)
    reach, cost = static_postures(problem, poses, mount, tip, torch_pitch(axis))
    if not np.isfinite(cost).all():
        i = int(np.argmin(reach))
        return Start("given", mount, np.inf, plan, False,
                     f"from the given platform path the seam point at t = {t[i]:.2f} s is out of reach "
                     f"by {(lim.reach_margin - reach[i]) * 1e3:.1f} mm")
    return Start("given", mount, float(cost.max()), plan)


def placed_start(placement: Placement) -> Start:
    """A start on an automatic placement; its plan is made when it is solved (:func:`start_plan`; an arm
    from its URDF's when it is screened, :func:`candidate_starts`)."""
    if not placement.feasible:
        return Start(placement.name, placement.mount_offset, np.inf, None, False, placement.reason, placement)
    return Start(placement.name, placement.mount_offset, placement.static_peak, None, True, "", placement)


def placed_problem(problem: Problem, start: Start) -> Problem:
    """``problem`` on a placement start's platform path, with the arm at the start's mount."""
    return replace(problem, platform=start.placement.motion, mount_offset=start.mount_offset)


def start_plan(problem: Problem, start: Start) -> Plan:
    """The plan a start begins from: the given one, or the paper's method (IK at the knots, cubic splines)
    on the placed path (the placement reached every knot with the reach margin, so the IK does too). For an
    arm from its URDF the knots' postures are the placement's own (:attr:`.placement.Placement.postures`,
    the ones its static peak was ranked on; a second IK could land on another branch), splined as the
    baseline's (:func:`.baseline.knot_plan`); :func:`candidate_starts` makes that plan when it screens."""
    if start.plan is not None:
        return start.plan
    placed = placed_problem(problem, start)
    if start.placement.postures is not None:
        return knot_plan(placed, knot_times(problem), start.placement.postures)
    return baseline_plan(placed)


def planned(problem: Problem, start: Start) -> Start:
    """A feasible placement start with its plan (:func:`start_plan`) made; a start whose plan cannot be made
    is skipped, its reason the :class:`ReachError`'s (never an exception: the multi-start solves the rest)."""
    if not start.feasible or start.plan is not None:
        return start
    try:
        return replace(start, plan=start_plan(problem, start))
    except ReachError as exc:
        return replace(start, feasible=False, static_peak=np.inf, reason=f"no start plan: {exc}")


def heading_mount(problem: Problem, heading: str, mount) -> np.ndarray:
    """The mount a start uses for ``heading``: the given one when it is fixed; when the optimizer may move
    it, the middle of the deck's edge that faces the work with that heading (the arm as close to the
    seam as the deck allows; from the given offset instead, IPOPT can slide a side-mounted arm back to the
    front and end worse: docs/decisions/0009-multi-start-screen.md)."""
    if not problem.mount_free:
        return np.asarray(mount, float)
    b = problem.mount_bounds
    toward_work = rotation(-HEADINGS[heading]) @ np.array([1.0, 0.0])
    return np.clip(np.round(toward_work) * 1e3, b[:, 0], b[:, 1])  # far along the work's direction, centred across


def candidate_starts(problem: Problem, given: Plan | None, mount=None, selection="auto") -> list[Start]:
    """Every start ``selection`` names (``auto``: the given path and every side and heading; ``single``:
    the given path if it is feasible, else the best placement; or a list of names), screened and ranked
    (solvable ones first, lowest static peak first)."""
    mount = problem.mount_offset if mount is None else np.asarray(mount, float)
    names = ("given",) + tuple(HEADINGS) if selection in SELECTIONS else tuple(selection)
    unknown = [n for n in names if n != "given" and n not in HEADINGS]
    if unknown:
        raise ValueError(f"solver.starts: unknown start(s) {unknown}; choose from auto, single, given, "
                         f"{', '.join(HEADINGS)}")
    starts = [given_start(problem, given, mount)] if given is not None and "given" in names else []
    headings = tuple(n for n in names if n in HEADINGS)
    if isinstance(problem.model.arm, UrdfArm) and not problem.mount_free and headings:
        # one mount for every heading: its placements in one batch (the IK's per-step overhead once), each
        # heading's in the order placements() gives it alone
        found = placements(problem, heading_mount(problem, headings[0], mount), headings)
        starts += [placed_start(p) for h in headings for p in found if p.heading == h]
    else:
        for heading in headings:
            starts += [placed_start(p) for p in placements(problem, heading_mount(problem, heading, mount), (heading,))]
    if isinstance(problem.model.arm, UrdfArm):
        # its plans from the placements' postures, made now (a spline: cheap), so that one that cannot be made
        # is a skipped start, not an error in the multi-start (the SCORBOT's baseline plans stay made lazily)
        starts = [planned(problem, s) for s in starts]
    ranked = sorted(starts, key=lambda s: (not s.feasible, s.static_peak))
    if selection == "single":
        usable = [s for s in ranked if s.feasible]
        first = next((s for s in usable if s.name == "given"), usable[0] if usable else None)
        return [first] if first is not None else ranked
    best = min((s.static_peak for s in ranked if s.feasible), default=np.inf)
    screened = [s if not s.feasible or s.name == "given" or s.static_peak <= SCREEN_RATIO * best else
                replace(s, feasible=False, reason=f"pruned: static joint peak {s.static_peak:.3f} of its limit is over "
                                                  f"{SCREEN_RATIO:g} x the best start's {best:.3f}")
                for s in ranked]
    if isinstance(problem.model.arm, UrdfArm) and problem.solver.branches > 1:
        # not screened: the static peak does not rank an arm's branches (docs/decisions/0026-urdf-arm-placement.md)
        screened += [b for s in screened if s.feasible and s.placement is not None for b in branch_starts(problem, s)]
    return screened


def branch_starts(problem: Problem, start: Start) -> list[Start]:
    """The other IK branches of a placement ``start`` (up to ``solver.branches`` - 1), each a start of its own
    named ``"<side> <heading> branch <i>"`` on the same platform path and mount (:mod:`.branches`)."""
    placed = placed_problem(problem, start)
    own = start_plan(problem, start).q[0, 3:]  # the knots' first is the plan's first sample
    return [Start(f"{start.name} branch {i}", start.mount_offset, peak, plan, placement=start.placement)
            for i, (_, plan, peak) in enumerate(branch_plans(placed, problem.solver.branches - 1, own), 1)]


def basin_of(problem: Problem, plan: Plan) -> str:
    """The basin ``"<side> <heading>"`` (a placement start's name) a plan begins in: the workpiece side its
    first footprint is furthest beyond, and the heading (:data:`.placement.HEADINGS`) nearest its yaw
    relative to facing that side."""
    pose = plan.q[0, :3]
    edge = furthest_edge(pose, problem.model.platform.footprint, problem.workpiece)
    heading = min(HEADINGS, key=lambda h: abs(wrapped_angle(pose[2] - heading_yaw(edge, h))))
    return f"{edge.name} {heading}"


def one_start_per_basin(problem: Problem, starts: list[Start]) -> list[Start]:
    """``starts`` with the placement in the given path's basin (:func:`basin_of`) marked not to be solved,
    when the given path is solved and the mount is fixed: the side and heading are what separates the
    optima, and from both starts IPOPT reaches the same one (docs/decisions/0027-whole-command-speed.md).
    With the mount free the placements start from another mount than the given path, so both are solved.
    The multi-start solves it after all when the given path's solve fails."""
    given = next((s for s in starts if s.name == "given" and s.feasible), None)
    if given is None or problem.mount_free:
        return starts
    basin = basin_of(problem, given.plan)
    return [replace(s, feasible=False, reason=f"{TWIN_REASON} ({basin}): solved once, from the given path")
            if s.feasible and s.name == basin else s for s in starts]


def closest_miss(found: list[Placement]) -> str:
    """One line naming why no placement can weld the seam: the one that missed by the least."""
    misses = [p for p in found if not p.feasible]
    near = min(misses, key=lambda p: p.miss, default=None)
    return "no platform placement reaches the seam" + (f"; closest: {near.reason}" if near is not None else "")


def require_usable(problem: Problem, starts: list[Start]) -> list[Start]:
    """``starts``, if any can be solved; else a :class:`ReachError` naming the closest miss."""
    if not any(s.feasible for s in starts):
        found = [s.placement for s in starts if s.placement is not None]
        reason = closest_miss(found) if found else "; ".join(f"{s.name}: {s.reason}" for s in starts)
        raise ReachError(f"{problem.source or problem.name}: {reason}")
    return starts


def automatic_platform(problem: Problem) -> Placement:
    """The best feasible placement (lowest static peak, any side and heading) for the problem's own mount;
    a :class:`ReachError` naming the closest miss when there is none."""
    found = placements(problem, problem.mount_offset)
    if not found[0].feasible:
        raise ReachError(f"{problem.source or problem.name}: {closest_miss(found)}")
    return found[0]


def baseline_platform(problem: Problem) -> tuple[Problem, str]:
    """The problem the baseline plans and how its platform path came about: the given path, or (without
    one) the best automatic placement. A :class:`ReachError` names the closest miss when none reaches."""
    if problem.platform is not None:
        return problem, problem.platform.describe()
    placed = automatic_platform(problem)
    return replace(problem, platform=placed.motion), placed.motion.describe()


__all__ = ["SCREEN_RATIO", "SELECTIONS", "Start", "arm_base_path", "automatic_platform", "baseline_platform",
           "basin_of", "branch_starts", "candidate_starts", "closest_miss", "given_start", "heading_mount",
           "one_start_per_basin", "placed_problem", "placed_start", "planned", "require_usable", "rotation",
           "start_plan"]

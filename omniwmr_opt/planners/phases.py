"""The phases of a collocation NLP and their per-point data (numpy only: no symbols).

A problem is a list of phases in time order: the weld of seam 0, then for every following seam a
transit of three phases — retract, move, approach — and the weld of that seam. A single seam is the
one-phase case. Neighbouring phases share their boundary collocation point, so q, q̇ and q̈ are
continuous by construction.

* A **weld** phase runs on the seam's fixed time law (node times in s from the seam's start, every
  corner of the law a node); its velocities and accelerations are stored as T·q̇ and T²·q̈ (T the seam's
  duration): at welding speeds they are otherwise 10⁻² and 10⁻⁴ of the positions, and IPOPT's steps are
  badly scaled.
* A **transit** phase runs over normalized time τ ∈ [0, 1] with a free duration r·T_ref (r a decision
  variable; T_ref one scale per transit, chosen by the start, an NLP parameter); its velocities and
  accelerations are stored as T_ref·q̇ and T_ref²·q̈.

What a start chooses — the workpiece edge the platform keeps beyond at every point, T_ref of every
transit — enters as NLP parameters (:func:`keepout_parameters`), so one NLP serves every start.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..dynamics import default_reference
from ..model import UrdfArm
from ..paths.keepout import furthest_edges, workpiece_edges
from ..problem import Problem
from ..problem.job import Job
from .baseline import seam_targets
from .transcription import HermiteSimpson

NODE_CLUSTERING = 0.8  # node spacing is (1 - 0.8)/(1 + 0.8) = 1/9 as wide at a segment's ends as mid-way
TRANSIT_SHARES = {"retract": 0.2, "move": 0.6, "approach": 0.2}  # of a transit's nodes
TRANSIT_LINE_TOLERANCE = 1e-3  # m, sideways play of the tip about the retract/approach line [E]
LIFT_MARGIN = 0.002  # m above the lift height at the collocation points, so that it holds between them
# the per-point constants of the main point function: the tip's reference point p0 (3) and the 3x3 matrix F
# (row-major) whose rows, applied to (tip - p0), are the tip constraint's rows
N_TIP_CONSTANTS = 12
# its per-point parameters: the keep-out edge (n_x, n_y, d), 1 / velocity scale (1/s), the next point's edge
N_POINT_PARAMETERS = 7
# an edge no footprint can come near (n = 0, d = -1 m: every gap is 1 m): the next point's rows where it
# shares this point's edge, so that no row repeats another
NO_EDGE = (0.0, 0.0, -1.0)


@dataclass(frozen=True, eq=False)
class Phase:
    """One phase. ``nodes``: weld, node times (s) from the seam's start; transit, normalized τ.
    ``points``: global collocation point indices (shared with the neighbours at the ends)."""

    stage: str  # "weld", "retract", "move" or "approach"
    index: int  # seam index (weld) or transit index
    problem: Problem  # the seam welded (weld), or the seam the transit leaves
    nodes: np.ndarray
    points: np.ndarray
    duration_var: int | None = None  # index into the r variables (transit), None (weld)
    free: bool = False  # a transit phase without path constraints on the torch (for tests of the timing)

    @property
    def weld(self) -> bool:
        return self.stage == "weld"

    @property
    def scale(self) -> float | None:
        """s: a weld's duration (its velocities are stored as scale·q̇); None for a transit (T_ref, a parameter)."""
        return float(self.nodes[-1] - self.nodes[0]) if self.weld else None


def node_times(problem: Problem, n_intervals: int) -> np.ndarray:
    """Node times (s): ``n_intervals`` spread over the seam's segments in proportion to their
    durations (at least two each), clustered toward each segment's ends, every corner a node."""
    law = problem.seam_law
    durations = law.segment_durations
    n_seg = len(durations)
    if n_intervals < 2 * n_seg:
        raise ValueError(f"solver.nodes = {n_intervals} is too few for {n_seg} seam segments (need >= {2 * n_seg})")
    share = np.maximum(2, np.floor(n_intervals * durations / durations.sum()).astype(int))
    while share.sum() < n_intervals:  # hand out the rest to the longest intervals
        share[np.argmax(durations / share)] += 1
    while share.sum() > n_intervals:
        share[np.argmax(np.where(share > 2, share, 0))] -= 1
    parts = [t0 + d * clustered(k) for t0, d, k in zip(law.segment_times, durations, share)]
    return np.concatenate(parts + [[law.duration]])


def clustered(n: int) -> np.ndarray:
    """n points in [0, 1) denser toward both ends, where the time law's jerk-limited ramps are."""
    u = np.arange(n) / n
    return u - NODE_CLUSTERING * np.sin(2 * np.pi * u) / (2 * np.pi)


def single_job(problem: Problem) -> Job:
    """``problem`` as a job of one seam (no transits)."""
    return Job(name=problem.name, description=problem.description, source=problem.source, seams=(problem,),
               transit=None, spec=problem.spec)


def job_phases(job: Job, method=None, n_intervals: int | None = None) -> list[Phase]:
    """The phases of ``job`` with their grids: each seam on ``solver.nodes`` intervals (``n_intervals``
    overrides it: one-seam jobs only), each transit on ``transit.nodes`` shared 1:3:1 by retract, move and
    approach; points as ``method`` (default Hermite–Simpson) places them."""
    method = method or HermiteSimpson()
    if n_intervals is not None and len(job.seams) > 1:
        raise ValueError("n_intervals overrides the grid of a single seam only; a job's seams take solver.nodes")
    phases, next_point, r = [], 0, 0
    n_tr = job.transit.nodes if job.transit else 0
    counts = {k: max(2, int(round(n_tr * s))) for k, s in TRANSIT_SHARES.items()}
    for i, problem in enumerate(job.seams):
        grids = [("weld", i, problem, node_times(problem, n_intervals or problem.solver.nodes), None)]
        if i + 1 < len(job.seams):
            for stage in ("retract", "move", "approach"):
                grids.append((stage, i, problem, np.append(clustered(counts[stage]), 1.0), r))
                r += 1
        for stage, index, prob, nodes, var in grids:
            n_pts = len(method.point_times(nodes))
            points = next_point + np.arange(n_pts)
            phases.append(Phase(stage, index, prob, np.asarray(nodes, float), points, var))
            next_point = points[-1]
    return phases


def n_points(phases) -> int:
    return int(phases[-1].points[-1]) + 1


def owners(phases: list[Phase]) -> np.ndarray:
    """The phase whose path constraints hold at each point: a shared point belongs to the weld beside it,
    else retract|move to the retract and move|approach to the approach (the move owns its interior)."""
    owner = np.full(n_points(phases), -1)
    rank = {"weld": 3, "retract": 2, "approach": 2, "move": 1}
    for k, ph in enumerate(phases):
        pts = ph.points
        take = (owner[pts] < 0) | np.array([rank[ph.stage] > rank[phases[o].stage] if o >= 0 else True
                                            for o in owner[pts]])
        owner[pts[take]] = k
    return owner


def welding_points(problem: Problem, times: np.ndarray) -> np.ndarray:
    """Collocation points off the seam's corners (where the torch axis is defined)."""
    corner_times = problem.seam_law.segment_times[1:]
    return np.flatnonzero(~np.isin(np.round(times, 12), np.round(corner_times, 12)))


def torch_error_directions(tangent: np.ndarray, target_axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors perpendicular to the requested torch axis: along the travel direction and across."""
    travel = tangent - np.sum(tangent * target_axis, axis=1, keepdims=True) * target_axis
    travel /= np.linalg.norm(travel, axis=1, keepdims=True)
    return travel, np.cross(target_axis, travel)


def _perpendicular_frame(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors perpendicular to the unit vector u."""
    other = np.array([1.0, 0.0, 0.0]) if abs(u[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(u, other)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(u, e1)


def transit_ends(job: Job, i: int) -> dict:
    """Seam i's end and seam i + 1's start: tip (m) and torch axis (unit, body to tip), world."""
    a, b = job.seams[i], job.seams[i + 1]
    tip_a, axis_a, _ = seam_targets(a, np.array([a.duration]))
    tip_b, axis_b, _ = seam_targets(b, np.array([0.0]))
    return {"retract": (tip_a[0], axis_a[0]), "approach": (tip_b[0], axis_b[0])}


@dataclass(frozen=True, eq=False)
class PointData:
    """The per-point constants of the NLP: the tip rows' reference and matrix (N_TIP_CONSTANTS, P) and
    bounds (3, P) each, the points where the torch angle is constrained and its two error directions
    (6, n), the arm joints the objective pins lightly (indices into the arm's joints) and their reference at
    every point (rad, (len(regularized), P)): the SCORBOT's roll q5, which the tip does not see, at the
    seam's ``torch.roll``; an arm from its URDF, every joint at its reference posture (its redundancy and
    the free roll about the torch axis)."""

    tip: np.ndarray
    tip_lo: np.ndarray
    tip_hi: np.ndarray
    angle_points: np.ndarray
    angle_directions: np.ndarray
    regularized: np.ndarray
    posture: np.ndarray


def point_data(job: Job, phases: list[Phase], method) -> PointData:
    """The per-point constants of ``phases`` (see :class:`PointData`): on a weld, the tip in a box of
    ± seam_tolerance/√3 per axis about the scheduled seam point and the torch angle at every point off the
    seam's corners; on a retract or approach, the tip on the line along the torch axis from the seam's end
    or start (within TRANSIT_LINE_TOLERANCE, between 0 and ``retract_distance`` along it, at the far end
    where the phase meets the move) and the torch angle about the welding axis; on the move, the tip at
    least ``lift_height`` + LIFT_MARGIN above the workpiece top."""
    owner = owners(phases)
    n_pts = len(owner)
    opts = job.solver
    box = 1.0 / np.sqrt(3.0)  # the box inscribed in the tolerance ball, in units of the tolerance
    tip = np.zeros((N_TIP_CONSTANTS, n_pts))
    lo, hi = np.full((3, n_pts), -np.inf), np.full((3, n_pts), np.inf)
    angle_points, angle_dirs = [], []
    d, lift, top = (job.transit.retract_distance, job.transit.lift_height, job.workpiece.height) if job.transit \
        else (1.0, 1.0, job.workpiece.height)
    for k, ph in enumerate(phases):
        mine = owner[ph.points] == k
        pts = ph.points[mine]
        if ph.weld:
            times = method.point_times(ph.nodes)
            target, axis, s = seam_targets(ph.problem, times)
            tip[0:3, pts] = target[mine].T
            tip[3:12, pts] = (np.eye(3) / opts.seam_tolerance).ravel()[:, None]
            lo[:, pts], hi[:, pts] = -box, box
            welding = np.zeros(len(times), bool)
            welding[welding_points(ph.problem, times)] = True
            sel = welding & mine
            travel, across = torch_error_directions(ph.problem.seam.tangent(s)[sel], axis[sel])
            angle_points.append(ph.points[sel])
            angle_dirs.append(np.vstack([travel.T, across.T]))
            continue
        if ph.free:
            continue
        if ph.stage == "move":
            tip[0:3, pts] = np.array([0.0, 0.0, top])[:, None]
            tip[5, pts] = 1.0 / lift  # F row 0 = e_z / lift
            lo[0, pts] = 1.0 + LIFT_MARGIN / lift
            continue
        origin, axis = transit_ends(job, ph.index)[ph.stage]
        up = -axis
        e1, e2 = _perpendicular_frame(up)
        tol = TRANSIT_LINE_TOLERANCE
        tip[0:3, pts] = origin[:, None]
        tip[3:12, pts] = np.concatenate([up / d, e1 / tol, e2 / tol])[:, None]
        lo[:, pts] = np.array([0.0, -box, -box])[:, None]
        hi[:, pts] = np.array([1.0, box, box])[:, None]
        # the retract ends, the approach begins, at the line's far end: not short of it (the lift height is
        # reached there) and at most the line's tolerance beyond
        far = ph.points[-1] if ph.stage == "retract" else ph.points[0]
        lo[0, far], hi[0, far] = 1.0, 1.0 + box * tol / d
        angle_points.append(pts)
        angle_dirs.append(np.repeat(np.concatenate([e1, e2])[:, None], len(pts), axis=1))
    if isinstance(job.model.arm, UrdfArm):
        regularized = np.arange(job.model.arm.n_joints)
        posture = np.repeat(default_reference(job.model)[:, None], n_pts, axis=1)
    else:  # each seam's own q5 (a transit: the one before)
        regularized = np.array([4])
        posture = np.array([[phases[o].problem.torch.roll for o in owner]])
    if not angle_points:
        return PointData(tip, lo, hi, np.zeros(0, int), np.zeros((6, 0)), regularized, posture)
    return PointData(tip, lo, hi, np.concatenate(angle_points), np.hstack(angle_dirs), regularized, posture)


def keepout_edges(job: Job, poses: np.ndarray, per_point: bool = True) -> np.ndarray:
    """(3, P): per point, the workpiece edge (n_x, n_y, d: the box is n·p <= d) the footprint at platform
    pose ``poses[:, k]`` (x, y, yaw) is furthest beyond; without ``per_point``, the first pose's edge at
    every point (a single seam is welded from the one side its start is beyond)."""
    edges = workpiece_edges(job.workpiece)
    poses = np.asarray(poses, float)
    best = np.broadcast_to(furthest_edges((poses if per_point else poses[:, :1]).T, job.model.platform.footprint,
                                          job.workpiece), (poses.shape[1],))
    return np.array([[edges[b].normal[0], edges[b].normal[1], edges[b].offset] for b in best]).T


def keepout_parameters(edges: np.ndarray) -> np.ndarray:
    """(6, P): each point's edge, and the next point's edge where it differs (else :data:`NO_EDGE`): where
    the side switches, two neighbours share a side they are both beyond, so the platform cannot cut the
    workpiece's corner between them."""
    edges = np.asarray(edges, float)
    following = np.concatenate([edges[:, 1:], edges[:, -1:]], axis=1)
    same = np.all(np.isclose(following, edges, rtol=0.0, atol=1e-12), axis=0)
    following[:, same] = np.asarray(NO_EDGE)[:, None]
    return np.vstack([edges, following])


__all__ = ["LIFT_MARGIN", "NO_EDGE", "N_POINT_PARAMETERS", "N_TIP_CONSTANTS", "Phase", "PointData", "TRANSIT_LINE_TOLERANCE",
           "TRANSIT_SHARES", "clustered", "job_phases", "keepout_edges", "keepout_parameters", "n_points", "node_times",
           "owners", "point_data", "single_job", "torch_error_directions", "transit_ends", "welding_points"]

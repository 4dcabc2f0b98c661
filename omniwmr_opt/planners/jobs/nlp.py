"""The multi-phase collocation NLP of a weld job (CasADi + IPOPT, Hermite–Simpson).

Phases in time order: weld seam 0, then for every following seam a transit of three phases — retract,
move, approach — and the weld of that seam. Neighbouring phases share their boundary collocation point,
so q, q̇ and q̈ are continuous by construction.

* A **weld** phase keeps the seam's fixed time law and everything the single-seam NLP (:mod:`.nlp`)
  imposes there: the tip on the scheduled seam point, the torch angle, rest at both ends.
* A **transit** phase runs over normalized time τ ∈ [0, 1] with a free duration r·T_ref (r a decision
  variable; T_ref one fixed scale per transit, the start's transit duration), so its interval lengths
  are h = r·T_ref·Δτ and its collocation defects are bilinear in (r, q̇, q̈): they are a per-interval
  point function rather than affine rows. Velocities and accelerations of a transit are stored as
  T_ref·q̇ and T_ref²·q̈.
  - retract: the tip within ``TRANSIT_LINE_TOLERANCE`` of the line from the seam's end back along the
    torch axis, between 0 and ``retract_distance`` along it, at its far end at the phase's end; the
    torch axis within the angle tolerance of the welding axis;
  - move: the tip at least ``lift_height`` (+ ``LIFT_MARGIN``) above the workpiece top;
  - approach: the mirror of the retract onto the next seam's start.
  Transit speeds and accelerations (joints, platform x, y, yaw) within the transit limits, wheel speeds
  within the transit wheel speed, each transit's total duration within [min, max].

Every point carries the torque epigraph rows of the job's shared peaks (P_J, P_W: the largest over the
whole job), the wheel normal loads and the platform keep-out against the workpiece edge its start is
furthest beyond at that point and at the next one (per point, so a platform can drive round the
workpiece; the next point's edge too, so that it cannot cut a corner between two points). Objective:

    w_J (P_J + ρ·mean p_j) + w_W (P_W + ρ·mean p_w) + w_T Σ transit durations
      + Σ_welds (T/T_w) σ (1/T)∫|q̈|²dt + σ_T Σ_transits ∫|T_ref² q̈|² dτ + ε (q5 − q5_ref)²

with the single-seam NLP's ρ, ε and each seam's own σ (:func:`.nlp.smoothness_weight`), weighted by the
seam's share of the welding time T_w (a job of like seams is regularized as one of them is);
w_T = ``solver.weights.time`` (1/s). Parameters p = (w_J, w_W, w_T, ω_s). The keep-out sides and T_ref come
from the start, so the NLP is built per start (no disk cache).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ...dynamics.coupled import coupled_expressions
from ...paths.keepout import platform_corners, workpiece_edges
from ...problem import Problem
from ...problem.job import Job, check_job_transcription
from ..baseline import seam_targets
from ..nlp import (CLEARANCE_MARGIN, LIMIT_MARGIN, PEAK_SPREAD, POSITION_MARGIN, ROLL_REGULARIZATION, Block, clustered,
                   elbow_range, ipopt_options, ipopt_solver, mount_bounds, node_times, quadrature_weights,
                   smoothness_weight, torch_angle_function, torch_error_directions, variable_layout, welding_points)
from ..progress import IterationProgress
from ..structured import PlacedBlock, PointBlock, nlp_derivatives
from ..transcription import HermiteSimpson

TRANSIT_LINE_TOLERANCE = 1e-3  # m, sideways play of the tip about the retract/approach line [E]
LIFT_MARGIN = 0.002  # m above the lift height at the collocation points, so that it holds between them
MIN_PHASE_DURATION = 0.1  # s, shortest retract, move or approach (keeps every phase's grid non-degenerate)
TRANSIT_SMOOTHNESS = 1e-6  # σ_T: on the stored T_ref²·q̈ of the transits; only makes their optimum unique
TRANSIT_SHARES = {"retract": 0.2, "move": 0.6, "approach": 0.2}  # of a transit's nodes
N_JOB_PARAMETERS = 4  # w_J, w_W, w_T, ω_s
MAIN_OUTPUTS = ("tip", "joint", "wheel", "omega", "loads", "keepout")
OBJECTIVE_TERMS = ("joint torque peaks", "wheel torque peaks", "cycle time", "smoothness", "transit smoothness",
                   "roll regularization")
N_MAIN_CONSTANTS = 19  # p0 (3), F (3x3, row-major), keep-out edge (n_x, n_y, d), 1 / velocity scale, next edge


@dataclass(frozen=True, eq=False)
class Phase:
    """One phase of the job NLP. ``nodes``: weld, node times (s) from the seam's start; transit,
    normalized τ. ``points``: global collocation point indices (shared with the neighbours at the ends)."""

    stage: str
    index: int  # seam index (weld) or transit index
    problem: Problem  # the seam welded (weld), or the seam the transit leaves
    nodes: np.ndarray
    points: np.ndarray
    scale: float  # s: velocities stored as scale·q̇, accelerations as scale²·q̈
    duration_var: int | None = None  # index into the r variables (transit), None (weld)
    free: bool = False  # a transit phase without path constraints on the torch (for tests of the timing)

    @property
    def weld(self) -> bool:
        return self.stage == "weld"


def job_phases(job: Job, transit_scales) -> list[Phase]:
    """The phases of ``job`` with their grids: each seam on ``solver.nodes`` intervals (as a single seam),
    each transit on ``transit.nodes`` shared 1:3:1 by retract, move and approach; ``transit_scales`` (s)
    is T_ref of every transit."""
    method = HermiteSimpson()
    phases, next_point, r = [], 0, 0
    n_tr = job.transit.nodes if job.transit else 0
    counts = {k: max(2, int(round(n_tr * s))) for k, s in TRANSIT_SHARES.items()}
    for i, problem in enumerate(job.seams):
        grids = [("weld", i, problem, node_times(problem, problem.solver.nodes), problem.duration, None)]
        if i + 1 < len(job.seams):
            for stage in ("retract", "move", "approach"):
                tau = np.append(clustered(counts[stage]), 1.0)
                grids.append((stage, i, problem, tau, float(transit_scales[i]), r))
                r += 1
        for stage, index, prob, nodes, scale, var in grids:
            n_pts = len(method.point_times(nodes))
            points = next_point + np.arange(n_pts)
            phases.append(Phase(stage, index, prob, np.asarray(nodes, float), points, scale, var))
            next_point = points[-1]
    return phases


def _owner(phases: list[Phase], n_pts: int) -> np.ndarray:
    """The phase whose path constraints hold at each point: a shared point belongs to the weld beside it,
    else retract|move to the retract and move|approach to the approach (the move owns its interior)."""
    owner = np.full(n_pts, -1)
    rank = {"weld": 3, "retract": 2, "approach": 2, "move": 1}
    for k, ph in enumerate(phases):
        pts = ph.points
        take = (owner[pts] < 0) | np.array([rank[ph.stage] > rank[phases[o].stage] if o >= 0 else True
                                            for o in owner[pts]])
        owner[pts[take]] = k
    return owner


def _frame(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors perpendicular to the unit vector u."""
    helper = np.array([1.0, 0.0, 0.0]) if abs(u[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(u, helper)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(u, e1)


def _transit_ends(job: Job, i: int) -> dict:
    """Seam i's end and seam i + 1's start: tip (m) and torch axis (unit, body to tip), world."""
    a, b = job.seams[i], job.seams[i + 1]
    tip_a, axis_a, _ = seam_targets(a, np.array([a.duration]))
    tip_b, axis_b, _ = seam_targets(b, np.array([0.0]))
    return {"retract": (tip_a[0], axis_a[0]), "approach": (tip_b[0], axis_b[0])}


def point_constants(job: Job, phases: list[Phase], owner: np.ndarray, edges: np.ndarray):
    """Per point: the main function's constants (N_MAIN_CONSTANTS, P), the tip rows' bounds (3, P) each, and the angle
    points with their two error directions (6, n)."""
    n_pts = len(owner)
    opts = job.solver
    box = 1.0 / np.sqrt(3.0)
    const = np.zeros((N_MAIN_CONSTANTS, n_pts))
    lo, hi = np.full((3, n_pts), -np.inf), np.full((3, n_pts), np.inf)
    angle_points, angle_dirs = [], []
    method = HermiteSimpson()
    d, lift, top = (job.transit.retract_distance, job.transit.lift_height, job.workpiece.height) if job.transit \
        else (1.0, 1.0, job.workpiece.height)
    for k, ph in enumerate(phases):
        mine = owner[ph.points] == k
        pts = ph.points[mine]
        const[12:15, ph.points] = edges[:, ph.points]
        const[15, ph.points] = 1.0 / ph.scale
        # and the next point's edge: where the side switches, two neighbours share a side they are both
        # beyond, so the platform cannot cut the workpiece's corner between them
        const[16:19, ph.points] = edges[:, np.minimum(ph.points + 1, n_pts - 1)]
        if ph.weld:
            times = method.point_times(ph.nodes)
            target, axis, s = seam_targets(ph.problem, times)
            tol = opts.seam_tolerance
            const[0:3, pts] = target[mine].T
            const[3:12, pts] = (np.eye(3) / tol).ravel()[:, None]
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
            const[0:3, pts] = np.array([0.0, 0.0, top])[:, None]
            const[5, pts] = 1.0 / lift  # F row 0 = e_z / lift
            lo[0, pts] = 1.0 + LIFT_MARGIN / lift
            continue
        origin, axis = _transit_ends(job, ph.index)[ph.stage]
        up = -axis
        e1, e2 = _frame(up)
        tol = TRANSIT_LINE_TOLERANCE
        const[0:3, pts] = origin[:, None]
        const[3:12, pts] = np.concatenate([up / d, e1 / tol, e2 / tol])[:, None]
        lo[:, pts] = np.array([0.0, -box, -box])[:, None]
        hi[:, pts] = np.array([1.0, box, box])[:, None]
        # the retract ends, the approach begins, at the line's far end: not short of it (the lift height is
        # reached there) and at most the line's tolerance beyond
        far = ph.points[-1] if ph.stage == "retract" else ph.points[0]
        lo[0, far], hi[0, far] = 1.0, 1.0 + box * tol / d
        angle_points.append(pts)
        angle_dirs.append(np.repeat(np.concatenate([e1, e2])[:, None], len(pts), axis=1))
    if not angle_points:
        return const, lo, hi, np.zeros(0, int), np.zeros((6, 0))
    return const, lo, hi, np.concatenate(angle_points), np.hstack(angle_dirs)


def keepout_edges(job: Job, q_guess: np.ndarray) -> np.ndarray:
    """(3, P): per point, the workpiece edge (n_x, n_y, d) the start's footprint is furthest beyond."""
    wp = job.workpiece
    edges = workpiece_edges(wp)
    corners = platform_corners(q_guess[:3].T, job.model.platform.footprint)  # (P, 4, 2)
    gaps = np.stack([np.min(corners @ e.normal, axis=1) - e.offset for e in edges], axis=1)
    best = np.argmax(gaps, axis=1)
    return np.array([[edges[b].normal[0], edges[b].normal[1], edges[b].offset] for b in best]).T


def _point_functions(job: Job) -> dict[str, ca.Function]:
    """main(y, c, p): y = (q, s q̇, s² q̈, mount, p_joint, p_wheel) at one point, c = N_MAIN_CONSTANTS ->
    MAIN_OUTPUTS (keepout: the four corners against the point's edge, then against the next point's);
    angle(y, c, p) as in the single-seam NLP; defect(y, c, p) on one transit interval:
    y = (q, v, a at its 3 points, r), c = Δτ -> the Hermite–Simpson defects in τ."""
    model, lim, opts = job.model, job.limits, job.solver
    y, c, p = ca.SX.sym("y", 35), ca.SX.sym("c", N_MAIN_CONSTANTS), ca.SX.sym("p", N_JOB_PARAMETERS)
    inv = c[15]
    q, v, a = y[0:8], y[8:16] * inv, y[16:24] * inv**2
    mount, p_joint, p_wheel = y[24:26], y[26:31], y[31:35]
    dyn = coupled_expressions(model, q, v, a, mount, sign_speed=p[3])
    tau = dyn["tau_arm"] / ca.DM(lim.joint_torque)
    tau_w = dyn["tau_wheel"] / lim.wheel_torque
    frame = ca.reshape(c[3:12], 3, 3).T  # row-major in c
    half = np.asarray(model.platform.footprint) / 2
    cy, sy = ca.cos(q[2]), ca.sin(q[2])
    gaps = [c[k] * (q[0] + cy * px - sy * py) + c[k + 1] * (q[1] + sy * px + cy * py) - c[k + 2]
            for k in (12, 16) for px, py in ((half[0], half[1]), (-half[0], half[1]), (-half[0], -half[1]),
                                            (half[0], -half[1]))]
    outputs = {"tip": ca.mtimes(frame, dyn["ee"] - c[0:3]), "joint": ca.vertcat(tau - p_joint, -tau - p_joint),
               "wheel": ca.vertcat(tau_w - p_wheel, -tau_w - p_wheel), "omega": dyn["omega_wheel"],
               "loads": dyn["normal_loads"], "keepout": ca.vertcat(*gaps)}
    main = ca.Function("main", [y, c, p], ca.cse([outputs[k] for k in MAIN_OUTPUTS]), ["y", "c", "p"],
                       list(MAIN_OUTPUTS))
    angle = torch_angle_function(model, opts, N_JOB_PARAMETERS)
    yd, dt = ca.SX.sym("y", 73), ca.SX.sym("c", 1)
    qq, vv, aa = (ca.reshape(yd[24 * k:24 * k + 24], 8, 3) for k in range(3))
    h = yd[72] * dt[0]
    defects = [qq[:, 2] - qq[:, 0] - h / 6 * (vv[:, 0] + 4 * vv[:, 1] + vv[:, 2]),
               vv[:, 2] - vv[:, 0] - h / 6 * (aa[:, 0] + 4 * aa[:, 1] + aa[:, 2]),
               qq[:, 1] - (qq[:, 0] + qq[:, 2]) / 2 - h / 8 * (vv[:, 0] - vv[:, 2]),
               vv[:, 1] - (vv[:, 0] + vv[:, 2]) / 2 - h / 8 * (aa[:, 0] - aa[:, 2])]
    # the Bezier control points of the cubic q̇ over the interval (from q̇, q̈ at its ends, h q̈/3 inside):
    # q̇ stays between them, so bounding them bounds the speed everywhere between the points
    speed = ca.vertcat(vv[:, 0] + h / 3 * aa[:, 0], vv[:, 2] - h / 3 * aa[:, 2])
    defect = ca.Function("defect", [yd, dt, p], [ca.vertcat(*defects), speed], ["y", "c", "p"], ["defect", "speed"])
    return {"main": main, "angle": angle, "defect": defect}


@dataclass(frozen=True, eq=False)
class JobNLP:
    """The transcribed job for one start (keep-out sides and transit scales fixed by it)."""

    job: Job
    phases: tuple
    transit_scales: np.ndarray  # s, T_ref per transit
    functions: dict
    layout: dict
    n_x: int
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    blocks: tuple
    build_time: float
    verbose: bool = False
    _solvers: dict = field(default_factory=dict, repr=False)

    @property
    def n_points(self) -> int:
        return self.layout["q"][1][1]

    def parameters(self, weights=None, time_weight=None, sign_speed=None) -> np.ndarray:
        w = self.job.solver.weights
        wj, ww = (w.joints, w.wheels) if weights is None else weights
        wt = w.time if time_weight is None else time_weight
        omega_s = self.job.model.platform.smooth_sign_speed if sign_speed is None else sign_speed
        return np.array([wj, ww, wt, omega_s], float)

    def solver(self, warm: bool = False) -> tuple[ca.Function, IterationProgress]:
        """IPOPT on this NLP (the single-seam NLP's settings) and its progress reporter."""
        if warm not in self._solvers:
            opts = self.job.solver
            ipopt = ipopt_options(opts, opts.max_iter, self.verbose, warm)
            self._solvers[warm] = ipopt_solver("job", self.functions, self.n_x, self.lbg, self.ubg, opts.max_iter, ipopt)
        return self._solvers[warm]

    def objective_terms(self, x, p) -> dict[str, float]:
        """Each term of the objective at the primal point ``x`` and parameters ``p`` (torque peaks, cycle
        time, smoothness of the welds and of the transits, roll regularization)."""
        values = np.asarray(self.functions["objective_terms"](x, p)).ravel()
        return dict(zip(OBJECTIVE_TERMS, map(float, values)))

    def durations(self, x) -> np.ndarray:
        """s, every phase's duration (weld: fixed; transit: r·T_ref)."""
        r = np.asarray(x, float)[self.layout["r"][0]]
        return np.array([ph.nodes[-1] - ph.nodes[0] if ph.weld else r[ph.duration_var] * ph.scale
                         for ph in self.phases])

    def unpack(self, x) -> dict:
        """Variables as copies: q (8, P), v and a still scaled per point (see :meth:`phase_motion`)."""
        x = np.asarray(x, float).ravel()
        return {k: x[s].reshape(shape, order="F").copy() for k, (s, shape) in self.layout.items()}

    def phase_motion(self, x, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Phase k's physical node times (s, from its own start) and q, q̇, q̈ at its points (n, 8)."""
        ph, vals = self.phases[k], self.unpack(x)
        dur = self.durations(x)[k]
        nodes = ph.nodes - ph.nodes[0] if ph.weld else ph.nodes * dur
        cols = ph.points
        return (nodes, vals["q"][:, cols].T, vals["v"][:, cols].T / ph.scale, vals["a"][:, cols].T / ph.scale**2)

    def pack(self, values: dict) -> np.ndarray:
        x = np.zeros(self.n_x)
        for k, (s, shape) in self.layout.items():
            if k in values:
                x[s] = np.broadcast_to(np.asarray(values[k], float), shape).ravel(order="F")
        return x

    def mount_bounds(self, mount_offset=None):
        """lbx, ubx with the mount fixed or free as for a single seam (the job's settings are seam 0's)."""
        return mount_bounds(self.job.seams[0], self.layout, self.lbx, self.ubx, mount_offset)


def _variable_bounds(job: Job, phases, layout, n_x, n_r, transit_scales):
    lbx, ubx = np.full(n_x, -np.inf), np.full(n_x, np.inf)

    def view(name):
        s, shape = layout[name]
        return lbx[s].reshape(shape, order="F"), ubx[s].reshape(shape, order="F"), s

    q_lo, q_hi, qs = view("q")
    v_lo, v_hi, vs = view("v")
    a_lo, a_hi, as_ = view("a")
    lim = job.limits
    for ph in phases:
        pts = ph.points
        qlim = lim.joint_position.copy()
        e_lo, e_hi = elbow_range(ph.problem)
        qlim[2] = ([max(qlim[2, 0], -e_hi), min(qlim[2, 1], -e_lo)] if ph.problem.torch.elbow == "up"
                   else [max(qlim[2, 0], e_lo), min(qlim[2, 1], e_hi)])
        q_lo[3:, pts] = (qlim[:, 0] + POSITION_MARGIN)[:, None]
        q_hi[3:, pts] = (qlim[:, 1] - POSITION_MARGIN)[:, None]
        if ph.weld:
            vmax = lim.joint_speed * ph.scale * (1 - LIMIT_MARGIN)
            v_lo[3:, pts], v_hi[3:, pts] = -vmax[:, None], vmax[:, None]
            for end in (pts[0], pts[-1]):  # at rest at both ends of every weld
                v_lo[:, end] = v_hi[:, end] = a_lo[:, end] = a_hi[:, end] = 0.0
            continue
        tl = job.transit.limits
        speed = np.concatenate([[tl.platform_speed] * 2, [tl.yaw_rate], tl.joint_speed]) * ph.scale
        acc = np.concatenate([[tl.platform_acceleration] * 2, [tl.yaw_acceleration], tl.joint_acceleration]) * ph.scale**2
        # a weld's end keeps its rest bounds (a later weld sets its own start at rest after this)
        inner = np.array([k for k in pts if not ((v_lo[:, k] == 0).all() and (v_hi[:, k] == 0).all())], int)
        if inner.size:
            cap = speed * (1 - LIMIT_MARGIN)
            v_lo[:, inner], v_hi[:, inner] = -cap[:, None], cap[:, None]
            a_lo[:, inner], a_hi[:, inner] = (-acc * (1 - LIMIT_MARGIN))[:, None], (acc * (1 - LIMIT_MARGIN))[:, None]
    lbx[qs], ubx[qs] = q_lo.ravel(order="F"), q_hi.ravel(order="F")
    lbx[vs], ubx[vs] = v_lo.ravel(order="F"), v_hi.ravel(order="F")
    lbx[as_], ubx[as_] = a_lo.ravel(order="F"), a_hi.ravel(order="F")
    for name in ("p_joint", "p_wheel", "P"):
        s, _ = layout[name]
        lbx[s], ubx[s] = 0.0, 1.0 - LIMIT_MARGIN
    r0 = layout["r"][0].start
    for ph in phases:
        if not ph.weld:
            lbx[r0 + ph.duration_var] = MIN_PHASE_DURATION / ph.scale
            ubx[r0 + ph.duration_var] = job.transit.max_duration / ph.scale
    return lbx, ubx


def build_job_nlp(job: Job, q_guess: np.ndarray, transit_scales, verbose: bool = False,
                  phases: list[Phase] | None = None) -> JobNLP:
    """Transcribe ``job`` for a start whose joint positions at the collocation points are ``q_guess``
    (8, P) (for the keep-out sides) and whose transits take ``transit_scales`` (s). ``phases``: another
    phase list than :func:`job_phases` gives (the same point numbering rules)."""
    check_job_transcription(job.solver.transcription, job.source or job.name)  # jobs built in code skip the loader
    start = time.perf_counter()
    method = HermiteSimpson()
    phases = job_phases(job, transit_scales) if phases is None else list(phases)
    n_pts = int(phases[-1].points[-1]) + 1
    n_r = sum(1 for ph in phases if not ph.weld)
    layout, n_x = variable_layout(n_pts, (("r", (n_r,)),))
    owner = _owner(phases, n_pts)
    edges = keepout_edges(job, q_guess)
    const, tip_lo, tip_hi, angle_pts, angle_dirs = point_constants(job, phases, owner, edges)
    fns = _point_functions(job)
    lim = job.limits

    x = ca.MX.sym("x", n_x)
    p = ca.MX.sym("p", N_JOB_PARAMETERS)

    def var(name):
        s, shape = layout[name]
        return ca.reshape(x[s], *shape) if len(shape) == 2 else x[s]

    def column(name, rows, points):
        return layout[name][0].start + 8 * np.asarray(points)[None, :] + np.arange(rows)[:, None]

    def shared(name, n):
        s, _ = layout[name]
        return np.repeat(np.arange(s.start, s.stop)[:, None], n, axis=1)

    every = np.arange(n_pts)
    main = PointBlock(fns["main"], np.vstack([column("q", 8, every), column("v", 8, every), column("a", 8, every),
                                              shared("mount", n_pts), shared("p_joint", n_pts),
                                              shared("p_wheel", n_pts)]), const)
    angle = PointBlock(fns["angle"], np.vstack([column("q", 8, angle_pts), shared("mount", len(angle_pts))]), angle_dirs)
    # transit intervals: (first point, phase) of every interval of a transit phase
    intervals = [(ph.points[2 * j], ph, ph.nodes[j + 1] - ph.nodes[j]) for ph in phases if not ph.weld
                 for j in range(len(ph.nodes) - 1)]
    r_start = layout["r"][0].start
    defect_index = np.array([np.concatenate([column(name, 8, [k, k + 1, k + 2]).ravel(order="F")
                                             for name in ("q", "v", "a")] + [[r_start + ph.duration_var]])
                             for k, ph, _ in intervals]).T if intervals else None

    q, v, a = var("q"), var("v"), var("a")
    p_joint, p_wheel, peak = var("p_joint"), var("p_wheel"), var("P")
    w_max = lim.wheel_speed * (1 - LIMIT_MARGIN)
    w_transit = (job.transit.limits.wheel_speed if job.transit else lim.wheel_speed) * (1 - LIMIT_MARGIN)
    is_weld = np.array([phases[o].weld for o in owner])
    omega_hi = np.where(is_weld, w_max, w_transit)
    n_min = lim.min_normal_load + LIMIT_MARGIN * abs(lim.min_normal_load) + 0.1
    spec = []  # (name, kind, rows per point, points, lo (per_point, n), hi, expression or block output)
    for ph in phases:
        if ph.weld:
            cols = ph.points
            h = ca.DM(np.diff(ph.nodes)).T
            for i, d in enumerate(method.defects(h, q[:, cols], v[:, cols] / ph.scale, a[:, cols] / ph.scale**2)):
                spec.append((f"collocation defect {i} (seam {ph.index})", "affine", 8, ph.points[0:-2:2], 0.0, 0.0, d))
    if intervals:
        starts = np.array([k for k, _, _ in intervals])
        spec.append(("transit collocation defect", ("defect", "defect"), 32, starts, 0.0, 0.0, None))
        tl = job.transit.limits
        speed = np.concatenate([[tl.platform_speed] * 2, [tl.yaw_rate], tl.joint_speed])
        cap = np.stack([np.tile(speed * ph.scale * (1 - LIMIT_MARGIN), 2) for _, ph, _ in intervals], axis=1)
        spec.append(("transit speed between points", ("defect", "speed"), 16, starts, -cap, cap, None))
    spec += [
        ("torch tip", ("main", "tip"), 3, every, tip_lo, tip_hi, None),
    ] + ([("torch angle", ("angle", "angle"), 2, angle_pts, -1.0, 1.0, None)] if len(angle_pts) else []) + [
        ("joint torque", ("main", "joint"), 10, every, -np.inf, 0.0, None),
        ("wheel torque", ("main", "wheel"), 8, every, -np.inf, 0.0, None),
        ("worst joint peak", "affine", 5, np.zeros(1, int), 0.0, np.inf, peak[0] - p_joint),
        ("worst wheel peak", "affine", 4, np.zeros(1, int), 0.0, np.inf, peak[1] - p_wheel),
        ("wheel speed", ("main", "omega"), 4, every, -omega_hi[None, :], omega_hi[None, :], None),
        ("wheel normal load", ("main", "loads"), 4, every, n_min, np.inf, None),
        ("platform keep-out", ("main", "keepout"), 8, every, lim.keepout_clearance + CLEARANCE_MARGIN, np.inf, None),
    ]
    r = var("r")
    # a transit's q̈ is a quadratic on each interval through its three points; it stays within the
    # acceleration limits over the whole interval when its Bezier control point 2 a_m - (a_0 + a_1)/2 does
    # (convex hull; at the points themselves the variable bounds hold it): affine rows
    for ph in phases:
        if ph.weld or ph.free:
            continue
        tl = job.transit.limits
        acc = np.concatenate([[tl.platform_acceleration] * 2, [tl.yaw_acceleration], tl.joint_acceleration])
        cap = (acc * ph.scale**2 * (1 - LIMIT_MARGIN))[:, None]
        pts = ph.points
        control = 2 * a[:, pts[1::2]] - (a[:, pts[0:-2:2]] + a[:, pts[2::2]]) / 2
        spec.append((f"transit acceleration between points ({ph.stage} {ph.index})", "affine", 8, pts[0:-2:2],
                     -cap, cap, control))
    transits = sorted({ph.index for ph in phases if not ph.weld})
    if transits:
        total = ca.vertcat(*[sum(r[ph.duration_var] * ph.scale for ph in phases if not ph.weld and ph.index == i)
                             for i in transits])
        spec.append(("transit duration", "affine", 1, np.array(transits), job.transit.min_duration,
                     job.transit.max_duration, total))

    blocks = {"main": main, "angle": angle} if len(angle_pts) else {"main": main}
    if intervals:
        blocks["defect"] = PointBlock(fns["defect"], defect_index,
                                      np.array([[dt for _, _, dt in intervals]], float))
    outputs = {name: dict(zip(pb.fn.name_out(), pb.outputs(x, p))) for name, pb in blocks.items()}
    g, affine_rows, lbg, ubg, out_blocks = [], [], [], [], []
    rows_of = {name: [None] * len(pb.fn.name_out()) for name, pb in blocks.items()}
    start_row = 0
    for name, kind, per, pts, lo, hi, expr in spec:
        size = per * len(pts)
        rows = start_row + np.arange(size)
        if kind == "affine":
            affine_rows.append(rows)
        else:
            fn_name, out = kind
            expr = outputs[fn_name][out]
            rows_of[fn_name][blocks[fn_name].fn.name_out().index(out)] = rows.reshape(len(pts), per).T
        expr = ca.vec(expr)
        if expr.shape[0] != size:
            raise AssertionError(f"constraint block {name}: {expr.shape[0]} rows, expected {size}")
        g.append(expr)
        lbg.append(np.broadcast_to(lo, (per, len(pts))).ravel(order="F"))
        ubg.append(np.broadcast_to(hi, (per, len(pts))).ravel(order="F"))
        out_blocks.append(Block(name, start_row, size, per, np.asarray(pts)))
        start_row += size
    placed = [PlacedBlock(blocks[name], np.vstack(rows)) for name, rows in rows_of.items()]

    roll = np.array([phases[o].problem.torch.roll for o in owner])  # each seam's own q5 (a transit: the one before)
    welding_time = sum(ph.scale for ph in phases if ph.weld)  # s
    terms = dict.fromkeys(OBJECTIVE_TERMS, 0)
    terms.update({"joint torque peaks": p[0] * (peak[0] + PEAK_SPREAD * ca.sum1(p_joint) / 5),
                  "wheel torque peaks": p[1] * (peak[1] + PEAK_SPREAD * ca.sum1(p_wheel) / 4),
                  "roll regularization": ROLL_REGULARIZATION * ca.sumsqr(q[7, :] - ca.DM(roll).T) / n_pts})
    for ph in phases:
        acc = a[:, ph.points]
        quad = quadrature_weights(method, ph.nodes)
        if ph.weld:  # (T/T_w) σ/T ∫|q̈|² dt = σ/T_w ∫|q̈|² dt, q̈ = a / T²
            terms["smoothness"] += (smoothness_weight(ph.problem) / welding_time
                                    * ca.sum2(ca.sum1(acc**2) * ca.DM(quad).T) / ph.scale**4)
        else:
            terms["transit smoothness"] += TRANSIT_SMOOTHNESS * ca.sum2(ca.sum1(acc**2) * ca.DM(quad).T)
            terms["cycle time"] += p[2] * r[ph.duration_var] * ph.scale
    objective = sum(terms.values())
    functions = nlp_derivatives(x, p, objective, ca.vertcat(*g), np.concatenate(affine_rows), placed)
    functions["objective_terms"] = ca.Function("objective_terms", [x, p], [ca.vertcat(*(ca.MX(v) if isinstance(v, int)
                                                                                         else v for v in terms.values()))])
    lbx, ubx = _variable_bounds(job, phases, layout, n_x, n_r, transit_scales)
    nlp = JobNLP(job, tuple(phases), np.asarray(transit_scales, float), functions, layout, n_x, lbx, ubx,
                 np.concatenate(lbg).astype(float), np.concatenate(ubg).astype(float), tuple(out_blocks), 0.0, verbose)
    nlp.solver(warm=False)
    object.__setattr__(nlp, "build_time", time.perf_counter() - start)
    return nlp

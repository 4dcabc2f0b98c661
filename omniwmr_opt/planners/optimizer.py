"""Direct-collocation optimizer: split the seam between arm and platform, choose the mount offset, and
minimize the torque peaks (CasADi + IPOPT, exact derivatives).

Formulation (see the README for the equations). Over the problem's fixed time grid (the seam's time
law; its corners are nodes), the decision variables are q, q̇, q̈ of all 8 coordinates at every
collocation point, the mount offset m (shared by all points; fixed by equal bounds when the problem
does not free it), and epigraph variables p_j ≥ |τ_j(t)|/τ_j,max for each joint and wheel, with
P_J ≥ p_j over joints and P_W ≥ p_w over wheels. Minimize

    w_J (P_J + ρ·mean_j p_j) + w_W (P_W + ρ·mean_w p_w) + σ/T ∫ |q̈|² dt + ε (q5 − q5_ref)²,

ρ = 0.1, σ = ``solver.smoothness``, ε = 1e-6, subject to the collocation defects, the torch tip on
the scheduled seam point (box of ± ``seam_tolerance`` per axis) and the torch axis within
``angle_tolerance_deg`` of the requested one at every point, joint position/speed limits, reach margin
(a bound on the elbow angle), wheel speed limits, p ≤ 1 (torque limits), minimum wheel normal load,
the platform footprint keeping its clearance from the workpiece (on the side the baseline starts on),
and rest at both ends.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np
from tqdm import tqdm

from ..dynamics import dynamics_functions, evaluate_coupled
from ..dynamics.kinematics import ArmGeometry
from ..errors import InfeasibleError
from ..paths.keepout import platform_corners, workpiece_edges
from ..plan import Plan
from ..problem import Problem
from .baseline import output_grid, seam_targets
from .evaluation import evaluate_motion
from .transcription import transcription

PEAK_SPREAD = 0.1  # ρ: weight of the mean per-actuator peak beside the worst one
ROLL_REGULARIZATION = 1e-6  # ε: pins the roll joint, which the tip does not see
SUCCESS = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
LOG_EVERY = 25
# IPOPT restarted from a solution: keep its multipliers and stay near the boundary (casadi#3666, Ipopt#203).
# The adaptive barrier matters most: with the monotone one a neighbouring mount point took 50-140
# iterations (the small fixed barrier stalls where the smoothed rolling-resistance sign is steep), with
# the adaptive one mostly 7-30, to equal or lower objectives (measured on the case 2 mount sweep).
WARM_START_OPTIONS = {"warm_start_init_point": "yes", "mu_init": 1e-6, "mu_strategy": "adaptive",
                      "warm_start_bound_push": 1e-9, "warm_start_bound_frac": 1e-9,
                      "warm_start_slack_bound_push": 1e-9, "warm_start_slack_bound_frac": 1e-9,
                      "warm_start_mult_bound_push": 1e-9}
# Limits are imposed this far inside at the collocation points so that they still hold between them,
# where the fine-grid verification checks them.
LIMIT_MARGIN = 0.005  # relative, on torque, speed and load limits
CLEARANCE_MARGIN = 0.001  # m, on the keep-out clearance
POSITION_MARGIN = np.deg2rad(0.1)  # rad, on the joint position limits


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
    parts = [t0 + d * _clustered(k) for t0, d, k in zip(law.segment_times, durations, share)]
    return np.concatenate(parts + [[law.duration]])


NODE_CLUSTERING = 0.8  # node spacing is (1 - 0.8)/(1 + 0.8) = 1/9 as wide at a segment's ends as mid-way


def _clustered(n: int) -> np.ndarray:
    """n points in [0, 1) denser toward both ends, where the time law's jerk-limited ramps are."""
    u = np.arange(n) / n
    return u - NODE_CLUSTERING * np.sin(2 * np.pi * u) / (2 * np.pi)


@dataclass(frozen=True)
class Block:
    """A named group of constraints g[start:start+size], laid out point-major (``per_point`` each)."""

    name: str
    start: int
    size: int
    per_point: int
    points: np.ndarray  # collocation point of each group of per_point rows
    labels: tuple = ()
    unit: str = ""


@dataclass(frozen=True, eq=False)
class CollocationNLP:
    """The transcribed problem, built once; solve it with different mount bounds and initial guesses."""

    problem: Problem
    method: object
    nodes: np.ndarray
    times: np.ndarray
    solver: ca.Function
    layout: dict  # variable name -> (slice, shape)
    n_x: int
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    blocks: tuple
    constraints: ca.Function  # (x, keep-out side) -> g, for diagnosis and screening starts
    objective: ca.Function  # (x, p = (w_J, w_W, keep-out side)) -> f
    reporter: object = field(default=None, repr=False)
    _nlp: dict = field(default_factory=dict, repr=False)
    _options: dict = field(default_factory=dict, repr=False)
    _warm_solver: list = field(default_factory=list, repr=False)

    def warm_solver(self) -> ca.Function:
        """The same NLP with IPOPT's warm-start settings (primal and dual start, small barrier), built
        on first use."""
        if not self._warm_solver:
            opts = dict(self._options)
            opts["ipopt"] = {**opts["ipopt"], **WARM_START_OPTIONS}
            self._warm_solver.append(ca.nlpsol("collocation_warm", "ipopt", self._nlp, opts))
        return self._warm_solver[0]

    @property
    def duration(self) -> float:
        return float(self.nodes[-1] - self.nodes[0])

    def assess(self, x, keepout, weights, mount_offset=None) -> tuple[float, float]:
        """Objective and largest constraint violation (in the constraints' own scaled units, bounds on the
        variables included) of the primal point ``x`` with the mount fixed at ``mount_offset``."""
        lbx, ubx = self.mount_bounds(mount_offset)
        x = np.asarray(x, float)
        g = np.asarray(self.constraints(x, keepout)).ravel()
        viol = np.concatenate([self.lbg - g, g - self.ubg, lbx - x, x - ubx])
        f = float(self.objective(x, np.concatenate([np.asarray(weights, float), np.asarray(keepout, float)])))
        return f, float(np.max(viol[np.isfinite(viol)], initial=0.0))

    def unpack(self, x) -> dict:
        """Variables in physical units (v in m/s or rad/s, a in m/s² or rad/s²), as copies: editing them
        leaves ``x`` as it was."""
        x = np.asarray(x, float).ravel()
        out = {k: x[s].reshape(shape, order="F").copy() for k, (s, shape) in self.layout.items()}
        out["v"] = out["v"] / self.duration
        out["a"] = out["a"] / self.duration**2
        return out

    def pack(self, values: dict) -> np.ndarray:
        """Inverse of :meth:`unpack`."""
        x = np.zeros(self.n_x)
        scale = {"v": self.duration, "a": self.duration**2}
        for k, (s, shape) in self.layout.items():
            if k in values:
                x[s] = (np.broadcast_to(np.asarray(values[k], float), shape) * scale.get(k, 1.0)).ravel(order="F")
        return x

    def mount_bounds(self, mount_offset=None) -> tuple[np.ndarray, np.ndarray]:
        """lbx, ubx with the mount fixed at ``mount_offset`` or, if None, free within the problem's bounds
        (when the problem frees it; else fixed at the problem's offset)."""
        lbx, ubx = self.lbx.copy(), self.ubx.copy()
        sl = self.layout["mount"][0]
        if mount_offset is None and self.problem.mount_free:
            lbx[sl], ubx[sl] = self.problem.mount_bounds[:, 0], self.problem.mount_bounds[:, 1]
        else:
            m = np.asarray(self.problem.mount_offset if mount_offset is None else mount_offset, float)
            lbx[sl], ubx[sl] = m, m
        return lbx, ubx


class _Progress(ca.Callback):
    """IPOPT iterations condensed to a progress bar: iteration, objective, infeasibility, time."""

    def __init__(self, name, nlp_sizes, lbg, ubg, max_iter):
        ca.Callback.__init__(self)
        self.nx, self.ng = nlp_sizes
        self.lbg, self.ubg = lbg, ubg
        self.max_iter = max_iter
        self.bar = None
        self.enabled = False
        self.start = time.perf_counter()
        self.construct(name, {})

    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return "ret"

    def get_sparsity_in(self, i):
        n = ca.nlpsol_out(i)
        if n == "f":
            return ca.Sparsity.scalar()
        if n in ("x", "lam_x"):
            return ca.Sparsity.dense(self.nx)
        if n in ("g", "lam_g"):
            return ca.Sparsity.dense(self.ng)
        return ca.Sparsity(0, 0)

    def reset(self, enabled: bool, label: str):
        self.enabled, self.label, self.iteration = enabled, label, 0
        self.start = time.perf_counter()
        if self.bar is not None:
            self.bar.close()
        # a live bar on a terminal; a condensed line every LOG_EVERY iterations in a log
        self.bar = tqdm(total=self.max_iter, desc=label, unit="it", leave=False) if enabled and sys.stderr.isatty() else None

    def eval(self, arg):
        if not self.enabled:
            return [0]
        self.iteration += 1
        names = ca.nlpsol_out()
        g = np.asarray(arg[names.index("g")]).ravel()
        inf = max(0.0, float(np.max(np.maximum(self.lbg - g, g - self.ubg), initial=0.0)))
        obj, elapsed = float(arg[names.index("f")]), time.perf_counter() - self.start
        if self.bar is not None:
            self.bar.update(1)
            self.bar.set_postfix(obj=f"{obj:.5g}", inf=f"{inf:.1e}", t=f"{elapsed:.1f}s")
        elif self.iteration % LOG_EVERY == 1:
            print(f"{self.label}: iteration {self.iteration - 1:4d}  objective {obj:.6g}  infeasibility {inf:.1e}  "
                  f"time {elapsed:.1f} s", file=sys.stderr, flush=True)
        return [0]

    def close(self):
        if self.bar is not None:
            self.bar.close()
            self.bar = None


def keepout_side(problem: Problem, pose0) -> tuple[np.ndarray, float]:
    """The workpiece edge (outward normal n, offset d: the box is n·p <= d) the platform keeps to: the one
    its footprint is furthest beyond at the pose ``pose0`` (x, y, yaw) where a start begins."""
    edges = workpiece_edges(problem.workpiece)
    corners = platform_corners(pose0, problem.model.platform.footprint)[0]
    gaps = [np.min(corners @ e.normal) - e.offset for e in edges]
    best = edges[int(np.argmax(gaps))]
    return best.normal, best.offset


def build_nlp(problem: Problem, n_intervals: int | None = None, method: str | None = None, verbose: bool = False,
              jit: bool | None = None) -> CollocationNLP:
    """Transcribe ``problem`` into an NLP (see module doc); the keep-out side is chosen per solve."""
    opts = problem.solver
    method_obj = transcription(method or opts.transcription)
    nodes = node_times(problem, n_intervals or opts.nodes)
    times = method_obj.point_times(nodes)
    n_pts = len(times)
    model, lim = problem.model, problem.limits
    fns = dynamics_functions(model)
    use_jit = opts.jit if jit is None else jit

    # decision variables
    layout, offset = {}, 0
    for name, shape in (("q", (8, n_pts)), ("v", (8, n_pts)), ("a", (8, n_pts)), ("mount", (2,)),
                        ("p_joint", (5,)), ("p_wheel", (4,)), ("P", (2,))):
        size = int(np.prod(shape))
        layout[name] = (slice(offset, offset + size), shape)
        offset += size
    x = ca.MX.sym("x", offset)

    def var(name):
        s, shape = layout[name]
        return ca.reshape(x[s], *shape) if len(shape) == 2 else x[s]

    # velocities and accelerations are stored in normalized time (T q̇, T² q̈): at welding speeds they
    # are otherwise 10⁻² and 10⁻⁴ of the positions, and IPOPT's steps are badly scaled
    duration = float(nodes[-1] - nodes[0])
    q, mount = var("q"), var("mount")
    v, a = var("v") / duration, var("a") / duration**2
    p_joint, p_wheel, peak = var("p_joint"), var("p_wheel"), var("P")
    mounts = ca.repmat(mount, 1, n_pts)

    coupled, tool = fns.coupled, fns.tool_pose
    if use_jit:
        # compile the dynamics (not the whole NLP: its expanded C is enormous, gcc runs for many minutes);
        # the NLP then stays an MX graph calling the compiled functions and their derivatives
        from ..dynamics.batch import jit_compiled

        coupled, tool = jit_compiled(coupled) or coupled, jit_compiled(tool) or tool
    dyn = coupled.map(n_pts)(q, v, a, mounts)
    tau_arm, tau_wheel, omega_wheel, loads = dyn[0], dyn[1], dyn[2], dyn[3]
    tcp, axis = tool.map(n_pts)(q, mounts)

    # targets along the seam
    target, target_axis, s = seam_targets(problem, times)
    corner_times = problem.seam_law.segment_times[1:]
    at_corner = np.isin(np.round(times, 12), np.round(corner_times, 12))

    g, lbg, ubg, blocks = [], [], [], []
    every = np.arange(n_pts)

    def add(name, expr, lo, hi, points, per_point, labels=(), unit=""):
        expr = ca.vec(expr)
        size = expr.shape[0]
        start = sum(len(b) for b in lbg)
        g.append(expr)
        lbg.append(np.broadcast_to(lo, (size,)).astype(float))
        ubg.append(np.broadcast_to(hi, (size,)).astype(float))
        blocks.append(Block(name, start, size, per_point, np.asarray(points), tuple(labels), unit))

    h = ca.DM(np.diff(nodes)).T
    interval_start = method_obj.node_index(len(nodes))[:-1]  # the point where each interval begins
    for i, d in enumerate(method_obj.defects(h, q, v, a)):
        add(f"collocation defect {i}", d, 0.0, 0.0, interval_start, 8)
    tol = opts.seam_tolerance
    # the box inscribed in the tolerance ball, in units of the tolerance (IPOPT's tolerances are absolute)
    box = 1.0 / np.sqrt(3.0)
    add("torch tip off the seam", (tcp - ca.DM(target.T)) / tol, -box, box, every, 3, ("x", "y", "z"),
        f"x {tol * 1e3:g} mm")
    # torch axis: its components along the travel direction and across the seam, both perpendicular to
    # the requested axis, within ±sin(tolerance) (travel and work angle errors); a dot product with the
    # requested axis would have no gradient where it is best, and IPOPT would stall on it
    welding = np.flatnonzero(~at_corner)
    travel_dir, across_dir = _torch_error_directions(problem.seam.tangent(s)[welding], target_axis[welding])
    sin_tol = np.sin(np.deg2rad(opts.angle_tolerance_deg))
    a_w = axis[:, welding]
    add("torch angle", ca.vertcat(ca.sum1(a_w * ca.DM(travel_dir.T)), ca.sum1(a_w * ca.DM(across_dir.T))) / sin_tol,
        -1.0, 1.0, welding, 2, ("travel", "work"), f"x sin({opts.angle_tolerance_deg:g} deg)")
    scale_j = ca.DM(1.0 / lim.joint_torque)
    norm_tau = tau_arm * ca.repmat(scale_j, 1, n_pts)
    pj = ca.repmat(p_joint, 1, n_pts)
    add("joint torque", ca.vertcat(norm_tau - pj, -norm_tau - pj), -np.inf, 0.0, every, 10,
        tuple(f"q{i} {sgn}" for sgn in "+-" for i in range(1, 6)), "of limit")
    norm_w = tau_wheel / lim.wheel_torque
    pw = ca.repmat(p_wheel, 1, n_pts)
    add("wheel torque", ca.vertcat(norm_w - pw, -norm_w - pw), -np.inf, 0.0, every, 8,
        tuple(f"{w} {sgn}" for sgn in "+-" for w in ("FL", "FR", "RL", "RR")), "of limit")
    add("worst joint peak", peak[0] - p_joint, 0.0, np.inf, np.zeros(5, int), 5)
    add("worst wheel peak", peak[1] - p_wheel, 0.0, np.inf, np.zeros(4, int), 4)
    w_max = lim.wheel_speed * (1 - LIMIT_MARGIN)
    add("wheel speed", omega_wheel, -w_max, w_max, every, 4, ("FL", "FR", "RL", "RR"), "rad/s")
    n_min = lim.min_normal_load + LIMIT_MARGIN * abs(lim.min_normal_load) + 0.1
    add("wheel normal load", loads, n_min, np.inf, every, 4, ("FL", "FR", "RL", "RR"), "N")

    # the workpiece edge the platform keeps beyond is an NLP parameter (outward normal, offset), so one
    # NLP serves starts on every side of the workpiece
    side = ca.MX.sym("keepout_side", 3)
    half = np.asarray(model.platform.footprint) / 2
    c, sn = ca.cos(q[2, :]), ca.sin(q[2, :])
    corner_gaps = []
    for cx, cy in ((half[0], half[1]), (-half[0], half[1]), (-half[0], -half[1]), (half[0], -half[1])):
        px = q[0, :] + c * cx - sn * cy
        py = q[1, :] + sn * cx + c * cy
        corner_gaps.append(side[0] * px + side[1] * py - side[2])
    add("platform keep-out", ca.vertcat(*corner_gaps), lim.keepout_clearance + CLEARANCE_MARGIN, np.inf, every, 4,
        ("corner FL", "corner RL", "corner RR", "corner FR"), "m")

    # objective; the joint/wheel weights are NLP parameters, so a weight sweep reuses this NLP
    weights = ca.MX.sym("weights", 2)
    quad = _quadrature_weights(method_obj, nodes)
    smooth = ca.sum2(ca.sum1(a**2) * ca.DM(quad).T) / (nodes[-1] - nodes[0])
    objective = (weights[0] * (peak[0] + PEAK_SPREAD * ca.sum1(p_joint) / 5)
                 + weights[1] * (peak[1] + PEAK_SPREAD * ca.sum1(p_wheel) / 4)
                 + opts.smoothness * smooth
                 + ROLL_REGULARIZATION * ca.sumsqr(q[7, :] - problem.torch.roll) / n_pts)

    # variable bounds
    lbx, ubx = np.full(offset, -np.inf), np.full(offset, np.inf)

    def bound(name, lo, hi, rows=None, cols=None):
        s, shape = layout[name]
        lo_a, hi_a = lbx[s].reshape(shape, order="F"), ubx[s].reshape(shape, order="F")
        idx = (slice(None) if rows is None else rows, slice(None) if cols is None else cols)[:len(shape)]
        lo_a[idx], hi_a[idx] = lo, hi
        lbx[s], ubx[s] = lo_a.ravel(order="F"), hi_a.ravel(order="F")

    qlim = lim.joint_position.copy()
    elbow_lo, elbow_hi = _elbow_range(problem)
    if problem.torch.elbow == "up":
        qlim[2] = [max(qlim[2, 0], -elbow_hi), min(qlim[2, 1], -elbow_lo)]
    else:
        qlim[2] = [max(qlim[2, 0], elbow_lo), min(qlim[2, 1], elbow_hi)]
    for j in range(5):
        bound("q", qlim[j, 0] + POSITION_MARGIN, qlim[j, 1] - POSITION_MARGIN, rows=3 + j)
        v_max = lim.joint_speed[j] * duration * (1 - LIMIT_MARGIN)
        bound("v", -v_max, v_max, rows=3 + j)
    for k in (0, n_pts - 1):  # at rest at both ends
        bound("v", 0.0, 0.0, cols=k)
        bound("a", 0.0, 0.0, cols=k)
    bound("p_joint", 0.0, 1.0 - LIMIT_MARGIN)  # p <= 1 is the torque limit
    bound("p_wheel", 0.0, 1.0 - LIMIT_MARGIN)
    bound("P", 0.0, 1.0 - LIMIT_MARGIN)

    nlp = {"x": x, "p": ca.vertcat(weights, side), "f": objective, "g": ca.vertcat(*g)}
    n_g = sum(len(b) for b in lbg)
    lbg_a, ubg_a = np.concatenate(lbg), np.concatenate(ubg)
    reporter = _Progress("progress", (offset, n_g), lbg_a, ubg_a, opts.max_iter)
    solver_opts = {
        "expand": not use_jit,
        "print_time": False,
        "iteration_callback": reporter,
        # MUMPS with AMF ordering: the KKT matrix is banded in time plus a few dense columns (mount,
        # peaks); METIS (the automatic choice at N = 400) costs twice as much per iteration there, AMD
        # twice as much at N = 100 (measured)
        "ipopt": {"max_iter": opts.max_iter, "tol": opts.tol, "print_level": 5 if verbose else 0,
                  "sb": "yes", "acceptable_tol": 1e-4, "acceptable_iter": 10, "mumps_pivot_order": 2},
    }
    solver = ca.nlpsol("collocation", "ipopt", nlp, solver_opts)
    constraints = ca.Function("g", [x, side], [nlp["g"]])  # g does not depend on the weights
    objective_fn = ca.Function("f", [x, nlp["p"]], [objective])
    return CollocationNLP(problem, method_obj, nodes, times, solver, layout, offset, lbx, ubx, lbg_a, ubg_a,
                          tuple(blocks), constraints, objective_fn, reporter, nlp, solver_opts)


def _torch_error_directions(tangent: np.ndarray, target_axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors perpendicular to the requested torch axis: along the travel direction and across."""
    travel = tangent - np.sum(tangent * target_axis, axis=1, keepdims=True) * target_axis
    travel /= np.linalg.norm(travel, axis=1, keepdims=True)
    return travel, np.cross(target_axis, travel)


def _elbow_range(problem: Problem) -> tuple[float, float]:
    """|q3| range (rad) that keeps the wrist centre inside the reach annulus by the reach margin:
    D² = a2² + a3² + 2 a2 a3 cos q3 is the shoulder-to-wrist distance."""
    geo, m = ArmGeometry.of(problem.model), problem.limits.reach_margin
    def angle(d):
        c = (d**2 - geo.a2**2 - geo.a3**2) / (2 * geo.a2 * geo.a3)
        return float(np.arccos(np.clip(c, -1.0, 1.0)))
    return angle(geo.max_reach - m), angle(geo.min_reach + m)


def _quadrature_weights(method, nodes) -> np.ndarray:
    """Weights of ∫ f dt over the collocation points (trapezoid, or Simpson for Hermite–Simpson)."""
    h = np.diff(nodes)
    if method.name == "hermite_simpson":
        w = np.zeros(2 * len(nodes) - 1)
        w[0:-2:2] += h / 6
        w[1::2] += 4 * h / 6
        w[2::2] += h / 6
        return w
    w = np.zeros(len(nodes))
    w[:-1] += h / 2
    w[1:] += h / 2
    return w


@dataclass(frozen=True, eq=False)
class Solution:
    """An NLP solution: primal/dual values (for warm starts), the verified plan and solver facts."""

    plan: Plan
    x: np.ndarray
    lam_x: np.ndarray
    lam_g: np.ndarray
    objective: float
    status: str
    success: bool
    iterations: int
    solve_time: float
    mount_offset: np.ndarray
    nlp: CollocationNLP
    weights: np.ndarray  # (w_J, w_W) used
    keepout: np.ndarray  # (n_x, n_y, d): the workpiece edge n·p <= d the platform kept beyond
    starts: tuple = ()  # one report per start of a multi-start (see planners.basins)

    def info(self) -> dict:
        info = {"solver": {"status": self.status, "success": self.success, "iterations": self.iterations,
                           "time_s": self.solve_time, "objective": self.objective,
                           "transcription": self.nlp.method.name, "nodes": len(self.nlp.nodes) - 1}}
        if self.starts:
            info["starts"] = list(self.starts)
        return info


def initial_guess(nlp: CollocationNLP, plan: Plan, mount_offset=None) -> np.ndarray:
    """Primal start from a plan: its platform motion, and the arm joints re-solved by IK at every
    collocation point so that the start lies on the seam (a spline through the plan's joints would not);
    velocities and accelerations from a clamped cubic spline through those IK values. Falls back to the
    plan's own joints where the IK fails. Peaks from the plan's torques."""
    from scipy.interpolate import CubicSpline

    from ..dynamics import torch_pitch, world_ik
    from ..errors import ReachError

    problem, t = nlp.problem, nlp.times
    m = np.asarray(plan.mount_offset if mount_offset is None else mount_offset, float)
    cols = {}
    for name, arr in (("q", plan.q), ("v", plan.qd), ("a", plan.qdd)):
        cols[name] = np.stack([np.interp(t, plan.t, arr[:, j]) for j in range(8)])
    tip, axis, _ = seam_targets(problem, t)
    try:
        q_arm = world_ik(problem.model, cols["q"][:3].T, m, tip, torch_pitch(axis),
                         problem.torch.roll, problem.torch.elbow, margin=0.0, check_limits=False)
        q_arm[:, 0] = np.unwrap(q_arm[:, 0])
        q_arm[:, 0] += 2 * np.pi * np.round((cols["q"][3, 0] - q_arm[0, 0]) / (2 * np.pi))
        spline = CubicSpline(t, q_arm, axis=0, bc_type="clamped")
        cols["q"][3:], cols["v"][3:], cols["a"][3:] = q_arm.T, spline(t, 1).T, spline(t, 2).T
    except ReachError:
        pass  # keep the plan's own joints; IPOPT starts a little off the seam
    lim = nlp.problem.limits
    pj = np.abs(plan.tau_arm).max(0) / lim.joint_torque
    pw = np.abs(plan.tau_wheel).max(0) / lim.wheel_torque
    return nlp.pack({**cols, "mount": m, "p_joint": np.minimum(pj, 1), "p_wheel": np.minimum(pw, 1),
                     "P": [min(pj.max(), 1), min(pw.max(), 1)]})


def solve_nlp(nlp: CollocationNLP, x0: np.ndarray, mount_offset=None, warm: Solution | None = None,
              progress: bool = True, label: str = "optimizing", weights=None) -> Solution:
    """Solve from ``x0`` (primal) or, with ``warm``, from a previous solution's primal and dual values.
    ``mount_offset`` fixes the mount there (None: the problem's choice); ``weights`` = (w_J, w_W)
    overrides the problem's ``solver.weights``. The platform keeps beyond the workpiece edge it starts
    beyond (the warm solution's edge, else the one at the first pose of ``x0``)."""
    lbx, ubx = nlp.mount_bounds(mount_offset)
    w = nlp.problem.solver.weights
    p_w = np.array([w.joints, w.wheels] if weights is None else weights, float)
    if warm is not None:
        side = np.asarray(warm.keepout, float)
    else:
        normal, offset = keepout_side(nlp.problem, nlp.unpack(x0)["q"][:3, 0])
        side = np.append(normal, offset)
    args = {"x0": np.clip(x0, lbx, ubx), "lbx": lbx, "ubx": ubx, "lbg": nlp.lbg, "ubg": nlp.ubg,
            "p": np.concatenate([p_w, side])}
    if warm is not None:
        lam_x = warm.lam_x.copy()
        sl = nlp.layout["mount"][0]
        if not np.array_equal(lbx[sl], ubx[sl]) or not np.allclose(lbx[sl], warm.mount_offset):
            lam_x[sl] = 0.0  # the mount's bounds moved: its old bound multipliers mean nothing now
        args.update(lam_x0=lam_x, lam_g0=warm.lam_g)
    solver = nlp.warm_solver() if warm is not None else nlp.solver
    nlp.reporter.reset(progress, label)
    start = time.perf_counter()
    try:
        out = solver(**args)
    finally:
        nlp.reporter.close()
    elapsed = time.perf_counter() - start
    stats = solver.stats()
    x = np.asarray(out["x"]).ravel()
    values = nlp.unpack(x)
    plan = verify(nlp, values)
    status = stats.get("return_status", "unknown")
    return Solution(plan, x, np.asarray(out["lam_x"]).ravel(), np.asarray(out["lam_g"]).ravel(),
                    float(out["f"]), status, status in SUCCESS, int(stats.get("iter_count", -1)), elapsed,
                    values["mount"].copy(), nlp, p_w, side)


def verify(nlp: CollocationNLP, values: dict, factor: int = 10) -> Plan:
    """Re-evaluate a solution on a grid ``factor`` times finer than the nodes, interpolating as the
    transcription defines, so limits are checked between nodes too."""
    t = output_grid(nlp.nodes, factor)
    q, v, a = nlp.method.interpolate(nlp.nodes, values["q"].T, values["v"].T, values["a"].T, t)
    return evaluate_motion(nlp.problem, t, q, v, a, values["mount"])


def resample(sol: Solution, rate: float) -> Plan:
    """The solution on a uniform grid at ``rate`` Hz (for a controller), interpolated as the transcription
    defines and evaluated with the same dynamics."""
    nlp = sol.nlp
    values = nlp.unpack(sol.x)
    t = np.arange(nlp.nodes[0], nlp.nodes[-1] + 0.5 / rate, 1.0 / rate)
    t = t[t <= nlp.nodes[-1] + 1e-12]
    q, v, a = nlp.method.interpolate(nlp.nodes, values["q"].T, values["v"].T, values["a"].T, t)
    return evaluate_motion(nlp.problem, t, q, v, a, values["mount"])


def diagnose(nlp: CollocationNLP, x: np.ndarray, keepout, top: int = 3) -> list[str]:
    """The most violated constraint blocks at ``x`` (keep-out side ``keepout`` = (n_x, n_y, d)), each with
    where on the seam it binds."""
    g = np.asarray(nlp.constraints(x, keepout)).ravel()
    viol = np.maximum(nlp.lbg - g, g - nlp.ubg)
    viol = np.where(np.isfinite(viol), viol, 0.0)
    found = []
    s_of = lambda k: float(nlp.problem.seam_law.sample(np.array([nlp.times[k]]))[0][0])  # noqa: E731
    for b in nlp.blocks:
        seg = viol[b.start:b.start + b.size]
        if seg.size == 0 or seg.max() <= 1e-6:
            continue
        i = int(np.argmax(seg))
        row, point = i % b.per_point, b.points[min(i // b.per_point, len(b.points) - 1)]
        label = f" {b.labels[row]}" if b.labels else ""
        value, lo, hi = g[b.start + i], nlp.lbg[b.start + i], nlp.ubg[b.start + i]
        bound_txt = f">= {lo:.4g}" if value < lo else f"<= {hi:.4g}"
        found.append((seg.max() / max(1.0, abs(lo) if np.isfinite(lo) else 1.0, abs(hi) if np.isfinite(hi) else 1.0),
                      f"{b.name}{label} binds at t = {nlp.times[point]:.2f} s (seam s = {s_of(point) * 1e3:.1f} mm): "
                      f"{value:.4g} {b.unit} needs {bound_txt}".rstrip()))
    # a peak variable at its bound of 1: the torque limit itself binds; find where along the seam
    vals = nlp.unpack(x)
    lim = nlp.problem.limits
    dyn = evaluate_coupled(nlp.problem.model, vals["q"].T, vals["v"].T, vals["a"].T, vals["mount"])
    for name, key, labels, limit in (("p_joint", "tau_arm", ("q1", "q2", "q3", "q4", "q5"), lim.joint_torque),
                                     ("p_wheel", "tau_wheel", ("FL", "FR", "RL", "RR"), np.full(4, lim.wheel_torque))):
        for j in np.flatnonzero(vals[name] >= 1 - LIMIT_MARGIN - 1e-6):
            k = int(np.argmax(np.abs(dyn[key][:, j])))
            found.append((1.0, f"{'joint' if key == 'tau_arm' else 'wheel'} torque {labels[j]} binds at its limit at "
                               f"t = {nlp.times[k]:.2f} s (seam s = {s_of(k) * 1e3:.1f} mm): needs "
                               f"{dyn[key][k, j]:.3g} N·m, limit {limit[j]:.3g} N·m"))
    found.sort(key=lambda f: -f[0])
    return [text for _, text in found[:top]]


def optimize(problem: Problem, initial: Plan | None, warm: Solution | None = None, nlp: CollocationNLP | None = None,
             progress: bool = True, verbose: bool = False) -> Solution:
    """Optimize ``problem``: from ``warm`` (a previous solution) if given, else over the basins
    ``solver.starts`` selects (:func:`.basins.multistart`), ``initial`` being the user's own plan (the
    baseline on the given platform path; None when there is none). Raises :class:`InfeasibleError` with
    a diagnosis naming the binding constraint when IPOPT fails."""
    from .basins import multistart

    nlp = nlp or build_nlp(problem, verbose=verbose)
    if warm is None:
        return multistart(problem, nlp, initial, progress)
    sol = solve_nlp(nlp, warm.x, warm=warm, progress=progress)
    if not sol.success:
        reasons = diagnose(nlp, sol.x, sol.keepout)
        detail = "; ".join(reasons) if reasons else "no constraint violated at the last iterate"
        raise InfeasibleError(f"{problem.source or problem.name}: optimizer stopped with {sol.status} after "
                              f"{sol.iterations} iterations: {detail}")
    return sol

"""The collocation NLP of a problem: variables, constraints, objective, bounds (CasADi + IPOPT).

Over the problem's fixed time grid (the seam's time law; its corners are nodes), the decision
variables are q, q̇, q̈ of all 8 coordinates at every collocation point, the mount offset m (shared
by all points; fixed by equal bounds when the problem does not free it), and epigraph variables
p_j ≥ |τ_j(t)|/τ_j,max for each joint and wheel, with P_J ≥ p_j over joints and P_W ≥ p_w over
wheels. Minimize

    w_J (P_J + ρ·mean_j p_j) + w_W (P_W + ρ·mean_w p_w) + σ/T ∫ |q̈|² dt + ε (q5 − q5_ref)²,

ρ = 0.1, σ = ``solver.smoothness`` / ((1/T)∫|p̈|²dt) (the share over the scheduled torch tip's own mean
square acceleration, :func:`smoothness_weight`, so that the term keeps its size against the torque
peaks at every speed and size), ε = 1e-6, subject to the collocation defects, the torch tip on
the scheduled seam point (box of ± ``seam_tolerance`` per axis) and the torch axis within
``angle_tolerance_deg`` of the requested one at every point, joint position/speed limits, reach margin
(a bound on the elbow angle), wheel speed limits, p ≤ 1 (torque limits), minimum wheel normal load,
the platform footprint keeping its clearance from one workpiece edge, and rest at both ends.

The NLP's parameters are p = (w_J, w_W, n_x, n_y, d, ω_s, σ): the weights, the workpiece edge n·p ≤ d
the platform keeps beyond, the rolling-resistance sign smoothing ω_s (rad/s) and the smoothness weight. Everything that is a
bound (limits, the mount when fixed) or a parameter can change between solves without a rebuild; the
symbolic functions are cached on disk (:mod:`.nlp_cache`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..dynamics.coupled import coupled_expressions
from ..dynamics.kinematics import ArmGeometry
from ..dynamics.rigid_body import tool_pose
from ..paths import mean_square_tip_acceleration
from ..paths.keepout import platform_corners, workpiece_edges
from ..problem import Problem
from . import compiled, nlp_cache
from .baseline import seam_targets
from .progress import IterationProgress
from .structured import PlacedBlock, PointBlock, nlp_derivatives
from .transcription import transcription

PEAK_SPREAD = 0.1  # ρ: weight of the mean per-actuator peak beside the worst one
ROLL_REGULARIZATION = 1e-6  # ε: pins the roll joint, which the tip does not see
# Limits are imposed this far inside at the collocation points so that they still hold between them,
# where the fine-grid verification checks them.
LIMIT_MARGIN = 0.005  # relative, on torque, speed and load limits
CLEARANCE_MARGIN = 0.001  # m, on the keep-out clearance
POSITION_MARGIN = np.deg2rad(0.1)  # rad, on the joint position limits
NODE_CLUSTERING = 0.8  # node spacing is (1 - 0.8)/(1 + 0.8) = 1/9 as wide at a segment's ends as mid-way
# IPOPT restarted from a solution: keep its multipliers, stay near the boundary, adaptive barrier
# (casadi#3666, Ipopt#203); why: docs/decisions/0005-warm-start-adaptive-barrier.md
WARM_START_OPTIONS = {"warm_start_init_point": "yes", "mu_init": 1e-6, "mu_strategy": "adaptive",
                      "warm_start_bound_push": 1e-9, "warm_start_bound_frac": 1e-9,
                      "warm_start_slack_bound_push": 1e-9, "warm_start_slack_bound_frac": 1e-9,
                      "warm_start_mult_bound_push": 1e-9}
# IPOPT's first barrier in a cold solve (default 0.1): a large one pushes a nearly feasible start out of its
# basin; why: docs/decisions/0006-cold-start-barrier.md
COLD_START_MU = 1e-5
N_PARAMETERS = 7  # w_J, w_W, n_x, n_y, d, ω_s, σ
# above this many intervals (the default solver.nodes, where IPOPT was tuned) the objective is scaled by
# N / REFERENCE_INTERVALS so the barrier's pull does not grow with N; why: docs/decisions/0003-objective-scaling.md
REFERENCE_INTERVALS = 60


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
    """The transcribed problem, built once; solve it with different bounds, parameters and starts."""

    problem: Problem
    method: object
    nodes: np.ndarray
    times: np.ndarray
    functions: dict  # nlp (the oracle), grad_f, jac_g, hess_lag: CasADi functions of (x, p, ...)
    layout: dict  # variable name -> (slice, shape)
    n_x: int
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    blocks: tuple
    build_time: float  # s, symbolic functions (or loading them) and the solver interface
    cache: str  # "hit", "miss" (built and stored) or "off"
    verbose: bool = False
    _solvers: dict = field(default_factory=dict, repr=False)

    def solver(self, warm: bool = False, max_iter: int | None = None) -> tuple[ca.Function, IterationProgress]:
        """IPOPT on this NLP (``warm``: with the warm-start settings; ``max_iter``: another iteration
        budget than ``solver.max_iter``), and its progress reporter, built on first use. All solvers
        share the same derivative functions."""
        opts = self.problem.solver
        max_iter = opts.max_iter if max_iter is None else max_iter
        key = (warm, max_iter)
        if key not in self._solvers:
            ipopt = ipopt_options(opts, max_iter, self.verbose, warm)
            if len(self.nodes) - 1 > REFERENCE_INTERVALS:
                ipopt["obj_scaling_factor"] = (len(self.nodes) - 1) / REFERENCE_INTERVALS
            self._solvers[key] = ipopt_solver("collocation_warm" if warm else "collocation", self.functions,
                                              self.n_x, self.lbg, self.ubg, max_iter, ipopt)
        return self._solvers[key]

    @property
    def duration(self) -> float:
        return float(self.nodes[-1] - self.nodes[0])

    def parameters(self, weights, keepout, sign_speed: float | None = None, smoothness: float | None = None) -> np.ndarray:
        """The NLP parameter vector: weights (w_J, w_W), keep-out edge (n_x, n_y, d), sign smoothing
        ω_s in rad/s (None: the model's physical value), smoothness weight σ in s⁴/m² (None: the
        problem's, :func:`smoothness_weight`)."""
        omega_s = self.problem.model.platform.smooth_sign_speed if sign_speed is None else sign_speed
        sigma = smoothness_weight(self.problem) if smoothness is None else smoothness
        return np.concatenate([np.asarray(weights, float), np.asarray(keepout, float), [omega_s, sigma]])

    def constraints(self, x, keepout) -> np.ndarray:
        """g(x) with the platform kept beyond edge ``keepout`` = (n_x, n_y, d), physical smoothing."""
        return np.asarray(self.functions["nlp"](x, self.parameters((0.0, 0.0), keepout))[1]).ravel()

    def assess(self, x, keepout, weights, mount_offset=None) -> tuple[float, float]:
        """Objective and largest constraint violation (in the constraints' own scaled units, bounds on the
        variables included) of the primal point ``x`` with the mount fixed at ``mount_offset``."""
        lbx, ubx = self.mount_bounds(mount_offset)
        x = np.asarray(x, float)
        f, g = self.functions["nlp"](x, self.parameters(weights, keepout))
        g = np.asarray(g).ravel()
        viol = np.concatenate([self.lbg - g, g - self.ubg, lbx - x, x - ubx])
        return float(f), float(np.max(viol[np.isfinite(viol)], initial=0.0))

    def objective_terms(self, x, weights, smoothness: float | None = None) -> dict[str, float]:
        """Each term of the objective (see :func:`objective_terms`) at the primal point ``x``, with the weights
        (w_J, w_W) and the smoothness weight σ (None: the problem's, :func:`smoothness_weight`)."""
        v = {k: ca.DM(val) for k, val in self.unpack(x).items()}
        sigma = smoothness_weight(self.problem) if smoothness is None else smoothness
        terms = objective_terms(self.problem, self.method, self.nodes, v["q"], v["a"], v["p_joint"], v["p_wheel"],
                                v["P"], np.asarray(weights, float), sigma)
        return {k: float(val) for k, val in terms.items()}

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
        return mount_bounds(self.problem, self.layout, self.lbx, self.ubx, mount_offset)

    def info(self) -> dict:
        """Build facts for the summary."""
        return {"build_time_s": self.build_time, "cache": self.cache}


def ipopt_options(opts, max_iter: int, verbose: bool, warm: bool) -> dict:
    """IPOPT's settings for a collocation NLP (``opts``: the problem's solver section)."""
    # MUMPS with AMF ordering: the KKT matrix is banded in time plus a few dense columns (mount, peaks);
    # why: docs/decisions/0007-linear-solver-mumps-amf.md
    ipopt = {"max_iter": max_iter, "tol": opts.tol, "print_level": 5 if verbose else 0, "sb": "yes",
             "acceptable_tol": 1e-4, "acceptable_iter": 10, "mumps_pivot_order": 2, "mu_init": COLD_START_MU}
    if warm:
        ipopt.update(WARM_START_OPTIONS)
    return ipopt


def ipopt_solver(name: str, functions: dict, n_x: int, lbg, ubg, max_iter: int,
                 ipopt: dict) -> tuple[ca.Function, IterationProgress]:
    """IPOPT with the ``ipopt`` settings on an NLP given by ``functions`` (nlp, grad_f, jac_g, hess_lag, as
    :func:`.structured.nlp_derivatives` makes them; ``n_x`` variables, constraint bounds ``lbg``,
    ``ubg``), and the progress reporter it calls every iteration."""
    reporter = IterationProgress(f"{name}_progress", (n_x, len(lbg)), lbg, ubg, max_iter)
    solver = ca.nlpsol(name, "ipopt", functions["nlp"],
                       {"grad_f": functions["grad_f"], "jac_g": functions["jac_g"], "hess_lag": functions["hess_lag"],
                        "print_time": False, "iteration_callback": reporter, "ipopt": ipopt})
    return solver, reporter


def mount_bounds(problem: Problem, layout: dict, lbx, ubx, mount_offset=None) -> tuple[np.ndarray, np.ndarray]:
    """Copies of lbx, ubx with the mount variables fixed at ``mount_offset`` or, if None, free within
    ``problem``'s bounds (when it frees the mount; else fixed at its offset)."""
    lbx, ubx = np.array(lbx, float), np.array(ubx, float)
    sl = layout["mount"][0]
    if mount_offset is None and problem.mount_free:
        lbx[sl], ubx[sl] = problem.mount_bounds[:, 0], problem.mount_bounds[:, 1]
    else:
        m = np.asarray(problem.mount_offset if mount_offset is None else mount_offset, float)
        lbx[sl], ubx[sl] = m, m
    return lbx, ubx


def keepout_side(problem: Problem, pose0) -> tuple[np.ndarray, float]:
    """The workpiece edge (outward normal n, offset d: the box is n·p <= d) the platform keeps to: the one
    its footprint is furthest beyond at the pose ``pose0`` (x, y, yaw) where a start begins."""
    edges = workpiece_edges(problem.workpiece)
    corners = platform_corners(pose0, problem.model.platform.footprint)[0]
    gaps = [np.min(corners @ e.normal) - e.offset for e in edges]
    best = edges[int(np.argmax(gaps))]
    return best.normal, best.offset


def variable_layout(n_pts: int, extra: tuple = ()) -> tuple[dict, int]:
    """Variable name -> (slice of x, shape) and the size of x: the collocation points' q, v, a, then the
    shared ones, then ``extra`` (name, shape) pairs."""
    layout, offset = {}, 0
    for name, shape in (("q", (8, n_pts)), ("v", (8, n_pts)), ("a", (8, n_pts)), ("mount", (2,)),
                        ("p_joint", (5,)), ("p_wheel", (4,)), ("P", (2,))) + tuple(extra):
        size = int(np.prod(shape))
        layout[name] = (slice(offset, offset + size), shape)
        offset += size
    return layout, offset


def welding_points(problem: Problem, times: np.ndarray) -> np.ndarray:
    """Collocation points off the seam's corners (where the torch axis is defined)."""
    corner_times = problem.seam_law.segment_times[1:]
    return np.flatnonzero(~np.isin(np.round(times, 12), np.round(corner_times, 12)))


# the outputs of the point function "main", in order (see _point_functions)
MAIN_OUTPUTS = ("tip", "joint", "wheel", "omega", "loads", "keepout")


def _constraint_blocks(problem: Problem, method, nodes, times) -> list[dict]:
    """Every constraint block in g order (numpy only: no symbols): name, source ("affine", or the point
    function and output that produce it), the points it holds at, its rows' bounds, labels and unit."""
    opts, lim = problem.solver, problem.limits
    n_pts = len(times)
    every = np.arange(n_pts)
    interval_start = method.node_index(len(nodes))[:-1]
    box = 1.0 / np.sqrt(3.0)  # the box inscribed in the tolerance ball, in units of the tolerance
    tol = opts.seam_tolerance
    w_max = lim.wheel_speed * (1 - LIMIT_MARGIN)
    n_min = lim.min_normal_load + LIMIT_MARGIN * abs(lim.min_normal_load) + 0.1
    wheels = ("FL", "FR", "RL", "RR")
    n_defects = len(method.defects(ca.DM.ones(1, len(nodes) - 1), *(ca.DM.zeros(8, n_pts),) * 3))
    blocks = [dict(name=f"collocation defect {i}", source=("affine",), per_point=8, points=interval_start, lo=0.0, hi=0.0)
              for i in range(n_defects)]
    blocks += [
        dict(name="torch tip off the seam", source=("main", "tip"), per_point=3, points=every, lo=-box, hi=box,
             labels=("x", "y", "z"), unit=f"x {tol * 1e3:g} mm"),
        dict(name="torch angle", source=("angle", "angle"), per_point=2, points=welding_points(problem, times),
             lo=-1.0, hi=1.0, labels=("travel", "work"), unit=f"x sin({opts.angle_tolerance_deg:g} deg)"),
        dict(name="joint torque", source=("main", "joint"), per_point=10, points=every, lo=-np.inf, hi=0.0,
             labels=tuple(f"q{i} {sgn}" for sgn in "+-" for i in range(1, 6)), unit="of limit"),
        dict(name="wheel torque", source=("main", "wheel"), per_point=8, points=every, lo=-np.inf, hi=0.0,
             labels=tuple(f"{w} {sgn}" for sgn in "+-" for w in wheels), unit="of limit"),
        dict(name="worst joint peak", source=("affine",), per_point=5, points=np.zeros(1, int), lo=0.0, hi=np.inf),
        dict(name="worst wheel peak", source=("affine",), per_point=4, points=np.zeros(1, int), lo=0.0, hi=np.inf),
        dict(name="wheel speed", source=("main", "omega"), per_point=4, points=every, lo=-w_max, hi=w_max,
             labels=wheels, unit="rad/s"),
        dict(name="wheel normal load", source=("main", "loads"), per_point=4, points=every, lo=n_min, hi=np.inf,
             labels=wheels, unit="N"),
        dict(name="platform keep-out", source=("main", "keepout"), per_point=4, points=every,
             lo=lim.keepout_clearance + CLEARANCE_MARGIN, hi=np.inf,
             labels=("corner FL", "corner RL", "corner RR", "corner FR"), unit="m"),
    ]
    start = 0
    for b in blocks:
        b["size"] = b["per_point"] * len(b["points"])
        b["start"] = start
        start += b["size"]
    return blocks


def _variable_bounds(problem: Problem, layout: dict, n_x: int, n_pts: int, duration: float):
    lim = problem.limits
    lbx, ubx = np.full(n_x, -np.inf), np.full(n_x, np.inf)

    def bound(name, lo, hi, rows=None, cols=None):
        s, shape = layout[name]
        lo_a, hi_a = lbx[s].reshape(shape, order="F"), ubx[s].reshape(shape, order="F")
        idx = (slice(None) if rows is None else rows, slice(None) if cols is None else cols)[:len(shape)]
        lo_a[idx], hi_a[idx] = lo, hi
        lbx[s], ubx[s] = lo_a.ravel(order="F"), hi_a.ravel(order="F")

    qlim = lim.joint_position.copy()
    elbow_lo, elbow_hi = elbow_range(problem)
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
    return lbx, ubx


def _point_functions(problem: Problem, duration: float) -> dict[str, ca.Function]:
    """The SX functions evaluated at every collocation point (see :class:`.structured.PointBlock`).

    main(y, c, p): y = (q, T q̇, T² q̈ (8 each), mount (2), p_joint (5), p_wheel (4)), c = the scheduled
    torch tip (3, m) -> tip, joint, wheel, omega, loads, keepout (MAIN_OUTPUTS).
    angle(y, c, p): y = (q (8), mount (2)), c = travel and across directions (3 + 3) -> angle (2).
    """
    model, lim, opts = problem.model, problem.limits, problem.solver
    y = ca.SX.sym("y", 35)
    c = ca.SX.sym("c", 3)
    p = ca.SX.sym("p", N_PARAMETERS)
    q, v, a = y[0:8], y[8:16] / duration, y[16:24] / duration**2
    mount, p_joint, p_wheel = y[24:26], y[26:31], y[31:35]
    dyn = coupled_expressions(model, q, v, a, mount, sign_speed=p[5])
    tau = dyn["tau_arm"] / ca.DM(lim.joint_torque)
    tau_w = dyn["tau_wheel"] / lim.wheel_torque
    half = np.asarray(model.platform.footprint) / 2
    cy, sy = ca.cos(q[2]), ca.sin(q[2])
    gaps = []
    # the footprint's corners against the keep-out edge n·p <= d (an NLP parameter, so one NLP serves
    # starts on every side of the workpiece)
    for px_, py_ in ((half[0], half[1]), (-half[0], half[1]), (-half[0], -half[1]), (half[0], -half[1])):
        gaps.append(p[2] * (q[0] + cy * px_ - sy * py_) + p[3] * (q[1] + sy * px_ + cy * py_) - p[4])
    outputs = {
        "tip": (dyn["ee"] - c) / opts.seam_tolerance,
        "joint": ca.vertcat(tau - p_joint, -tau - p_joint),
        "wheel": ca.vertcat(tau_w - p_wheel, -tau_w - p_wheel),
        "omega": dyn["omega_wheel"],
        "loads": dyn["normal_loads"],
        "keepout": ca.vertcat(*gaps),
    }
    main = ca.Function("main", [y, c, p], ca.cse([outputs[k] for k in MAIN_OUTPUTS]), ["y", "c", "p"],
                       list(MAIN_OUTPUTS))
    return {"main": main, "angle": torch_angle_function(model, opts, N_PARAMETERS)}


def torch_angle_function(model, opts, n_parameters: int) -> ca.Function:
    """angle(y, c, p): y = (q (8), mount (2)), c = two unit directions perpendicular to the requested torch
    axis (3 + 3) -> the achieved axis's components along them in units of sin(``angle_tolerance_deg``)
    (travel and work angle errors); p, the NLP's parameters (unused). A dot product with the requested
    axis would have no gradient where it is best, and IPOPT would stall on it."""
    ya, c, p = ca.SX.sym("y", 10), ca.SX.sym("c", 6), ca.SX.sym("p", n_parameters)
    _, axis = tool_pose(model, ya[0:8], ya[8:10])
    sin_tol = np.sin(np.deg2rad(opts.angle_tolerance_deg))
    angle = ca.vertcat(ca.dot(axis, c[0:3]), ca.dot(axis, c[3:6])) / sin_tol
    return ca.Function("angle", [ya, c, p], [angle], ["y", "c", "p"], ["angle"])


def _point_blocks(problem: Problem, layout: dict, times: np.ndarray, fns: dict) -> dict[str, PointBlock]:
    n_pts = len(times)
    k = np.arange(n_pts)

    def column(name, rows, points):
        s, _ = layout[name]
        return s.start + 8 * points[None, :] + np.arange(rows)[:, None]

    def shared(name, points):
        s, _ = layout[name]
        return np.repeat(np.arange(s.start, s.stop)[:, None], len(points), axis=1)

    target, welding, travel, across = _seam_constants(problem, times)
    main_index = np.vstack([column("q", 8, k), column("v", 8, k), column("a", 8, k), shared("mount", k),
                            shared("p_joint", k), shared("p_wheel", k)])
    angle_index = np.vstack([column("q", 8, welding), shared("mount", welding)])
    return {"main": PointBlock(fns["main"], main_index, target.T.copy()),
            "angle": PointBlock(fns["angle"], angle_index, np.vstack([travel.T, across.T]))}


def _symbolic_functions(problem: Problem, method, nodes, times, layout, n_x, blocks) -> dict[str, ca.Function]:
    """Build the oracle and its exact derivatives (the expensive part the cache saves)."""
    duration = float(nodes[-1] - nodes[0])
    x = ca.MX.sym("x", n_x)
    p = ca.MX.sym("p", N_PARAMETERS)

    def var(name):
        s, shape = layout[name]
        return ca.reshape(x[s], *shape) if len(shape) == 2 else x[s]

    # velocities and accelerations are stored in normalized time (T q̇, T² q̈): at welding speeds they
    # are otherwise 10⁻² and 10⁻⁴ of the positions, and IPOPT's steps are badly scaled
    q, v, a = var("q"), var("v") / duration, var("a") / duration**2
    p_joint, p_wheel, peak = var("p_joint"), var("p_wheel"), var("P")
    point_blocks = _point_blocks(problem, layout, times, _point_functions(problem, duration))
    outputs = {name: dict(zip(pb.fn.name_out(), pb.outputs(x, p))) for name, pb in point_blocks.items()}

    h = ca.DM(np.diff(nodes)).T
    defects = iter(method.defects(h, q, v, a))
    affine = {"worst joint peak": peak[0] - p_joint, "worst wheel peak": peak[1] - p_wheel}
    g, affine_rows = [], []
    rows_of = {name: [None] * len(pb.fn.name_out()) for name, pb in point_blocks.items()}
    for b in blocks:
        kind = b["source"][0]
        if kind == "affine":
            expr = next(defects) if b["name"].startswith("collocation defect") else affine[b["name"]]
            affine_rows.append(b["start"] + np.arange(b["size"]))
        else:
            fn_name, out = b["source"]
            expr = outputs[fn_name][out]
            o = point_blocks[fn_name].fn.name_out().index(out)
            rows_of[fn_name][o] = b["start"] + np.arange(b["size"]).reshape(len(b["points"]), b["per_point"]).T
        expr = ca.vec(expr)
        if expr.shape[0] != b["size"]:
            raise AssertionError(f"constraint block {b['name']}: {expr.shape[0]} rows, expected {b['size']}")
        g.append(expr)
    placed = [PlacedBlock(point_blocks[name], np.vstack(rows)) for name, rows in rows_of.items()]

    terms = objective_terms(problem, method, nodes, q, a, p_joint, p_wheel, peak, p[0:2], p[6])
    return nlp_derivatives(x, p, sum(terms.values()), ca.vertcat(*g), np.concatenate(affine_rows), placed)


def objective_terms(problem: Problem, method, nodes, q, a, p_joint, p_wheel, peak, weights, smoothness) -> dict:
    """The NLP objective's terms by name (CasADi symbols, or DM numbers for numeric arguments): the two
    torque terms w (P + ρ·mean p), the smoothness regularizer σ/T ∫|q̈|²dt (σ = ``smoothness``, q̈ = ``a``,
    SI) and the roll regularization. Their sum is the objective."""
    quad = quadrature_weights(method, nodes)
    duration = float(nodes[-1] - nodes[0])
    return {
        "joint torque peaks": weights[0] * (peak[0] + PEAK_SPREAD * ca.sum1(p_joint) / 5),
        "wheel torque peaks": weights[1] * (peak[1] + PEAK_SPREAD * ca.sum1(p_wheel) / 4),
        "smoothness": smoothness * ca.sum2(ca.sum1(a**2) * ca.DM(quad).T) / duration,
        "roll regularization": ROLL_REGULARIZATION * ca.sumsqr(q[7, :] - problem.torch.roll) / q.shape[1],
    }


TORQUE_TERMS = ("joint torque peaks", "wheel torque peaks")


def peak_terms(p_joint, p_wheel) -> np.ndarray:
    """(P_J + ρ·mean p_j, P_W + ρ·mean p_w) of per-actuator peak shares p (|τ| / τ_max), P their largest: the
    objective's torque terms before their weights."""
    pj, pw = np.asarray(p_joint, float), np.asarray(p_wheel, float)
    return np.array([pj.max() + PEAK_SPREAD * pj.mean(), pw.max() + PEAK_SPREAD * pw.mean()])


def torque_objective(plan, limits, weights) -> float:
    """The objective's torque terms w_J (P_J + ρ·mean p_j) + w_W (P_W + ρ·mean p_w) of ``plan`` on its own
    samples (the fine verification grid of a solution): p the per-actuator peak |τ| / τ_max, P their
    largest. The quantity the optimizer minimizes, measured where the limits are checked."""
    terms = peak_terms(np.abs(plan.tau_arm).max(0) / limits.joint_torque, np.abs(plan.tau_wheel).max(0) / limits.wheel_torque)
    return float(np.dot(weights, terms))


def build_nlp(problem: Problem, n_intervals: int | None = None, method: str | None = None, verbose: bool = False,
              cache: bool = True) -> CollocationNLP:
    """Transcribe ``problem`` into an NLP (see module doc). The symbolic functions come from the on-disk
    cache when a problem of the same structure was built before (``cache=False``: always build)."""
    start = time.perf_counter()
    method_obj = transcription(method or problem.solver.transcription)
    nodes = node_times(problem, n_intervals or problem.solver.nodes)
    times = method_obj.point_times(nodes)
    n_pts = len(times)
    layout, n_x = variable_layout(n_pts)
    spec = _constraint_blocks(problem, method_obj, nodes, times)
    build = lambda: _symbolic_functions(problem, method_obj, nodes, times, layout, n_x, spec)  # noqa: E731
    if cache:
        key = _structure_key(problem, method_obj, nodes, times)
        functions, status = nlp_cache.functions(key, build)
        if functions["nlp"].size1_in(0) != n_x or functions["nlp"].size1_out(1) != spec[-1]["start"] + spec[-1]["size"]:
            functions, status = build(), "off"  # a stale entry whose key missed a change of structure
        else:  # the entry's compiled library when there is one (else the VM's; compiled.py)
            functions = compiled.attach(functions, key)
    else:
        functions, status = build(), "off"
    lbx, ubx = _variable_bounds(problem, layout, n_x, n_pts, float(nodes[-1] - nodes[0]))
    lbg = np.concatenate([np.broadcast_to(b["lo"], (b["size"],)) for b in spec]).astype(float)
    ubg = np.concatenate([np.broadcast_to(b["hi"], (b["size"],)) for b in spec]).astype(float)
    blocks = tuple(Block(b["name"], b["start"], b["size"], b["per_point"], np.asarray(b["points"]),
                         tuple(b.get("labels", ())), b.get("unit", "")) for b in spec)
    nlp = CollocationNLP(problem, method_obj, nodes, times, functions, layout, n_x, lbx, ubx, lbg, ubg, blocks,
                         0.0, status, verbose)
    nlp.solver(warm=False)
    object.__setattr__(nlp, "build_time", time.perf_counter() - start)
    return nlp


def _structure_key(problem: Problem, method, nodes, times) -> str:
    """Cache key: every number the symbolic functions are built from (not bounds, not parameters)."""
    target, welding, travel, across = _seam_constants(problem, times)
    opts, lim = problem.solver, problem.limits
    return nlp_cache.structure_key(
        repr(problem.model), method.name, nodes, target, travel, across, welding, opts.seam_tolerance,
        opts.angle_tolerance_deg, problem.torch.roll, lim.joint_torque, lim.wheel_torque,
        PEAK_SPREAD, ROLL_REGULARIZATION)


def smoothness_weight(problem: Problem) -> float:
    """σ (s⁴/m²): the weight of the regularizer (1/T)∫|q̈|²dt, ``solver.smoothness`` divided by the
    scheduled torch tip's own (1/T)∫|p̈|²dt. Both grow as (speed)⁴ and (size)² on the same geometry, so
    the term keeps its share of the torque objective on a seam welded faster, slower or larger:
    ``solver.smoothness`` is the term's value for a plan that accelerates as much as the tip must."""
    return problem.solver.smoothness / mean_square_tip_acceleration(problem.seam, problem.seam_law)


def _seam_constants(problem: Problem, times) -> tuple[np.ndarray, ...]:
    """The per-point data of the point functions: scheduled torch tips (N, 3, m), the welding points
    (off the corners), and there the travel and across directions (unit, world)."""
    target, target_axis, s = seam_targets(problem, times)
    welding = welding_points(problem, times)
    travel, across = torch_error_directions(problem.seam.tangent(s)[welding], target_axis[welding])
    return target, welding, travel, across


def torch_error_directions(tangent: np.ndarray, target_axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors perpendicular to the requested torch axis: along the travel direction and across."""
    travel = tangent - np.sum(tangent * target_axis, axis=1, keepdims=True) * target_axis
    travel /= np.linalg.norm(travel, axis=1, keepdims=True)
    return travel, np.cross(target_axis, travel)


def elbow_range(problem: Problem) -> tuple[float, float]:
    """|q3| range (rad) that keeps the wrist centre inside the reach annulus by the reach margin:
    D² = a2² + a3² + 2 a2 a3 cos q3 is the shoulder-to-wrist distance."""
    geo, m = ArmGeometry.of(problem.model), problem.limits.reach_margin
    def angle(d):
        c = (d**2 - geo.a2**2 - geo.a3**2) / (2 * geo.a2 * geo.a3)
        return float(np.arccos(np.clip(c, -1.0, 1.0)))
    return angle(geo.max_reach - m), angle(geo.min_reach + m)


def quadrature_weights(method, nodes) -> np.ndarray:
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

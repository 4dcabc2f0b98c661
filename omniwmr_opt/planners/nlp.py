"""The collocation NLP of a problem — one seam, or a weld job of several with transits — over its phase
list (:mod:`.phases`): variables, constraints, objective, bounds (CasADi + IPOPT).

At every collocation point the decision variables are q, q̇, q̈ of all 3 + n coordinates (x, y, yaw and the
arm's n joints; stored per phase in
its scaled time, :mod:`.phases`); shared by all points are the mount offset m (fixed by equal bounds when
the problem does not free it) and epigraph variables p_j ≥ |τ_j(t)|/τ_j,max for each joint and wheel, with
P_J ≥ p_j over joints and P_W ≥ p_w over wheels; every transit phase adds its duration factor r. Minimize

    w_J (P_J + ρ·mean_j p_j) + w_W (P_W + ρ·mean_w p_w) + w_T Σ transit durations
      + Σ_welds (T/T_w) σ (1/T)∫|q̈|²dt + σ_T Σ_transits ∫|T_ref² q̈|² dτ + ε Σ_j (q_j − q_j,ref)²,

ρ = 0.1, ε = 1e-6, σ_T = TRANSIT_SMOOTHNESS; σ of each seam is ``solver.smoothness`` / ((1/T)∫|p̈|²dt), the
share over the scheduled torch tip's own mean square acceleration (:func:`smoothness_weight`), so that the
term keeps its size against the torque peaks at every speed and size; each seam's term is weighted by its
share T/T_w of the welding time, so a job of like seams is regularized as one of them is (a single seam:
σ (1/T)∫|q̈|²dt). Subject to

* at every point: the torch tip on its phase's path (weld: the scheduled seam point, box of
  ± ``seam_tolerance``/√3 per axis; retract and approach: the line along the torch axis; move: above the
  lift height), the torch axis within ``angle_tolerance_deg`` of the requested one (off the seam's
  corners; about the welding axis on retract and approach), torque epigraph rows (p ≤ 1 the torque
  limits), wheel speeds, minimum wheel normal loads, the platform's footprint beyond its keep-out edge
  and the next point's edge (so that it cannot cut a corner where the side switches; a single seam, welded
  from the one side its start is beyond, keeps one edge at every point);
* joint position limits and reach margin (a bound on the elbow angle); on welds joint speeds and rest at
  both ends; on transits the transit speed and acceleration limits, also between the points, and each
  transit's total duration within [min, max];
* collocation defects (welds: the problem's transcription; transits: Hermite–Simpson in τ).

The NLP's parameters p = (w_J, w_W, w_T, ω_s, σ_0..σ_{S-1}, T_ref,0..T_ref,S-2, then per point the keep-out
edge (n_x, n_y, d), 1/velocity scale and the next point's edge): the weights, the sign smoothing ω_s
(rad/s), the seams' smoothness weights, the transits' reference durations (s) and what the start chose
at every point. Everything that is a bound (limits, the mount when fixed, what scales with T_ref) or a
parameter can change between solves without a rebuild: one NLP per problem structure, cached on disk
(:mod:`.nlp_cache`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..dynamics import arm_kinematics, default_reference
from ..dynamics.coupled import coupled_expressions
from ..dynamics.kinematics import ArmGeometry
from ..dynamics.numerical_ik import reach_bound
from ..dynamics.rigid_body import tool_pose
from ..model import UrdfArm
from ..paths import mean_square_tip_acceleration
from ..problem import Problem
from ..problem.job import Job, check_job_transcription
from . import compiled, nlp_cache
from .blas import one_blas_thread
from .heap import keep_freed_memory
from .phases import (N_POINT_PARAMETERS, N_TIP_CONSTANTS, Phase, job_phases, keepout_edges, keepout_parameters,
                     n_points, owners, point_data, single_job)
from .progress import IterationProgress
from .structured import PlacedBlock, PointBlock, nlp_derivatives
from .transcription import HermiteSimpson, transcription

PEAK_SPREAD = 0.1  # ρ: weight of the mean per-actuator peak beside the worst one
ROLL_REGULARIZATION = 1e-6  # ε: pins the roll joint, which the tip does not see
TRANSIT_SMOOTHNESS = 1e-6  # σ_T: on the stored T_ref²·q̈ of the transits; only makes their optimum unique
MIN_PHASE_DURATION = 0.1  # s, shortest retract, move or approach (keeps every phase's grid non-degenerate)
# Limits are imposed this far inside at the collocation points so that they still hold between them,
# where the fine-grid verification checks them.
LIMIT_MARGIN = 0.005  # relative, on torque, speed and load limits
CLEARANCE_MARGIN = 0.001  # m, on the keep-out clearance
POSITION_MARGIN = np.deg2rad(0.1)  # rad, on the joint position limits
# IPOPT restarted from a solution: keep its multipliers, stay near the boundary, adaptive barrier
# (casadi#3666, Ipopt#203); why: docs/decisions/0005-warm-start-adaptive-barrier.md
WARM_START_OPTIONS = {"warm_start_init_point": "yes", "mu_init": 1e-6, "mu_strategy": "adaptive",
                      "warm_start_bound_push": 1e-9, "warm_start_bound_frac": 1e-9,
                      "warm_start_slack_bound_push": 1e-9, "warm_start_slack_bound_frac": 1e-9,
                      "warm_start_mult_bound_push": 1e-9}
# IPOPT's first barrier in a cold solve (default 0.1): a large one pushes a nearly feasible start out of its
# basin; why: docs/decisions/0006-cold-start-barrier.md
COLD_START_MU = 1e-5
N_WEIGHTS = 4  # w_J, w_W, w_T, ω_s: the first parameters, then σ per seam, T_ref per transit, the per-point ones
# above this many intervals in a seam (the default solver.nodes, where IPOPT was tuned) the objective is scaled by
# N / REFERENCE_INTERVALS so the barrier's pull does not grow with N; why: docs/decisions/0003-objective-scaling.md
REFERENCE_INTERVALS = 60
OBJECTIVE_TERMS = ("joint torque peaks", "wheel torque peaks", "cycle time", "smoothness", "transit smoothness",
                   "roll regularization")
TORQUE_TERMS = ("joint torque peaks", "wheel torque peaks")
# the outputs of the point function "main", in order (see _point_functions)
MAIN_OUTPUTS = ("tip", "joint", "wheel", "omega", "loads", "keepout")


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
    """The transcribed problem, built once per structure; solve it with different bounds, parameters and
    starts. Bounds that scale with a transit's T_ref are stored per unit T_ref (see :meth:`bounds`)."""

    job: Job
    phases: tuple
    method: object  # the welds' transcription
    functions: dict  # nlp (the oracle), grad_f, jac_g, hess_lag, objective_terms: CasADi functions of (x, p, ...);
    # loaded from a compiled library, also "library": its file name (compiled.LIBRARY_KEY)
    layout: dict  # variable name -> (slice, shape)
    n_x: int
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    blocks: tuple
    # per variable and per constraint row: the transit whose T_ref scales its bounds (-1: none), and the power
    x_transit: np.ndarray
    x_power: np.ndarray
    g_transit: np.ndarray
    g_power: np.ndarray
    build_time: float  # s, symbolic functions (or loading them) and the solver interface
    cache: str  # "hit", "miss" (built and stored) or "off"
    verbose: bool = False
    cache_key: str | None = None  # the structure's entry in the on-disk cache (None: built without it)
    _solvers: dict = field(default_factory=dict, repr=False)

    @property
    def problem(self) -> Problem:
        """The first seam's problem: the model, limits, workpiece, mount and solver settings every seam shares."""
        return self.job.seams[0]

    @property
    def single(self) -> bool:
        """One weld phase: a single seam."""
        return len(self.phases) == 1

    @property
    def nodes(self) -> np.ndarray:
        """Node times (s) of a single seam (its only phase)."""
        return self._only_phase().nodes

    @property
    def times(self) -> np.ndarray:
        """Collocation point times (s) of a single seam."""
        return self.method.point_times(self._only_phase().nodes)

    @property
    def duration(self) -> float:
        """s, a single seam's duration."""
        return self._only_phase().scale

    def _only_phase(self) -> Phase:
        if not self.single:
            raise ValueError("a job's NLP has no single time grid: use its phases")
        return self.phases[0]

    @property
    def n_points(self) -> int:
        return self.layout["q"][1][1]

    @property
    def n_seams(self) -> int:
        return len(self.job.seams)

    @property
    def n_transits(self) -> int:
        return transit_count(self.phases)

    def solver(self, warm: bool = False, max_iter: int | None = None) -> tuple[ca.Function, IterationProgress]:
        """IPOPT on this NLP (``warm``: with the warm-start settings; ``max_iter``: another iteration
        budget than ``solver.max_iter``), and its progress reporter, built on first use. All solvers
        share the same derivative functions."""
        opts = self.problem.solver
        max_iter = opts.max_iter if max_iter is None else max_iter
        key = (warm, max_iter)
        if key not in self._solvers:
            ipopt = ipopt_options(opts, max_iter, self.verbose, warm)
            longest = max((len(ph.nodes) - 1 for ph in self.phases if ph.weld), default=0)
            if longest > REFERENCE_INTERVALS:
                ipopt["obj_scaling_factor"] = longest / REFERENCE_INTERVALS
            self._solvers[key] = ipopt_solver("collocation_warm" if warm else "collocation", self.functions,
                                              self.n_x, self.lbg, self.ubg, max_iter, ipopt)
        return self._solvers[key]

    def adopt_library(self) -> bool:
        """Switch this NLP's functions to its structure's compiled library when they are still the VM's (or
        the quick library's, and the optimized one is there now) and another process has compiled it
        meanwhile (a study's workers: one compiles, the others solve on the VM until it is there). The
        library computes the same numbers (:mod:`.compiled`), so what a solve returns does not depend on
        when this happens. True when the functions are a library's."""
        current = compiled.library_of(self.functions)
        if current == compiled.LIB or self.cache_key is None:
            return current is not None
        loaded = compiled.load_entry(self.cache_key, self.n_x, len(self.lbg),
                                     n_parameters(self.n_seams, self.n_transits, self.n_points))
        if loaded is None or compiled.library_of(loaded) == current:
            return current is not None
        object.__setattr__(self, "functions", loaded)  # the solvers hold the old functions: built anew on use
        self._solvers.clear()
        return True

    def point_scales(self, transit_scales=()) -> np.ndarray:
        """(P,) s: each point's velocity scale (weld: its seam's duration; transit: its T_ref). A point two
        phases share takes the later phase's (a weld's end is at rest, so the choice does not matter)."""
        scales = np.zeros(self.n_points)
        ts = self._transit_scales(transit_scales)
        for ph in self.phases:
            scales[ph.points] = ph.scale if ph.weld else ts[ph.index]
        return scales

    def _transit_scales(self, transit_scales) -> np.ndarray:
        """The transits' T_ref (s), one per transit (a ValueError otherwise: without them a job's transit
        bounds and rates would be read per unit T_ref as if they were physical)."""
        ts = np.asarray(transit_scales, float).reshape(-1)
        if ts.size != self.n_transits:
            raise ValueError(f"{self.n_transits} transit scales needed, got {ts.size}")
        return ts

    def parameters(self, weights=None, keepout=None, sign_speed: float | None = None, smoothness=None,
                   time_weight: float | None = None, transit_scales=()) -> np.ndarray:
        """The NLP parameter vector: weights (w_J, w_W) (None: ``solver.weights``), keep-out edges (n_x, n_y, d)
        — one (3,) for every point or (3, P) per point —, sign smoothing ω_s in rad/s (None: the model's physical
        value), smoothness weights σ in s⁴/m² (one, or one per seam; None: :func:`smoothness_weight`), the
        cycle-time weight w_T in 1/s (None: ``solver.weights.time``) and the transits' T_ref (s)."""
        w = self.problem.solver.weights
        wj, ww = (w.joints, w.wheels) if weights is None else weights
        wt = w.time if time_weight is None else time_weight
        omega_s = self.problem.model.platform.smooth_sign_speed if sign_speed is None else sign_speed
        sigma = (np.array([smoothness_weight(p) for p in self.job.seams]) if smoothness is None
                 else np.broadcast_to(np.asarray(smoothness, float), (self.n_seams,)))
        ts = self._transit_scales(transit_scales)
        edges = np.zeros((3, self.n_points)) if keepout is None else np.asarray(keepout, float)
        edges = np.repeat(edges.reshape(3, 1), self.n_points, axis=1) if edges.ndim == 1 else edges
        sides = keepout_parameters(edges)
        per_point = np.vstack([sides[0:3], 1.0 / self.point_scales(ts)[None, :], sides[3:6]])
        return np.concatenate([[wj, ww, wt, omega_s], sigma, ts, per_point.ravel(order="F")])

    def keepout_edges(self, x) -> np.ndarray:
        """(3, P): the edge each point's footprint is furthest beyond at the primal point ``x`` (a single
        seam: the first point's, at every point; see :func:`.phases.keepout_edges`)."""
        s, shape = self.layout["q"]
        return keepout_edges(self.job, np.asarray(x, float)[s].reshape(shape, order="F")[:3], self.n_transits > 0)

    def bounds(self, transit_scales=(), mount_offset=None) -> tuple[np.ndarray, ...]:
        """lbx, ubx, lbg, ubg for transits of reference durations ``transit_scales`` (s), the mount fixed at
        ``mount_offset`` or, if None, free within the problem's bounds (when it frees the mount; else fixed
        at its offset)."""
        ts = self._transit_scales(transit_scales)
        fx = _scale_factors(self.x_transit, self.x_power, ts)
        fg = _scale_factors(self.g_transit, self.g_power, ts)
        lbx, ubx = mount_bounds(self.problem, self.layout, self.lbx * fx, self.ubx * fx, mount_offset)
        return lbx, ubx, self.lbg * fg, self.ubg * fg

    def mount_bounds(self, mount_offset=None, transit_scales=()) -> tuple[np.ndarray, np.ndarray]:
        """lbx, ubx (see :meth:`bounds`)."""
        return self.bounds(transit_scales, mount_offset)[0:2]

    def constraints(self, x, keepout, transit_scales=()) -> np.ndarray:
        """g(x) with the platform kept beyond edges ``keepout`` (see :meth:`parameters`), physical smoothing."""
        p = self.parameters((0.0, 0.0), keepout, transit_scales=transit_scales)
        return np.asarray(self.functions["nlp"](x, p)[1]).ravel()

    def assess(self, x, keepout, weights, mount_offset=None, transit_scales=()) -> tuple[float, float]:
        """Objective and largest constraint violation (in the constraints' own scaled units, bounds on the
        variables included) of the primal point ``x`` with the mount fixed at ``mount_offset``."""
        lbx, ubx, lbg, ubg = self.bounds(transit_scales, mount_offset)
        x = np.asarray(x, float)
        f, g = self.functions["nlp"](x, self.parameters(weights, keepout, transit_scales=transit_scales))
        g = np.asarray(g).ravel()
        viol = np.concatenate([lbg - g, g - ubg, lbx - x, x - ubx])
        return float(f), float(np.max(viol[np.isfinite(viol)], initial=0.0))

    def objective_terms(self, x, p) -> dict[str, float]:
        """Each term of the objective at the primal point ``x`` and parameters ``p``: torque peaks,
        smoothness, roll regularization and, with transits, cycle time and transit smoothness."""
        values = np.asarray(self.functions["objective_terms"](x, p)).ravel()
        terms = dict(zip(OBJECTIVE_TERMS, map(float, values)))
        if self.n_transits == 0:
            del terms["cycle time"], terms["transit smoothness"]
        return terms

    def durations(self, x, transit_scales=()) -> np.ndarray:
        """s, every phase's duration (weld: fixed; transit: r·T_ref)."""
        r = np.asarray(x, float)[self.layout["r"][0]]
        ts = self._transit_scales(transit_scales)
        return np.array([ph.scale if ph.weld else r[ph.duration_var] * ts[ph.index] for ph in self.phases])

    def unpack(self, x, transit_scales=()) -> dict:
        """Variables in physical units (v in m/s or rad/s, a in m/s² or rad/s²; r as stored), as copies:
        editing them leaves ``x`` as it was."""
        x = np.asarray(x, float).ravel()
        out = {k: x[s].reshape(shape, order="F").copy() for k, (s, shape) in self.layout.items()}
        scale = self.point_scales(transit_scales)
        out["v"] = out["v"] / scale
        out["a"] = out["a"] / scale**2
        return out

    def pack(self, values: dict, transit_scales=()) -> np.ndarray:
        """Inverse of :meth:`unpack`."""
        x = np.zeros(self.n_x)
        scale = self.point_scales(transit_scales)
        factor = {"v": scale, "a": scale**2}
        for k, (s, shape) in self.layout.items():
            if k in values:
                x[s] = (np.broadcast_to(np.asarray(values[k], float), shape) * factor.get(k, 1.0)).ravel(order="F")
        return x

    def phase_motion(self, x, k: int, transit_scales=()) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Phase k's physical node times (s, from its own start) and q, q̇, q̈ at its points (points, 3 + n)."""
        ph, vals = self.phases[k], self.unpack(x, transit_scales)
        nodes = ph.nodes - ph.nodes[0] if ph.weld else ph.nodes * self.durations(x, transit_scales)[k]
        cols = ph.points
        return nodes, vals["q"][:, cols].T, vals["v"][:, cols].T, vals["a"][:, cols].T

    def info(self) -> dict:
        """Build facts for the summary: build time, cache use and which derivatives ran (``compiled``, the quick
        library's ``compiled -O0``, or ``vm``)."""
        return {"build_time_s": self.build_time, "cache": self.cache, "derivatives": compiled.describe(self.functions)}


def _scale_factors(transit: np.ndarray, power: np.ndarray, scales: np.ndarray) -> np.ndarray:
    if not scales.size:
        return np.ones(len(transit))
    return np.where(transit >= 0, scales[np.maximum(transit, 0)] ** power, 1.0)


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
    keep_freed_memory()  # MUMPS's workspace reused between iterations, not faulted in again (heap.py)
    one_blas_thread()  # MUMPS's dense fronts on this thread: the other cores run the other starts (blas.py)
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


def variable_layout(n_pts: int, n_r: int, n_arm: int = 5) -> tuple[dict, int]:
    """Variable name -> (slice of x, shape) and the size of x: the collocation points' q, v, a (3 + ``n_arm``
    coordinates each), then the shared ones, then the transit phases' duration factors r."""
    layout, offset = {}, 0
    n_q = 3 + n_arm
    for name, shape in (("q", (n_q, n_pts)), ("v", (n_q, n_pts)), ("a", (n_q, n_pts)), ("mount", (2,)),
                        ("p_joint", (n_arm,)), ("p_wheel", (4,)), ("P", (2,)), ("r", (n_r,))):
        size = int(np.prod(shape))
        layout[name] = (slice(offset, offset + size), shape)
        offset += size
    return layout, offset


def transit_count(phases) -> int:
    """The number of transits among ``phases`` (one more than the largest transit index)."""
    return 1 + max((ph.index for ph in phases if not ph.weld), default=-1)


def n_parameters(n_seams: int, n_transits: int, n_pts: int) -> int:
    """Size of the NLP parameter vector of ``n_seams`` seams, ``n_transits`` transits and ``n_pts`` points."""
    return N_WEIGHTS + n_seams + n_transits + N_POINT_PARAMETERS * n_pts


def _point_functions(job: Job, n_global: int, corners: bool) -> dict[str, ca.Function]:
    """The SX functions evaluated at every collocation point (see :class:`.structured.PointBlock`).

    main(y, c, p): y = (q, s q̇, s² q̈ (3 + n each), mount (2), p_joint (n), p_wheel (4)) at one point, c = the tip
    reference p0 (3) and matrix F (3x3, row-major), then the point's parameters (keep-out edge (3), 1/s,
    next edge (3)) -> MAIN_OUTPUTS (keepout: the footprint's four corners against the point's edge, then
    against the next point's). angle(y, c, p): y = (q, mount), c = two unit directions perpendicular to the
    requested torch axis -> angle (2). defect(y, c, p) on one transit interval: y = (q, v, a at its three
    points, r), c = Δτ -> the Hermite–Simpson defects in τ and the Bezier control points of q̇.
    p: the NLP's global parameters (w_J, w_W, w_T, ω_s, ...). Without ``corners`` (no transit: the platform
    welds from one side) the keep-out has the point's own edge's rows only."""
    model, lim, opts = job.model, job.limits, job.solver
    n_c = N_TIP_CONSTANTS + N_POINT_PARAMETERS
    n = model.arm.n_joints
    n_q = 3 + n
    y, c, p = ca.SX.sym("y", 3 * n_q + 2 + n + 4), ca.SX.sym("c", n_c), ca.SX.sym("p", n_global)
    inv = c[15]
    q, v, a = y[0:n_q], y[n_q:2 * n_q] * inv, y[2 * n_q:3 * n_q] * inv**2
    mount, p_joint, p_wheel = y[3 * n_q:3 * n_q + 2], y[3 * n_q + 2:3 * n_q + 2 + n], y[3 * n_q + 2 + n:]
    dyn = coupled_expressions(model, q, v, a, mount, sign_speed=p[3])
    tau = dyn["tau_arm"] / ca.DM(lim.joint_torque)
    frame = ca.reshape(c[3:12], 3, 3).T  # row-major in c
    half = np.asarray(model.platform.footprint) / 2
    cy, sy = ca.cos(q[2]), ca.sin(q[2])
    gaps = [c[k] * (q[0] + cy * px - sy * py) + c[k + 1] * (q[1] + sy * px + cy * py) - c[k + 2]
            for k in ((12, 16) if corners else (12,))
            for px, py in ((half[0], half[1]), (-half[0], half[1]), (-half[0], -half[1]), (half[0], -half[1]))]
    outputs = {"tip": ca.mtimes(frame, dyn["ee"] - c[0:3]), "joint": ca.vertcat(tau - p_joint, -tau - p_joint),
               "wheel": wheel_peak_rows(model, lim, dyn, p_wheel), "omega": dyn["omega_wheel"],
               "loads": dyn["normal_loads"], "keepout": ca.vertcat(*gaps)}
    names = main_outputs(job)
    if "reach" in names:
        outputs["reach"] = reach_rows(job, dyn["ee"], q)
    main = ca.Function("main", [y, c, p], ca.cse([outputs[k] for k in names]), ["y", "c", "p"], list(names))
    fns = {"main": main, "angle": torch_angle_function(model, opts, n_global)}
    yd, dt = ca.SX.sym("y", 9 * n_q + 1), ca.SX.sym("c", 1)
    qq, vv, aa = (ca.reshape(yd[3 * n_q * k:3 * n_q * (k + 1)], n_q, 3) for k in range(3))
    h = yd[9 * n_q] * dt[0]
    defects = [qq[:, 2] - qq[:, 0] - h / 6 * (vv[:, 0] + 4 * vv[:, 1] + vv[:, 2]),
               vv[:, 2] - vv[:, 0] - h / 6 * (aa[:, 0] + 4 * aa[:, 1] + aa[:, 2]),
               qq[:, 1] - (qq[:, 0] + qq[:, 2]) / 2 - h / 8 * (vv[:, 0] - vv[:, 2]),
               vv[:, 1] - (vv[:, 0] + vv[:, 2]) / 2 - h / 8 * (aa[:, 0] - aa[:, 2])]
    # the Bezier control points of the cubic q̇ over the interval (from q̇, q̈ at its ends, h q̈/3 inside):
    # q̇ stays between them, so bounding them bounds the speed everywhere between the points
    speed = ca.vertcat(vv[:, 0] + h / 3 * aa[:, 0], vv[:, 2] - h / 3 * aa[:, 2])
    fns["defect"] = ca.Function("defect", [yd, dt, p], [ca.vertcat(*defects), speed], ["y", "c", "p"],
                                ["defect", "speed"])
    return fns


def main_outputs(job: Job) -> tuple[str, ...]:
    """The main point function's outputs: MAIN_OUTPUTS, and ``reach`` for an arm from its URDF with a reach
    margin (the SCORBOT's margin is a bound on its elbow angle, a variable bound)."""
    return MAIN_OUTPUTS + (("reach",) if isinstance(job.model.arm, UrdfArm) and job.limits.reach_margin > 0 else ())


def reach_scale(model) -> float:
    """(m/rad)²: the mean eigenvalue of J Jᵀ (J the tip-position Jacobian in the arm's joints) at the arm's
    reference posture, the unit the reach rows are measured in."""
    jac = np.asarray(arm_kinematics(model)(default_reference(model))[2])
    return float(np.trace(jac @ jac.T) / 3.0)


def reach_rows(job: Job, tip, q) -> ca.SX:
    """The reach margin m (m/rad, ``limits.reach_margin``) as rows ≥ 0: the leading principal minors of
    J Jᵀ − m² I (J = ∂tip/∂q_arm, 3 × n), in units of :func:`reach_scale` to their powers 1, 2, 3. All three
    positive is J Jᵀ − m² I positive definite (Sylvester), i.e. every singular value of J, the smallest
    :func:`.dynamics.reach_margin` among them, above m: the plan keeps that far from full stretch and every
    other position singularity."""
    jac = ca.jacobian(tip, q[3:])
    s = reach_scale(job.model)
    m = (jac @ jac.T - job.limits.reach_margin**2 * ca.SX.eye(3)) / s
    d2 = m[0, 0] * m[1, 1] - m[0, 1] * m[1, 0]
    return ca.vertcat(m[0, 0], d2, ca.det(m))


def torch_angle_function(model, opts, n_parameters: int) -> ca.Function:
    """angle(y, c, p): y = (q (3 + n), mount (2)), c = two unit directions perpendicular to the requested torch
    axis (3 + 3) -> the achieved axis's components along them in units of sin(``angle_tolerance_deg``)
    (travel and work angle errors); p, the NLP's parameters (unused). A dot product with the requested
    axis would have no gradient where it is best, and IPOPT would stall on it."""
    n_q = 3 + model.arm.n_joints
    ya, c, p = ca.SX.sym("y", n_q + 2), ca.SX.sym("c", 6), ca.SX.sym("p", n_parameters)
    _, axis = tool_pose(model, ya[0:n_q], ya[n_q:n_q + 2])
    sin_tol = np.sin(np.deg2rad(opts.angle_tolerance_deg))
    angle = ca.vertcat(ca.dot(axis, c[0:3]), ca.dot(axis, c[3:6])) / sin_tol
    return ca.Function("angle", [ya, c, p], [angle], ["y", "c", "p"], ["angle"])


@dataclass(frozen=True, eq=False)
class _Layout:
    """Everything numeric the NLP is built from (no symbols): the cache key is made of it."""

    job: Job
    phases: tuple
    method: object
    layout: dict
    n_x: int
    data: object  # phases.PointData
    owner: np.ndarray
    intervals: tuple  # (first point, phase, Δτ) of every transit interval

    @property
    def n_points(self) -> int:
        return len(self.owner)

    @property
    def corners(self) -> bool:
        """Keep-out rows against the next point's edge too: with transits, where the platform drives round the
        workpiece (a single seam is welded from the one side its start is beyond)."""
        return transit_count(self.phases) > 0


def _constraint_blocks(lay: _Layout) -> list[dict]:
    """Every constraint block in g order (numpy only: no symbols): name, source ("affine" with its kind, or
    the point function and output that produce it), the points it holds at, its rows' bounds (per unit
    T_ref where ``transit``/``power`` say so), labels and unit."""
    job, phases, method = lay.job, lay.phases, lay.method
    opts, lim = job.solver, job.limits
    n_arm = job.model.arm.n_joints
    n_q = 3 + n_arm
    every = np.arange(lay.n_points)
    tol = opts.seam_tolerance
    is_weld = np.array([phases[o].weld for o in lay.owner])
    w_weld = lim.wheel_speed * (1 - LIMIT_MARGIN)
    w_transit = (job.transit.limits.wheel_speed if job.transit else lim.wheel_speed) * (1 - LIMIT_MARGIN)
    omega_hi = np.where(is_weld, w_weld, w_transit)[None, :]
    n_min = lim.min_normal_load + LIMIT_MARGIN * abs(lim.min_normal_load) + 0.1
    wheels = ("FL", "FR", "RL", "RR")
    blocks = []
    for ph in phases:
        if not ph.weld:
            continue
        n_defects = len(method.defects(ca.DM.ones(1, len(ph.nodes) - 1), *(ca.DM.zeros(n_q, len(ph.points)),) * 3))
        seam = "" if len(job.seams) == 1 else f" (seam {ph.index})"
        starts = ph.points[method.node_index(len(ph.nodes))[:-1]]
        blocks += [dict(name=f"collocation defect {i}{seam}", source=("affine", "defect", ph, i), per_point=n_q,
                        points=starts, lo=0.0, hi=0.0) for i in range(n_defects)]
    tip_name = "torch tip off the seam" if len(job.seams) == 1 else "torch tip off its path"
    blocks += [
        dict(name=tip_name, source=("main", "tip"), per_point=3, points=every, lo=lay.data.tip_lo,
             hi=lay.data.tip_hi, labels=("x", "y", "z"), unit=f"x {tol * 1e3:g} mm" if len(job.seams) == 1 else ""),
    ]
    if len(lay.data.angle_points):
        blocks.append(dict(name="torch angle", source=("angle", "angle"), per_point=2, points=lay.data.angle_points,
                           lo=-1.0, hi=1.0, labels=("travel", "work"), unit=f"x sin({opts.angle_tolerance_deg:g} deg)"))
    blocks += [
        dict(name="joint torque", source=("main", "joint"), per_point=2 * n_arm, points=every, lo=-np.inf, hi=0.0,
             labels=tuple(f"q{i} {sgn}" for sgn in "+-" for i in range(1, n_arm + 1)), unit="of limit"),
        dict(name="wheel torque", source=("main", "wheel"), per_point=8, points=every, lo=-np.inf, hi=0.0,
             labels=tuple(f"{w} {sgn}" for sgn in "+-" for w in wheels), unit="of limit"),
        dict(name="worst joint peak", source=("affine", "peak", 0), per_point=n_arm, points=np.zeros(1, int), lo=0.0,
             hi=np.inf),
        dict(name="worst wheel peak", source=("affine", "peak", 1), per_point=4, points=np.zeros(1, int), lo=0.0,
             hi=np.inf),
        dict(name="wheel speed", source=("main", "omega"), per_point=4, points=every, lo=-omega_hi, hi=omega_hi,
             labels=wheels, unit="rad/s"),
        dict(name="wheel normal load", source=("main", "loads"), per_point=4, points=every, lo=n_min, hi=np.inf,
             labels=wheels, unit="N"),
        dict(name="platform keep-out", source=("main", "keepout"), per_point=8 if lay.corners else 4, points=every,
             lo=lim.keepout_clearance + CLEARANCE_MARGIN, hi=np.inf,
             labels=tuple(f"corner {c}{nxt}" for nxt in ("", " (next edge)")[:2 if lay.corners else 1]
                          for c in ("FL", "RL", "RR", "FR")), unit="m"),
    ]
    if "reach" in main_outputs(job):
        blocks.append(dict(name="reach margin", source=("main", "reach"), per_point=3, points=every, lo=0.0,
                           hi=np.inf, labels=("minor 1", "minor 2", "minor 3"),
                           unit=f"of J Jᵀ − m² I (units of {reach_scale(job.model):.3g} (m/rad)², its powers)"))
    if lay.intervals:
        tl = job.transit.limits
        starts = np.array([k for k, _, _ in lay.intervals])
        which = np.array([ph.index for _, ph, _ in lay.intervals])
        speed = np.tile(np.concatenate([[tl.platform_speed] * 2, [tl.yaw_rate], tl.joint_speed]) * (1 - LIMIT_MARGIN), 2)
        blocks += [
            dict(name="transit collocation defect", source=("defect", "defect"), per_point=4 * n_q, points=starts,
                 lo=0.0, hi=0.0),
            dict(name="transit speed between points", source=("defect", "speed"), per_point=2 * n_q, points=starts,
                 lo=-speed[:, None], hi=speed[:, None], transit=which, power=1),
        ]
        acc = np.concatenate([[tl.platform_acceleration] * 2, [tl.yaw_acceleration], tl.joint_acceleration])
        cap = (acc * (1 - LIMIT_MARGIN))[:, None]
        # a transit's q̈ is a quadratic on each interval through its three points; it stays within the
        # acceleration limits over the whole interval when its Bezier control point 2 a_m - (a_0 + a_1)/2 does
        # (convex hull; at the points themselves the variable bounds hold it): affine rows
        for ph in phases:
            if ph.weld or ph.free:
                continue
            blocks.append(dict(name=f"transit acceleration between points ({ph.stage} {ph.index})",
                               source=("affine", "bezier", ph), per_point=n_q, points=ph.points[0:-2:2], lo=-cap, hi=cap,
                               transit=np.full(len(ph.points[0:-2:2]), ph.index), power=2))
        transits = np.arange(transit_count(phases))
        # Σ r of the transit's phases within [min, max] / T_ref: the rows stay affine in x whatever T_ref is
        blocks.append(dict(name="transit duration", source=("affine", "duration"), per_point=1, points=transits,
                           lo=job.transit.min_duration, hi=job.transit.max_duration, transit=transits, power=-1))
    start = 0
    for b in blocks:
        b["size"] = b["per_point"] * len(b["points"])
        b["start"] = start
        start += b["size"]
    return blocks


def _variable_bounds(lay: _Layout) -> tuple[np.ndarray, ...]:
    """lbx, ubx (per unit T_ref where the transit bounds scale with it) and, per variable, that transit and
    power (-1, 0 where nothing scales)."""
    job, phases, layout = lay.job, lay.phases, lay.layout
    lim = job.limits
    n_x = lay.n_x
    lbx, ubx = np.full(n_x, -np.inf), np.full(n_x, np.inf)
    transit, power = np.full(n_x, -1), np.zeros(n_x)

    def view(name, arr):
        s, shape = layout[name]
        return arr[s].reshape(shape, order="F")

    def store(name, arr, values):
        s, _ = layout[name]
        arr[s] = values.ravel(order="F")

    q_lo, q_hi, v_lo, v_hi, a_lo, a_hi = (view(n, arr) for n in ("q", "v", "a") for arr in (lbx, ubx))
    v_tr, a_tr = view("v", transit.astype(float)), view("a", transit.astype(float))
    v_pow, a_pow = view("v", power), view("a", power)
    for ph in phases:
        pts = ph.points
        qlim = lim.joint_position.copy()
        if not isinstance(job.model.arm, UrdfArm):  # the SCORBOT's reach margin: a bound on its elbow angle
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
        speed = np.concatenate([[tl.platform_speed] * 2, [tl.yaw_rate], tl.joint_speed])
        acc = np.concatenate([[tl.platform_acceleration] * 2, [tl.yaw_acceleration], tl.joint_acceleration])
        # a weld's end keeps its rest bounds (a later weld sets its own start at rest after this)
        inner = np.array([k for k in pts if not ((v_lo[:, k] == 0).all() and (v_hi[:, k] == 0).all())], int)
        if inner.size:
            v_lo[:, inner], v_hi[:, inner] = (-speed * (1 - LIMIT_MARGIN))[:, None], (speed * (1 - LIMIT_MARGIN))[:, None]
            a_lo[:, inner], a_hi[:, inner] = (-acc * (1 - LIMIT_MARGIN))[:, None], (acc * (1 - LIMIT_MARGIN))[:, None]
            v_tr[:, inner], a_tr[:, inner] = ph.index, ph.index
            v_pow[:, inner], a_pow[:, inner] = 1, 2
    for name, lo, hi in (("q", q_lo, q_hi), ("v", v_lo, v_hi), ("a", a_lo, a_hi)):
        store(name, lbx, lo), store(name, ubx, hi)
    store("v", transit, v_tr.astype(int)), store("a", transit, a_tr.astype(int))
    store("v", power, v_pow), store("a", power, a_pow)
    for name in ("p_joint", "p_wheel", "P"):  # p <= 1 is the torque limit
        s, _ = layout[name]
        lbx[s], ubx[s] = 0.0, 1.0 - LIMIT_MARGIN
    r0 = layout["r"][0].start
    for ph in phases:
        if not ph.weld:
            k = r0 + ph.duration_var
            lbx[k], ubx[k] = MIN_PHASE_DURATION, job.transit.max_duration
            transit[k], power[k] = ph.index, -1
    return lbx, ubx, transit, power


def _symbolic_functions(lay: _Layout, spec: list[dict]) -> dict[str, ca.Function]:
    """Build the oracle and its exact derivatives (the expensive part the cache saves)."""
    job, phases, layout, method = lay.job, lay.phases, lay.layout, lay.method
    n_pts, n_seams, n_transits = lay.n_points, len(job.seams), transit_count(phases)
    n_global = N_WEIGHTS + n_seams + n_transits
    n_q = 3 + job.model.arm.n_joints
    x = ca.MX.sym("x", lay.n_x)
    p = ca.MX.sym("p", n_parameters(n_seams, n_transits, n_pts))
    fns = _point_functions(job, n_global, lay.corners)

    def var(name):
        s, shape = layout[name]
        return ca.reshape(x[s], *shape) if len(shape) == 2 else x[s]

    def column(name, rows, points):
        return layout[name][0].start + n_q * np.asarray(points)[None, :] + np.arange(rows)[:, None]

    def shared(name, n):
        s, _ = layout[name]
        return np.repeat(np.arange(s.start, s.stop)[:, None], n, axis=1)

    every = np.arange(n_pts)
    point_params = n_global + N_POINT_PARAMETERS * every[None, :] + np.arange(N_POINT_PARAMETERS)[:, None]
    blocks = {"main": PointBlock(fns["main"], np.vstack([column("q", n_q, every), column("v", n_q, every),
                                                         column("a", n_q, every), shared("mount", n_pts),
                                                         shared("p_joint", n_pts), shared("p_wheel", n_pts)]),
                                 lay.data.tip, point_params)}
    angle_pts = lay.data.angle_points
    if len(angle_pts):
        blocks["angle"] = PointBlock(fns["angle"], np.vstack([column("q", n_q, angle_pts),
                                                              shared("mount", len(angle_pts))]), lay.data.angle_directions)
    r_start = layout["r"][0].start
    if lay.intervals:
        index = np.array([np.concatenate([column(name, n_q, [k, k + 1, k + 2]).ravel(order="F")
                                          for name in ("q", "v", "a")] + [[r_start + ph.duration_var]])
                          for k, ph, _ in lay.intervals]).T
        blocks["defect"] = PointBlock(fns["defect"], index, np.array([[dt for _, _, dt in lay.intervals]], float))
    outputs = {name: dict(zip(pb.fn.name_out(), pb.outputs(x, p))) for name, pb in blocks.items()}

    q, v, a, r = var("q"), var("v"), var("a"), var("r")
    p_joint, p_wheel, peak = var("p_joint"), var("p_wheel"), var("P")

    def affine(source):
        kind = source[1]
        if kind == "defect":
            ph, i = source[2], source[3]
            cols = ph.points
            h = ca.DM(np.diff(ph.nodes)).T
            return method.defects(h, q[:, cols], v[:, cols] / ph.scale, a[:, cols] / ph.scale**2)[i]
        if kind == "peak":
            return peak[source[2]] - (p_joint if source[2] == 0 else p_wheel)
        if kind == "bezier":
            pts = source[2].points
            return 2 * a[:, pts[1::2]] - (a[:, pts[0:-2:2]] + a[:, pts[2::2]]) / 2
        # transit duration: Σ r over the transit's phases
        return ca.vertcat(*[sum(r[ph.duration_var] for ph in phases if not ph.weld and ph.index == i)
                            for i in range(n_transits)])

    g, affine_rows = [], []
    rows_of = {name: [None] * len(pb.fn.name_out()) for name, pb in blocks.items()}
    for b in spec:
        rows = b["start"] + np.arange(b["size"])
        if b["source"][0] == "affine":
            expr = affine(b["source"])
            affine_rows.append(rows)
        else:
            fn_name, out = b["source"]
            expr = outputs[fn_name][out]
            rows_of[fn_name][blocks[fn_name].fn.name_out().index(out)] = rows.reshape(len(b["points"]), b["per_point"]).T
        expr = ca.vec(expr)
        if expr.shape[0] != b["size"]:
            raise AssertionError(f"constraint block {b['name']}: {expr.shape[0]} rows, expected {b['size']}")
        g.append(expr)
    placed = [PlacedBlock(blocks[name], np.vstack(rows)) for name, rows in rows_of.items()]

    terms = objective_terms(lay, q, a, r, p_joint, p_wheel, peak, p)
    functions = nlp_derivatives(x, p, sum(terms.values()), ca.vertcat(*g), np.concatenate(affine_rows), placed)
    functions["objective_terms"] = ca.Function("objective_terms", [x, p], [ca.vertcat(*terms.values())])
    return functions


def objective_terms(lay: _Layout, q, a, r, p_joint, p_wheel, peak, p) -> dict:
    """The NLP objective's terms by name (CasADi symbols): the two torque terms w (P + ρ·mean p), the cycle
    time w_T Σ r·T_ref, the welds' smoothness Σ (T/T_w) σ/T ∫|q̈|²dt, the transits' σ_T ∫|T_ref² q̈|²dτ and the
    roll regularization; ``a`` as stored (scaled), p the NLP parameters. Their sum is the objective."""
    job, phases = lay.job, lay.phases
    n_seams = len(job.seams)
    sigma, t_ref = p[N_WEIGHTS:N_WEIGHTS + n_seams], p[N_WEIGHTS + n_seams:N_WEIGHTS + n_seams + transit_count(phases)]
    welding_time = sum(ph.scale for ph in phases if ph.weld)  # s
    terms = {"joint torque peaks": p[0] * (peak[0] + PEAK_SPREAD * ca.sum1(p_joint) / p_joint.shape[0]),
             "wheel torque peaks": p[1] * (peak[1] + PEAK_SPREAD * ca.sum1(p_wheel) / 4),
             "cycle time": ca.MX(0), "smoothness": ca.MX(0), "transit smoothness": ca.MX(0),
             "roll regularization": ROLL_REGULARIZATION * ca.sumsqr(q[(3 + lay.data.regularized).tolist(), :]
                                                                    - ca.DM(lay.data.posture)) / lay.n_points}
    for ph in phases:
        acc = a[:, ph.points]
        method = lay.method if ph.weld else HermiteSimpson()
        quad = ca.DM(quadrature_weights(method, ph.nodes)).T
        if ph.weld:  # (T/T_w) σ/T ∫|q̈|² dt = σ/T_w ∫|q̈|² dt, q̈ = a / T²
            terms["smoothness"] += sigma[ph.index] / welding_time * ca.sum2(ca.sum1(acc**2) * quad) / ph.scale**4
        else:
            terms["transit smoothness"] += TRANSIT_SMOOTHNESS * ca.sum2(ca.sum1(acc**2) * quad)
            terms["cycle time"] += p[2] * r[ph.duration_var] * t_ref[ph.index]
    return terms


def wheel_peak_rows(model, limits, dyn, p_wheel):
    """The wheel epigraph rows (≤ 0) at one point: ±τ'/τ_max + f − p_w, τ' the wheel torque less its rolling
    resistance f·tanh(ω/ω_s), f = C_rr·N·r/τ_max. So |τ'| + f ≤ p_w: the torque at either sign of the wheel's
    speed. With ω_s = 0.01 rad/s the sign flips far inside an interval, and a bound on |τ_w| itself let a
    wheel reverse between two points with its traction on top of the full resistance, unseen (the
    stiffener job: verified wheel peak 1.39x the points'). Where the traction drives the wheel |τ'| + f = |τ_w|;
    where it brakes it, or the wheel is at rest, the bound is up to 2f above: conservative
    (why: docs/decisions/0025-wheel-peak-either-sign.md)."""
    plat = model.platform
    rest = (dyn["tau_wheel"] - dyn["wheel_parts"]["rolling_resistance"]) / limits.wheel_torque
    f = plat.rolling_resistance * dyn["normal_loads"] * plat.wheel_radius / limits.wheel_torque
    return ca.vertcat(rest + f - p_wheel, -rest + f - p_wheel)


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


def build_nlp(problem: Problem | Job, n_intervals: int | None = None, method: str | None = None,
              verbose: bool = False, cache: bool = True, phases: list[Phase] | None = None,
              compile_mode: str = "background") -> CollocationNLP:
    """Transcribe ``problem`` (one seam, or a job) into an NLP (see module doc); ``n_intervals`` and
    ``method`` override a single seam's ``solver.nodes`` and ``solver.transcription``; ``phases`` another
    phase list than :func:`.phases.job_phases` gives. The symbolic functions come from the on-disk cache
    when a problem of the same structure was built before (``cache=False``: always build); a structure
    without its compiled library is compiled as ``compile_mode`` says unless ``$OMNIWMR_OPT_COMPILE`` does
    (:func:`.compiled.mode`)."""
    start = time.perf_counter()
    job = single_job(problem) if isinstance(problem, Problem) else problem
    method_obj = transcription(method or job.solver.transcription)
    if len(job.seams) > 1 or (phases is not None and len(phases) > 1):
        check_job_transcription(method_obj.name, job.source or job.name)  # jobs built in code skip the loader
    phases = tuple(job_phases(job, method_obj, n_intervals) if phases is None else phases)
    n_pts = n_points(phases)
    layout, n_x = variable_layout(n_pts, sum(1 for ph in phases if not ph.weld), job.model.arm.n_joints)
    intervals = tuple((ph.points[2 * j], ph, ph.nodes[j + 1] - ph.nodes[j]) for ph in phases if not ph.weld
                      for j in range(len(ph.nodes) - 1))
    lay = _Layout(job, phases, method_obj, layout, n_x, point_data(job, list(phases), method_obj), owners(list(phases)),
                  intervals)
    spec = _constraint_blocks(lay)
    n_g = spec[-1]["start"] + spec[-1]["size"]
    build = lambda: _symbolic_functions(lay, spec)  # noqa: E731
    key = None
    if cache:
        key = _structure_key(lay)
        # a structure compiled before: its library alone (reading the VM's functions would take longer)
        functions = compiled.load_entry(key, n_x, n_g, n_parameters(len(job.seams), transit_count(phases), n_pts),
                                        compile_mode)
        status = "hit"
        if functions is None:
            functions, status = nlp_cache.functions(key, build)
        if functions["nlp"].size1_in(0) != n_x or functions["nlp"].size1_out(1) != n_g:
            functions, status, key = build(), "off", None  # a stale entry whose key missed a change of structure
        else:  # the entry's compiled library when there is one (else the VM's; compiled.py)
            functions = compiled.attach(functions, key, compile_mode)
    else:
        functions, status = build(), "off"
    lbx, ubx, x_transit, x_power = _variable_bounds(lay)
    lbg, ubg, g_transit, g_power = _constraint_bounds(spec, n_g)
    blocks = tuple(Block(b["name"], b["start"], b["size"], b["per_point"], np.asarray(b["points"]),
                         tuple(b.get("labels", ())), b.get("unit", "")) for b in spec)
    nlp = CollocationNLP(job, phases, method_obj, functions, layout, n_x, lbx, ubx, lbg, ubg, blocks, x_transit,
                         x_power, g_transit, g_power, 0.0, status, verbose, key)
    nlp.solver(warm=False)
    object.__setattr__(nlp, "build_time", time.perf_counter() - start)
    return nlp


def _constraint_bounds(spec: list[dict], n_g: int) -> tuple[np.ndarray, ...]:
    lbg, ubg = np.zeros(n_g), np.zeros(n_g)
    transit, power = np.full(n_g, -1), np.zeros(n_g)
    for b in spec:
        rows = slice(b["start"], b["start"] + b["size"])
        shape = (b["per_point"], len(b["points"]))
        lbg[rows] = np.broadcast_to(b["lo"], shape).ravel(order="F")
        ubg[rows] = np.broadcast_to(b["hi"], shape).ravel(order="F")
        if "transit" in b:
            transit[rows] = np.broadcast_to(np.asarray(b["transit"])[None, :], shape).ravel(order="F")
            power[rows] = b["power"]
    return lbg, ubg, transit, power


def _structure_key(lay: _Layout) -> str:
    """Cache key: every number the symbolic functions are built from (not bounds, not parameters)."""
    job = lay.job
    opts, lim = job.solver, job.limits
    phases = tuple((ph.stage, ph.index, ph.nodes, ph.points, ph.free) for ph in lay.phases)
    return nlp_cache.structure_key(
        repr(job.model), lay.method.name, phases, lay.data.tip, lay.data.angle_points, lay.data.angle_directions,
        lay.data.posture, lay.data.regularized, lay.owner, opts.angle_tolerance_deg, lim.joint_torque,
        lim.wheel_torque, PEAK_SPREAD, ROLL_REGULARIZATION, TRANSIT_SMOOTHNESS,
        lim.reach_margin if "reach" in main_outputs(job) else None)


def smoothness_weight(problem: Problem) -> float:
    """σ (s⁴/m²): the weight of the regularizer (1/T)∫|q̈|²dt, ``solver.smoothness`` divided by the
    scheduled torch tip's own (1/T)∫|p̈|²dt. Both grow as (speed)⁴ and (size)² on the same geometry, so
    the term keeps its share of the torque objective on a seam welded faster, slower or larger:
    ``solver.smoothness`` is the term's value for a plan that accelerates as much as the tip must. On a
    seam that takes longer to weld than R/v (R the radius of the ball the arm's tip cannot leave,
    :func:`..dynamics.numerical_ik.reach_bound`; v the law's travel speed), the tip's mean is at least
    that of its densest stretch of R/v: the split between arm and platform is decided within the arm's
    reach, so a straight seam's σ stops growing with its length (decision 0028)."""
    law = problem.seam_law
    window = reach_bound(problem.model)[1] / law.cruise_speed
    return problem.solver.smoothness / mean_square_tip_acceleration(problem.seam, law, window)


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

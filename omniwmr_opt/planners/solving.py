"""Solve and verify the collocation NLP of :mod:`.nlp` from one start — a single seam or a weld job alike:
the primal start from a plan, IPOPT (cold or warm), the verification on a fine grid, resampling for a
controller, and the diagnosis that names the binding constraint when a solve fails. The starts
themselves are :mod:`.starts`; the multi-start over them :mod:`.multistart`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from ..dynamics import evaluate_coupled
from ..dynamics.kinematics import turn_shift
from ..errors import ReachError
from ..model import UrdfArm
from ..paths.splines import cubic_spline
from ..plan import SAMPLED, PhasedPlan, PhaseSpan, Plan
from ..problem import Problem
from .baseline import output_grid, seam_targets, torch_postures
from .evaluation import evaluate_motion, evaluate_transit_motion, join_phases
from .nlp import (LIMIT_MARGIN, MIN_PHASE_DURATION, CollocationNLP, peak_terms, smoothness_weight,
                  torque_objective)
from .transcription import HermiteSimpson

SUCCESS = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
FINE_FACTOR = 10  # verification samples per collocation interval
WHEEL_LABELS = ("FL", "FR", "RL", "RR")


@dataclass(frozen=True, eq=False)
class Solution:
    """An NLP solution: the verified plan, primal/dual values (for warm starts) and solver facts."""

    job_plan: PhasedPlan | None  # the verified plan by phase (None: a stored solution, for warm starts only)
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
    keepout: np.ndarray  # (3, P) or (3,): the workpiece edges (n_x, n_y, d), n·p <= d, the platform kept beyond
    starts: tuple = ()  # one report per start of a multi-start (see planners.multistart)
    smoothness: np.ndarray | None = None  # σ per seam solved with, s⁴/m² (None: nlp.smoothness_weight)
    time_weight: float | None = None  # w_T solved with, 1/s (None: solver.weights.time)
    transit_scales: np.ndarray = field(default_factory=lambda: np.zeros(0))  # s, T_ref of every transit

    @property
    def plan(self) -> Plan | None:
        """The verified plan (every phase in job time)."""
        return None if self.job_plan is None else self.job_plan.plan

    def parameters(self) -> np.ndarray:
        """The NLP parameters this solution was solved with."""
        return self.nlp.parameters(self.weights, self.keepout, smoothness=self.smoothness, time_weight=self.time_weight,
                                   transit_scales=self.transit_scales)

    def info(self) -> dict:
        nlp = self.nlp
        solver = {"status": self.status, "success": self.success, "iterations": self.iterations,
                  "time_s": self.solve_time, "objective": self.objective, "transcription": nlp.method.name,
                  "nodes": sum(len(ph.nodes) - 1 for ph in nlp.phases), **nlp.info()}
        if nlp.n_transits:
            solver.update(phases=len(nlp.phases), transit_scales_s=np.asarray(self.transit_scales).tolist())
        info = {"solver": solver, "objective_terms": nlp.objective_terms(self.x, self.parameters()),
                "torque_objective": torque_objective(self.plan, nlp.problem.limits, self.weights)}
        if self.starts:
            info["starts"] = list(self.starts)
        return info


def sampled_motion(plan: Plan, t: np.ndarray) -> dict[str, np.ndarray]:
    """q, q̇, q̈ (3 + n, len(t)) of ``plan`` at times t (s), linear between its samples."""
    return {name: np.stack([np.interp(t, plan.t, arr[:, j]) for j in range(arr.shape[1])])
            for name, arr in (("q", plan.q), ("v", plan.qd), ("a", plan.qdd))}


def seam_start(problem: Problem, t: np.ndarray, plan: Plan, mount) -> dict[str, np.ndarray]:
    """q, q̇, q̈ (3 + n, len(t)) of a start on the seam at times t (s, the seam's own): the plan's platform
    motion, and the arm joints re-solved by IK at every t so that the start lies on the seam (a spline
    through the plan's joints would not; an arm from its URDF takes the posture nearest the plan's own
    there); their rates from a clamped cubic spline through those IK values. Falls back to the plan's own
    joints where the IK fails."""
    cols = sampled_motion(plan, t)
    tip, axis, _ = seam_targets(problem, t)
    try:
        q_arm = torch_postures(problem, cols["q"][:3].T, tip, axis, mount, q_ref=cols["q"][3:].T, margin=0.0)
        if not isinstance(problem.model.arm, UrdfArm):
            q_arm[:, 0] = np.unwrap(q_arm[:, 0])
            q_arm[:, 0] += turn_shift(q_arm[0, 0], cols["q"][3, 0])
        spline = cubic_spline(t, q_arm, axis=0, bc_type="clamped")
        cols["q"][3:], cols["v"][3:], cols["a"][3:] = q_arm.T, spline(t, 1).T, spline(t, 2).T
    except ReachError:
        pass  # keep the plan's own joints; IPOPT starts a little off the seam
    return cols


def start_peaks(plan: Plan, limits) -> dict[str, np.ndarray]:
    """The peak variables of a start: each actuator's largest |τ| along ``plan`` as a share of its limit."""
    pj = np.abs(plan.tau_arm).max(0) / limits.joint_torque
    pw = np.abs(plan.tau_wheel).max(0) / limits.wheel_torque
    return {"p_joint": np.minimum(pj, 1), "p_wheel": np.minimum(pw, 1), "P": [min(pj.max(), 1), min(pw.max(), 1)]}


def as_job_plan(plan: Plan | PhasedPlan) -> PhasedPlan:
    """A single seam's plan as a job plan of one weld phase (a job plan as it is)."""
    if isinstance(plan, PhasedPlan):
        return plan
    return PhasedPlan(plan, (PhaseSpan("weld", 0, float(plan.t[0]), float(plan.t[-1])),))


def start_transit_scales(nlp: CollocationNLP, start: Plan | PhasedPlan) -> np.ndarray:
    """T_ref of every transit (s): the start's transit duration, within the transit's bounds."""
    tr = nlp.job.transit
    if tr is None:
        return np.zeros(0)
    return np.clip(as_job_plan(start).transit_durations(), tr.min_duration, tr.max_duration)


def initial_guess(nlp: CollocationNLP, start: Plan | PhasedPlan, mount_offset=None, on_seam: bool = False) -> np.ndarray:
    """Primal start from a plan (a single seam's, or a job plan with the NLP's phases), packed with the
    transit scales :func:`start_transit_scales` gives: the welds re-solved by IK onto the seam at every
    point (:func:`seam_start`; with ``on_seam``, a start whose welds already hold the torch on the seam —
    an optimized one — interpolated as it is); the transits' positions from the start and their rates from a
    clamped spline through them, which the collocation's cubics follow (ruckig's legs stop at every corner;
    why: docs/decisions/0012-job-start-rates.md); peaks from the start's torques."""
    job_plan = as_job_plan(start)
    plan = job_plan.plan
    mount = np.asarray(plan.mount_offset if mount_offset is None else mount_offset, float)
    scales = start_transit_scales(nlp, job_plan)
    q, v, a = (np.zeros((nlp.layout["q"][1][0], nlp.n_points)) for _ in range(3))
    r = np.zeros(nlp.layout["r"][1][0])
    transit_method = HermiteSimpson()
    for ph, span in zip(nlp.phases, job_plan.phases):
        if ph.weld:
            times = nlp.method.point_times(ph.nodes)
            if on_seam:
                cols = sampled_motion(plan, span.t0 + times - ph.nodes[0])
            else:
                cols = seam_start(ph.problem, times, local_plan(plan, span), mount)
        else:
            tau = transit_method.point_times(ph.nodes)
            t = span.t0 + tau * span.duration
            q_t = sampled_motion(plan, t)["q"]
            if span.duration > 1e-9:
                spline = cubic_spline(t - t[0], q_t, axis=1, bc_type="clamped")
                cols = {"q": q_t, "v": spline(t - t[0], 1), "a": spline(t - t[0], 2)}
            else:  # a move of no length (the next seam starts where this one ends, the torch as it is)
                cols = {"q": q_t, "v": np.zeros_like(q_t), "a": np.zeros_like(q_t)}
            r[ph.duration_var] = max(span.duration, MIN_PHASE_DURATION) / scales[ph.index]
        q[:, ph.points], v[:, ph.points], a[:, ph.points] = cols["q"], cols["v"], cols["a"]
    return nlp.pack({"q": q, "v": v, "a": a, "r": r, "mount": mount, **start_peaks(plan, nlp.problem.limits)}, scales)


def local_plan(plan: Plan, span: PhaseSpan) -> Plan:
    """The part of a plan inside ``span``, with its time from the span's start."""
    keep = (plan.t >= span.t0 - 1e-9) & (plan.t <= span.t1 + 1e-9)
    part = {f: getattr(plan, f)[keep] for f in SAMPLED}
    part["t"] = part["t"] - span.t0
    return replace(plan, **part, extras={})


def weighted_share(values: dict, weights) -> float:
    """The torque terms w_J (P_J + ρ·mean p_j) + w_W (P_W + ρ·mean p_w) of a point's peak variables with
    ``weights``, over the same with unit weights: the factor that keeps the regularizer's share of the
    torque terms when the weights are not (1, 1) (a Pareto sweep's w_J = 0.02 would otherwise leave the
    wheels' peak to the regularizer). 1 at unit weights."""
    parts = peak_terms(values["p_joint"], values["p_wheel"])
    total = parts.sum()
    return float(np.dot(weights, parts) / total) if total > 0 else 1.0


def solve_nlp(nlp: CollocationNLP, x0: np.ndarray, mount_offset=None, warm: Solution | None = None,
              progress: bool = True, label: str = "optimizing", weights=None, sign_speed: float | None = None,
              max_iter: int | None = None, smoothness=None, time_weight: float | None = None, transit_scales=None,
              bounds=None) -> Solution:
    """Solve from ``x0`` (primal, packed with ``transit_scales``) or, with ``warm``, from a previous solution's
    primal and dual values. ``mount_offset`` fixes the mount there (None: the problem's choice); ``bounds`` =
    (lbx, ubx) replaces the variable bounds altogether; ``weights`` = (w_J, w_W) and ``time_weight`` (1/s)
    override the problem's ``solver.weights``. The platform keeps beyond the workpiece edges it starts
    beyond at every point (the warm solution's, else those at ``x0``'s poses). ``transit_scales`` (s): T_ref
    of every transit (None: the warm solution's; none for a single seam). ``sign_speed`` (rad/s) overrides
    the rolling-resistance sign smoothing (None: the model's physical value); ``max_iter`` the iteration
    budget; ``smoothness`` the weights σ of the regularizer, one or one per seam (None: the problem's, scaled
    by :func:`weighted_share` of the start's peaks with ``weights``)."""
    if transit_scales is None:
        transit_scales = warm.transit_scales if warm is not None else np.zeros(0)
    scales = np.asarray(transit_scales, float)
    lbx, ubx, lbg, ubg = nlp.bounds(scales, mount_offset)
    if bounds is not None:
        lbx, ubx = bounds
    w = nlp.problem.solver.weights
    p_w = np.array([w.joints, w.wheels] if weights is None else weights, float)
    side = np.asarray(warm.keepout, float) if warm is not None else nlp.keepout_edges(x0)
    if smoothness is None and warm is not None and warm.smoothness is not None and np.array_equal(warm.weights, p_w):
        smoothness = warm.smoothness  # a warm restart keeps the objective it continues
    elif smoothness is None:
        share = weighted_share(nlp.unpack(x0, scales), p_w)
        smoothness = np.array([smoothness_weight(p) for p in nlp.job.seams]) * share
    smoothness = np.broadcast_to(np.asarray(smoothness, float), (nlp.n_seams,)).copy()
    p = nlp.parameters(p_w, side, sign_speed, smoothness, time_weight, scales)
    args = {"x0": np.clip(x0, lbx, ubx), "lbx": lbx, "ubx": ubx, "lbg": lbg, "ubg": ubg, "p": p}
    if warm is not None:
        lam_x = warm.lam_x.copy()
        sl = nlp.layout["mount"][0]
        if not np.array_equal(lbx[sl], ubx[sl]) or not np.allclose(lbx[sl], warm.mount_offset):
            lam_x[sl] = 0.0  # the mount's bounds moved: its old bound multipliers mean nothing now
        args.update(lam_x0=lam_x, lam_g0=warm.lam_g)
    solver, reporter = nlp.solver(warm=warm is not None, max_iter=max_iter)
    reporter.reset(progress, label)
    start = time.perf_counter()
    try:
        out = solver(**args)
    finally:
        reporter.close()
    elapsed = time.perf_counter() - start
    stats = solver.stats()
    # IPOPT relaxes bounds by 1e-8 (bound_relax_factor): put the result back inside them
    x = np.clip(np.asarray(out["x"]).ravel(), lbx, ubx)
    status = stats.get("return_status", "unknown")
    return Solution(verify(nlp, x, scales), x, np.asarray(out["lam_x"]).ravel(), np.asarray(out["lam_g"]).ravel(),
                    float(out["f"]), status, status in SUCCESS, int(stats.get("iter_count", -1)), elapsed,
                    nlp.unpack(x, scales)["mount"].copy(), nlp, p_w, side, smoothness=smoothness,
                    time_weight=time_weight, transit_scales=scales)


def evaluate_phases(nlp: CollocationNLP, x: np.ndarray, transit_scales, local_times) -> PhasedPlan:
    """The solution ``x`` evaluated in every phase at ``local_times(k, nodes, span)`` (s from the phase's
    start; ``nodes`` its physical node times, ``span`` its place in job time), interpolated as the phase's
    transcription defines, evaluated as weld or torch-off motion, and the phases joined in job time (one
    weld phase: its plan as it is)."""
    mount = nlp.unpack(x, transit_scales)["mount"]
    pieces, t0 = [], 0.0
    for k, ph in enumerate(nlp.phases):
        nodes, q, v, a = nlp.phase_motion(x, k, transit_scales)
        span = PhaseSpan(ph.stage, ph.index, t0, t0 + nodes[-1])
        t = local_times(k, nodes, span)
        method = nlp.method if ph.weld else HermiteSimpson()
        pos, vel, acc = method.interpolate(nodes, q, v, a, t)
        evaluate = evaluate_motion if ph.weld else evaluate_transit_motion
        plan = evaluate(ph.problem, t, pos, vel, acc, mount)
        pieces.append((span, replace(plan, t=plan.t + t0)))
        t0 += nodes[-1]
    if len(pieces) == 1:
        return as_job_plan(pieces[0][1])
    return join_phases(pieces, nlp.job.workpiece.height)


def verify(nlp: CollocationNLP, x: np.ndarray, transit_scales=(), factor: int = FINE_FACTOR) -> PhasedPlan:
    """Every phase re-evaluated on a grid ``factor`` times finer than its nodes, interpolating as the
    transcription defines, so limits are checked between nodes too."""
    return evaluate_phases(nlp, x, transit_scales, lambda k, nodes, span: output_grid(nodes, factor))


def resample(sol: Solution, rate: float) -> PhasedPlan:
    """The solution on a uniform grid at ``rate`` Hz (for a controller): each sample interpolated in its
    phase as the transcription defines, with the same evaluation as the verification."""
    end = sol.job_plan.phases[-1].t1
    grid = np.arange(0.0, end + 0.5 / rate, 1.0 / rate)
    # the time law ends within rounding of its nominal duration (20 s can end at 19.99999999999 s): a
    # tolerance of a micro-step keeps the last sample, which the interpolant clamps to the final node
    grid = grid[grid <= end + 1e-6 / rate]
    last = len(sol.nlp.phases) - 1

    def local_times(k, nodes, span):
        t = grid[(grid >= span.t0 - 1e-12) & ((grid < span.t1) | (k == last))]
        # a phase shorter than one step: its start only, so every phase is listed
        return (t if t.size else np.array([span.t0])) - span.t0

    return evaluate_phases(sol.nlp, sol.x, sol.transit_scales, local_times)


def point_places(nlp: CollocationNLP, x, transit_scales=()) -> list[tuple[float, str]]:
    """Per collocation point: its time (s, in the plan) and where it is, e.g. "seam s = 12.0 mm" or
    "seam 1, s = 3.0 mm" or "retract of transit 0" (a point two phases share: the earlier phase's)."""
    durations = nlp.durations(x, transit_scales)
    starts = np.concatenate([[0.0], np.cumsum(durations)[:-1]])
    places = [None] * nlp.n_points
    for k, ph in enumerate(nlp.phases):
        method = nlp.method if ph.weld else HermiteSimpson()
        local = method.point_times(ph.nodes - ph.nodes[0] if ph.weld else ph.nodes * durations[k])
        for pt, tl in zip(ph.points, local):
            if places[pt] is not None:
                continue
            if ph.weld:
                s = float(ph.problem.seam_law.sample(np.array([tl + ph.nodes[0]]))[0][0])
                seam = "seam" if nlp.single else f"seam {ph.index},"
                places[pt] = (starts[k] + tl, f"{seam} s = {s * 1e3:.1f} mm")
            else:
                places[pt] = (starts[k] + tl, f"{ph.stage} of transit {ph.index}")
    return places


def diagnose(nlp: CollocationNLP, x: np.ndarray, keepout, transit_scales=(), top: int = 3) -> list[str]:
    """The most violated constraint blocks at ``x`` (keep-out edges ``keepout``, see
    :meth:`.nlp.CollocationNLP.parameters`), each with when and where it binds."""
    g = nlp.constraints(x, keepout, transit_scales)
    _, _, lbg, ubg = nlp.bounds(transit_scales)
    viol = np.maximum(lbg - g, g - ubg)
    viol = np.where(np.isfinite(viol), viol, 0.0)
    places = point_places(nlp, x, transit_scales)
    found = []
    for b in nlp.blocks:
        seg = viol[b.start:b.start + b.size]
        if seg.size == 0 or seg.max() <= 1e-6:
            continue
        i = int(np.argmax(seg))
        row, point = i % b.per_point, int(b.points[min(i // b.per_point, len(b.points) - 1)])
        label = f" {b.labels[row]}" if b.labels else ""
        value, lo, hi = g[b.start + i], lbg[b.start + i], ubg[b.start + i]
        bound_txt = f">= {lo:.4g}" if value < lo else f"<= {hi:.4g}"
        t, where = places[min(point, nlp.n_points - 1)]
        if b.name == "transit duration":
            t, where = float("nan"), f"transit {point}"
        found.append((seg.max() / max(1.0, abs(lo) if np.isfinite(lo) else 1.0, abs(hi) if np.isfinite(hi) else 1.0),
                      f"{b.name}{label} binds at t = {t:.2f} s ({where}): {value:.4g} {b.unit} needs "
                      f"{bound_txt}".replace("  ", " ").rstrip()))
    # a peak variable at its bound of 1: the torque limit itself binds; find where
    vals = nlp.unpack(x, transit_scales)
    lim = nlp.problem.limits
    dyn = evaluate_coupled(nlp.problem.model, vals["q"].T, vals["v"].T, vals["a"].T, vals["mount"])
    joints = tuple(f"q{j + 1}" for j in range(len(lim.joint_torque)))
    for name, key, labels, limit in (("p_joint", "tau_arm", joints, lim.joint_torque),
                                     ("p_wheel", "tau_wheel", WHEEL_LABELS, np.full(4, lim.wheel_torque))):
        for j in np.flatnonzero(vals[name] >= 1 - LIMIT_MARGIN - 1e-6):
            k = int(np.argmax(np.abs(dyn[key][:, j])))
            t, where = places[k]
            found.append((1.0, f"{'joint' if key == 'tau_arm' else 'wheel'} torque {labels[j]} binds at its limit at "
                               f"t = {t:.2f} s ({where}): needs {dyn[key][k, j]:.3g} N·m, limit {limit[j]:.3g} N·m"))
    found.sort(key=lambda f: -f[0])
    return [text for _, text in found[:top]]


__all__ = ["FINE_FACTOR", "SUCCESS", "Solution", "as_job_plan", "diagnose", "evaluate_phases", "initial_guess",
           "local_plan", "point_places", "resample", "sampled_motion", "seam_start", "solve_nlp", "start_peaks",
           "start_transit_scales", "verify", "weighted_share"]

"""Solve and verify the collocation NLP of :mod:`.nlp` from one start: the primal start from a plan,
IPOPT (cold or warm), the verification on a fine grid, resampling for a controller, and the diagnosis
that names the binding constraint when a solve fails. The starts themselves are :mod:`.starts`; the
multi-start over them :mod:`.multistart`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline

from ..dynamics import evaluate_coupled, torch_pitch, world_ik
from ..errors import ReachError
from ..plan import Plan
from ..problem import Problem
from .baseline import output_grid, seam_targets
from .evaluation import evaluate_motion
from .nlp import LIMIT_MARGIN, CollocationNLP, keepout_side, peak_terms, smoothness_weight, torque_objective

SUCCESS = ("Solve_Succeeded", "Solved_To_Acceptable_Level")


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
    starts: tuple = ()  # one report per start of a multi-start (see planners.multistart)
    smoothness: float | None = None  # σ solved with, s⁴/m² (None: the problem's, nlp.smoothness_weight)

    def info(self) -> dict:
        info = {"solver": {"status": self.status, "success": self.success, "iterations": self.iterations,
                           "time_s": self.solve_time, "objective": self.objective,
                           "transcription": self.nlp.method.name, "nodes": len(self.nlp.nodes) - 1,
                           **self.nlp.info()},
                "objective_terms": self.nlp.objective_terms(self.x, self.weights, self.smoothness),
                "torque_objective": torque_objective(self.plan, self.nlp.problem.limits, self.weights)}
        if self.starts:
            info["starts"] = list(self.starts)
        return info


def sampled_motion(plan: Plan, t: np.ndarray) -> dict[str, np.ndarray]:
    """q, q̇, q̈ (8, len(t)) of ``plan`` at times t (s), linear between its samples."""
    return {name: np.stack([np.interp(t, plan.t, arr[:, j]) for j in range(8)])
            for name, arr in (("q", plan.q), ("v", plan.qd), ("a", plan.qdd))}


def seam_start(problem: Problem, t: np.ndarray, plan: Plan, mount) -> dict[str, np.ndarray]:
    """q, q̇, q̈ (8, len(t)) of a start on the seam at times t (s, the seam's own): the plan's platform
    motion, and the arm joints re-solved by IK at every t so that the start lies on the seam (a spline
    through the plan's joints would not); their rates from a clamped cubic spline through those IK
    values. Falls back to the plan's own joints where the IK fails."""
    cols = sampled_motion(plan, t)
    tip, axis, _ = seam_targets(problem, t)
    try:
        q_arm = world_ik(problem.model, cols["q"][:3].T, mount, tip, torch_pitch(axis),
                         problem.torch.roll, problem.torch.elbow, margin=0.0, check_limits=False)
        q_arm[:, 0] = np.unwrap(q_arm[:, 0])
        q_arm[:, 0] += 2 * np.pi * np.round((cols["q"][3, 0] - q_arm[0, 0]) / (2 * np.pi))
        spline = CubicSpline(t, q_arm, axis=0, bc_type="clamped")
        cols["q"][3:], cols["v"][3:], cols["a"][3:] = q_arm.T, spline(t, 1).T, spline(t, 2).T
    except ReachError:
        pass  # keep the plan's own joints; IPOPT starts a little off the seam
    return cols


def start_peaks(plan: Plan, limits) -> dict[str, np.ndarray]:
    """The peak variables of a start: each actuator's largest |τ| along ``plan`` as a share of its limit."""
    pj = np.abs(plan.tau_arm).max(0) / limits.joint_torque
    pw = np.abs(plan.tau_wheel).max(0) / limits.wheel_torque
    return {"p_joint": np.minimum(pj, 1), "p_wheel": np.minimum(pw, 1), "P": [min(pj.max(), 1), min(pw.max(), 1)]}


def initial_guess(nlp: CollocationNLP, plan: Plan, mount_offset=None) -> np.ndarray:
    """Primal start from a plan (see :func:`seam_start`); peaks from the plan's torques."""
    m = np.asarray(plan.mount_offset if mount_offset is None else mount_offset, float)
    cols = seam_start(nlp.problem, nlp.times, plan, m)
    return nlp.pack({**cols, "mount": m, **start_peaks(plan, nlp.problem.limits)})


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
              max_iter: int | None = None, smoothness: float | None = None) -> Solution:
    """Solve from ``x0`` (primal) or, with ``warm``, from a previous solution's primal and dual values.
    ``mount_offset`` fixes the mount there (None: the problem's choice); ``weights`` = (w_J, w_W)
    overrides the problem's ``solver.weights``. The platform keeps beyond the workpiece edge it starts
    beyond (the warm solution's edge, else the one at the first pose of ``x0``). ``sign_speed`` (rad/s)
    overrides the rolling-resistance sign smoothing (None: the model's physical value); ``max_iter`` overrides the
    problem's iteration budget; ``smoothness`` the weight σ of the regularizer (None: the problem's, scaled by
    :func:`weighted_share` of the start's peaks with ``weights``)."""
    lbx, ubx = nlp.mount_bounds(mount_offset)
    w = nlp.problem.solver.weights
    p_w = np.array([w.joints, w.wheels] if weights is None else weights, float)
    if warm is not None:
        side = np.asarray(warm.keepout, float)
    else:
        normal, offset = keepout_side(nlp.problem, nlp.unpack(x0)["q"][:3, 0])
        side = np.append(normal, offset)
    if smoothness is None and warm is not None and warm.smoothness is not None and np.array_equal(warm.weights, p_w):
        smoothness = warm.smoothness  # a warm restart keeps the objective it continues
    elif smoothness is None:
        smoothness = smoothness_weight(nlp.problem) * weighted_share(nlp.unpack(x0), p_w)
    args = {"x0": np.clip(x0, lbx, ubx), "lbx": lbx, "ubx": ubx, "lbg": nlp.lbg, "ubg": nlp.ubg,
            "p": nlp.parameters(p_w, side, sign_speed, smoothness)}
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
    values = nlp.unpack(x)
    plan = verify(nlp, values)
    status = stats.get("return_status", "unknown")
    return Solution(plan, x, np.asarray(out["lam_x"]).ravel(), np.asarray(out["lam_g"]).ravel(),
                    float(out["f"]), status, status in SUCCESS, int(stats.get("iter_count", -1)), elapsed,
                    values["mount"].copy(), nlp, p_w, side, smoothness=smoothness)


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
    # the time law ends within rounding of its nominal duration (20 s can end at 19.99999999999 s): a
    # tolerance of a micro-step keeps the last sample, which the interpolant clamps to the final node
    t = t[t <= nlp.nodes[-1] + 1e-6 / rate]
    q, v, a = nlp.method.interpolate(nlp.nodes, values["q"].T, values["v"].T, values["a"].T, t)
    return evaluate_motion(nlp.problem, t, q, v, a, values["mount"])


def diagnose(nlp: CollocationNLP, x: np.ndarray, keepout, top: int = 3) -> list[str]:
    """The most violated constraint blocks at ``x`` (keep-out side ``keepout`` = (n_x, n_y, d)), each with
    where on the seam it binds."""
    g = nlp.constraints(x, keepout)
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


__all__ = ["SUCCESS", "Solution", "diagnose", "initial_guess", "resample", "sampled_motion", "seam_start", "solve_nlp",
           "start_peaks", "verify", "weighted_share"]

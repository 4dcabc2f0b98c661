"""Optimize a weld job: the multi-phase NLP of :mod:`.nlp` solved from the job's baseline, verified
on a grid ten times finer than every phase's nodes, and the binding constraint named when it fails.

The start is the baseline (each seam's platform path from the file or from automatic placement, the
transits ruckig moves): it fixes the basin of every seam (side and heading) and the keep-out side at
every point. Welding phases start from the seam's IK along that platform path, as a single seam does.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np
from scipy.interpolate import CubicSpline

from ...errors import InfeasibleError
from ...plan import SAMPLED, JobPlan, PhaseSpan
from ...problem.job import Job
from ..baseline import output_grid
from ..evaluation import evaluate_motion, evaluate_transit_motion, join_phases
from .baseline import continued_heading, job_with_transits
from .nlp import MIN_PHASE_DURATION, JobNLP, build_job_nlp, job_phases
from ..nlp import LIMIT_MARGIN, torque_objective
from ..solving import SUCCESS, sampled_motion, seam_start, start_peaks
from ..transcription import HermiteSimpson

FINE_FACTOR = 10  # verification samples per collocation interval


@dataclass(frozen=True, eq=False)
class JobSolution:
    """A solved job: the verified job plan, the primal point and the solver's facts."""

    job_plan: JobPlan
    x: np.ndarray
    objective: float
    status: str
    success: bool
    iterations: int
    solve_time: float
    nlp: JobNLP
    lam_g: np.ndarray | None = None  # constraint multipliers (for warm starts and diagnosis)
    parameters: np.ndarray | None = None  # the NLP parameters solved with (w_J, w_W, w_T, ω_s)

    def info(self) -> dict:
        n_int = sum(len(ph.nodes) - 1 for ph in self.nlp.phases)
        p = self.nlp.parameters() if self.parameters is None else self.parameters
        return {"solver": {"status": self.status, "success": self.success, "iterations": self.iterations,
                           "time_s": self.solve_time, "objective": self.objective, "transcription": "hermite_simpson",
                           "nodes": n_int, "phases": len(self.nlp.phases), "build_time_s": self.nlp.build_time,
                           "cache": "off", "transit_scales_s": self.nlp.transit_scales.tolist()},
                "objective_terms": self.nlp.objective_terms(self.x, p),
                "torque_objective": torque_objective(self.job_plan.plan, self.nlp.job.limits, p[0:2])}


def transit_scales(job: Job, start: JobPlan) -> np.ndarray:
    """T_ref of every transit (s): the start's transit duration, within the transit's bounds."""
    tr = job.transit
    return np.clip(start.transit_durations(), tr.min_duration, tr.max_duration) if tr else np.zeros(0)


def job_guess(job: Job, start: JobPlan, on_seam: bool = False) -> tuple[np.ndarray, dict, np.ndarray]:
    """From the start: its joint positions at the collocation points (8, P) (they choose the keep-out
    sides), the primal values by variable name, and T_ref of every transit (s). ``on_seam``: the start's
    welding phases already hold the torch on the seam (an optimized seam), so they are interpolated as
    they are; else (a baseline's splines) the arm is re-solved by IK onto the seam at every point."""
    scales = transit_scales(job, start)
    phases = job_phases(job, scales)
    method = HermiteSimpson()
    n_pts = int(phases[-1].points[-1]) + 1
    q, v, a = (np.zeros((8, n_pts)) for _ in range(3))
    r = np.zeros(sum(1 for ph in phases if not ph.weld))
    plan = start.plan
    mount = plan.mount_offset
    for ph, span in zip(phases, start.phases):
        if ph.weld and not on_seam:
            cols = seam_start(ph.problem, method.point_times(ph.nodes), _local_plan(plan, span), mount)
        elif ph.weld:
            cols = sampled_motion(plan, span.t0 + method.point_times(ph.nodes))
        else:
            # positions from the start; rates from a clamped spline through them, which the collocation's
            # cubics follow (ruckig's legs stop at every corner); why: docs/decisions/0012-job-start-rates.md
            tau = method.point_times(ph.nodes)
            t = span.t0 + tau * span.duration
            q_t = sampled_motion(plan, t)["q"]
            if span.duration > 1e-9:
                spline = CubicSpline(t - t[0], q_t, axis=1, bc_type="clamped")
                cols = {"q": q_t, "v": spline(t - t[0], 1), "a": spline(t - t[0], 2)}
            else:  # a move of no length (the next seam starts where this one ends, the torch as it is)
                cols = {"q": q_t, "v": np.zeros_like(q_t), "a": np.zeros_like(q_t)}
            r[ph.duration_var] = max(span.duration, MIN_PHASE_DURATION) / ph.scale
        q[:, ph.points] = cols["q"]
        v[:, ph.points] = cols["v"] * ph.scale
        a[:, ph.points] = cols["a"] * ph.scale**2
    return q, {"q": q, "v": v, "a": a, "r": r, "mount": mount, **start_peaks(plan, job.limits)}, scales


def _local_plan(plan, span: PhaseSpan):
    """The part of a job plan inside ``span``, with its time from the span's start."""
    keep = (plan.t >= span.t0 - 1e-9) & (plan.t <= span.t1 + 1e-9)
    part = {f: getattr(plan, f)[keep] for f in SAMPLED}
    part["t"] = part["t"] - span.t0
    return replace(plan, **part, extras={})


def evaluate_phases(nlp: JobNLP, x: np.ndarray, local_times) -> JobPlan:
    """The solution ``x`` evaluated in every phase at ``local_times(k, nodes, span)`` (s from the phase's
    start; ``nodes`` its physical node times, ``span`` its place in job time), interpolated as
    Hermite–Simpson defines, evaluated as weld or torch-off motion, and the phases joined in job time."""
    method = HermiteSimpson()
    mount = nlp.unpack(x)["mount"]
    pieces, t0 = [], 0.0
    for k, ph in enumerate(nlp.phases):
        nodes, q, v, a = nlp.phase_motion(x, k)
        span = PhaseSpan(ph.stage, ph.index, t0, t0 + nodes[-1])
        t = local_times(k, nodes, span)
        pos, vel, acc = method.interpolate(nodes, q, v, a, t)
        evaluate = evaluate_motion if ph.weld else evaluate_transit_motion
        plan = evaluate(ph.problem, t, pos, vel, acc, mount)
        pieces.append((span, replace(plan, t=plan.t + t0)))
        t0 += nodes[-1]
    return join_phases(pieces, nlp.job.workpiece.height)


def verify_job(nlp: JobNLP, x: np.ndarray, factor: int = FINE_FACTOR) -> JobPlan:
    """Every phase re-evaluated on a grid ``factor`` times finer than its nodes."""
    return evaluate_phases(nlp, x, lambda k, nodes, span: output_grid(nodes, factor))


def diagnose_job(nlp: JobNLP, x: np.ndarray, top: int = 3) -> list[str]:
    """The most violated constraint blocks at ``x``, each with the phase and time where it binds."""
    g = np.asarray(nlp.functions["nlp"](x, nlp.parameters())[1]).ravel()
    viol = np.maximum(nlp.lbg - g, g - nlp.ubg)
    viol = np.where(np.isfinite(viol), viol, 0.0)
    durations = nlp.durations(x)
    starts = np.concatenate([[0.0], np.cumsum(durations)[:-1]])
    method = HermiteSimpson()
    where = {}
    for k, ph in enumerate(nlp.phases):
        local = method.point_times(ph.nodes - ph.nodes[0] if ph.weld else ph.nodes * durations[k])
        for pt, tl in zip(ph.points, local):
            where.setdefault(int(pt), (ph, starts[k] + tl))
    found = []
    for b in nlp.blocks:
        seg = viol[b.start:b.start + b.size]
        if seg.size == 0 or seg.max() <= 1e-6:
            continue
        i = int(np.argmax(seg))
        point = int(b.points[min(i // b.per_point, len(b.points) - 1)])
        ph, t = where.get(point, (None, float("nan")))
        phase = "" if ph is None else (f" (seam {ph.index})" if ph.weld else f" ({ph.stage} of transit {ph.index})")
        found.append((seg.max(), f"{b.name} row {i % b.per_point} binds at t = {t:.2f} s{phase}: "
                                 f"{g[b.start + i]:.4g} needs [{nlp.lbg[b.start + i]:.4g}, {nlp.ubg[b.start + i]:.4g}]"))
    vals = nlp.unpack(x)
    for name, what in (("p_joint", "joint"), ("p_wheel", "wheel")):
        for j in np.flatnonzero(vals[name] >= 1 - LIMIT_MARGIN - 1e-6):
            found.append((1.0, f"{what} torque {j + 1} binds at its limit"))
    found.sort(key=lambda f: -f[0])
    return [text for _, text in found[:top]]


def solve_job_nlp(nlp: JobNLP, x0: np.ndarray, bounds=None, progress: bool = True, label: str = "optimizing",
                  weights=None, time_weight: float | None = None) -> JobSolution:
    """Solve ``nlp`` from the primal ``x0`` within ``bounds`` = (lbx, ubx) (default: the NLP's, the mount
    as the job sets it); ``weights`` = (w_J, w_W) and ``time_weight`` (1/s) override the job's."""
    lbx, ubx = nlp.mount_bounds() if bounds is None else bounds
    solver, reporter = nlp.solver()
    reporter.reset(progress, label)
    t0 = time.perf_counter()
    p = nlp.parameters(weights=weights, time_weight=time_weight)
    try:
        out = solver(x0=np.clip(x0, lbx, ubx), lbx=lbx, ubx=ubx, lbg=nlp.lbg, ubg=nlp.ubg, p=p)
    finally:
        reporter.close()
    elapsed = time.perf_counter() - t0
    stats = solver.stats()
    x = np.clip(np.asarray(out["x"]).ravel(), lbx, ubx)  # IPOPT relaxes bounds by 1e-8
    status = stats.get("return_status", "unknown")
    return JobSolution(verify_job(nlp, x), x, float(out["f"]), status, status in SUCCESS,
                       int(stats.get("iter_count", -1)), elapsed, nlp, np.asarray(out["lam_g"]).ravel(), p)


def seams_first_start(job: Job, progress: bool = True) -> tuple[JobPlan, list[dict]]:
    """The start of the job optimizer and, per seam, the report of its basins: every seam optimized on
    its own over the basins its ``solver.starts`` selects (the given platform path and the automatic
    placements of every side and heading, screened, as a single seam is), in the best of them, joined
    by the baseline's ruckig transits between those plans. Each seam then starts at its own optimum
    and the job optimizer only trades the seams against the transits. Optimize from it with
    ``on_seam`` (the seams already hold the torch on the seam)."""
    from ...errors import ReachError
    from ..baseline import baseline_plan
    from ..multistart import optimize

    seams, reports = [], []
    last_yaw = None
    for problem in job.seams:
        # every seam at the job's mount: the transits join them there (a free mount is the job NLP's choice)
        problem = problem.with_mount(job.mount_offset, free=False)
        try:
            given = baseline_plan(problem) if problem.platform is not None else None
        except ReachError:
            given = None  # the given path does not reach: the placements still may
        sol = optimize(problem, given, progress=progress)
        plan = sol.plan
        plan = continued_heading(plan, last_yaw)
        last_yaw = plan.q[-1, 2]
        seams.append((problem, plan))
        reports.append({"seam": problem.name, "starts": list(sol.starts)})
    return job_with_transits(job, seams), reports


def optimize_job(job: Job, start: JobPlan, progress: bool = True, verbose: bool = False, weights=None,
                 time_weight: float | None = None, on_seam: bool = False) -> JobSolution:
    """Optimize ``job`` from ``start`` (e.g. :func:`seams_first_start` with ``on_seam``, or the baseline:
    any job plan with the job's phases). Raises :class:`InfeasibleError` naming the binding constraint
    when IPOPT fails."""
    q_guess, values, scales = job_guess(job, start, on_seam)
    nlp = build_job_nlp(job, q_guess, scales, verbose=verbose)
    sol = solve_job_nlp(nlp, nlp.pack(values), progress=progress, label=f"optimizing {job.name}", weights=weights,
                        time_weight=time_weight)
    if not sol.success:
        reasons = diagnose_job(nlp, sol.x)
        detail = "; ".join(reasons) if reasons else "no constraint violated at the last iterate"
        raise InfeasibleError(f"{job.source or job.name}: optimizer stopped with {sol.status} after {sol.iterations} "
                              f"iterations: {detail}")
    return sol


def resample_job(sol: JobSolution, rate: float) -> JobPlan:
    """The job plan on a uniform grid at ``rate`` Hz (for a controller): each sample interpolated in its
    phase as Hermite–Simpson defines, with the same evaluation as the verification."""
    end = sol.job_plan.phases[-1].t1
    grid = np.arange(0.0, end + 0.5 / rate, 1.0 / rate)
    grid = grid[grid <= end + 1e-6 / rate]  # keep the last sample (see solving.resample)
    last = len(sol.nlp.phases) - 1

    def local_times(k, nodes, span):
        t = grid[(grid >= span.t0 - 1e-12) & ((grid < span.t1) | (k == last))]
        # a phase shorter than one step: its start only, so every phase is listed
        return (t if t.size else np.array([span.t0])) - span.t0

    return evaluate_phases(sol.nlp, sol.x, local_times)

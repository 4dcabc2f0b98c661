"""The summary (``summary.json``) of a plan by phase — a single seam's or a weld job's (:func:`summarize`).

A job's summary is a single plan's (:func:`~omniwmr_opt.report.summary.plan_summary` over the whole job:
torque peaks, energy, loads, limit violations), with the seam metrics taken over the welding samples only
(each seam against its own torch) and the job's own numbers: cycle, welding and transit times, the phases,
and each transit's torch clearance. Times come from the phase spans, never from sample counts; a sample
on a phase boundary belongs to the later phase (:meth:`~omniwmr_opt.plan.PhasedPlan.samples`). SI units.
"""

from __future__ import annotations

from dataclasses import asdict, replace

import numpy as np

from ..plan import STAGES, PhasedPlan, Plan
from ..planners.evaluation import joint_units
from .summary import plan_summary, time_integral, time_rms, worst_violations

# extras defined only while welding (NaN elsewhere): measured per seam, not over the whole plan
WELD_EXTRAS = ("seam_error", "tracking_error", "work_angle_deg", "travel_angle_deg")
# torch clearance: a move's lowest tip may be this much below the lift height (m)
CLEARANCE_TOLERANCE = 1e-6


def footprint_tolerance(job) -> float:
    """m, how far below the workpiece top a transit's tip may be over the footprint: the seam tolerance
    (a transit starts and ends at seam points, which the planners reach only within it), at least 1e-6."""
    solver = getattr(job.seams[0], "solver", None)
    return max(CLEARANCE_TOLERANCE, float(getattr(solver, "seam_tolerance", 0.0) or 0.0))


def torch_height(plan: Plan, workpiece) -> np.ndarray:
    """(N,) m, the torch tip above the workpiece top: the plan's ``torch_height`` column, else from ee_z."""
    if "torch_height" in plan.extras:
        return np.asarray(plan.extras["torch_height"], float)
    return plan.ee[:, 2] - workpiece.height


def over_footprint(plan: Plan, workpiece) -> np.ndarray:
    """(N,) bool, the torch tip above the workpiece's footprint (its x, y rectangle, edges included)."""
    x, y = plan.ee[:, 0], plan.ee[:, 1]
    return (x >= workpiece.x[0]) & (x <= workpiece.x[1]) & (y >= workpiece.y[0]) & (y <= workpiece.y[1])


def _lowest(height: np.ndarray, t: np.ndarray, mask: np.ndarray) -> tuple[float | None, float | None]:
    """The minimum of ``height`` over ``mask`` and its time; (None, None) for no samples."""
    if not mask.any():
        return None, None
    k = np.flatnonzero(mask)[int(np.argmin(height[mask]))]
    return float(height[k]), float(t[k])


def _seam_metrics(job_plan: PhasedPlan, job) -> tuple[list[dict], dict]:
    """Per seam: its errors over its own welding samples; and the whole job's over all of them."""
    plan, ex = job_plan.plan, job_plan.plan.extras
    seams, sq_integral, weld_span = [], 0.0, 0.0
    whole = {"seam_error": [], "tracking_error": [], "work": [], "travel": []}
    for i, problem in enumerate(job.seams):
        mask = job_plan.samples("weld", i)
        if not mask.any():
            raise ValueError(f"job plan has no samples welding seam {i} ({problem.name})")
        t = plan.t[mask]
        err, track = ex["seam_error"][mask], ex["tracking_error"][mask]
        work = np.abs(ex["work_angle_deg"][mask] - np.rad2deg(problem.torch.work_angle))
        travel = np.abs(ex["travel_angle_deg"][mask] - np.rad2deg(problem.torch.travel_angle))
        spans = job_plan.spans("weld", i)
        seams.append({
            "index": i,
            "name": problem.name,
            "seam_error_m": {"max": float(err.max()), "rms": time_rms(err, t) if len(t) > 1 else float(abs(err[0]))},
            "tracking_error_m": {"max": float(track.max())},
            "torch_angle_error_deg": {"work": float(work.max()), "travel": float(travel.max())},
            "duration_s": float(sum(p.duration for p in spans)),
            "scheduled_duration_s": float(problem.duration),
            "t0_s": float(spans[0].t0),
            "t1_s": float(spans[-1].t1),
            "samples": int(mask.sum()),
        })
        sq_integral += time_integral(err**2, t)
        weld_span += float(t[-1] - t[0])
        for key, values in (("seam_error", err), ("tracking_error", track), ("work", work), ("travel", travel)):
            whole[key].append(values.max())
    rms = float(np.sqrt(sq_integral / weld_span)) if weld_span > 0 else max(s["seam_error_m"]["rms"] for s in seams)
    overall = {
        "seam_error_m": {"max": float(max(whole["seam_error"])), "rms": rms},
        "tracking_error_m": {"max": float(max(whole["tracking_error"]))},
        "torch_angle_error_deg": {"work": float(max(whole["work"])), "travel": float(max(whole["travel"]))},
    }
    return seams, overall


def transit_clearance(job_plan: PhasedPlan, job) -> list[dict]:
    """Per transit: the torch tip's lowest height above the workpiece top during its ``move`` stage against
    the lift height, and its lowest over the workpiece's footprint during the whole transit (retract, move
    and approach: it must never be below the top there); ``ok`` when both hold (the move within 1e-6 m,
    the footprint within :func:`footprint_tolerance`)."""
    n = job_plan.transit_count
    if n and job.transit is None:
        raise ValueError(f"job {job.name!r} has no transit settings, but its plan has {n} transit(s)")
    plan = job_plan.plan
    height, footprint = torch_height(plan, job.workpiece), over_footprint(plan, job.workpiece)
    fp_tol = footprint_tolerance(job)
    out = []
    for i in range(n):
        lift = float(job.transit.lift_height)
        move_min, move_t = _lowest(height, plan.t, job_plan.samples("move", i))
        fp_min, fp_t = _lowest(height, plan.t, job_plan.samples("transit", i) & footprint)
        # a move of no length (a seam ending where the next begins, with the same torch axis) is clear
        move_ok = move_min is None or move_min >= lift - CLEARANCE_TOLERANCE
        footprint_ok = fp_min is None or fp_min >= -fp_tol
        stages = {s: float(sum(p.duration for p in job_plan.spans(s, i))) for s in STAGES[1:]}
        out.append({
            "index": i,
            "from_seam": i,
            "to_seam": i + 1,
            "duration_s": float(sum(stages.values())),
            "stage_durations_s": stages,
            "lift_height_m": lift,
            "min_move_height_m": move_min,
            "min_move_height_time_s": move_t,
            "min_height_over_footprint_m": fp_min,
            "min_height_over_footprint_time_s": fp_t,
            "footprint_tolerance_m": fp_tol,
            "move_clear": bool(move_ok),
            "footprint_clear": bool(footprint_ok),
            "ok": bool(move_ok and footprint_ok),
        })
    return out


def transit_limit_violations(job_plan: PhasedPlan, job) -> list[dict]:
    """The transit limits (speeds and accelerations of the joints, platform x, y and yaw; wheel speeds)
    each exceeded anywhere in a transit, as ``limit_violations`` rows. The jerks are the baseline's
    ruckig setting only (the collocation leaves them free), so they are not checked."""
    if job.transit is None or job.transit.limits is None or not job_plan.transit_count:
        return []  # nothing to check (a job of one seam, or transit settings without limits)

    lim, plan = job.transit.limits, job_plan.plan
    mask = job_plan.samples("transit")
    if not mask.any():
        return []
    t = plan.t[mask]
    joints = plan.joint_names
    kinds, n = job.model.arm.joint_kinds, len(joints)
    found = (worst_violations("transit joint speed", joints, plan.qd[mask, 3:], lim.joint_speed, t,
                              joint_units(kinds, n, 1))
             + worst_violations("transit joint acceleration", joints, plan.qdd[mask, 3:], lim.joint_acceleration, t,
                                joint_units(kinds, n, 2))
             + worst_violations("transit platform speed", ("x", "y"), plan.qd[mask, :2], lim.platform_speed, t, "m/s")
             + worst_violations("transit platform acceleration", ("x", "y"), plan.qdd[mask, :2], lim.platform_acceleration, t,
                      "m/s^2")
             + worst_violations("transit yaw rate", ("yaw",), plan.qd[mask, 2:3], lim.yaw_rate, t, "rad/s")
             + worst_violations("transit yaw acceleration", ("yaw",), plan.qdd[mask, 2:3], lim.yaw_acceleration, t, "rad/s^2")
             + worst_violations("transit wheel speed", ("FL", "FR", "RL", "RR"), plan.omega_wheel[mask], lim.wheel_speed, t,
                      "rad/s"))
    return [vars(v) | {"text": v.describe()} for v in found]


def job_summary(job_plan: PhasedPlan, job, planner: str, info: dict | None = None) -> dict:
    """Metrics of a job plan as a JSON-ready dict (see module doc); ``info`` (e.g. solver, starts) is added
    last."""
    plan = job_plan.plan
    # the whole plan's actuator metrics and limit violations, without the weld-only extras (NaN in transits)
    actuators = replace(plan, extras={k: v for k, v in plan.extras.items() if k not in WELD_EXTRAS})
    summary = plan_summary(actuators, job.seams[0], planner)
    summary["problem"] = job.name
    violations = summary.pop("limit_violations")
    seams, overall = _seam_metrics(job_plan, job)
    summary.update(overall)
    ex = plan.extras
    if "reach_margin" in ex:
        summary["min_reach_margin_m"] = float(np.min(ex["reach_margin"]))
    if "keepout_clearance" in ex:
        summary["min_keepout_clearance_m"] = float(np.min(ex["keepout_clearance"]))
    summary["limit_violations"] = violations + transit_limit_violations(job_plan, job)
    clearance = transit_clearance(job_plan, job)
    summary.update({
        "cycle_time_s": float(job_plan.cycle_time),
        "welding_time_s": float(job_plan.welding_time),
        "transit_time_s": float(job_plan.transit_time),
        "transit_durations_s": [float(d) for d in job_plan.transit_durations()],
        "phases": [asdict(p) for p in job_plan.phases],
        "seams": seams,
        "transit_clearance": clearance,
        "torch_clearance_ok": all(c["ok"] for c in clearance),
    })
    summary.update(info or {})
    return summary


def summarize(job_plan: PhasedPlan, job, planner: str, info: dict | None = None) -> dict:
    """The summary of a plan by phase: a single seam's (:func:`.summary.plan_summary` of its one phase) or a
    job's of several seams (:func:`job_summary`); ``info`` (e.g. solver, starts) is added last."""
    if len(job.seams) == 1:
        return plan_summary(job_plan.plan, job.seams[0], planner, info)
    return job_summary(job_plan, job, planner, info)

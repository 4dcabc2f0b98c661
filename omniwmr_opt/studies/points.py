"""One study point solved: the baseline at its mount, or the optimizer warm along its chain, cold from its
best-screened basin (a job of several seams: from each seam optimized alone in the best of its basins), or
from a neighbour's solution moved to it; and its row of metrics. The study kinds (:mod:`.design`,
:mod:`.speed`) solve their points with these.
"""

from __future__ import annotations

import time

import numpy as np

from ..errors import OmniWMRError
from ..plan import WHEELS
from ..planners import baseline_plan
from ..planners.multistart import seams_first_start, solution_key
from ..planners.solving import initial_guess, solve_nlp, start_transit_scales
from ..planners.starts import baseline_platform, candidate_starts, require_usable, rotation, start_plan
from ..planners.transits import job_baseline
from ..problem import Job
from ..report.job_report import job_summary
from ..report.summary import plan_summary
from .engine import StudyPoint, stored_solution

# IPOPT iterations a propagation solve may take from a neighbour's shifted solution: a warm start that
# has not converged by then has left the neighbour's basin, and the point keeps its own solution;
# why: docs/decisions/0010-propagation-seeds.md
PROPAGATION_MAX_ITER = 25


def point_metrics(summary: dict) -> dict:
    """The flat per-point row of ``points.csv`` from a plan summary."""
    row = {}
    for j in summary["joints"]:  # the plan's own joints, q1..qn
        row[f"peak_{j}_Nm"] = summary["joints"][j]["peak_torque_Nm"]
        row[f"peak_{j}_norm"] = summary["joints"][j]["peak_torque_normalized"]
        row[f"rms_{j}_Nm"] = summary["joints"][j]["rms_torque_Nm"]
    for w in WHEELS:
        row[f"peak_{w}_Nm"] = summary["wheels"][w]["peak_torque_Nm"]
        row[f"peak_{w}_norm"] = summary["wheels"][w]["peak_torque_normalized"]
        row[f"rms_{w}_Nm"] = summary["wheels"][w]["rms_torque_Nm"]
    row["peak_joint_norm"] = summary["peak_joint_torque_normalized"]
    row["peak_wheel_norm"] = summary["peak_wheel_torque_normalized"]
    row["energy_joints_J"] = summary["energy_J"]["joints"]
    row["energy_wheels_J"] = summary["energy_J"]["wheels"]
    row["min_normal_load_N"] = summary["min_normal_load"]["N"]
    row["seam_error_max_m"] = summary["seam_error_m"]["max"]
    row["violations"] = len(summary["limit_violations"])
    return row


def shifted_start(nlp, previous, mount) -> np.ndarray:
    """A neighbour's solution moved to another mount offset: the platform shifted by −R(yaw)·Δm, so the
    arm's base, and with it the whole arm motion and the torch path, stay where they were."""
    values = nlp.unpack(previous.x, previous.transit_scales)
    delta = np.asarray(mount, float) - values["mount"]
    values["q"][:2] -= np.einsum("nij,j->in", rotation(values["q"][2]), delta)
    values["mount"] = np.asarray(mount, float)
    return nlp.pack(values, previous.transit_scales)


def mirrored_start(nlp, solution) -> np.ndarray:
    """A solution for the mount (x, y) as a primal start for (−x, −y): the same platform position with the
    platform turned by 180° and the base joint turned back by 180° (so the arm base and the whole arm
    stay where they were in the world), the wheels' roles swapped (FL↔RR, FR↔RL). The base joint's
    stops are not symmetric about the turned platform, so the start may lie outside them."""
    values = nlp.unpack(solution.x, solution.transit_scales)
    values["q"][2] += np.pi
    q1 = values["q"][3]
    values["q"][3] = q1 - (np.pi if np.mean(q1) >= 0 else -np.pi)  # the turn that stays nearer the stops' middle
    values["mount"] = -values["mount"]
    values["p_wheel"] = values["p_wheel"][[3, 2, 1, 0]]
    return nlp.pack(values, solution.transit_scales)


def cold_start(problem, base, mount, starts: str):
    """The start a chain begins from at ``mount`` (None: the problem's, free): the best-screened basin
    (``auto``) or the given path (``single``; the best placement when it has none)."""
    fixed = problem if mount is None else problem.with_mount(mount, free=False)
    found = require_usable(fixed, candidate_starts(fixed, base, selection="single" if starts == "single" else "auto"))
    return next(s for s in found if s.feasible)


def cold_solve(problem, base, nlp, mount, starts: str, weights=None):
    """A chain's first solve at ``mount`` (None: the problem's, free) and the name of its start: from
    :func:`cold_start`'s basin, or for a job of several seams from each seam optimized alone in the best of
    its basins at that mount, joined by the baseline's transits."""
    if isinstance(problem, Job):
        start, _ = seams_first_start(problem if mount is None else problem.with_mount(mount, free=False), progress=False)
        x0 = initial_guess(nlp, start, mount, on_seam=True)
        return solve_nlp(nlp, x0, mount_offset=mount, progress=False, weights=weights,
                         transit_scales=start_transit_scales(nlp, start)), "seams first"
    start = cold_start(problem, base, mount, starts)
    x0 = initial_guess(nlp, start_plan(problem, start), start.mount_offset)
    return solve_nlp(nlp, x0, mount_offset=mount, progress=False, weights=weights), start.name


def point_summary(problem, sol_or_plan, planner: str) -> dict:
    """The summary of a point's plan (a job's: :func:`.report.job_report.job_summary`)."""
    if isinstance(problem, Job):
        return job_summary(getattr(sol_or_plan, "job_plan", sol_or_plan), problem, planner)
    return plan_summary(getattr(sol_or_plan, "plan", sol_or_plan), problem, planner)


def solve_optimized(problem, base, nlp, point: StudyPoint, previous, basin: str | None, starts: str, seeds=()):
    """Solve a point and name its basin: with ``seeds``, warm from each seed shifted to this point's
    mount; else warm from the previous point of the chain (in ``basin``) and, where the point's
    best-screened basin is another one (``auto``) or the chain begins, cold from that basin's start.
    The best solution is kept: a chain follows the better basin across the boundary between two."""
    t0 = time.perf_counter()
    mount = None if point.mount is None else np.asarray(point.mount, float)
    found = []  # (solution, basin, how it started)
    for seed in seeds:
        warm = stored_solution(seed.arrays, nlp)
        if seed.mirror:  # a turned-round start: no multipliers fit it, solve it cold
            found.append((solve_nlp(nlp, mirrored_start(nlp, warm), mount_offset=mount, progress=False,
                                    weights=point.weights), f"{seed.basin} turned round",
                          f"mirrored from point {seed.index}"))
            continue
        x0 = warm.x if mount is None else shifted_start(nlp, warm, mount)
        found.append((solve_nlp(nlp, x0, mount_offset=mount, warm=warm, progress=False, weights=point.weights,
                                max_iter=min(PROPAGATION_MAX_ITER, problem.solver.max_iter)), seed.basin,
                      f"propagated from point {seed.index}"))
    if not seeds and previous is not None:
        x0 = previous.x if mount is None else shifted_start(nlp, previous, mount)
        found.append((solve_nlp(nlp, x0, mount_offset=mount, warm=previous, progress=False, weights=point.weights),
                      basin, "warm from the previous point"))
    if not seeds and (previous is None or (starts == "auto" and not isinstance(problem, Job))):
        name = None if isinstance(problem, Job) else cold_start(problem, base, mount, starts).name
        if previous is None or name != basin:
            sol, name = cold_solve(problem, base, nlp, mount, starts, point.weights)
            found.append((sol, name, f"cold from {name}"))
    sol, basin, how = min(found, key=lambda f: solution_key(f[0]))
    summary = point_summary(problem, sol, "optimized")
    row = {"status": sol.status, "success": sol.success, "iterations": sol.iterations,
           "solve_time_s": time.perf_counter() - t0, "objective": sol.objective,
           "heading_deg": float(np.rad2deg(np.mean(sol.plan.q[:, 2]))), "basin": basin, "start": how,
           "starts_solved": len(found)}
    row.update(point_metrics(summary))
    q1 = sol.plan.q[:, 3]
    row["q1_stop_margin_deg"] = float(np.rad2deg(np.min(np.abs(q1[:, None] - problem.limits.joint_position[0][None, :]))))
    row["q1_min_deg"], row["q1_max_deg"] = float(np.rad2deg(q1.min())), float(np.rad2deg(q1.max()))
    return row, sol, basin


def solve_baseline(problem, point: StudyPoint):
    """The paper's method at the point's mount (None: the problem's), on the given platform path or the
    automatic placement: the point's row and the plan (None where the path cannot reach the seam)."""
    start = time.perf_counter()
    mount = problem.mount_offset if point.mount is None else point.mount
    try:
        if isinstance(problem, Job):
            plan = job_baseline(problem.with_mount(mount))[0]
        else:
            plan = baseline_plan(baseline_platform(problem.with_mount(mount))[0])
    except OmniWMRError as exc:
        return {"status": "infeasible", "success": False, "iterations": 0, "solve_time_s": 0.0,
                "objective": None, "message": str(exc).split(": ", 1)[-1][:200]}, None
    row = {"status": "baseline", "success": True, "iterations": 0, "solve_time_s": time.perf_counter() - start,
           "objective": None}
    row.update(point_metrics(point_summary(problem, plan, "baseline")))
    return row, plan


__all__ = ["PROPAGATION_MAX_ITER", "cold_solve", "cold_start", "mirrored_start", "point_summary", "point_metrics",
           "shifted_start", "solve_baseline", "solve_optimized"]

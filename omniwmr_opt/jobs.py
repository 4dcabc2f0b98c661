"""Plan a weld job of several seams with the baseline and/or the optimizer and write ``results/<name>/``.

The Python API behind ``omniwmr-opt solve`` for job files (a job of one seam is planned exactly as that
seam's problem, by :mod:`.solve`). Everything is computed before anything is written; each folder is
replaced atomically.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from .plan import JobPlan, PhaseSpan
from .planners.jobs.baseline import job_baseline
from .planners.jobs.optimizer import optimize_job, resample_job, seams_first_start
from .problem.job import Job
from .errors import ReachError
from .report.job_report import job_comparison_markdown, job_optimized_only_markdown, job_summary
from .report.output import atomic_directory, atomic_file, write_json
from .report.plots import job_plan_plots
from .report.timeline import plot_timeline
from .solve import baseline_check, plan_problem, results_directory, write_results

PLANNERS = ("baseline", "optimized", "both")


@dataclass(frozen=True, eq=False)
class JobResult:
    """One planner's job plan, its summary (``summary.json``) and the solver's solution."""

    planner: str
    job_plan: JobPlan | None  # None: the planner could not plan (the summary says why)
    summary: dict
    solution: object = None  # JobSolution (a job of one seam: the single-seam Solution)


def _single_seam_result(res) -> JobResult:
    """A single seam's planner result as a job's: one weld phase, the plan and summary as they are."""
    if res.plan is None:
        return JobResult(res.planner, None, res.summary, res.solution)
    phases = (PhaseSpan("weld", 0, float(res.plan.t[0]), float(res.plan.t[-1])),)
    return JobResult(res.planner, JobPlan(res.plan, phases), res.summary, res.solution)


def job_directory(job: Job, out: str | Path | None = None) -> Path:
    """``out``, else the file's ``output.directory``, else ``results/<name>`` (relative to the cwd)."""
    if out is not None:
        return Path(out)
    directory = job.seams[0].output_directory
    return Path(directory) if directory else Path("results") / job.name


def plan_job(job: Job, planner: str = "both", progress: bool = True, verbose: bool = False,
             time_weight: float | None = None) -> dict[str, JobResult]:
    """Run the planners (no files written). The optimizer starts from each seam optimized alone in the best
    of its basins (side and heading, as ``solver.starts`` selects), joined by the baseline's transits;
    ``time_weight`` (1/s) overrides ``solver.weights.time``."""
    if planner not in PLANNERS:
        raise ValueError(f"unknown planner {planner!r}; choose from {PLANNERS}")
    if job.single:
        return {name: _single_seam_result(res) for name, res in plan_problem(job.seams[0], planner, None, progress,
                                                                              verbose).items()}
    results = {}
    if planner in ("baseline", "both"):
        try:
            base_plan, paths = job_baseline(job)
            results["baseline"] = JobResult("baseline", base_plan, job_summary(base_plan, job, "baseline",
                                                                               {"platform_paths": paths}))
        except ReachError as exc:
            if planner == "baseline":
                raise
            # the optimizer places the platform itself: plan without the baseline, and say why it failed
            results["baseline"] = JobResult("baseline", None, {"problem": job.name, "planner": "baseline",
                                                               "feasible": False, "reason": str(exc).split(": ", 1)[-1]})
    if planner in ("optimized", "both"):
        start, seam_starts = seams_first_start(job, progress)
        sol = optimize_job(job, start, progress=progress, verbose=verbose, time_weight=time_weight, on_seam=True)
        info = sol.info()
        info["start"] = {"from": "each seam optimized alone in the best of its basins (solver.starts), joined by the "
                                 "baseline's ruckig transits", "seams": seam_starts}
        summary = job_summary(sol.job_plan, job, "optimized", info)
        base = results.get("baseline")
        if base is not None and base.job_plan is not None:
            check = baseline_check(job.solver.weights, job.limits, base.job_plan.plan, base.summary, summary)
            if check is not None:
                summary["baseline_check"] = check
        results["optimized"] = JobResult("optimized", sol.job_plan, summary, sol)
    return results


def write_job_results(results: dict[str, JobResult], job: Job, root: Path, export_rate: float | None = None,
                      progress: bool = False) -> Path:
    """Each planner's folder (``plan.csv`` with its ``phase`` column, ``summary.json``, plots, the optimized
    plan resampled at ``export_rate`` Hz), and with both ``comparison.md``; ``timeline.png`` of every plan,
    (with ``output.animation``) ``animation.gif`` and (with ``output.viewer``) ``viewer.html``: the plans in
    3-D side by side."""
    root.mkdir(parents=True, exist_ok=True)
    plots = job.seams[0].plots
    for name, res in results.items():
        with atomic_directory(root / name) as tmp:
            write_json(res.summary, tmp / "summary.json")
            if res.job_plan is None:  # an infeasible baseline: its reason only
                continue
            res.job_plan.plan.to_csv(tmp / "plan.csv")
            if plots:
                job_plan_plots(res.job_plan, job, tmp, name)
            if export_rate and res.solution is not None:
                resample_job(res.solution, export_rate).plan.to_csv(tmp / f"trajectory_{export_rate:g}hz.csv")
    if {"baseline", "optimized"} <= set(results):
        b, o = results["baseline"].summary, results["optimized"].summary
        text = (job_comparison_markdown(job.name, b, o) if results["baseline"].job_plan is not None
                else job_optimized_only_markdown(job.name, b, o))
        atomic_file(root / "comparison.md", lambda p: p.write_text(text))
    plans = {name: res.job_plan for name, res in results.items() if res.job_plan is not None}
    settings = job.seams[0].spec.output
    folder = root if len(results) > 1 else root / next(iter(results))
    if settings.viewer and plans:
        from .report.viewer import write_plan_viewer  # plotly: imported only when a viewer is written

        write_plan_viewer({name: jp.plan for name, jp in plans.items()}, job.model, folder / "viewer.html",
                          problem=job, title=job.name)
    if plots and plans:
        atomic_file(root / "timeline.png", lambda p: plot_timeline(plans, p, job.name, job.limits))
        if settings.animation:
            from .report.animation import animate_plans

            atomic_file(folder / "animation.gif", lambda tmp: animate_plans(
                {name: jp.plan for name, jp in plans.items()}, tmp, job.model, job, fps=settings.animation_fps,
                speed=settings.animation_speed, progress=progress))
    return root


def solve_job(job: Job, planner: str = "both", out: str | Path | None = None, write: bool = True,
              export_rate: float | None = None, progress: bool = True, verbose: bool = False) -> dict[str, JobResult]:
    """Plan ``job`` and (with ``write``) store the results under ``results/<name>/`` (a job of one seam:
    exactly as :func:`.solve.solve` plans and writes that seam's problem)."""
    results = plan_job(job, planner, progress, verbose)
    if write and job.single:
        from .solve import PlannerResult

        single = {name: PlannerResult(name, None if r.job_plan is None else r.job_plan.plan, r.summary, r.solution)
                  for name, r in results.items()}
        write_results(single, job.seams[0], results_directory(job.seams[0], out), export_rate or job.seams[0].export_rate)
    elif write:
        write_job_results(results, job, job_directory(job, out), export_rate or job.seams[0].export_rate, progress)
    return results


__all__ = ["JobResult", "PLANNERS", "job_directory", "plan_job", "solve_job", "write_job_results"]

"""Plan a problem — a single seam, or a weld job of several with transits — with the baseline and/or the
optimizer, and write ``results/<name>/``.

The Python API behind ``omniwmr-opt solve``; it works the same from a notebook. A single seam is the job
of one weld phase: the same planners, plan type, summary, report and writer serve both, a job adding its
cycle, transit and per-seam numbers. Everything is computed before anything is written, and each folder
is replaced atomically, so a failed or infeasible solve leaves the previous results as they were.
"""

from __future__ import annotations

import contextlib
import gc
from dataclasses import dataclass, replace
from pathlib import Path

from .errors import ReachError
from .plan import PhasedPlan, Plan
from .pool import beside, split_beside, while_waiting
from .planners import baseline_plan
from .planners.compiled import start_queued
from .planners.multistart import optimize, optimize_from, prepare_workers, seams_first_start
from .planners.nlp import TORQUE_TERMS, torque_objective
from .planners.nlp_cache import store_deferred, stores_deferred
from .planners.phases import single_job
from .planners.solving import Solution, as_job_plan, resample
from .planners.starts import baseline_platform
from .planners.transits import job_baseline
from .problem import Job, Problem
from .report.comparison import comparison_markdown, comparison_plot
from .report.job_report import summarize
from .report.output import atomic_directory, atomic_file, temporary_file, write_json

PLANNERS = ("baseline", "optimized", "both")


@dataclass(frozen=True, eq=False)
class PlannerResult:
    """One planner's plan by phase, its summary (the ``summary.json`` content) and the solver's solution."""

    planner: str
    job_plan: PhasedPlan | None  # None: the planner could not plan (the summary says why)
    summary: dict
    solution: Solution | None = None

    @property
    def plan(self) -> Plan | None:
        """The plan (every phase in time order)."""
        return None if self.job_plan is None else self.job_plan.plan


def as_job(problem: Problem | Job) -> Job:
    """A problem as the job of its one seam; a job as it is."""
    return single_job(problem) if isinstance(problem, Problem) else problem


def results_directory(problem: Problem | Job, out: str | Path | None = None) -> Path:
    """``out``, else the file's ``output.directory``, else ``results/<name>`` (relative to the cwd)."""
    if out is not None:
        return Path(out)
    directory = as_job(problem).seams[0].output_directory
    return Path(directory) if directory else Path("results") / problem.name


def run_baseline(problem: Problem | Job) -> PlannerResult:
    """The paper's method: each seam on its given platform path, or on the automatic placement without one;
    a job's seams joined by ruckig transits."""
    job = as_job(problem)
    if job.single:
        planned, path = baseline_platform(job.seams[0])
        job_plan, info = as_job_plan(baseline_plan(planned)), {"platform_path": path}
    else:
        job_plan, paths = job_baseline(job)
        info = {"platform_paths": paths}
    return PlannerResult("baseline", job_plan, summarize(job_plan, job, "baseline", info))


def run_optimizer(problem: Problem | Job, initial: Plan | None, progress: bool = True, verbose: bool = False,
                  given_failure: str | None = None, time_weight: float | None = None, workers: int = 1) -> PlannerResult:
    """Optimize. A single seam: over the basins, ``initial`` (the baseline on the given path, or any plan:
    a warm start) being one of the starts; ``given_failure`` says why the given path is no start (listed as
    skipped). A job of several seams: from each seam optimized alone in the best of its basins, joined by
    the baseline's transits (``time_weight``, 1/s, overrides ``solver.weights.time``). The starts are solved in
    up to ``workers`` processes (the same plan whatever their number). Raises InfeasibleError."""
    job = as_job(problem)
    if job.single:
        sol = optimize(job.seams[0], initial, progress=progress, verbose=verbose, workers=workers)
        info = sol.info()
        if given_failure is not None:
            info["starts"] = [{"start": "given", "static_joint_peak": None, "status": "skipped", "reason": given_failure,
                               "chosen": False}] + info.get("starts", [])
    else:
        start, seam_starts = seams_first_start(job, progress, workers)
        sol = optimize_from(job, start, progress=progress, verbose=verbose, time_weight=time_weight, on_seam=True)
        info = sol.info()
        info["start"] = {"from": "each seam optimized alone in the best of its basins (solver.starts), joined by the "
                                 "baseline's ruckig transits", "seams": seam_starts}
    return PlannerResult("optimized", sol.job_plan, summarize(sol.job_plan, job, "optimized", info), sol)


def plan_problem(problem: Problem | Job, planner: str = "both", warm_start: Plan | None = None, progress: bool = True,
                 verbose: bool = False, time_weight: float | None = None, workers: int = 1) -> dict[str, PlannerResult]:
    """Run the planners (no files written). A single seam's optimizer starts from every basin
    ``solver.starts`` selects, among them ``warm_start`` or the baseline on the given path; a job's from
    each seam optimized so. When the baseline cannot reach the seam the optimizer still plans, and the
    baseline's result records why it could not. ``workers``: processes the optimizer's starts are solved in."""
    if planner not in PLANNERS:
        raise ValueError(f"unknown planner {planner!r}; choose from {PLANNERS}")
    job = as_job(problem)
    if warm_start is not None and not job.single:
        raise ValueError(f"a warm start takes a single-seam plan; {job.name} has {len(job.seams)} seams")
    if planner in ("optimized", "both") and job.single and workers > 1 and job.solver.starts != "single":
        prepare_workers(job.seams[0])  # the workers started ahead build its NLP while the baseline is planned
    results = {}
    base = None
    given_path = job.single and job.seams[0].platform is not None
    if planner in ("baseline", "both") or (warm_start is None and given_path):
        try:
            base = run_baseline(job)
        except ReachError as exc:
            if planner == "baseline":
                raise
            # the optimizer moves the platform, which is what it is for: plan without the baseline
            reason = str(exc).split(": ", 1)[-1]
            base = PlannerResult("baseline", None, {"problem": job.name, "planner": "baseline", "feasible": False,
                                                    "reason": reason})
        if planner in ("baseline", "both"):
            results["baseline"] = base
    if planner in ("optimized", "both"):
        given = base.plan if base is not None and given_path else None
        failure = base.summary.get("reason") if base is not None and base.plan is None else None
        opt = run_optimizer(job, warm_start if warm_start is not None else given, progress, verbose,
                            failure if warm_start is None and job.single else None, time_weight, workers)
        results["optimized"] = against_baseline(job, base, opt, baseline_started=warm_start is None)
    return results


def baseline_check(weights, limits, base_plan: Plan, base_summary: dict, opt_summary: dict) -> dict | None:
    """The optimized summary's torque objective (w_J (P_J + ρ·mean p_j) + w_W (P_W + ρ·mean p_w) on the
    verification grid) against the baseline plan's, when the baseline breaks no limit (else None): both,
    whether the optimized is not above, and if it is, the NLP objective term that outweighed the torques."""
    if base_summary["limit_violations"]:
        return None
    baseline = torque_objective(base_plan, limits, (weights.joints, weights.wheels))
    optimized = opt_summary["torque_objective"]
    check = {"baseline_torque_objective": baseline, "optimized_torque_objective": optimized,
             "holds": bool(optimized <= baseline), "fallback": False}
    if not check["holds"]:
        terms = opt_summary["objective_terms"]
        other = max((k for k in terms if k not in TORQUE_TERMS), key=lambda k: terms[k])
        check["outweighing_term"] = other
        check["message"] = (f"the optimized plan's torque objective {optimized:.4f} is above the baseline's "
                            f"{baseline:.4f}: the NLP objective's {other} term ({terms[other]:.4g}) outweighed its "
                            f"torque terms ({sum(terms[k] for k in TORQUE_TERMS):.4g})")
    return check


def against_baseline(problem: Problem | Job, base: PlannerResult | None, opt: PlannerResult,
                     baseline_started: bool = True) -> PlannerResult:
    """The optimized result checked against the baseline (:func:`baseline_check`): when the baseline plan
    exists and breaks no limit, the optimized torque objective must not be above the baseline's. The
    summary's ``baseline_check`` records both and whether it holds; when it does not, it names the
    objective term that outweighed the torques and, if the baseline was one of the starts
    (``baseline_started`` and a solved ``given`` start: single seams), the baseline's plan is returned as
    the optimized result (``baseline_check.fallback``), never a worse one."""
    job = as_job(problem)
    if base is None or base.plan is None or opt.plan is None:
        return opt
    check = baseline_check(job.solver.weights, job.limits, base.plan, base.summary, opt.summary)
    if check is None or check["holds"]:
        return opt if check is None else replace(opt, summary={**opt.summary, "baseline_check": check})
    given = next((r for r in opt.summary.get("starts", ()) if r["start"] == "given"), None)
    if not (baseline_started and given is not None and given.get("objective") is not None):
        return replace(opt, summary={**opt.summary, "baseline_check": check})
    check["fallback"] = True
    check["message"] += "; the baseline's plan (a start of the optimizer) is reported as the optimized plan"
    info = {k: opt.summary[k] for k in ("solver", "starts", "objective_terms", "torque_objective") if k in opt.summary}
    summary = summarize(base.job_plan, job, "optimized", {**info, "torque_objective": check["baseline_torque_objective"],
                                                          "baseline_check": check})
    return PlannerResult("optimized", base.job_plan, summary, None)


def write_planner(result: PlannerResult, problem: Problem | Job, directory: Path, plots: bool = True,
                  export_rate: float | None = None, plots_beside: bool = False) -> Path:
    """Write ``plan.csv`` (a job's with its ``phase`` column), ``summary.json``, the plots (and the resampled
    export; and, with ``output.simulate``, a single seam's closed loop) into ``directory``; with
    ``plots_beside``, half of the plots rendered in a child beside this process (:func:`.pool.split_beside`:
    the same files)."""
    job = as_job(problem)
    with atomic_directory(directory) as tmp:
        if result.plan is not None and job.single and job.seams[0].spec.output.simulate:  # closed loop: in the summary
            from .report.closed_loop import simulate_planner

            result.summary["closed_loop"] = simulate_planner(result.plan, job.seams[0], tmp / "simulation")
        write_json(result.summary, tmp / "summary.json")
        if result.plan is None:  # an infeasible baseline: its reason only
            return directory
        result.plan.to_csv(tmp / "plan.csv")
        if plots:
            from .report.plots import plan_plots, plot_tasks  # matplotlib: imported when there is something to plot

            if plots_beside:
                split_beside(plot_tasks(result.job_plan, job, tmp, result.planner))
            else:
                plan_plots(result.job_plan, job, tmp, result.planner)
        if export_rate and result.solution is not None:
            resample(result.solution, export_rate).plan.to_csv(tmp / f"trajectory_{export_rate:g}hz.csv")
    return directory


def write_results(results: dict[str, PlannerResult], problem: Problem | Job, root: Path,
                  export_rate: float | None = None, progress: bool = False) -> Path:
    """Write each planner's folder and, with both, ``comparison.md`` and ``comparison.png``; a job's
    ``timeline.png`` of every plan; the 3-D views (``animation.gif``, :func:`start_animation`, rendered beside
    (:func:`.pool.beside`) while the rest is written; ``viewer.html``, :func:`write_viewer`)."""
    job = as_job(problem)
    plots = job.seams[0].plots
    root.mkdir(parents=True, exist_ok=True)
    animation = start_animation(results, job, root, progress)
    try:
        for k, (name, res) in enumerate(results.items()):
            # every planner's plots but the last one's half beside: the last ones take as long here as the
            # animation there (docs/decisions/0034-cached-labels-deferred-store.md)
            write_planner(res, job, root / name, plots, export_rate if name == "optimized" else None,
                          plots_beside=k < len(results) - 1)
        if {"baseline", "optimized"} <= set(results):
            b, o = results["baseline"].summary, results["optimized"].summary
            from .report.closed_loop import closed_loop_markdown

            text = comparison_markdown(job.name, b, o) + closed_loop_markdown(b, o)
            atomic_file(root / "comparison.md", lambda p: p.write_text(text))
            if results["baseline"].plan is not None:
                atomic_file(root / "comparison.png", lambda p: comparison_plot(job.name, b, o, p))
        plans = {name: res.job_plan for name, res in results.items() if res.job_plan is not None}
        if plots and plans and not job.single:
            from .report.timeline import plot_timeline

            atomic_file(root / "timeline.png", lambda p: plot_timeline(plans, p, job.name, job.limits))
        write_viewer(results, job, root)
        store_deferred()  # while the animation renders beside (nlp_cache.stores_deferred)
    except BaseException:
        if animation is not None:
            abandon_animation(animation)
        raise
    if animation is not None:
        finish_animation(animation)
    return root


@dataclass(frozen=True, eq=False)
class _Rendering:
    """An animation being rendered beside this process into ``tmp``, to be renamed to ``path``."""

    future: object
    tmp: Path
    path: Path


def finish_animation(rendering: _Rendering) -> Path:
    """Wait for an animation started by :func:`start_animation` and put it in place (its error raised, its
    temporary file removed, if it failed); its path."""
    try:
        rendering.future.result()
        rendering.tmp.replace(rendering.path)
    finally:
        rendering.tmp.unlink(missing_ok=True)
    return rendering.path


def abandon_animation(rendering: _Rendering) -> None:
    """Wait for an animation to end (an error in it as well) and remove what it wrote: the results it
    belonged to were not written."""
    try:
        with contextlib.suppress(Exception):
            rendering.future.result()
    finally:
        rendering.tmp.unlink(missing_ok=True)


def _views_folder(results: dict[str, PlannerResult], root: Path) -> Path:
    """Where the 3-D views go: ``root`` when several planners ran, else the one planner's folder."""
    return root if len(results) > 1 else root / next(iter(results))


def _scene(job: Job) -> Problem | Job:
    """What the 3-D views draw around the plans: a single seam's problem; a job, with all its seams."""
    return job.seams[0] if job.single else job


def start_animation(results: dict[str, PlannerResult], job: Job, root: Path, progress: bool = False) -> _Rendering | None:
    """``animation.gif`` of every plan that exists (with plots and ``output.animation``), started beside this
    process: its scenes are computed here (the kinematics use CasADi), the frames rendered in the child into
    a temporary file in ``root`` (its folder may be replaced meanwhile)."""
    plans = {name: res.plan for name, res in results.items() if res.plan is not None}
    settings = job.seams[0].spec.output
    if not plans or not (job.seams[0].plots and settings.animation):
        return None
    from .report.animation import animation_scenes, write_animation

    scene = _scene(job)
    scenes = animation_scenes(plans, job.model, scene, fps=settings.animation_fps, speed=settings.animation_speed)
    path = _views_folder(results, root) / "animation.gif"
    tmp = temporary_file(path, folder=root)
    future = beside(write_animation, scenes, tmp, settings.animation_fps, progress, scene.name)
    return _Rendering(future, tmp, path)


def write_viewer(results: dict[str, PlannerResult], job: Job, root: Path) -> Path | None:
    """``viewer.html`` (with ``output.viewer``) of every plan that exists, side by side: in ``root`` when
    several planners ran, else in the one planner's folder."""
    plans = {name: res.plan for name, res in results.items() if res.plan is not None}
    if not plans or not job.seams[0].spec.output.viewer:
        return None
    from .report.viewer import write_plan_viewer  # plotly: imported only when a viewer is written

    return write_plan_viewer(plans, job.model, _views_folder(results, root) / "viewer.html", problem=_scene(job),
                             title=job.name)


def solve(problem: Problem | Job, planner: str = "both", out: str | Path | None = None, write: bool = True,
          warm_start: Plan | None = None, export_rate: float | None = None, progress: bool = True,
          verbose: bool = False, workers: int = 1) -> dict[str, PlannerResult]:
    """Plan ``problem`` (a single seam or a job) and (with ``write``) store the results under
    ``results/<name>/``; the optimizer's starts in up to ``workers`` processes. The structures it solved on
    the VM are then compiled in the background (:func:`.planners.compiled.start_queued`), after the solves
    and the figures they would slow."""
    # the NLPs built here are written to the cache while the animation renders; matplotlib is imported while
    # this process waits for the optimizer's last starts, if it does (it is not needed before the figures)
    seam = as_job(problem).seams[0]
    with stores_deferred():
        with while_waiting(import_figures) if write and seam.plots else contextlib.nullcontext():
            results = plan_problem(problem, planner, warm_start, progress, verbose, workers=workers)
        if write:
            rate = export_rate or seam.export_rate
            with heap_frozen():
                write_results(results, problem, results_directory(problem, out), rate, progress)
    start_queued()
    return results


def import_figures() -> None:
    """Import what the figures and the animation draw with (matplotlib: 0.3-0.5 s), ahead of them."""
    import importlib

    for name in ("omniwmr_opt.report.plots", "omniwmr_opt.report.timeline", "omniwmr_opt.report.animation"):
        importlib.import_module(name)


@contextlib.contextmanager
def heap_frozen():
    """The objects alive now left out of the garbage collector's passes until the block ends (``gc.freeze``).
    The figures' many short-lived objects trigger full collections, and each full pass went over the whole
    heap the planning left (modules, NLPs, solutions), which no figure frees: 0.15 s of case 2's writing
    (docs/decisions/0035-heap-frozen-gif-deltas.md). What the block itself leaves as garbage is still
    collected; what was frozen is collectable again afterwards. Where something froze objects already (a
    caller's own ``gc.freeze``), nothing is done: unfreezing would thaw its objects too."""
    if gc.get_freeze_count():
        yield
        return
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()


__all__ = ["PLANNERS", "PlannerResult", "against_baseline", "as_job", "baseline_check", "plan_problem",
           "results_directory", "run_baseline", "run_optimizer", "solve", "write_results"]

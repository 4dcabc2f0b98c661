"""Solve a problem with the baseline and/or the optimizer and write ``results/<name>/``.

The Python API behind ``omniwmr-opt solve``; it works the same from a notebook. Everything is computed
before anything is written, and each folder is replaced atomically, so a failed or infeasible solve
leaves the previous results as they were.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

from .errors import ReachError
from .plan import Plan
from .planners import baseline_plan
from .planners.multistart import optimize
from .planners.nlp import TORQUE_TERMS, torque_objective
from .planners.solving import Solution, resample
from .planners.starts import baseline_platform
from .problem import Problem
from .report.comparison import comparison_markdown, comparison_plot
from .report.output import atomic_directory, atomic_file, write_json
from .report.plots import plan_plots
from .report.summary import plan_summary

PLANNERS = ("baseline", "optimized", "both")


@dataclass(frozen=True, eq=False)
class PlannerResult:
    """One planner's plan, its summary (the ``summary.json`` content) and the solver's solution."""

    planner: str
    plan: Plan | None  # None: the planner could not plan (the summary says why)
    summary: dict
    solution: Solution | None = None


def results_directory(problem: Problem, out: str | Path | None = None) -> Path:
    """``out``, else the problem's ``output.directory``, else ``results/<name>`` (relative to the cwd)."""
    if out is not None:
        return Path(out)
    return Path(problem.output_directory) if problem.output_directory else Path("results") / problem.name


def baseline_problem(problem: Problem) -> tuple[Problem, str]:
    """The problem the baseline plans and how its platform path came about (see
    :func:`.planners.starts.baseline_platform`)."""
    return baseline_platform(problem)


def run_baseline(problem: Problem) -> PlannerResult:
    """The paper's method on the given platform path, or on the automatic placement without one."""
    planned, path = baseline_problem(problem)
    plan = baseline_plan(planned)
    return PlannerResult("baseline", plan, plan_summary(plan, problem, "baseline", {"platform_path": path}))


def run_optimizer(problem: Problem, initial: Plan | None, progress: bool = True, verbose: bool = False,
                  given_failure: str | None = None) -> PlannerResult:
    """Optimize over the basins, ``initial`` (the baseline on the given path, or any plan: a warm start)
    being one of the starts; ``given_failure`` says why the given path is no start (listed as skipped).
    Raises InfeasibleError."""
    sol = optimize(problem, initial, progress=progress, verbose=verbose)
    info = sol.info()
    if given_failure is not None:
        info["starts"] = [{"start": "given", "static_joint_peak": None, "status": "skipped", "reason": given_failure,
                           "chosen": False}] + info.get("starts", [])
    return PlannerResult("optimized", sol.plan, plan_summary(sol.plan, problem, "optimized", info), sol)


def plan_problem(problem: Problem, planner: str = "both", warm_start: Plan | None = None, progress: bool = True,
                 verbose: bool = False) -> dict[str, PlannerResult]:
    """Run the planners (no files written). The optimizer starts from every basin ``solver.starts``
    selects, among them ``warm_start`` or the baseline on the given path. When the given path cannot
    reach the seam the optimizer still plans, and the baseline's result records why it could not."""
    if planner not in PLANNERS:
        raise ValueError(f"unknown planner {planner!r}; choose from {PLANNERS}")
    results = {}
    base = None
    if planner in ("baseline", "both") or (warm_start is None and problem.platform is not None):
        try:
            base = run_baseline(problem)
        except ReachError as exc:
            if planner == "baseline":
                raise
            # the optimizer moves the platform, which is what it is for: plan without the baseline
            reason = str(exc).split(": ", 1)[-1]
            base = PlannerResult("baseline", None, {"problem": problem.name, "planner": "baseline", "feasible": False,
                                                    "reason": reason})
        if planner in ("baseline", "both"):
            results["baseline"] = base
    if planner in ("optimized", "both"):
        given = base.plan if base is not None and problem.platform is not None else None
        failure = base.summary.get("reason") if base is not None and base.plan is None else None
        opt = run_optimizer(problem, warm_start if warm_start is not None else given, progress, verbose,
                            failure if warm_start is None else None)
        results["optimized"] = against_baseline(problem, base, opt, baseline_started=warm_start is None)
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


def against_baseline(problem: Problem, base: PlannerResult | None, opt: PlannerResult,
                     baseline_started: bool = True) -> PlannerResult:
    """The optimized result checked against the baseline (:func:`baseline_check`): when the baseline plan
    exists and breaks no limit, the optimized torque objective must not be above the baseline's. The
    summary's ``baseline_check`` records both and whether it holds; when it does not, it names the
    objective term that outweighed the torques and, if the baseline was one of the starts
    (``baseline_started`` and a solved ``given`` start), the baseline's plan is returned as the optimized
    result (``baseline_check.fallback``), never a worse one."""
    if base is None or base.plan is None or opt.plan is None:
        return opt
    check = baseline_check(problem.solver.weights, problem.limits, base.plan, base.summary, opt.summary)
    if check is None or check["holds"]:
        return opt if check is None else replace(opt, summary={**opt.summary, "baseline_check": check})
    given = next((r for r in opt.summary.get("starts", ()) if r["start"] == "given"), None)
    if not (baseline_started and given is not None and given.get("objective") is not None):
        return replace(opt, summary={**opt.summary, "baseline_check": check})
    check["fallback"] = True
    check["message"] += "; the baseline's plan (a start of the optimizer) is reported as the optimized plan"
    info = {k: opt.summary[k] for k in ("solver", "starts", "objective_terms", "torque_objective") if k in opt.summary}
    summary = plan_summary(base.plan, problem, "optimized", {**info, "torque_objective": check["baseline_torque_objective"],
                                                             "baseline_check": check})
    return PlannerResult("optimized", base.plan, summary, None)


def write_planner(result: PlannerResult, problem: Problem, directory: Path, plots: bool = True,
                  export_rate: float | None = None) -> Path:
    """Write ``plan.csv``, ``summary.json``, the plots (and the resampled export) into ``directory``."""
    with atomic_directory(directory) as tmp:
        if result.plan is not None and problem.spec.output.simulate:  # closed loop (issue 26): numbers in the summary
            from .report.closed_loop import simulate_planner

            result.summary["closed_loop"] = simulate_planner(result.plan, problem, tmp / "simulation")
        write_json(result.summary, tmp / "summary.json")
        if result.plan is None:  # an infeasible baseline: its reason only
            return directory
        result.plan.to_csv(tmp / "plan.csv")
        if plots:
            plan_plots(result.plan, problem, tmp, result.planner)
        if export_rate and result.solution is not None:
            resample(result.solution, export_rate).to_csv(tmp / f"trajectory_{export_rate:g}hz.csv")
    return directory


def write_results(results: dict[str, PlannerResult], problem: Problem, root: Path,
                  export_rate: float | None = None, progress: bool = False) -> Path:
    """Write each planner's folder and, with both, ``comparison.md`` and ``comparison.png``."""
    root.mkdir(parents=True, exist_ok=True)
    for name, res in results.items():
        write_planner(res, problem, root / name, problem.plots, export_rate if name == "optimized" else None)
    if {"baseline", "optimized"} <= set(results):
        b, o = results["baseline"].summary, results["optimized"].summary
        from .report.closed_loop import closed_loop_markdown

        text = comparison_markdown(problem.name, b, o) + closed_loop_markdown(b, o)
        atomic_file(root / "comparison.md", lambda p: p.write_text(text))
        atomic_file(root / "comparison.png", lambda p: comparison_plot(problem.name, b, o, p))
    write_3d_views(results, problem, root, progress)
    return root


def write_3d_views(results: dict[str, PlannerResult], problem: Problem, root: Path, progress: bool = False) -> list[Path]:
    """``animation.gif`` (with plots and ``output.animation``) and ``viewer.html`` (with ``output.viewer``)
    of every plan that exists, side by side: in ``root`` when several planners ran, else in the one
    planner's folder."""
    plans = {name: res.plan for name, res in results.items() if res.plan is not None}
    if not plans:
        return []
    folder = root if len(results) > 1 else root / next(iter(results))
    out, settings = [], problem.spec.output
    if problem.plots and settings.animation:
        from .report.animation import animate_plans

        # written beside and renamed, as every other result: an interrupted solve leaves no half a GIF
        out.append(atomic_file(folder / "animation.gif", lambda tmp: animate_plans(
            plans, tmp, problem.model, problem, fps=settings.animation_fps, speed=settings.animation_speed,
            progress=progress)))
    if settings.viewer:
        from .report.viewer import write_plan_viewer  # plotly: imported only when a viewer is written

        out.append(write_plan_viewer(plans, problem.model, folder / "viewer.html", problem=problem, title=problem.name))
    return out


def solve(problem: Problem, planner: str = "both", out: str | Path | None = None, write: bool = True,
          warm_start: Plan | None = None, export_rate: float | None = None, progress: bool = True,
          verbose: bool = False) -> dict[str, PlannerResult]:
    """Plan ``problem`` and (with ``write``) store the results under ``results/<name>/``."""
    results = plan_problem(problem, planner, warm_start, progress, verbose)
    if write:
        write_results(results, problem, results_directory(problem, out), export_rate or problem.export_rate, progress)
    return results


__all__ = ["PLANNERS", "PlannerResult", "against_baseline", "baseline_problem", "plan_problem", "results_directory", "solve",
           "write_results"]

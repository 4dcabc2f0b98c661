"""Solve a problem with the baseline and/or the optimizer and write ``results/<name>/``.

The Python API behind ``omniwmr-opt solve``; it works the same from a notebook. Everything is computed
before anything is written, and each folder is replaced atomically, so a failed or infeasible solve
leaves the previous results as they were.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from .plan import Plan
from .planners import baseline_plan
from .planners.optimizer import Solution, optimize, resample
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
    plan: Plan
    summary: dict
    solution: Solution | None = None


def results_directory(problem: Problem, out: str | Path | None = None) -> Path:
    """``out``, else the problem's ``output.directory``, else ``results/<name>`` (relative to the cwd)."""
    if out is not None:
        return Path(out)
    return Path(problem.output_directory) if problem.output_directory else Path("results") / problem.name


def run_baseline(problem: Problem) -> PlannerResult:
    plan = baseline_plan(problem)
    return PlannerResult("baseline", plan, plan_summary(plan, problem, "baseline"))


def run_optimizer(problem: Problem, initial: Plan, progress: bool = True, verbose: bool = False) -> PlannerResult:
    """Optimize from ``initial`` (a baseline or any plan: a warm start); raises InfeasibleError."""
    sol = optimize(problem, initial, progress=progress, verbose=verbose)
    return PlannerResult("optimized", sol.plan, plan_summary(sol.plan, problem, "optimized", sol.info()), sol)


def plan_problem(problem: Problem, planner: str = "both", warm_start: Plan | None = None, progress: bool = True,
                 verbose: bool = False) -> dict[str, PlannerResult]:
    """Run the planners (no files written). The optimizer starts from ``warm_start`` or the baseline."""
    if planner not in PLANNERS:
        raise ValueError(f"unknown planner {planner!r}; choose from {PLANNERS}")
    results = {}
    if planner in ("baseline", "both") or warm_start is None:
        base = run_baseline(problem)
        if planner in ("baseline", "both"):
            results["baseline"] = base
    if planner in ("optimized", "both"):
        initial = warm_start if warm_start is not None else base.plan
        results["optimized"] = run_optimizer(problem, initial, progress, verbose)
    return results


def write_planner(result: PlannerResult, problem: Problem, directory: Path, plots: bool = True,
                  export_rate: float | None = None) -> Path:
    """Write ``plan.csv``, ``summary.json``, the plots (and the resampled export) into ``directory``."""
    with atomic_directory(directory) as tmp:
        result.plan.to_csv(tmp / "plan.csv")
        write_json(result.summary, tmp / "summary.json")
        if plots:
            plan_plots(result.plan, problem, tmp, result.planner)
        if export_rate and result.solution is not None:
            resample(result.solution, export_rate).to_csv(tmp / f"trajectory_{export_rate:g}hz.csv")
    return directory


def write_results(results: dict[str, PlannerResult], problem: Problem, root: Path,
                  export_rate: float | None = None) -> Path:
    """Write each planner's folder and, with both, ``comparison.md`` and ``comparison.png``."""
    root.mkdir(parents=True, exist_ok=True)
    for name, res in results.items():
        write_planner(res, problem, root / name, problem.plots, export_rate if name == "optimized" else None)
    if {"baseline", "optimized"} <= set(results):
        b, o = results["baseline"].summary, results["optimized"].summary
        atomic_file(root / "comparison.md", lambda p: p.write_text(comparison_markdown(problem.name, b, o)))
        atomic_file(root / "comparison.png", lambda p: comparison_plot(problem.name, b, o, p))
    return root


def solve(problem: Problem, planner: str = "both", out: str | Path | None = None, write: bool = True,
          warm_start: Plan | None = None, export_rate: float | None = None, progress: bool = True,
          verbose: bool = False) -> dict[str, PlannerResult]:
    """Plan ``problem`` and (with ``write``) store the results under ``results/<name>/``."""
    results = plan_problem(problem, planner, warm_start, progress, verbose)
    if write:
        write_results(results, problem, results_directory(problem, out), export_rate or problem.export_rate)
    return results


__all__ = ["PLANNERS", "PlannerResult", "plan_problem", "results_directory", "solve", "write_results"]

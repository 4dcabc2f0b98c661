"""Solve a problem with one or more planners and write ``results/<name>/<planner>/``.

The Python API behind ``omniwmr-opt solve``; it works the same from a notebook.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from .plan import Plan
from .planners import baseline_plan
from .problem import Problem
from .report.output import atomic_directory, write_json
from .report.plots import plan_plots
from .report.summary import plan_summary

PLANNERS = ("baseline",)


@dataclass(frozen=True, eq=False)
class PlannerResult:
    """One planner's plan, its summary (the ``summary.json`` content) and where it was written."""

    planner: str
    plan: Plan
    summary: dict
    directory: Path | None = None


def results_directory(problem: Problem, out: str | Path | None = None) -> Path:
    """``out``, else the problem's ``output.directory``, else ``results/<name>`` (relative to the cwd)."""
    if out is not None:
        return Path(out)
    return Path(problem.output_directory) if problem.output_directory else Path("results") / problem.name


def run_planner(problem: Problem, planner: str) -> PlannerResult:
    """Plan ``problem`` with ``planner`` (no files written)."""
    if planner != "baseline":
        raise ValueError(f"unknown planner {planner!r}; choose from {PLANNERS}")
    plan = baseline_plan(problem)
    return PlannerResult(planner, plan, plan_summary(plan, problem, planner))


def write_result(result: PlannerResult, problem: Problem, directory: Path, plots: bool = True) -> PlannerResult:
    """Write ``plan.csv``, ``summary.json`` and the plots into ``directory`` (atomically)."""
    with atomic_directory(directory) as tmp:
        result.plan.to_csv(tmp / "plan.csv")
        write_json(result.summary, tmp / "summary.json")
        if plots:
            plan_plots(result.plan, problem, tmp, result.planner)
    return PlannerResult(result.planner, result.plan, result.summary, directory)


def solve(problem: Problem, planners=("baseline",), out: str | Path | None = None, write: bool = True) -> dict:
    """Run each planner; with ``write`` store each under ``<results>/<planner>/``. Returns
    ``{planner: PlannerResult}``."""
    root = results_directory(problem, out)
    results = {}
    for name in planners:
        res = run_planner(problem, name)
        results[name] = write_result(res, problem, root / name, problem.plots) if write else res
    return results

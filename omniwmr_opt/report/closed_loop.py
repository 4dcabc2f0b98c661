"""``output.simulate``: each plan of a solve run in closed loop under every controller, and the path
accuracy beside the torque peaks in ``comparison.md``."""

from __future__ import annotations

from pathlib import Path

from ..plan import Plan
from ..problem import Problem
from ..simulation import CONTROLLERS, load_settings, simulate_plan
from .tracking import write_closed_loop


def simulate_planner(plan: Plan, problem: Problem, directory: Path) -> dict:
    """Every controller on ``plan``, written to ``directory/<controller>/``; the numbers for summary.json."""
    settings = load_settings()
    out = {}
    for name in CONTROLLERS:
        s = write_closed_loop(problem, simulate_plan(problem, plan, name, settings), directory / name)
        out[name] = {k: s[k] for k in ("completed", "divergence", "path_accuracy_max_m", "path_accuracy_rms_m",
                                       "plan_path_accuracy_max_m")}
        out[name]["tip_tracking_error_max_m"] = s["tip_tracking_error_m"]["max"]
        out[name]["saturated_ticks"] = sum(s["saturated_ticks"].values())
    return out


def closed_loop_markdown(baseline: dict, optimized: dict) -> str:
    """The comparison's closed-loop section ('' when neither summary has one)."""
    if "closed_loop" not in baseline and "closed_loop" not in optimized:
        return ""
    lines = ["", "## Closed loop (MuJoCo, `omniwmr-opt simulate`)", "",
             "Path accuracy: distance of the torch tip from the seam while welding (max / RMS, mm); the plan's own "
             "is the planned tip's. Controllers and gains: `omniwmr_opt/simulation/defaults.yaml`.", "",
             "| controller | baseline max | baseline RMS | optimized max | optimized RMS |", "|---|---|---|---|---|"]

    def cell(summary, name, key):
        row = summary.get("closed_loop", {}).get(name)
        if row is None:
            return "-"
        text = f"{row[key] * 1e3:.4f}"
        return text if row["completed"] else f"{text} (diverged)"

    for name in CONTROLLERS:
        cells = [cell(s, name, key) for s in (baseline, optimized) for key in ("path_accuracy_max_m", "path_accuracy_rms_m")]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    own = [f"{s['closed_loop'][CONTROLLERS[0]]['plan_path_accuracy_max_m'] * 1e3:.4f}" if "closed_loop" in s else "-"
           for s in (baseline, optimized)]
    lines.append(f"| the plan's own (max) | {own[0]} | | {own[1]} | |")
    return "\n".join(lines) + "\n"

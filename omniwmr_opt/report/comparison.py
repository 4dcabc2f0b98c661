"""Baseline against optimized plan: ``comparison.md`` and ``comparison.png`` (reads summaries only).

One report for a single seam and a weld job: a job's summary (its ``seams``) adds the cycle, transit and
per-seam rows and each transit's torch clearance to what a single seam's report shows.
"""

from __future__ import annotations

from pathlib import Path

from ..plan import WHEELS
from .summary import JOINTS


def summary_joints(*summaries: dict) -> list[str]:
    """The joints of the summaries' arm (``q1..qn``, in their order), from the first summary that has
    ``joints``."""
    for s in summaries:
        if s.get("joints"):
            return list(s["joints"])
    return list(JOINTS)


def percent_change(new: float, old: float) -> str:
    """``new`` against ``old`` as a signed change in % ("n/a" when both are zero, "new" when only old is)."""
    if abs(old) < 1e-12:
        return "n/a" if abs(new) < 1e-12 else "new"
    return f"{100 * (new / old - 1):+.1f} %"


_pct = percent_change  # the older private name (tests/test_job_reports.py reads the rows with it)


def starts_markdown(optimized: dict) -> list[str]:
    """The multi-start's table: every basin tried, its screen and its outcome."""
    starts = optimized.get("starts")
    if not starts:
        return []
    lines = ["## Starts (basins)", "",
             "| start | static joint peak | status | objective | joint peak | wheel peak | iterations | chosen |",
             "|---|---|---|---|---|---|---|---|"]
    for r in starts:
        static = "—" if r.get("static_joint_peak") is None else f"{100 * r['static_joint_peak']:.2f} %"
        if r.get("objective") is None:
            lines.append(f"| {r['start']} | {static} | {r.get('reason') or r['status']} | | | | | |")
            continue
        lines.append(f"| {r['start']} | {static} | {r['status']} | {r['objective']:.5f} | {100 * r['peak_joint']:.2f} % | "
                     f"{100 * r['peak_wheel']:.2f} % | {r['iterations']} | {'**yes**' if r.get('chosen') else ''} |")
    return lines + [""]


def objective_markdown(optimized: dict) -> list[str]:
    """The NLP objective's terms at the chosen solution, and the check of its torque objective against the
    baseline's (see :func:`omniwmr_opt.solve.against_baseline`)."""
    terms = optimized.get("objective_terms")
    lines = []
    check = optimized.get("baseline_check")
    if check and not check["holds"]:
        lines += [f"**Warning**: {check['message']}.", ""]
    if terms:
        total = sum(terms.values())
        lines += ["## Objective", "", "The NLP objective's terms at the chosen solution (collocation points):", "",
                  "| term | value | share |", "|---|---|---|"]
        lines += [f"| {name} | {value:.5g} | {100 * value / total:.1f} % |" for name, value in terms.items()]
        lines += [f"| total | {total:.5g} | |", ""]
    if "torque_objective" in optimized:
        text = f"Torque objective on the verification grid: {optimized['torque_objective']:.5f}"
        if check:
            text += (f" (baseline {check['baseline_torque_objective']:.5f}: "
                     f"{'not above it' if check['holds'] else 'above it'})")
        lines += [text + ".", ""]
    return lines


def _mm(v: float | None) -> str:
    return "—" if v is None else f"{1e3 * v:.2f}"


def job_rows(s: dict) -> list[tuple[str, str, float | None]]:
    """(quantity, shown value, number for the change column) a job's summary adds, in table order: its
    times, each transit's duration, each seam's error, each transit's torch clearance. None for a single seam."""
    if "seams" not in s:
        return []
    rows = [
        ("cycle time [s]", f"{s['cycle_time_s']:.2f}", s["cycle_time_s"]),
        ("welding time [s]", f"{s['welding_time_s']:.2f}", s["welding_time_s"]),
        ("transit time [s]", f"{s['transit_time_s']:.2f}", s["transit_time_s"]),
    ]
    for i, d in enumerate(s["transit_durations_s"]):
        rows.append((f"transit {i} (seam {i} → {i + 1}) [s]", f"{d:.2f}", d))
    for seam in s["seams"]:
        e = seam["seam_error_m"]["max"]
        rows.append((f"seam {seam['index']} ({seam['name']}) error, max [mm]", f"{1e3 * e:.4f}", e))
    for c in s["transit_clearance"]:
        m = c["min_move_height_m"]
        rows.append((f"transit {c['index']} lowest torch in move vs lift [mm]",
                     f"{_mm(m)} vs {_mm(c['lift_height_m'])}{'' if c['move_clear'] else ' (below)'}", m))
    rows.append(("torch clearance", "ok" if s["torch_clearance_ok"] else "**violated**", None))
    return rows


def _job_table(baseline: dict | None, optimized: dict) -> list[str]:
    """The job's rows beside the baseline's, with the change of each number (only the optimized plan's
    without a baseline); rows only the baseline has (a transit more) at the end."""
    o_rows = job_rows(optimized)
    if not o_rows:
        return []
    if baseline is None:
        return ["| job | optimized |", "|---|---|"] + [f"| {q} | {shown} |" for q, shown, _ in o_rows] + [""]
    b_rows = job_rows(baseline)
    b_by_name = {q: (shown, v) for q, shown, v in b_rows}
    lines = ["| job | baseline | optimized | change |", "|---|---|---|---|"]
    for q, shown, v in o_rows:
        b_shown, b_v = b_by_name.get(q, ("—", None))
        change = percent_change(v, b_v) if v is not None and b_v is not None else ""
        lines.append(f"| {q} | {b_shown} | {shown} | {change} |")
    o_names = {q for q, _, _ in o_rows}
    lines += [f"| {q} | {shown} | — | |" for q, shown, _ in b_rows if q not in o_names]
    return lines + [""]


def violation_lines(titled: list[tuple[str, dict]]) -> list[str]:
    """One line per limit violation of each titled summary and, for a job, per transit whose torch comes too
    low (in the move, or over the workpiece's footprint)."""
    lines = [f"- {title} violates: {v['text']}" for title, s in titled for v in s["limit_violations"]]
    for title, s in titled:
        for c in s.get("transit_clearance", ()):
            if not c["move_clear"] and c["min_move_height_m"] is None:
                lines.append(f"- {title}: transit {c['index']} has no move samples to check its lift height on")
            elif not c["move_clear"]:
                lines.append(f"- {title}: transit {c['index']}'s move dips to {_mm(c['min_move_height_m'])} mm at "
                             f"t = {c['min_move_height_time_s']:.2f} s, below the {_mm(c['lift_height_m'])} mm "
                             "lift height")
            if not c["footprint_clear"]:
                lines.append(f"- {title}: in transit {c['index']} the torch tip is {_mm(c['min_height_over_footprint_m'])} "
                             f"mm from the workpiece top over its footprint at t = "
                             f"{c['min_height_over_footprint_time_s']:.2f} s")
    return lines + [""]


def _what(optimized: dict) -> list[str]:
    """A job's line saying what its numbers are over."""
    if "seams" not in optimized:
        return []
    return [f"A job of {len(optimized['seams'])} seams; times from the phases, seam errors over each seam's welding "
            "samples, torch heights above the workpiece top.", ""]


def optimized_only_markdown(problem_name: str, baseline: dict, optimized: dict) -> str:
    """When the baseline could not plan: why, and the optimized plan's peaks (and a job's rows)."""
    lines = [f"# {problem_name}: baseline vs optimized", "",
             f"**Baseline infeasible**: {baseline.get('reason', 'no reason recorded')}. The optimizer moves the "
             "platform, so it plans where the paper's method cannot.", ""] + _what(optimized) + [
             "| actuator | optimized peak [N·m] | optimized of limit |", "|---|---|---|"]
    for group, names in (("joints", summary_joints(optimized)), ("wheels", WHEELS)):
        for n in names:
            o = optimized[group][n]
            lines.append(f"| {n} | {o['peak_torque_Nm']:.4f} | {100 * o['peak_torque_normalized']:.2f} % |")
    lines += ["", f"Seam error max {1e3 * optimized['seam_error_m']['max']:.4f} mm; "
              f"{len(optimized['limit_violations'])} limit violation(s); mount offset "
              f"{[round(v, 4) for v in optimized['mount_offset_m']]} m.", ""]
    lines += _job_table(None, optimized) + violation_lines([("Optimized", optimized)])
    return "\n".join(lines + objective_markdown(optimized) + starts_markdown(optimized))


def comparison_markdown(problem_name: str, baseline: dict, optimized: dict) -> str:
    """Per actuator: peaks (N·m and of limit) and change; then seam error, energy, loads, mount, solver,
    and every start of the multi-start."""
    if baseline.get("feasible") is False:
        return optimized_only_markdown(problem_name, baseline, optimized)
    lines = [f"# {problem_name}: baseline vs optimized", "",
             "Produced by `omniwmr-opt solve`; peaks are on the verification grid (10× finer than the "
             "knots/nodes).", ""] + _what(optimized) + [
             "| actuator | baseline peak [N·m] | optimized peak [N·m] | change | baseline of limit | optimized of limit |",
             "|---|---|---|---|---|---|"]
    for group, names in (("joints", summary_joints(optimized, baseline)), ("wheels", WHEELS)):
        for n in names:
            b, o = baseline[group][n], optimized[group][n]
            lines.append(f"| {n} | {b['peak_torque_Nm']:.4f} | {o['peak_torque_Nm']:.4f} | "
                         f"{percent_change(o['peak_torque_Nm'], b['peak_torque_Nm'])} | "
                         f"{100 * b['peak_torque_normalized']:.2f} % | "
                         f"{100 * o['peak_torque_normalized']:.2f} % |")
    bj, oj = baseline["peak_joint_torque_normalized"], optimized["peak_joint_torque_normalized"]
    bw, ow = baseline["peak_wheel_torque_normalized"], optimized["peak_wheel_torque_normalized"]
    solver = optimized.get("solver", {})
    lines += [
        "", "| quantity | baseline | optimized |", "|---|---|---|",
        f"| largest joint peak, of limit | {100 * bj:.2f} % | {100 * oj:.2f} % ({percent_change(oj, bj)}) |",
        f"| largest wheel peak, of limit | {100 * bw:.2f} % | {100 * ow:.2f} % ({percent_change(ow, bw)}) |",
        f"| seam error, max [mm] | {1e3 * baseline['seam_error_m']['max']:.4f} | {1e3 * optimized['seam_error_m']['max']:.4f} |",
        f"| torch angle error, max work / travel [deg] | {baseline['torch_angle_error_deg']['work']:.2f} / "
        f"{baseline['torch_angle_error_deg']['travel']:.2f} | {optimized['torch_angle_error_deg']['work']:.2f} / "
        f"{optimized['torch_angle_error_deg']['travel']:.2f} |",
        f"| energy, joints / wheels [J] | {baseline['energy_J']['joints']:.3f} / {baseline['energy_J']['wheels']:.3f} | "
        f"{optimized['energy_J']['joints']:.3f} / {optimized['energy_J']['wheels']:.3f} |",
        f"| minimum normal load [N] | {baseline['min_normal_load']['N']:.1f} ({baseline['min_normal_load']['wheel']}) | "
        f"{optimized['min_normal_load']['N']:.1f} ({optimized['min_normal_load']['wheel']}) |",
        f"| mount offset [m] | {baseline['mount_offset_m']} | {[round(v, 4) for v in optimized['mount_offset_m']]} |",
        f"| limit violations | {len(baseline['limit_violations'])} | {len(optimized['limit_violations'])} |",
        "", f"Solver: {solver.get('status', '?')}, {solver.get('iterations', '?')} iterations, "
        f"{solver.get('time_s', float('nan')):.1f} s, {solver.get('transcription', '?')} with "
        f"{solver.get('nodes', '?')} intervals.", "",
    ]
    lines += _job_table(baseline, optimized)
    if baseline.get("platform_path"):
        lines += [f"Baseline platform path: {baseline['platform_path']}.", ""]
    for i, path in enumerate(baseline.get("platform_paths", ())):
        lines += [f"Baseline platform path of seam {i}: {path}."] + ([""] if i + 1 == len(baseline["platform_paths"]) else [])
    lines += violation_lines([("Baseline", baseline), ("Optimized", optimized)])
    return "\n".join(lines + objective_markdown(optimized) + starts_markdown(optimized))


def comparison_plot(problem_name: str, baseline: dict, optimized: dict, path: Path) -> Path:
    """Bars of each actuator's peak torque as a share of its limit, baseline vs optimized."""
    import numpy as np

    from .figures import plt, save_figure

    joints = summary_joints(optimized, baseline)
    names = joints + list(WHEELS)
    groups = ["joints"] * len(joints) + ["wheels"] * len(WHEELS)
    feasible = baseline.get("feasible") is not False
    b = [100 * baseline[g][n]["peak_torque_normalized"] if feasible else 0.0 for g, n in zip(groups, names)]
    o = [100 * optimized[g][n]["peak_torque_normalized"] for g, n in zip(groups, names)]
    x = np.arange(len(names))
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.bar(x - 0.2, b, 0.4, label="baseline (paper's method)" if feasible else "baseline: infeasible (see comparison.md)")
    ax.bar(x + 0.2, o, 0.4, label="optimized")
    ax.set_xticks(x, [f"{n}\n({'joint' if g == 'joints' else 'wheel'})" for g, n in zip(groups, names)])
    ax.set_ylabel("peak |torque| / limit [%]")
    ax.set_title(f"{problem_name}: torque peaks")
    ax.grid(alpha=0.3, axis="y")
    ax.legend()
    return save_figure(fig, path)

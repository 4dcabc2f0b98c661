"""A job's timeline (PNG): each planner's phases as coloured bars with the torch on/off, and below them the
largest joint and wheel torque as a share of its limit over time, so the peaks can be placed in the cycle."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..plan import STAGES, PhasedPlan
from .figures import plt, save_figure

# transit stages' colours; the welds take shades of one colour family (see weld_colour)
STAGE_COLOURS = {"retract": "tab:orange", "move": "tab:green", "approach": "tab:purple"}
TORCH_COLOURS = {True: "0.15", False: "0.85"}  # torch on (welding) / off


def weld_colour(index: int, count: int):
    """Seam ``index`` of ``count``: a shade of blue, lighter for the later seams."""
    return plt.cm.Blues(0.85 - 0.45 * index / max(count - 1, 1))


def normalized_peaks(job_plan: PhasedPlan, limits=None) -> tuple[np.ndarray, np.ndarray]:
    """(N,) each, the largest |τ| / τ_max over the arm joints and over the wheels at every sample.
    ``limits`` (a problem's :class:`~omniwmr_opt.problem.Limits`); None: the default robot's limits (of a
    plan of its arm only)."""
    if limits is None:
        from ..model import default_robot_model

        model = default_robot_model()
        if job_plan.plan.n_joints != model.arm.n_joints:
            raise ValueError(f"a plan of {job_plan.plan.n_joints} arm joints needs its problem's limits")
        joint_limit, wheel_limit = model.arm.torque_limits, model.platform.wheel_torque_limit
    else:
        joint_limit, wheel_limit = limits.joint_torque, limits.wheel_torque
    plan = job_plan.plan
    joints = np.max(np.abs(plan.tau_arm) / np.asarray(joint_limit, float), axis=1)
    wheels = np.max(np.abs(plan.tau_wheel), axis=1) / float(wheel_limit)
    return joints, wheels


def plot_timeline(job_plans: dict[str, PhasedPlan], path: str | Path, title: str = "", limits=None) -> Path:
    """One row of phase bars per planner (welds labelled ``seam i``, retract / move / approach in their own
    colours, a torch on/off strip under each row), and below them the largest normalized joint (solid)
    and wheel (dashed) torque over time per planner. ``limits`` normalize the torques (None: the default
    robot's limits). Returns the path."""
    path = Path(path)
    labels = list(job_plans)
    n = len(labels)
    fig, (ax, ax_tau) = plt.subplots(2, 1, figsize=(10, 3.6 + max(2.0, 0.6 + 0.7 * n)), sharex=True,
                                     gridspec_kw={"height_ratios": [max(2.0, 0.6 + 0.7 * n), 3.0]})
    seams = max(jp.seam_count for jp in job_plans.values())
    for row, label in enumerate(labels):
        jp, y = job_plans[label], n - 1 - row
        for p in jp.phases:
            colour = weld_colour(p.index, seams) if p.stage == "weld" else STAGE_COLOURS[p.stage]
            ax.broken_barh([(p.t0, p.duration)], (y - 0.15, 0.5), facecolors=colour, edgecolor="white", lw=0.6)
            ax.broken_barh([(p.t0, p.duration)], (y - 0.35, 0.14), facecolors=TORCH_COLOURS[p.stage == "weld"],
                           edgecolor="none")
            if p.stage == "weld":
                ax.text(p.t0 + 0.5 * p.duration, y + 0.1, f"seam {p.index}", ha="center", va="center",
                        fontsize=8, color="white" if p.index < 0.6 * seams else "black", clip_on=True)
    ax.set_yticks(range(n), labels[::-1])
    ax.set_ylim(-0.6, n - 0.4)
    ax.set_ylabel("planner")
    ax.grid(alpha=0.3, axis="x")
    handles = [plt.Rectangle((0, 0), 1, 1, color=weld_colour(i, seams), label=f"weld, seam {i}") for i in range(seams)]
    handles += [plt.Rectangle((0, 0), 1, 1, color=STAGE_COLOURS[s], label=s) for s in STAGES[1:]]
    handles += [plt.Rectangle((0, 0), 1, 1, color=TORCH_COLOURS[on], label=f"torch {'on' if on else 'off'} (strip)")
                for on in (True, False)]
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    ax.set_title(title or "job timeline")

    for k, label in enumerate(labels):
        jp = job_plans[label]
        joints, wheels = normalized_peaks(jp, limits)
        colour = f"C{k % 10}"
        ax_tau.plot(jp.plan.t, 100 * joints, "-", color=colour, lw=1.2, label=f"{label}: joints")
        ax_tau.plot(jp.plan.t, 100 * wheels, "--", color=colour, lw=1.2, label=f"{label}: wheels")
    if n == 1:  # the transits shaded, to read the peaks against the phases
        for p in next(iter(job_plans.values())).spans("transit"):
            ax_tau.axvspan(p.t0, p.t1, color=STAGE_COLOURS[p.stage], alpha=0.12, lw=0)
    ax_tau.set_xlabel("time [s]")
    ax_tau.set_ylabel("largest |τ| / τ_max [%]")
    ax_tau.set_ylim(bottom=0)
    ax_tau.grid(alpha=0.3)
    ax_tau.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    return save_figure(fig, path)

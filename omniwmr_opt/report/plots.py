"""Plots of a plan (PNG, every axis labelled with its unit). They only read plans and problems."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..paths.keepout import platform_corners
from ..plan import STAGES, WHEELS, Plan
from ..problem import Problem
from .figures import plt, save_figure
from .timeline import plot_timeline

JOINT_LABELS = ("q1 base", "q2 shoulder", "q3 elbow", "q4 pitch", "q5 roll")


def plot_top_view(plan: Plan, problem: Problem, path: Path, title: str = "") -> Path:
    """Top view (the paper's Fig. 6): seam, torch path, platform centre path and footprints, workpiece."""
    fig, ax = plt.subplots(figsize=(9, 6))
    wp = problem.workpiece
    ax.add_patch(plt.Rectangle((wp.x[0], wp.y[0]), wp.x[1] - wp.x[0], wp.y[1] - wp.y[0], color="0.85",
                               label="workpiece"))
    s = np.linspace(0, problem.seam.length, 400)
    seam = problem.seam.point(s)
    ax.plot(seam[:, 0], seam[:, 1], "k-", lw=3, alpha=0.4, label="seam")
    ax.plot(plan.ee[:, 0], plan.ee[:, 1], "r-", lw=1.2, marker="^", markevery=[0], label="torch tip (^: start)")
    ax.plot(plan.q[:, 0], plan.q[:, 1], "b--", lw=1.2, marker="o", markevery=[0], label="platform centre (o: start)")
    c, sn = np.cos(plan.q[:, 2]), np.sin(plan.q[:, 2])
    mx, my = plan.mount_offset
    base = plan.q[:, :2] + np.column_stack([c * mx - sn * my, sn * mx + c * my])
    ax.plot(base[:, 0], base[:, 1], "g:", lw=1.2, marker="s", markevery=[0], label="arm base axis")
    for k, alpha in ((0, 0.9), (len(plan.t) // 2, 0.5), (len(plan.t) - 1, 0.9)):
        corners = platform_corners(plan.q[k, :3], problem.model.platform.footprint)[0]
        ax.add_patch(plt.Polygon(corners, fill=False, ec="b", alpha=alpha, lw=0.8))
    return _finish_top_view(fig, ax, path, title or f"{problem.name}: top view")


def _finish_top_view(fig, ax, path: Path, title: str) -> Path:
    """World x-y axes at equal scale, labelled in m, with the legend beside them; saved to ``path``."""
    ax.set_aspect("equal")
    ax.set_xlabel("world x [m]")
    ax.set_ylabel("world y [m]")
    ax.set_title(title)
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8)
    ax.grid(alpha=0.3)
    return save_figure(fig, path)


def _lines(ax, t, values, labels, ylabel):
    for j in range(values.shape[1]):
        ax.plot(t, values[:, j], label=labels[j])
    ax.set_xlabel("time [s]")
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")


def plot_joint_angles(plan: Plan, path: Path, title: str = "") -> Path:
    """Arm joint angles (the paper's Fig. 3)."""
    fig, ax = plt.subplots(figsize=(7, 4))
    _lines(ax, plan.t, np.rad2deg(plan.q[:, 3:]), JOINT_LABELS, "joint angle [deg]")
    ax.set_title(title or "arm joint angles")
    return save_figure(fig, path)


def plot_joint_torques(plan: Plan, path: Path, title: str = "") -> Path:
    """Arm joint torques (the paper's Figs. 4, 5, 7)."""
    fig, ax = plt.subplots(figsize=(7, 4))
    _lines(ax, plan.t, plan.tau_arm, JOINT_LABELS, "joint torque [N·m]")
    ax.set_title(title or "arm joint torques (link side)")
    return save_figure(fig, path)


def plot_wheels(plan: Plan, path: Path, title: str = "") -> Path:
    """Wheel torques and speeds."""
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    _lines(a1, plan.t, plan.tau_wheel, WHEELS, "wheel torque [N·m]")
    _lines(a2, plan.t, plan.omega_wheel, WHEELS, "wheel speed [rad/s]")
    a1.set_title(title or "wheel torques and speeds")
    return save_figure(fig, path)


def plot_normal_loads(plan: Plan, path: Path, min_load: float | None = None, title: str = "") -> Path:
    """Wheel normal loads, with the tip-over margin."""
    fig, ax = plt.subplots(figsize=(7, 4))
    _lines(ax, plan.t, plan.normal_loads, WHEELS, "normal load [N]")
    if min_load is not None:
        ax.axhline(min_load, color="r", ls="--", lw=1, label="minimum allowed")
        ax.legend(fontsize=8, loc="best")
    ax.set_title(title or "wheel normal loads")
    return save_figure(fig, path)


def plot_seam_error(plan: Plan, path: Path, title: str = "") -> Path:
    """Torch tip distance to the seam (mm)."""
    fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.plot(plan.t, plan.extras["seam_error"] * 1e3, "r-", label="distance to seam")
    ax.plot(plan.t, plan.extras["tracking_error"] * 1e3, "k:", label="distance to scheduled point")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("torch tip error [mm]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title or "seam error")
    return save_figure(fig, path)


def plan_plots(plan: Plan, problem: Problem, directory: Path, label: str) -> list[Path]:
    """All standard plots of a plan into ``directory``."""
    d = Path(directory)
    name = f"{problem.name} ({label})"
    return [
        plot_top_view(plan, problem, d / "top_view.png", f"{name}: top view"),
        plot_joint_angles(plan, d / "joint_angles.png", f"{name}: arm joint angles"),
        plot_joint_torques(plan, d / "joint_torques.png", f"{name}: arm joint torques"),
        plot_wheels(plan, d / "wheels.png", f"{name}: wheel torques and speeds"),
        plot_normal_loads(plan, d / "normal_loads.png", problem.limits.min_normal_load, f"{name}: wheel normal loads"),
        plot_seam_error(plan, d / "seam_error.png", f"{name}: torch tip error"),
    ]


# --- weld jobs: several seams and the transits between them ---


def plot_job_top_view(job_plan, job, path: Path, title: str = "") -> Path:
    """Top view of a job: workpiece, every seam (its index, an arrow in its welding direction), the torch tip
    while welding (solid) and during the transits (dashed), the platform centre path over the whole job,
    and the platform's footprint where each weld starts and ends."""
    plan = job_plan.plan
    fig, ax = plt.subplots(figsize=(9, 6))
    wp = job.workpiece
    ax.add_patch(plt.Rectangle((wp.x[0], wp.y[0]), wp.x[1] - wp.x[0], wp.y[1] - wp.y[0], color="0.85",
                               label="workpiece"))
    for i, problem in enumerate(job.seams):
        length = problem.seam.length
        pts = problem.seam.point(np.linspace(0, length, 400))
        ax.plot(pts[:, 0], pts[:, 1], "k-", lw=3, alpha=0.4, label="seams" if i == 0 else None)
        a, b = problem.seam.point(np.array([0.45 * length, 0.55 * length]))
        ax.annotate("", xy=b[:2], xytext=a[:2], arrowprops=dict(arrowstyle="-|>", color="k", lw=1.5))
        start = pts[0]
        ax.plot(*start[:2], "ko", ms=4)
        ax.annotate(f"{i}", start[:2], xytext=(4, 4), textcoords="offset points", fontsize=10, weight="bold")
    for i in range(job_plan.seam_count):
        k = job_plan.samples("weld", i)
        ax.plot(plan.ee[k, 0], plan.ee[k, 1], "r-", lw=1.0, label="torch tip, welding" if i == 0 else None)
    for i in range(job_plan.transit_count):
        k = np.zeros(len(plan.t), bool)
        for stage in STAGES[1:]:
            k |= job_plan.stage_mask(stage, i)  # boundaries included: the dashes meet the welds
        ax.plot(plan.ee[k, 0], plan.ee[k, 1], "r--", lw=1.2, label="torch tip, transits (torch off)" if i == 0 else None)
    ax.plot(plan.q[:, 0], plan.q[:, 1], "b:", lw=1.2, marker="o", markevery=[0], label="platform centre (o: start)")
    times = sorted({p.t0 for p in job_plan.spans("weld")} | {p.t1 for p in job_plan.spans("weld")})
    for n, t in enumerate(times):
        k = int(np.argmin(np.abs(plan.t - t)))
        corners = platform_corners(plan.q[k, :3], job.model.platform.footprint)[0]
        ax.add_patch(plt.Polygon(corners, fill=False, ec="b", alpha=0.35 + 0.55 * (n in (0, len(times) - 1)), lw=0.8,
                                 label="platform at weld starts / ends" if n == 0 else None))
    ax.autoscale_view()
    return _finish_top_view(fig, ax, path, title or f"{job.name}: top view")


def plot_job_seam_error(job_plan, path: Path, title: str = "") -> Path:
    """Torch tip distance to the seam (mm) over each seam's welding samples (the transits, where it is not
    defined, shaded)."""
    plan, ex = job_plan.plan, job_plan.plan.extras
    fig, ax = plt.subplots(figsize=(8, 3.5))
    for i in range(job_plan.seam_count):
        k = job_plan.samples("weld", i)
        colour = f"C{i % 10}"
        ax.plot(plan.t[k], ex["seam_error"][k] * 1e3, "-", color=colour, label=f"seam {i}: distance to seam")
        if "tracking_error" in ex:
            ax.plot(plan.t[k], ex["tracking_error"][k] * 1e3, ":", color=colour, label=f"seam {i}: to scheduled point")
    for n, p in enumerate(job_plan.spans("transit")):
        ax.axvspan(p.t0, p.t1, color="0.9", lw=0, label="transit (torch off)" if n == 0 else None)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("torch tip error [mm]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.set_title(title or "seam error while welding")
    return save_figure(fig, path)


def job_plan_plots(job_plan, job, directory: Path, label: str) -> list[Path]:
    """All standard plots of a job plan into ``directory``: its timeline, the top view, the time series of
    the whole job and the seam error while welding."""
    d = Path(directory)
    name = f"{job.name} ({label})"
    plan = job_plan.plan
    return [
        plot_timeline({label: job_plan}, d / "timeline.png", f"{name}: timeline", limits=job.limits),
        plot_job_top_view(job_plan, job, d / "top_view.png", f"{name}: top view"),
        plot_joint_angles(plan, d / "joint_angles.png", f"{name}: arm joint angles"),
        plot_joint_torques(plan, d / "joint_torques.png", f"{name}: arm joint torques"),
        plot_wheels(plan, d / "wheels.png", f"{name}: wheel torques and speeds"),
        plot_normal_loads(plan, d / "normal_loads.png", job.limits.min_normal_load, f"{name}: wheel normal loads"),
        plot_job_seam_error(job_plan, d / "seam_error.png", f"{name}: torch tip error while welding"),
    ]

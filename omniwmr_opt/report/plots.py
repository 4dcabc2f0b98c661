"""Plots of a plan (PNG, every axis labelled with its unit). They only read plans and problems."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..model import UrdfArm
from ..paths.keepout import platform_corners
from ..plan import STAGES, WHEELS, PhasedPlan, Plan
from .figures import plt, save_figure
from .timeline import plot_timeline

JOINT_LABELS = ("q1 base", "q2 shoulder", "q3 elbow", "q4 pitch", "q5 roll")  # the SCORBOT's


def joint_labels(plan: Plan, model=None) -> tuple[str, ...]:
    """The legend's names of a plan's joints: the SCORBOT's :data:`JOINT_LABELS`; a URDF arm's
    ``qi <its URDF joint name>`` when its ``model`` is given; else ``q1..qn``."""
    n = plan.n_joints
    if model is not None and isinstance(model.arm, UrdfArm) and model.arm.n_joints == n:
        return tuple(f"{q} {name}" for q, name in zip(plan.joint_names, model.arm.joint_names))
    if n == len(JOINT_LABELS) and (model is None or not isinstance(model.arm, UrdfArm)):
        return JOINT_LABELS
    return plan.joint_names


def plot_top_view(job_plan: PhasedPlan, job, path: Path, title: str = "") -> Path:
    """Top view (the paper's Fig. 6) of a plan by phase (a single seam's or a job's): the workpiece, every
    seam (with an arrow in its welding direction; numbered when there are several), the torch tip while
    welding (solid) and during the transits (dashed), the platform centre and arm base paths, and the
    platform's footprint where each weld starts, half way and where it ends."""
    plan = job_plan.plan
    fig, ax = plt.subplots(figsize=(9, 6))
    wp = job.workpiece
    ax.add_patch(plt.Rectangle((wp.x[0], wp.y[0]), wp.x[1] - wp.x[0], wp.y[1] - wp.y[0], color="0.85",
                               label="workpiece"))
    several = len(job.seams) > 1
    for i, problem in enumerate(job.seams):
        length = problem.seam.length
        pts = problem.seam.point(np.linspace(0, length, 400))
        ax.plot(pts[:, 0], pts[:, 1], "k-", lw=3, alpha=0.4, label=("seams" if several else "seam") if i == 0 else None)
        a, b = problem.seam.point(np.array([0.45 * length, 0.55 * length]))
        ax.annotate("", xy=b[:2], xytext=a[:2], arrowprops=dict(arrowstyle="-|>", color="k", lw=1.5))
        if several:
            ax.plot(*pts[0, :2], "ko", ms=4)
            ax.annotate(f"{i}", pts[0, :2], xytext=(4, 4), textcoords="offset points", fontsize=10, weight="bold")
    for i in range(job_plan.seam_count):
        k = job_plan.samples("weld", i)
        ax.plot(plan.ee[k, 0], plan.ee[k, 1], "r-", lw=1.2, marker="^", markevery=[0],
                label="torch tip, welding (^: start)" if i == 0 else None)
    for i in range(job_plan.transit_count):
        k = np.zeros(len(plan.t), bool)
        for stage in STAGES[1:]:
            k |= job_plan.stage_mask(stage, i)  # boundaries included: the dashes meet the welds
        ax.plot(plan.ee[k, 0], plan.ee[k, 1], "r--", lw=1.2, label="torch tip, transits (torch off)" if i == 0 else None)
    ax.plot(plan.q[:, 0], plan.q[:, 1], "b--", lw=1.2, marker="o", markevery=[0], label="platform centre (o: start)")
    c, sn = np.cos(plan.q[:, 2]), np.sin(plan.q[:, 2])
    mx, my = plan.mount_offset
    base = plan.q[:, :2] + np.column_stack([c * mx - sn * my, sn * mx + c * my])
    ax.plot(base[:, 0], base[:, 1], "g:", lw=1.2, marker="s", markevery=[0], label="arm base axis")
    for n, span in enumerate(job_plan.spans("weld")):
        for t, alpha in ((span.t0, 0.9), (0.5 * (span.t0 + span.t1), 0.5), (span.t1, 0.9)):
            k = int(np.argmin(np.abs(plan.t - t)))
            corners = platform_corners(plan.q[k, :3], job.model.platform.footprint)[0]
            ax.add_patch(plt.Polygon(corners, fill=False, ec="b", alpha=alpha, lw=0.8,
                                     label="platform at weld start, middle, end" if n == 0 and alpha == 0.5 else None))
    ax.autoscale_view()
    return _finish_top_view(fig, ax, path, title or f"{job.name}: top view")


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


def joint_kinds(plan: Plan, model=None) -> tuple[str, ...]:
    """The kind of each of a plan's joints (``revolute``, ``continuous``, ``prismatic``): its ``model``'s arm's
    when it has the plan's n joints, else all revolute (the plan table alone does not say)."""
    if model is not None and model.arm.n_joints == plan.n_joints:
        return tuple(model.arm.joint_kinds)
    return ("revolute",) * plan.n_joints


@dataclass(frozen=True)
class JointPanel:
    """One axes of a per-joint figure: the joints it shows (indices into q1..qn), their legend labels, their
    values over time in the panel's unit ((N, len(joints))) and the y label with that unit."""

    joints: tuple[int, ...]
    labels: tuple[str, ...]
    values: np.ndarray
    ylabel: str


def _panels(values: np.ndarray, labels, kinds, rotary: tuple[str, float], linear: tuple[str, float]) -> list[JointPanel]:
    """The joints split by kind: the revolute and continuous ones in one panel (``rotary``: its y label and
    the factor from SI), the prismatic ones in another (``linear``); a panel only for a kind present."""
    out = []
    for prismatic, (ylabel, factor) in ((False, rotary), (True, linear)):
        idx = tuple(j for j, k in enumerate(kinds) if (k == "prismatic") == prismatic)
        if idx:
            out.append(JointPanel(idx, tuple(labels[j] for j in idx), values[:, list(idx)] * factor, ylabel))
    return out


def joint_position_panels(plan: Plan, model=None) -> list[JointPanel]:
    """The arm joints' positions as plotted: a revolute or continuous joint's angle in degrees, a prismatic
    joint's travel in mm (the plan table holds rad and m)."""
    return _panels(plan.q[:, 3:], joint_labels(plan, model), joint_kinds(plan, model),
                   ("joint angle [deg]", float(np.rad2deg(1.0))), ("joint position [mm]", 1e3))


def joint_effort_panels(plan: Plan, model=None) -> list[JointPanel]:
    """The arm joints' efforts as plotted (link side): a revolute or continuous joint's torque in N·m, a
    prismatic joint's force in N."""
    return _panels(plan.tau_arm, joint_labels(plan, model), joint_kinds(plan, model),
                   ("joint torque [N·m]", 1.0), ("joint force [N]", 1.0))


def _plot_panels(plan: Plan, panels: list[JointPanel], path: Path, title: str) -> Path:
    """The panels stacked over a shared time axis (one axes when the arm has one kind of joint)."""
    fig, axes = plt.subplots(len(panels), 1, figsize=(7, 4 * len(panels)), sharex=True, squeeze=False)
    for ax, panel in zip(axes[:, 0], panels):
        _lines(ax, plan.t, panel.values, panel.labels, panel.ylabel)
    axes[0, 0].set_title(title)
    return save_figure(fig, path)


def plot_joint_angles(plan: Plan, path: Path, title: str = "", model=None) -> Path:
    """Arm joint positions (the paper's Fig. 3): angles in degrees, a prismatic joint's travel in mm
    (:func:`joint_position_panels`); ``model`` names a URDF arm's joints and gives their kinds."""
    return _plot_panels(plan, joint_position_panels(plan, model), path, title or "arm joint angles")


def plot_joint_torques(plan: Plan, path: Path, title: str = "", model=None) -> Path:
    """Arm joint torques (the paper's Figs. 4, 5, 7), a prismatic joint's force in N
    (:func:`joint_effort_panels`); ``model`` names a URDF arm's joints and gives their kinds."""
    return _plot_panels(plan, joint_effort_panels(plan, model), path, title or "arm joint torques (link side)")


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


def plot_seam_error(job_plan: PhasedPlan, path: Path, title: str = "") -> Path:
    """Torch tip distance to the seam and to the scheduled point (mm) over each seam's welding samples (the
    transits, where they are not defined, shaded)."""
    plan, ex = job_plan.plan, job_plan.plan.extras
    several = job_plan.seam_count > 1
    fig, ax = plt.subplots(figsize=(8 if several else 7, 3.5))
    for i in range(job_plan.seam_count):
        k = job_plan.samples("weld", i)
        colour = f"C{i % 10}" if several else "r"
        which = f"seam {i}: " if several else ""
        ax.plot(plan.t[k], ex["seam_error"][k] * 1e3, "-", color=colour, label=f"{which}distance to seam")
        if "tracking_error" in ex:
            ax.plot(plan.t[k], ex["tracking_error"][k] * 1e3, ":", color=colour if several else "k",
                    label=f"{which}distance to scheduled point")
    for n, p in enumerate(job_plan.spans("transit")):
        ax.axvspan(p.t0, p.t1, color="0.9", lw=0, label="transit (torch off)" if n == 0 else None)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("torch tip error [mm]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, **(dict(loc="upper left", bbox_to_anchor=(1.01, 1.0)) if several else {}))
    ax.set_title(title or "seam error")
    return save_figure(fig, path)


def plot_tasks(job_plan: PhasedPlan, job, directory: Path, label: str) -> list[tuple]:
    """The standard plots of a plan by phase (a single seam's or a job's) into ``directory``, as ``(fn, args)``
    pairs to call (each writes one PNG and returns its path; independent of the others): a job's timeline,
    the top view, the joint angles and torques, the wheels, the normal loads and the seam error."""
    d = Path(directory)
    name = f"{job.name} ({label})"
    plan = job_plan.plan
    timeline = [(plot_timeline, ({label: job_plan}, d / "timeline.png", f"{name}: timeline", job.limits))] \
        if job_plan.transit_count else []
    return timeline + [
        (plot_top_view, (job_plan, job, d / "top_view.png", f"{name}: top view")),
        (plot_joint_angles, (plan, d / "joint_angles.png", f"{name}: arm joint angles", job.model)),
        (plot_joint_torques, (plan, d / "joint_torques.png", f"{name}: arm joint torques", job.model)),
        (plot_wheels, (plan, d / "wheels.png", f"{name}: wheel torques and speeds")),
        (plot_normal_loads, (plan, d / "normal_loads.png", job.limits.min_normal_load, f"{name}: wheel normal loads")),
        (plot_seam_error, (job_plan, d / "seam_error.png", f"{name}: torch tip error")),
    ]


def plan_plots(job_plan: PhasedPlan, job, directory: Path, label: str) -> list[Path]:
    """All standard plots of a plan by phase into ``directory`` (:func:`plot_tasks`), here, in turn."""
    return [fn(*args) for fn, args in plot_tasks(job_plan, job, directory, label)]

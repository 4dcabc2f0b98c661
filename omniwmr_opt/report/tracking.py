"""The closed loop's figure, ``tracking.png``, and a simulation's files with it: what
:func:`..simulation.write_simulation` writes (``tracking.csv``, ``simulation.json``) and the figure."""

from __future__ import annotations

from pathlib import Path

from ..plan import coordinates
from ..problem import Problem
from ..simulation import SimulationResult, tracking, write_simulation
from ..simulation.outputs import Tracking
from ..simulation.run import linear_coordinates
from .figures import plt, save_figure


def write_closed_loop(problem: Problem, result: SimulationResult, directory: str | Path,
                      plan_path: str | None = None) -> dict:
    """``tracking.csv``, ``simulation.json`` and ``tracking.png`` of one run in ``directory``; returns the
    summary (``simulation.json``'s content)."""
    tr = tracking(problem, result)
    summary = write_simulation(problem, result, directory, plan_path, tr=tr)
    tracking_plot(problem, result, tr, Path(directory) / "tracking.png")
    return summary


def tracking_plot(problem: Problem, result: SimulationResult, tr: Tracking, path: Path) -> Path:
    """The run's tip against the seam and against the plan's tip (mm), and each coordinate's tracking error
    q_cmd − q (mm for the platform's x, y and a prismatic joint, mrad for the angles) over time (s)."""
    fig, ax = plt.subplots(3, 1, figsize=(9, 8.5), sharex=True)
    t = result.t
    ax[0].plot(t, tr.actual.distance * 1e3, label="simulated tip")
    ax[0].plot(t, tr.plan.distance * 1e3, "--", label="plan's tip")
    ax[0].set_ylabel("distance from seam [mm]")
    ax[0].legend(loc="upper right")
    ax[1].plot(t, tr.actual.across * 1e3, label="across (in plane)")
    ax[1].plot(t, tr.actual.height * 1e3, label="height")
    ax[1].plot(t, tr.actual.along * 1e3, label="along the seam vs schedule")
    ax[1].plot(t, tr.tracking_error * 1e3, ":", label="|tip − plan's tip|")
    ax[1].set_ylabel("tip deviation [mm]")
    ax[1].legend(loc="upper right", fontsize=8)
    err = result.q_ref - result.q
    linear = linear_coordinates(problem.model)  # a prismatic joint's error is a length, as the platform's x, y
    for j, name in enumerate(coordinates(result.n_joints)):
        ax[2].plot(t, err[:, j] * 1e3, label=f"{name} [{'mm' if linear[j] else 'mrad'}]", lw=0.8)
    ax[2].set_ylabel("tracking error q_cmd − q [mm, mrad]")
    ax[2].set_xlabel("time [s]")
    ax[2].legend(loc="upper right", ncol=4, fontsize=7)
    title = f"{problem.name}: {result.controller}"
    if result.diverged:
        title += f" (DIVERGED: {result.divergence})"
    ax[0].set_title(title, fontsize=9)
    for a in ax:
        a.grid(alpha=0.3)
    return save_figure(fig, path, dpi=110)


__all__ = ["tracking_plot", "write_closed_loop"]

"""What the controllers track: the plan's motion on the control grid, and the checks that a plan file
belongs to the problem it is simulated with.

Between the plan's samples the reference is the quintic Hermite interpolant through each pair of
samples' q, q̇, q̈: C² and exact at the samples, so the reference tip passes through the plan's tip at
every sample, and a cubic (the baseline's splines) is reproduced exactly.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..dynamics import tool_poses
from ..errors import ProblemError
from ..paths.seam import seam_distance
from ..plan import PLANAR_WRENCH, TEXT_COLUMNS, Plan, arm_torques, plan_columns, plan_from_csv, read_table, table_joints
from ..problem import Problem
from ..trajectory import motion_from_columns, table_motion_columns

# quintic Hermite basis on s in [0, 1], coefficients of s^0..s^5: value/slope/curvature at s = 0, then at 1
_BASIS = np.array([
    [1, 0, 0, -10, 15, -6],
    [0, 1, 0, -6, 8, -3],
    [0, 0, 0.5, -1.5, 1.5, -0.5],
    [0, 0, 0, 10, -15, 6],
    [0, 0, 0, -4, 7, -3],
    [0, 0, 0, 0.5, -1, 0.5],
])


def quintic_hermite(t_knots, q, qd, qdd, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Position, rate and acceleration (len(t), k) of the piecewise quintic through samples (N, k) at
    ``t_knots`` (N,) with the given first and second derivatives; t is clipped to the knots' span."""
    t_knots = np.asarray(t_knots, float)
    t = np.clip(np.asarray(t, float), t_knots[0], t_knots[-1])
    k = np.clip(np.searchsorted(t_knots, t, side="right") - 1, 0, len(t_knots) - 2)
    h = (t_knots[k + 1] - t_knots[k])[:, None]
    s = (t - t_knots[k])[:, None] / h
    powers = s ** np.arange(6)
    d1 = np.arange(6) * np.concatenate([np.zeros_like(s), s ** np.arange(5)], axis=1)
    d2 = np.arange(6) * (np.arange(6) - 1) * np.concatenate([np.zeros_like(s), np.zeros_like(s), s ** np.arange(4)], axis=1)
    ends = [q[k], qd[k] * h, qdd[k] * h**2, q[k + 1], qd[k + 1] * h, qdd[k + 1] * h**2]
    out = []
    for basis_powers, scale in ((powers, 1.0), (d1, h), (d2, h**2)):
        w = basis_powers @ _BASIS.T  # (n, 6) weights of the six end values
        out.append(sum(w[:, i:i + 1] * ends[i] for i in range(6)) / scale)
    return out[0], out[1], out[2]


@dataclass(frozen=True, eq=False)
class PlanInput:
    """A plan as the simulator reads it: the motion, and its torques where the file has them."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    mount_offset: np.ndarray
    tau_arm: np.ndarray | None  # (N, n) N·m, the plan's coupled inverse dynamics; None if not in the file
    planar_wrench: np.ndarray | None  # (N, 3) platform frame
    source: str = "plan"

    @classmethod
    def of(cls, plan: Plan, source: str = "plan") -> PlanInput:
        return cls(plan.t, plan.q, plan.qd, plan.qdd, np.asarray(plan.mount_offset, float), plan.tau_arm,
                   plan.planar_wrench, source)

    @property
    def has_torques(self) -> bool:
        return self.tau_arm is not None and self.planar_wrench is not None

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])


def read_plan_input(path: str | Path, problem: Problem) -> PlanInput:
    """A plan table, or a trajectory CSV with only the motion columns (then without torques, and the arm at
    the problem's mount offset unless the file has ``mount_x, mount_y``). Its joints must be the problem's
    arm's."""
    cols = read_table(path, text_columns=TEXT_COLUMNS, finite_columns=table_motion_columns)
    n, arm = table_joints(cols), problem.model.arm
    if n != arm.n_joints:
        raise ProblemError(f"{path}: the plan has {n} arm joints (q1..q{n}), the problem's arm "
                           f"{problem.model.name} has {arm.n_joints}")
    if all(c in cols for c in plan_columns(n)):
        return PlanInput.of(plan_from_csv(path), str(path))
    motion = motion_from_columns(cols, source=path)
    torque_columns = arm_torques(n)
    mount = (np.array([cols["mount_x"][0], cols["mount_y"][0]]) if "mount_x" in cols and "mount_y" in cols
             else np.asarray(problem.mount_offset, float))
    torques = all(c in cols for c in torque_columns + PLANAR_WRENCH)
    return PlanInput(motion.t, motion.q, motion.qd, motion.qdd, mount,
                     np.column_stack([cols[c] for c in torque_columns]) if torques else None,
                     np.column_stack([cols[c] for c in PLANAR_WRENCH]) if torques else None, str(path))


def check_plan(plan: PlanInput, problem: Problem, seam_tol: float, duration_rel: float) -> None:
    """Raise :class:`ProblemError` (one line) if the plan is not a plan of ``problem``: another duration,
    another fixed mount offset, or its torch tip off the problem's seam by more than ``seam_tol`` (m)."""
    where = f"{plan.source}: not a plan of problem {problem.name}"
    n = problem.model.arm.n_joints
    if plan.q.shape[1] != 3 + n:
        raise ProblemError(f"{where}: it has {plan.q.shape[1] - 3} arm joints, the problem's arm {n}")
    if abs(plan.t[0]) > 1e-9 or abs(plan.duration - problem.duration) > duration_rel * problem.duration:
        raise ProblemError(f"{where}: it runs {plan.t[0]:.3f}..{plan.t[-1]:.3f} s, the problem's weld "
                           f"0..{problem.duration:.3f} s")
    if not problem.mount_free and np.max(np.abs(plan.mount_offset - problem.mount_offset)) > 1e-6:
        raise ProblemError(f"{where}: its arm mount {np.round(plan.mount_offset, 4).tolist()} m is not the problem's "
                           f"{np.round(problem.mount_offset, 4).tolist()} m")
    tip, _ = tool_poses(problem.model, plan.q, plan.mount_offset)
    dist = seam_distance(tip, problem.seam)
    off = np.flatnonzero(dist > seam_tol)
    if off.size:
        first, worst = int(off[0]), int(np.argmax(dist))
        raise ProblemError(f"{where}: its torch tip is {dist[first] * 1e3:.1f} mm from the seam at t = {plan.t[first]:.3f} s "
                           f"(up to {dist[worst] * 1e3:.1f} mm at t = {plan.t[worst]:.3f} s; allowed {seam_tol * 1e3:g} mm)")

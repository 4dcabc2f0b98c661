"""Do an arm's IK branches make separate optima? (docs/decisions/0026-urdf-arm-placement.md)

For a problem without a platform path, its best automatic placement (the multi-start screen's first
start, or the one named by ``--start``): every distinct IK branch at the first knot (LM from many cold
seeds, solutions clustered in joint space with the free torch roll left out), each continued along the
knots from that posture (warm-started LM, one knot after the other), splined as the baseline does, and the
optimizer solved from each such start. Prints one line per branch: its first-knot posture, the start's
static and dynamic joint peaks, IPOPT's status, objective and the optimized joint peak.

    PYTHONPATH=. OMNIWMR_OPT_COMPILE=off python benchmarks/urdf_branches.py problems/ur5_placed.yaml
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

import numpy as np
from scipy.interpolate import CubicSpline

from omniwmr_opt.dynamics.kinematics import world_to_mount, world_to_mount_directions
from omniwmr_opt.dynamics.numerical_ik import ik_seeds, refine_torch_ik, task_pose, torch_ik
from omniwmr_opt.planners.baseline import knot_times, output_grid, seam_targets
from omniwmr_opt.planners.evaluation import evaluate_motion
from omniwmr_opt.planners.multistart import solve_start
from omniwmr_opt.planners.optimizer import build_nlp
from omniwmr_opt.planners.starts import Start, candidate_starts
from omniwmr_opt.problem import load_problem

SEEDS = 256  # cold seeds at the first knot: enough to hit every branch of a 6- or 7-axis arm many times
DISTINCT = 0.3  # rad: postures farther apart than this (wrapped, roll left out) are different branches


def branches(model, pose, mount, tip, axis) -> np.ndarray:
    """Distinct IK postures (B, n) of one torch target, the nearest the default reference first."""
    tip_m = world_to_mount(model, pose[None], mount, tip[None])
    axis_m = world_to_mount_directions(pose[None], axis[None])
    seeds = ik_seeds(model, torch_ik(model, tip_m, axis_m).q[0], SEEDS)
    sol = refine_torch_ik(model, np.repeat(tip_m, SEEDS, 0), np.repeat(axis_m, SEEDS, 0), seeds, null_gain=0.0)
    good = sol.q[(sol.tip_error < 1e-9) & (sol.axis_error < 1e-9)]
    wrapped = np.angle(np.exp(1j * good[:, :-1]))  # the last joint carries the free roll
    found: list[int] = []
    for i in range(len(good)):
        if all(np.linalg.norm(np.angle(np.exp(1j * (wrapped[i] - wrapped[j])))) > DISTINCT for j in found):
            found.append(i)
    return good[found]


def continued(problem, pose, mount, tip, axis, q0) -> np.ndarray | None:
    """Knot postures (K, n) from ``q0`` at the first knot, each from the one before; None where it loses it."""
    model = problem.model
    tip_m = world_to_mount(model, pose, mount, tip)
    axis_m = world_to_mount_directions(pose, axis)
    q = [q0]
    for k in range(1, len(tip)):
        sol = refine_torch_ik(model, tip_m[k:k + 1], axis_m[k:k + 1], q[-1][None], null_gain=0.0)
        if sol.tip_error[0] > 1e-9 or sol.axis_error[0] > 1e-9:
            return None
        q.append(sol.q[0])
    q = np.array(q)
    return q if np.all(task_pose(model, q)[2] >= problem.limits.reach_margin) else None


def branch_plan(problem, q_knots):
    """The baseline's plan (clamped cubic splines through the knot postures) on the problem's platform path."""
    knots = knot_times(problem)
    spline = CubicSpline(knots, q_knots, axis=0, bc_type="clamped")
    t = output_grid(knots)
    pose, pose_d, pose_dd = problem.platform.pose(t)
    return evaluate_motion(problem, t, np.column_stack([pose, spline(t)]), np.column_stack([pose_d, spline(t, 1)]),
                           np.column_stack([pose_dd, spline(t, 2)]), problem.mount_offset,
                           extras={"is_knot": np.isin(t, knots) * 1.0})


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("problem")
    parser.add_argument("--start", default=None, help="the placement to branch (default: the screen's best)")
    parser.add_argument("--max-branches", type=int, default=8, help="solve at most this many (first found first)")
    args = parser.parse_args()
    problem = load_problem(args.problem)
    starts = [s for s in candidate_starts(problem, None) if s.feasible]
    base = next(s for s in starts if s.name == args.start) if args.start else starts[0]
    placed = replace(problem, platform=base.placement.motion, mount_offset=base.mount_offset)
    knots = knot_times(placed)
    tip, axis, _ = seam_targets(placed, knots)
    pose, _, _ = placed.platform.pose(knots)
    found = branches(placed.model, pose[0], base.mount_offset, tip[0], axis[0])
    print(f"{args.problem}: placement {base.name} (static peak {base.static_peak:.4f}); {len(found)} distinct IK "
          f"postures at the first knot")
    nlp = build_nlp(problem)
    lim = problem.limits
    for b, q0 in enumerate(found[:args.max_branches]):
        q_knots = continued(placed, pose, base.mount_offset, tip, axis, q0)
        label = f"branch {b}: q0 = {np.round(np.angle(np.exp(1j * q0)), 2).tolist()}"
        if q_knots is None:
            print(f"{label}: lost along the seam (reach margin or IK)")
            continue
        plan = branch_plan(placed, q_knots)
        peak = float(np.max(np.abs(plan.tau_arm) / lim.joint_torque))
        t0 = time.perf_counter()
        sol, row = solve_start(nlp, Start(f"{base.name} branch {b}", base.mount_offset, np.nan, plan), progress=False)
        print(f"{label}: start joint peak {peak:.4f}; {row['status']}, objective {row['objective']:.5f}, "
              f"optimized joint peak {row['peak_joint']:.4f} ({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()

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

from omniwmr_opt.dynamics.kinematics import wrapped_angle
from omniwmr_opt.planners.baseline import knot_plan, knot_times, seam_targets
from omniwmr_opt.planners.branches import continued_postures, ik_branches
from omniwmr_opt.planners.multistart import solve_start
from omniwmr_opt.planners.optimizer import build_nlp
from omniwmr_opt.planners.starts import Start, candidate_starts
from omniwmr_opt.problem import load_problem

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
    found = ik_branches(placed, pose[0], base.mount_offset, tip[0], axis[0])
    print(f"{args.problem}: placement {base.name} (static peak {base.static_peak:.4f}); {len(found)} distinct IK "
          f"postures at the first knot")
    nlp = build_nlp(problem)
    lim = problem.limits
    for b, q0 in enumerate(found[:args.max_branches]):
        q_knots = continued_postures(placed, pose, base.mount_offset, tip, axis, q0)
        label = f"branch {b}: q0 = {np.round(wrapped_angle(q0), 2).tolist()}"
        if q_knots is None:
            print(f"{label}: lost along the seam (reach margin or IK)")
            continue
        plan = knot_plan(placed, knots, q_knots)
        peak = float(np.max(np.abs(plan.tau_arm) / lim.joint_torque))
        t0 = time.perf_counter()
        sol, row = solve_start(nlp, Start(f"{base.name} branch {b}", base.mount_offset, np.nan, plan), progress=False)
        print(f"{label}: start joint peak {peak:.4f}; {row['status']}, objective {row['objective']:.5f}, "
              f"optimized joint peak {row['peak_joint']:.4f} ({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()

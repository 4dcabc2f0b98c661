"""Closed-loop simulation: timing of a 50 s plan at 1 kHz, and the path-accuracy table of issue 26.

    .venv/bin/python benchmarks/simulate.py                      # timing: the committed case 2 plans
    .venv/bin/python benchmarks/simulate.py --speeds 1 4.06      # + the table at these speed factors
    .venv/bin/python benchmarks/simulate.py --no-timing --disturbances   # what each disturbance costs (s = 1)

Timing: each controller on the committed optimized case 2 plan (50 s, control at 1 kHz, MuJoCo RK4 at
0.25 ms), wall time of the loop and of the whole call (reference, gains, model building included).
Table: every controller, and the feedforward controller fed the plan's torques without their coupling
part (the row "feedforward − coupling": its difference from "feedforward" is what the coupling alone
costs). At speed factor s = 1 the committed plans; at any other s both planners run first on the
problem compressed s times in time (:meth:`Problem.scaled_in_time`, as ``study speed`` does), cold.
Nothing is written.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from omniwmr_opt.plan import plan_from_csv
from omniwmr_opt.problem import load_problem
from omniwmr_opt.simulation import CONTROLLERS, load_settings, simulate_plan, simulation_summary, tracking

ROOT = Path(__file__).resolve().parents[1]
PROBLEM = ROOT / "problems" / "case2_zigzag_offset.yaml"
RESULTS = ROOT / "results" / "case2_zigzag_offset"


def timing() -> None:
    problem = load_problem(PROBLEM)
    plan = plan_from_csv(RESULTS / "optimized" / "plan.csv")
    for name in CONTROLLERS:
        start = time.perf_counter()
        result = simulate_plan(problem, plan, name)
        total = time.perf_counter() - start
        print(f"{plan.duration:.1f} s plan at {result.settings.control_rate:g} Hz, {name}: {len(result.t)} ticks, "
              f"loop {result.wall_time_s:.2f} s, whole call {total:.2f} s")


def plans_at(speed: float):
    if speed == 1.0:
        return load_problem(PROBLEM), {p: plan_from_csv(RESULTS / p / "plan.csv") for p in ("baseline", "optimized")}
    from omniwmr_opt.solve import plan_problem

    problem = load_problem(PROBLEM).scaled_in_time(speed)
    return problem, {name: res.plan for name, res in plan_problem(problem, "both", progress=False).items()}


def without_coupling(problem, plan):
    """The plan with the coupling part of its torques taken out (:func:`torque_decomposition`: C_r1 + R_r q̈_p
    on the arm, M_p1 q̈_p + C_p1 + R_p q̈_r on the platform): fed forward, what the coupling alone is worth."""
    import dataclasses

    from omniwmr_opt.dynamics import torque_decomposition
    from omniwmr_opt.simulation import PlanInput

    coupling = torque_decomposition(problem.model, plan.q, plan.qd, plan.qdd, plan.mount_offset)["coupling"]
    return dataclasses.replace(PlanInput.of(plan, "plan without coupling"), tau_arm=plan.tau_arm - coupling[:, 3:],
                               planar_wrench=plan.planar_wrench - coupling[:, :3])


def table(speeds) -> None:
    print("| s | mean welding speed [mm/s] | plan | controller | path accuracy max [mm] | rms [mm] | plan's own max [mm] | "
          "tip − plan's tip max [mm] | along-seam lag vs plan max [mm] | saturated ticks | completed |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for speed in speeds:
        problem, plans = plans_at(speed)
        v = problem.seam.length / problem.duration * 1e3
        for planner, plan in plans.items():
            if plan is None:
                print(f"| {speed:g} | {v:.1f} | {planner} | - | no plan | | | | | | |")
                continue
            runs = [(name, plan) for name in CONTROLLERS]
            runs.insert(2, ("feedforward − coupling", without_coupling(problem, plan)))
            for name, executed in runs:
                r = simulate_plan(problem, executed, name.split()[0])
                s = simulation_summary(problem, r, tracking(problem, r))
                print(f"| {speed:g} | {v:.1f} | {planner} | {name} | {s['path_accuracy_max_m'] * 1e3:.4f} | "
                      f"{s['path_accuracy_rms_m'] * 1e3:.4f} | {s['plan_path_accuracy_max_m'] * 1e3:.4f} | "
                      f"{s['tip_tracking_error_m']['max'] * 1e3:.4f} | {s['along_seam_lag_m']['max'] * 1e3:.4f} | "
                      f"{sum(s['saturated_ticks'].values())} | {'yes' if s['completed'] else s['divergence']} |",
                      flush=True)


DISTURBANCES = ({}, {"torch_mass_error": 0.2}, {"torch_mass_error": -0.2}, {"control_delay_ticks": 3},
                {"encoder_noise_rad": 1e-4})


def disturbances() -> None:
    """Each disturbance of ``defaults.yaml`` alone, on both committed case 2 plans, every controller."""
    problem, plans = plans_at(1.0)
    print("| plan | disturbance | controller | path accuracy max [mm] | rms [mm] | tip − plan's tip max [mm] | completed |")
    print("|---|---|---|---|---|---|---|")
    for planner, plan in plans.items():
        for switch in DISTURBANCES:
            settings = load_settings().replace(disturbances=switch)
            label = ", ".join(f"{k} {v:g}" for k, v in switch.items()) or "none"
            for name in CONTROLLERS:
                r = simulate_plan(problem, plan, name, settings)
                s = simulation_summary(problem, r, tracking(problem, r))
                print(f"| {planner} | {label} | {name} | {s['path_accuracy_max_m'] * 1e3:.4f} | "
                      f"{s['path_accuracy_rms_m'] * 1e3:.4f} | {s['tip_tracking_error_m']['max'] * 1e3:.4f} | "
                      f"{'yes' if s['completed'] else s['divergence']} |", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--speeds", type=float, nargs="*", help="also print the path-accuracy table at these factors")
    parser.add_argument("--no-timing", action="store_true")
    parser.add_argument("--disturbances", action="store_true", help="also print what each disturbance costs")
    args = parser.parse_args()
    if not args.no_timing:
        timing()
    if args.speeds:
        table(args.speeds)
    if args.disturbances:
        disturbances()


if __name__ == "__main__":
    main()

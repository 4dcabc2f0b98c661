"""Optimizer cost against the number of collocation intervals, and the effect of code generation,
measured in one run on ``case2_zigzag_offset``.

    python benchmarks/solve.py [--nodes 50 100 200 400]

Prints build time, solve time and iterations for each N, the ratio t(400)/t(100) (target <= 5: the KKT
system is banded, so the cost should grow about linearly) and, at N = 100, the solve with the dynamics
JIT-compiled to C against the expanded-SX default.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from omniwmr_opt.planners import baseline_plan
from omniwmr_opt.planners.optimizer import build_nlp, initial_guess, solve_nlp
from omniwmr_opt.problem import load_problem

PROBLEM = Path(__file__).resolve().parents[1] / "problems" / "case2_zigzag_offset.yaml"


def run(problem, base, nodes: int, jit: bool = False):
    start = time.perf_counter()
    nlp = build_nlp(problem, n_intervals=nodes, jit=jit)
    built = time.perf_counter() - start
    sol = solve_nlp(nlp, initial_guess(nlp, base), progress=False)
    return built, sol


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--nodes", type=int, nargs="+", default=[50, 100, 200, 400])
    args = ap.parse_args()
    problem = load_problem(PROBLEM)
    base = baseline_plan(problem)
    print(f"problem: {problem.name}; transcription {problem.solver.transcription}")
    print(f"{'N':>5s} {'build [s]':>10s} {'solve [s]':>10s} {'iterations':>11s} {'s/iteration':>12s} "
          f"{'objective':>10s}  status")
    times = {}
    for n in args.nodes:
        built, sol = run(problem, base, n)
        times[n] = sol.solve_time
        print(f"{n:5d} {built:10.2f} {sol.solve_time:10.2f} {sol.iterations:11d} "
              f"{sol.solve_time / max(sol.iterations, 1):12.4f} {sol.objective:10.5f}  {sol.status}")
    if 100 in times and 400 in times:
        print(f"t(400)/t(100) = {times[400] / times[100]:.2f} (target <= 5)")
    built, sol = run(problem, base, 100, jit=True)
    ref = times.get(100)
    if ref is None:
        _, ref_sol = run(problem, base, 100)
        ref = ref_sol.solve_time
    print(f"code generation (dynamics JIT-compiled, N = 100): build {built:.1f} s, solve {sol.solve_time:.2f} s, "
          f"{sol.iterations} iterations; speed-up of the solve vs expanded SX: {ref / sol.solve_time:.2f}x")


if __name__ == "__main__":
    main()

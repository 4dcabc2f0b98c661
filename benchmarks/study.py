"""A 21-point 1-D mount sweep against 21 independent cold solves, measured in one run.

    python benchmarks/study.py [--workers 2]

The sweep (``omniwmr-opt study mount`` on ``case2_zigzag_offset``, x from -0.2 to 0.2 m) reuses one NLP
per worker and warm-starts each point from its neighbour, on a local process pool. The reference is
one cold solve (build the NLP, start from the baseline) at the middle offset, times 21. Target: the
sweep takes at most a third of that.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from omniwmr_opt.planners import baseline_plan
from omniwmr_opt.planners.optimizer import build_nlp, initial_guess, solve_nlp
from omniwmr_opt.problem import load_problem
from omniwmr_opt.studies.design import mount_study, run_study

PROBLEM = Path(__file__).resolve().parents[1] / "problems" / "case2_zigzag_offset.yaml"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--points", type=int, default=21)
    args = ap.parse_args()

    start = time.perf_counter()
    problem = load_problem(PROBLEM)
    base = baseline_plan(problem)
    nlp = build_nlp(problem, base)
    sol = solve_nlp(nlp, initial_guess(nlp, base, (0.0, 0.0)), mount_offset=(0.0, 0.0), progress=False)
    cold = time.perf_counter() - start
    print(f"one cold solve (load, baseline, build NLP, solve from the baseline): {cold:.1f} s, "
          f"{sol.iterations} iterations, {sol.status}")

    with tempfile.TemporaryDirectory() as tmp:
        study = mount_study(PROBLEM, x=(-0.2, 0.2, args.points), out=Path(tmp))
        start = time.perf_counter()
        table = run_study(study, workers=args.workers, progress=False)
        sweep = time.perf_counter() - start
    grid = [r for r in table.rows if r["label"] == "grid"]
    iters = [r["iterations"] for r in grid]
    ok = sum(r["success"] for r in grid)
    print(f"{args.points}-point sweep on {args.workers} workers (incl. the free-mount optimum): {sweep:.1f} s; "
          f"{ok}/{len(grid)} solved; iterations per point: mean {sum(iters) / len(iters):.0f}, max {max(iters)}")
    print(f"sweep / ({args.points} x cold solve) = {sweep / (args.points * cold):.3f} (target <= 0.333)")


if __name__ == "__main__":
    main()

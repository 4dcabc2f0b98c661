"""Design-study costs, measured in one run (case2_zigzag_offset, local process pool).

    python benchmarks/study.py [--workers 2] [--part basins|sweep|both]

``basins`` (default): the 2-D mount study of ``results/README.md`` (x -0.22..0.22 m in 12 steps, y
-0.12..0.12 m in 3: 36 points) twice in one run, basin-aware (``--starts auto``: chains begin at the
best-screened basin, then basin propagation until no neighbour improves a point) and single-basin
(``--starts single``: the given path, no propagation); prints both wall times, the ratio (target: at
most 1.5) and how many points the basin-aware study found lower.

``sweep``: a 21-point 1-D sweep (x from -0.2 to 0.2 m) against 21 independent cold solves; the sweep
reuses one NLP per worker and warm-starts each point from its neighbour (target: at most a third).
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


def timed_study(starts: str, x, y, workers: int):
    with tempfile.TemporaryDirectory() as tmp:
        study = mount_study(PROBLEM, x=x, y=y, out=Path(tmp), starts=starts)
        start = time.perf_counter()
        table = run_study(study, workers=workers, progress=False)
        return time.perf_counter() - start, table


def grid_rows(table):
    return {(round(r["mount_x"], 6), round(r["mount_y"], 6)): r for r in table.rows if r["label"] == "grid"}


def basins(workers: int) -> None:
    x, y = (-0.22, 0.22, 12), (-0.12, 0.12, 3)
    t_single, single = timed_study("single", x, y, workers)
    t_auto, auto = timed_study("auto", x, y, workers)
    rs, ra = grid_rows(single), grid_rows(auto)
    lower = sum(1 for k in ra if ra[k]["success"] and (not rs[k]["success"]
                                                       or ra[k]["peak_joint_norm"] < rs[k]["peak_joint_norm"] - 1e-4))
    changed = sum(1 for r in ra.values() if r.get("propagated"))
    best = lambda rows: min(r["peak_joint_norm"] for r in rows.values() if r["success"])  # noqa: E731
    print(f"36-point 2-D study, single-basin: {t_single:.1f} s; best joint peak {best(rs):.4f}")
    print(f"36-point 2-D study, basins explored + propagation: {t_auto:.1f} s; best joint peak {best(ra):.4f}; "
          f"{changed} points changed by propagation; {lower} points lower than single-basin")
    print(f"basin-aware / single-basin = {t_auto / t_single:.3f} (target <= 1.5)")


def sweep(workers: int, points: int = 21) -> None:
    start = time.perf_counter()
    problem = load_problem(PROBLEM)
    base = baseline_plan(problem)
    nlp = build_nlp(problem)
    sol = solve_nlp(nlp, initial_guess(nlp, base, (0.0, 0.0)), mount_offset=(0.0, 0.0), progress=False)
    cold = time.perf_counter() - start
    print(f"one cold solve (load, baseline, build NLP, solve from the baseline): {cold:.1f} s, "
          f"{sol.iterations} iterations, {sol.status}")
    t, table = timed_study("auto", (-0.2, 0.2, points), None, workers)
    grid = [r for r in table.rows if r["label"] == "grid"]
    iters = [r["iterations"] for r in grid]
    ok = sum(r["success"] for r in grid)
    print(f"{points}-point sweep on {workers} workers (incl. propagation and the free-mount optimum): {t:.1f} s; "
          f"{ok}/{len(grid)} solved; iterations per point: mean {sum(iters) / len(iters):.0f}, max {max(iters)}")
    print(f"sweep / ({points} x cold solve) = {t / (points * cold):.3f} (target <= 0.333)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--part", choices=("basins", "sweep", "both"), default="basins")
    args = ap.parse_args()
    if args.part in ("basins", "both"):
        basins(args.workers)
    if args.part in ("sweep", "both"):
        sweep(args.workers)


if __name__ == "__main__":
    main()

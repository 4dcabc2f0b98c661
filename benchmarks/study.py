"""Design-study costs, measured in one run (case2_zigzag_offset, local process pool).

    python benchmarks/study.py [--workers 2] [--part basins|sweep|both|regenerate] [--repeat 2] [--no-record]

``basins`` (default): the 2-D mount study of ``results/README.md`` (x -0.22..0.22 m in 12 steps, y
-0.12..0.12 m in 3: 36 points) twice in one run, basin-aware (``--starts auto``: chains begin at the
best-screened basin, then basin propagation until no neighbour improves a point) and single-basin
(``--starts single``: the given path, no propagation), ``--repeat`` times each, alternating, the
fastest of each kept; prints both wall times, the ratio (target: at most 1.5) and how many points the
basin-aware study found lower.

``sweep``: a 21-point 1-D sweep (x from -0.2 to 0.2 m) against 21 independent cold solves; the sweep
reuses one NLP per worker and warm-starts each point from its neighbour (target: at most a third).
With ``--against REV`` the same sweep also runs on git revision REV (a temporary worktree) in the same
run, and the wall-time ratio REV / this checkout is printed with the largest difference in joint peak
over the 21 points (target against 0035a89: at least 2x faster, same points).

    python benchmarks/study.py --part sweep --against 0035a89

``regenerate`` (needs ``--against REV``): the committed mount study of case 2 as ``results/README.md``
regenerates it — the whole ``omniwmr-opt study mount`` command, a fresh process with an empty NLP cache
and its own output folder — on this checkout and on REV, alternating, ``--repeat`` rounds; prints each
side's fastest wall time and the CPU time of that run (all processes), the ratio REV / this checkout
(issue 25's target: at least 1.5 against 78e8bcb) and whether both sides' ``points.csv`` equal the
committed one in every column but the solve times.

    python benchmarks/study.py --part regenerate --against 78e8bcb

Every run writes its rows to ``benchmarks/results/`` (:mod:`record`), unless ``--no-record``.
"""

from __future__ import annotations

import argparse
import csv
import inspect
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from omniwmr_opt.planners import baseline_plan
from omniwmr_opt.planners.optimizer import build_nlp, initial_guess, solve_nlp
from omniwmr_opt.problem import load_problem
from omniwmr_opt.studies.design import mount_study, run_study

sys.path.insert(0, str(Path(__file__).resolve().parent))
from record import write_record  # noqa: E402
from revision import ROOT, current_name, emit, revision_name, run_worker, worktree  # noqa: E402

PROBLEM = ROOT / "problems" / "case2_zigzag_offset.yaml"


def cpu_seconds() -> float:
    """CPU time (user + system) of this process and of its finished children (the pool's workers), s."""
    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def timed_study(starts: str | None, x, y, workers: int, problem: Path = PROBLEM, with_cpu: bool = False):
    """Wall time and table of a mount study (``starts`` None: the revision's own default); with
    ``with_cpu``, also the CPU time it took in all processes (s), which other load on a shared machine
    disturbs far less than the wall time."""
    with tempfile.TemporaryDirectory() as tmp:
        extra = {"starts": starts} if starts and "starts" in inspect.signature(mount_study).parameters else {}
        study = mount_study(problem, x=x, y=y, out=Path(tmp), **extra)
        start, cpu = time.perf_counter(), cpu_seconds()
        table = run_study(study, workers=workers, progress=False)  # the pool's workers are joined on return
        wall = time.perf_counter() - start
        return (wall, cpu_seconds() - cpu, table) if with_cpu else (wall, table)


def grid_rows(table):
    return {(round(r["mount_x"], 6), round(r["mount_y"], 6)): r for r in table.rows if r["label"] == "grid"}


def basins(workers: int, repeat: int = 1) -> tuple[list[dict], list[str]]:
    """Both studies ``repeat`` times, alternating (single, auto, single, ...), the fastest run of each
    kept: the shared machine's speed drifts over minutes, and one study after the other would put the
    drift into the ratio (why: docs/decisions/0014-optimizer-speed-targets.md). Returns the rows and the
    printed summary lines."""
    x, y = (-0.22, 0.22, 12), (-0.12, 0.12, 3)
    runs = {"single": [], "auto": []}
    for _ in range(repeat):
        for starts in runs:
            runs[starts].append(timed_study(starts, x, y, workers, with_cpu=True))
    (t_single, cpu_single, single), (t_auto, cpu_auto, auto) = (
        (min(r[0] for r in runs[k]), min(r[1] for r in runs[k]), runs[k][0][2]) for k in ("single", "auto"))
    if repeat > 1:
        print("wall times of the runs [s]: " + "; ".join(f"{k} " + ", ".join(f"{r[0]:.1f}" for r in v)
                                                         for k, v in runs.items()))
    rs, ra = grid_rows(single), grid_rows(auto)
    lower = sum(1 for k in ra if ra[k]["success"] and (not rs[k]["success"]
                                                       or ra[k]["peak_joint_norm"] < rs[k]["peak_joint_norm"] - 1e-4))
    changed = sum(1 for r in ra.values() if r.get("propagated"))
    best = lambda rows: min(r["peak_joint_norm"] for r in rows.values() if r["success"])  # noqa: E731
    lines = [f"36-point 2-D study, single-basin: {t_single:.1f} s wall, {cpu_single:.1f} s CPU; best joint peak "
             f"{best(rs):.4f}",
             f"36-point 2-D study, basins explored + propagation: {t_auto:.1f} s wall, {cpu_auto:.1f} s CPU; best joint "
             f"peak {best(ra):.4f}; {changed} points changed by propagation; {lower} points lower than single-basin",
             f"basin-aware / single-basin = {t_auto / t_single:.3f} wall, {cpu_auto / cpu_single:.3f} CPU (target <= 1.5; "
             f"the CPU ratio is the one other load on the machine hardly moves)"]
    print("\n".join(lines))
    rows = [{"study": "single-basin", "wall_s": t_single, "cpu_s": cpu_single, "best_joint_peak": best(rs),
             "wall_runs_s": [r[0] for r in runs["single"]]},
            {"study": "basin-aware", "wall_s": t_auto, "cpu_s": cpu_auto, "best_joint_peak": best(ra),
             "changed_by_propagation": changed, "lower_than_single": lower, "wall_runs_s": [r[0] for r in runs["auto"]]}]
    return rows, lines


def sweep_measure(workers: int, problem_path: Path, points: int = 21) -> None:
    """Worker: one cold solve and the sweep, for whichever ``omniwmr_opt`` is imported."""
    start = time.perf_counter()
    problem = load_problem(problem_path)
    base = baseline_plan(problem)
    nlp = build_nlp(problem)
    sol = solve_nlp(nlp, initial_guess(nlp, base, (0.0, 0.0)), mount_offset=(0.0, 0.0), progress=False)
    cold = time.perf_counter() - start
    t, table = timed_study(None, (-0.2, 0.2, points), None, workers, problem_path)
    grid = sorted((r for r in table.rows if r["label"] == "grid"), key=lambda r: r["mount_x"])
    emit({"cold": cold, "cold_iterations": sol.iterations, "cold_status": sol.status, "sweep": t,
          "solved": sum(bool(r["success"]) for r in grid), "points": len(grid),
          "iterations": [int(r["iterations"]) for r in grid], "x": [r["mount_x"] for r in grid],
          "peak_joint": [r["peak_joint_norm"] for r in grid]})


def sweep_report(name: str, r: dict) -> str:
    it = r["iterations"]
    return (f"{name}: one cold solve (load, baseline, build, solve) {r['cold']:.1f} s, {r['cold_iterations']} iterations, "
          f"{r['cold_status']}; {r['points']}-point sweep (incl. propagation and the free-mount optimum) "
          f"{r['sweep']:.1f} s, {r['solved']}/{r['points']} solved, iterations per point mean {sum(it) / len(it):.0f}, "
            f"max {max(it)}; sweep / ({r['points']} x cold solve) = {r['sweep'] / (r['points'] * r['cold']):.3f}")


def sweep_row(name: str, r: dict) -> dict:
    it = r["iterations"]
    return {"checkout": name, "cold_s": r["cold"], "cold_iterations": r["cold_iterations"], "cold_status": r["cold_status"],
            "sweep_s": r["sweep"], "solved": r["solved"], "points": r["points"],
            "iterations_mean": sum(it) / len(it), "iterations_max": max(it),
            "sweep_per_cold": r["sweep"] / (r["points"] * r["cold"])}


def sweep(workers: int, against: str | None) -> tuple[list[dict], list[str]]:
    """The sweep here (and on ``against``); returns the rows and the printed summary lines."""
    here = run_worker(Path(__file__), ["--part", "sweep", "--workers", str(workers)], ROOT)[0]
    name = f"this checkout ({current_name()})"
    lines, rows = [sweep_report(name, here)], [sweep_row(name, here)]
    print(lines[-1])
    if not against:
        return rows, lines
    with worktree(against) as tree:
        there = run_worker(Path(__file__), ["--part", "sweep", "--workers", str(workers), "--problem",
                                            str(tree / "problems" / PROBLEM.name)], tree)[0]
    rev = revision_name(against)
    lines.append(sweep_report(f"revision {rev}", there))
    rows.append(sweep_row(f"revision {rev}", there))
    print(lines[-1])
    diff = max(abs(a - b) for a, b in zip(here["peak_joint"], there["peak_joint"]))
    lower = sum(a < b - 1e-4 for a, b in zip(here["peak_joint"], there["peak_joint"]))
    higher = sum(a > b + 1e-4 for a, b in zip(here["peak_joint"], there["peak_joint"]))
    lines.append(f"sweep time {rev} / this checkout = {there['sweep'] / here['sweep']:.2f} (target >= 2); largest "
                 f"joint-peak difference over the points {diff:.4f} of the limit; {lower} point(s) lower here, {higher} "
                 f"higher (by more than 1e-4 of the limit)")
    print(lines[-1])
    return rows, lines


MOUNT_STUDY = ["study", "mount", "problems/case2_zigzag_offset.yaml", "--x", "-0.22:0.22:12", "--y", "-0.12:0.12:3",
               "--quiet"]  # results/README.md's command
COMMITTED_POINTS = ROOT / "results" / "case2_zigzag_offset" / "study_mount" / "points.csv"


def study_points(path: Path) -> list[dict]:
    """The rows of a study's ``points.csv`` without its solve times (which differ run to run)."""
    with open(path, newline="") as f:
        return [{k: v for k, v in row.items() if not k.endswith("time_s")} for row in csv.DictReader(f)]


def same_points(points: list[dict], committed: list[dict]) -> bool:
    """Every point equal to the committed one in the columns both have (an older revision may lack newer ones)."""
    if len(points) != len(committed):
        return False
    shared = set(committed[0]) & set(points[0]) if points else set()
    return all(all(p[k] == c[k] for k in shared) for p, c in zip(points, committed))


def regenerate_once(tree: Path) -> tuple[float, float, list[dict]]:
    """The mount study's command on the package in ``tree``: wall and CPU time (s, this process's children)
    and its points."""
    with tempfile.TemporaryDirectory() as tmp:
        env = {k: v for k, v in os.environ.items() if k != "OMNIWMR_OPT_COMPILE"}
        env.update(PYTHONPATH=str(tree), OMNIWMR_OPT_CACHE=str(Path(tmp) / "cache"))
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        start = time.perf_counter()
        subprocess.run([sys.executable, "-m", "omniwmr_opt.cli", *MOUNT_STUDY, "--out", str(Path(tmp) / "study")],
                       cwd=tree, env=env, check=True, stdout=subprocess.DEVNULL)
        wall = time.perf_counter() - start
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
        return wall, cpu, study_points(Path(tmp) / "study" / "points.csv")


def regenerate(against: str, repeat: int) -> tuple[list[dict], list[str]]:
    """The committed mount study regenerated here and on ``against``, alternating (see the module doc)."""
    committed = study_points(COMMITTED_POINTS)
    rev = revision_name(against)
    names = (f"this checkout ({current_name()})", f"revision {rev}")
    runs = {name: [] for name in names}
    with worktree(against) as tree:
        for _ in range(repeat):
            for name, where in zip(names, (ROOT, tree)):
                wall, cpu, points = regenerate_once(where)
                same = same_points(points, committed)
                runs[name].append({"wall": wall, "cpu": cpu, "same_points": same, "points": points})
                print(f"{name}: {wall:.1f} s wall, {cpu:.1f} s CPU, points as committed: {same}", flush=True)
    rows = []
    for name in names:
        best = min(runs[name], key=lambda r: r["wall"])
        rows.append({"side": name, "wall": best["wall"], "cpu": best["cpu"], "walls": [r["wall"] for r in runs[name]],
                     "same_points": all(r["same_points"] for r in runs[name])})
    here, there = rows
    mine, theirs = runs[names[0]][-1]["points"], runs[names[1]][-1]["points"]
    peak = max(abs(float(a["peak_joint_norm"]) - float(b["peak_joint_norm"])) for a, b in zip(mine, theirs))
    objective = max(abs(float(a["objective"]) / float(b["objective"]) - 1) for a, b in zip(mine, theirs))
    basins = sum(a["basin"] == b["basin"] for a, b in zip(mine, theirs))
    lines = [f"mount study regenerated: {there['side']} / {here['side']} = {there['wall'] / here['wall']:.2f} wall, "
             f"{there['cpu'] / here['cpu']:.2f} CPU (fastest of {repeat}; target >= 1.5 against 78e8bcb); points as "
             f"committed: here {here['same_points']}, {there['side']} {there['same_points']}",
             f"points here against {there['side']}: the same basin at {basins} of {len(mine)}, largest joint-peak "
             f"difference {peak:.2e} of the limit, largest objective difference {objective:.2e} relative"]
    print("\n".join(lines))
    return rows, lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--part", choices=("basins", "sweep", "both", "regenerate"), default="basins")
    ap.add_argument("--repeat", type=int, default=2,
                    help="basins: runs of each study, alternating; the fastest wall and CPU time of each are kept")
    ap.add_argument("--against", metavar="REV", help="git revision to run the sweep on beside this checkout")
    ap.add_argument("--no-record", action="store_true", help="do not write the run to benchmarks/results/")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--problem", type=Path, default=PROBLEM, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        sweep_measure(args.workers, args.problem)
        return
    sections, lines = [], []
    if args.part in ("basins", "both"):
        rows, more = basins(args.workers, args.repeat)
        sections.append({"title": f"36-point mount study, basin-aware against single-basin ({args.workers} workers)",
                         "rows": rows})
        lines += more
    if args.part in ("sweep", "both"):
        rows, more = sweep(args.workers, args.against)
        sections.append({"title": f"21-point sweep against 21 cold solves ({args.workers} workers)", "rows": rows})
        lines += more
    if args.part == "regenerate":
        if not args.against:
            ap.error("--part regenerate needs --against REV")
        rows, more = regenerate(args.against, args.repeat)
        sections.append({"title": "the committed case 2 mount study, the whole command, cold cache", "rows": rows})
        lines += more
    if not args.no_record:
        write_record("study", sections, lines)


if __name__ == "__main__":
    main()

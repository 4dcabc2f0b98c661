"""Basin propagation in a mount study: after the chains, every grid point is offered its best
neighbour's solution (moved to its mount) and, once no neighbour is left to offer, its mirror's turned
round; the worker re-solves it from there where that would improve it, and the point keeps the better.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..paths.keepout import keepout_clearance
from ..report.output import atomic_file
from .engine import (Seed, Study, StudyPoint, Task, load_arrays, point_files, store_row, store_solution, stored_row,
                     stored_solution, tried_seeds, worker_context)
from .points import shifted_start, solve_optimized

# a neighbour's solution must lower a point's objective by this share to be tried and to replace it:
# warm chains that stop at IPOPT's acceptable level differ by ~1e-4, noise for a design answer
PROPAGATION_GAIN = 1e-3
MAX_PROPAGATION_ROUNDS = 20  # a pass that has not settled by then is reported as such
INVARIANCE_TOLERANCE = 0.01  # mirrored mounts must agree within this share of the joint peak...
Q1_STOP_MARGIN_DEG = 0.5  # ...or the worse hold its base joint this close to a stop (deg)

BASIN_HEADING_DEG = 45.0  # mean platform headings further apart than this are different basins


def _same_basin(row: dict, own: dict, seed: Seed) -> bool:
    """Whether a point (its row and stored arrays) and a seed are in one basin: the same keep-out side
    and mean heading within ``BASIN_HEADING_DEG``."""
    turn = (row["heading_deg"] - seed.heading_deg + 180.0) % 360.0 - 180.0
    return abs(turn) < BASIN_HEADING_DEG and np.allclose(own["keepout"], seed.arrays["keepout"])


# a neighbour in another basin is tried only if its solution, shifted to the point, intrudes into the
# keep-out by at most this (m); why: docs/decisions/0010-propagation-seeds.md
MAX_REPAIR = 0.05


def _keepout_deficit(nlp, arrays: dict, point: StudyPoint) -> float:
    """How far (m) a neighbour's solution, shifted to ``point``'s mount, comes inside the keep-out."""
    seed = stored_solution(arrays, nlp)
    q = nlp.unpack(shifted_start(nlp, seed, point.mount), seed.transit_scales)["q"]
    problem = nlp.problem
    wp = problem.workpiece
    clearance = keepout_clearance(q[:3].T, problem.model.platform.footprint, wp.x, wp.y).min()
    return float(problem.limits.keepout_clearance - clearance)


SHIFT_FEASIBILITY = 1e-6  # largest constraint violation (scaled units) of a shifted solution taken as feasible


def _shift_improves(nlp, arrays: dict, point: StudyPoint, own: float) -> bool:
    """Whether a neighbour's solution, shifted to ``point``'s mount, is feasible there with an objective
    lower than ``own`` by ``PROPAGATION_GAIN`` (no solve: one evaluation of the NLP's functions)."""
    seed = stored_solution(arrays, nlp)
    x0 = shifted_start(nlp, seed, point.mount)
    w = nlp.problem.solver.weights
    weights = (w.joints, w.wheels) if point.weights is None else point.weights
    f, violation = nlp.assess(x0, arrays["keepout"], weights, point.mount, arrays.get("transit_scales", ()))
    return violation <= SHIFT_FEASIBILITY and f < own - PROPAGATION_GAIN * abs(own)


def seed_worth_solving(nlp, row: dict, own: dict | None, seed: Seed, point: StudyPoint) -> bool:
    """Whether a neighbour's solution, shifted to ``point``, would improve it: in the point's own basin,
    when the shifted solution is already feasible with a lower objective (else it only retraces the
    point's own descent); in another basin, when its shifted platform needs little repair (at most
    ``MAX_REPAIR`` into the keep-out). A point without a solution takes any seed."""
    if seed.mirror or own is None or not row.get("success"):
        return True
    if _same_basin(row, own, seed):
        return _shift_improves(nlp, seed.arrays, point, row["objective"])
    return _keepout_deficit(nlp, seed.arrays, point) <= MAX_REPAIR


def propagate_point(task: Task, store: Path) -> dict:
    """Re-solve the task's one point from each of its seeds; store the best if it beats the point's own
    solution (by ``PROPAGATION_GAIN``). The seeds tried are recorded beside the point (``.tried.json``),
    so a resumed study does not try them again; the point itself is rewritten only when it improves."""
    point = task.points[0]
    npz_path = point_files(store, point.index)[1]
    row = stored_row(store, point.index)
    problem, base, nlp = worker_context(task.problem_path)
    own_arrays = load_arrays(npz_path) if npz_path.exists() else None
    keep = [seed_worth_solving(nlp, row, own_arrays, s, point) for s in task.seeds]
    solved = tuple(s for s, k in zip(task.seeds, keep) if k)
    result, sol = (solve_optimized(problem, base, nlp, point, None, None, task.starts, solved)[:2] if solved
                   else (None, None))
    # recorded after the point itself, so a study killed in between tries the seed again
    tried = tried_seeds(store, point.index) + [[s.index, s.objective, 0.0, 0] for s, k in zip(task.seeds, keep) if not k]
    tried += [[s.index, s.objective, result["solve_time_s"], result["iterations"]] for s in solved]
    row = _store_improvement(store, point, row, result, sol, solved)
    atomic_file(store / f"{point.index:05d}.tried.json", lambda tmp: tmp.write_text(json.dumps(tried)))
    return row


def _store_improvement(store: Path, point: StudyPoint, row: dict, result, sol, seeds) -> dict:
    """Store a propagation solve if it improves the point; record a mirror attempt that did not."""
    json_path, npz_path = point_files(store, point.index)
    if sol is None:
        return row
    own = row.get("objective")
    improves = sol.success and result["violations"] == 0 and (
        not row.get("success") or own is None or sol.objective < own - PROPAGATION_GAIN * abs(own))
    if improves:
        store_solution(npz_path, sol)
        row = store_row(json_path, {**row, **result, "mount_x": float(sol.mount_offset[0]),
                                    "mount_y": float(sol.mount_offset[1]),
                                    "propagated": int(row.get("propagated") or 0) + 1,
                                    "objective_before_propagation": row.get("objective_before_propagation", own)})
    elif any(s.mirror for s in seeds):
        # the mirror basin, tried and worse: what it gave, for the study's invariance check
        row = store_row(json_path, {**row, "mirror_attempt": {
            "objective": result["objective"], "peak_joint_norm": result["peak_joint_norm"],
            "q1_stop_margin_deg": result["q1_stop_margin_deg"], "status": result["status"]}})
    return row


def grid_neighbours(study: Study) -> dict[int, list[int]]:
    """Each grid point's neighbours along x and y (indices of ``study.points``)."""
    xs, ys = study.grid
    cell = {(int(np.argmin(np.abs(xs - p.mount[0]))), int(np.argmin(np.abs(ys - p.mount[1])))): p.index
            for p in study.points}
    return {idx: [cell[(i + di, j + dj)] for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1)) if (i + di, j + dj) in cell]
            for (i, j), idx in cell.items()}


def propagate(study: Study, run, progress: bool = True) -> dict:
    """Basin propagation: offer every point its best neighbour with a lower objective (by
    ``PROPAGATION_GAIN``) whose solution it has not tried, in rounds until no neighbour improves any point;
    the worker re-solves the point from it where the shifted solution would improve it
    (:func:`seed_worth_solving`), and, once no neighbour is left to offer, from its mirror
    turned round where the mirrored pair disagrees. Each round reads its seeds from the store before it
    runs (so serial, pool and Dask runs agree); every seed tried is recorded, so a resumed study does not
    retry it."""
    store = study.out / "points" / "optimized"
    neighbours, mirrors = grid_neighbours(study), grid_mirrors(study)
    changed, attempts, rounds = set(), 0, 0
    for rounds in range(1, MAX_PROPAGATION_ROUNDS + 1):
        rows = {p.index: stored_row(store, p.index) for p in study.points}
        tasks = []
        for point in study.points:
            row = rows[point.index]
            own = row["objective"] if row.get("success") else np.inf
            tried = {(int(t[0]), float(t[1])) for t in tried_seeds(store, point.index)}
            lower = [j for j in neighbours[point.index] if rows[j].get("success")
                     and rows[j]["objective"] < own - PROPAGATION_GAIN * abs(own if np.isfinite(own) else 0.0)
                     and (j, rows[j]["objective"]) not in tried and point_files(store, j)[1].exists()]
            # the best one: the worker (which has the NLP) decides whether it is worth a solve; one seed per
            # point and round (why: docs/decisions/0010-propagation-seeds.md)
            seeds = [Seed(j, rows[j]["objective"], load_arrays(point_files(store, j)[1]), rows[j].get("basin"),
                          rows[j].get("heading_deg", 0.0))
                     for j in sorted(lower, key=lambda j: rows[j]["objective"])[:1]]
            m = mirrors.get(point.index)
            if not seeds and m is not None and _mirror_may_improve(row, rows[m], tried, m):
                seeds.append(Seed(m, rows[m]["objective"], load_arrays(point_files(store, m)[1]), rows[m].get("basin"),
                                  rows[m].get("heading_deg", 0.0), mirror=True))
            if seeds:
                tasks.append(Task(study.problem_path, "optimized", (point,), str(store), study.starts, tuple(seeds),
                                  kind=study.kind))
        if not tasks:
            return {"rounds": rounds - 1, "attempts": attempts, "changed": len(changed), "settled": True}
        attempts += sum(len(t.seeds) for t in tasks)
        for r in run(tasks, progress):
            if r["objective"] is not None and r["objective"] != rows[r["index"]].get("objective"):
                changed.add(r["index"])
    return {"rounds": rounds, "attempts": attempts, "changed": len(changed), "settled": False}


def grid_mirrors(study: Study) -> dict[int, int]:
    """Each grid point's mirror (−x, −y) on the grid, where there is one (not the point itself)."""
    at = {(round(p.mount[0], 9), round(p.mount[1], 9)): p.index for p in study.points}
    return {p.index: at[key] for p in study.points
            if (key := (round(-p.mount[0], 9) + 0.0, round(-p.mount[1], 9) + 0.0)) in at and at[key] != p.index}


def _mirror_may_improve(row: dict, mirror: dict, tried: set, m: int) -> bool:
    """Whether to solve a point from its mirror turned round: the pair fails the invariance check (joint
    peaks apart by more than ``INVARIANCE_TOLERANCE``, this point the worse), the point is free of the
    base joint's stops (one held at a stop is limited by it, which explains the difference) and that start
    is untried."""
    if not (row.get("success") and mirror.get("success")) or (m, mirror["objective"]) in tried:
        return False
    return (row["peak_joint_norm"] > mirror["peak_joint_norm"] * (1 + INVARIANCE_TOLERANCE)
            and row["q1_stop_margin_deg"] >= Q1_STOP_MARGIN_DEG)


__all__ = ["INVARIANCE_TOLERANCE", "MAX_PROPAGATION_ROUNDS", "MAX_REPAIR", "PROPAGATION_GAIN", "Q1_STOP_MARGIN_DEG",
           "grid_mirrors", "grid_neighbours", "propagate", "propagate_point", "seed_worth_solving"]

"""Run a design study's points: serially, on a local process pool, or on a Dask cluster; resumable.

A study is a list of points (a mount offset and objective weights each). Points are grouped into fixed
*chunks* along the study's order (serpentine over a grid, so neighbours follow each other); a chunk
is one task: its first point starts cold from the baseline, every next point warm-starts from the
one before it (primal and dual values). The chunks do not depend on how they are executed, so the
serial, process-pool and Dask runs of a study give the same numbers.

Every solved point is written to ``<study>/points/<index>.json`` (metrics) and ``<index>.npz`` (its
primal/dual values, for warm-starting the next point on resume) as soon as it is done, each by an
atomic rename. A re-run skips stored points and resumes each chunk from its last stored point;
``points.csv`` is assembled from the stored points and replaced atomically, never half-written.
"""

from __future__ import annotations

import json
import os
import time
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..errors import OmniWMRError
from ..paths.keepout import keepout_clearance
from ..planners.basins import rotation
from ..plan import WHEELS
from ..report.output import atomic_file
from ..report.summary import JOINTS, plan_summary

CHUNK = 4  # points per task; a chunk shares one warm-start chain
# a neighbour's solution must lower a point's objective by this share to be tried and to replace it:
# warm chains that stop at IPOPT's acceptable level differ by ~1e-4, noise for a design answer
PROPAGATION_GAIN = 1e-3


@dataclass(frozen=True)
class StudyPoint:
    """One design point: where the arm is bolted (m, platform frame; None = free) and the weights."""

    index: int
    mount: tuple[float, float] | None
    weights: tuple[float, float] | None = None  # (w_J, w_W); None: the problem's
    label: str = ""
    speed: float | None = None  # speed study: every time law compressed by this factor (None: as given)


@dataclass(frozen=True)
class Seed:
    """A solved neighbour handed to a point of the propagation pass: its index, objective and the primal
    and dual values to warm-start from (carried in the task, so a pass does not depend on the order in
    which its tasks run or rewrite the store)."""

    index: int
    objective: float
    arrays: dict  # x, lam_x, lam_g, mount, weights, keepout
    basin: str | None = None  # the neighbour's basin (the start its chain began from)
    heading_deg: float = 0.0  # the neighbour's mean platform heading
    mirror: bool = False  # the point's mirror (−x, −y), turned round (mirrored_start), not a neighbour


@dataclass(frozen=True)
class Task:
    """A chunk of points solved in sequence by one worker; with ``seeds``, one point re-solved from each
    seed (the propagation pass) and kept only if that improves it."""

    problem_path: str
    planner: str
    points: tuple[StudyPoint, ...]
    store: str
    starts: str = "auto"  # "auto": a chain begins at the best-screened basin; "single": at the given path
    seeds: tuple[Seed, ...] = ()
    nodes: int | None = None  # the optimizer's collocation intervals (None: the problem's solver.nodes)
    simulate: bool = False  # speed study: also run each plan in closed loop (issue 26)


def chunks(points: list[StudyPoint], size: int = CHUNK) -> list[tuple[StudyPoint, ...]]:
    return [tuple(points[i:i + size]) for i in range(0, len(points), size)]


def point_files(store: Path, index: int) -> tuple[Path, Path]:
    return store / f"{index:05d}.json", store / f"{index:05d}.npz"


def stored_row(store: Path, index: int) -> dict | None:
    path = point_files(store, index)[0]
    return json.loads(path.read_text()) if path.exists() else None


@lru_cache(maxsize=4)
def worker_context(problem_path: str, speed: float | None = None, nodes: int | None = None):
    """Per-process cache: the problem (compressed in time by ``speed``, on ``nodes`` collocation intervals;
    None: as the file says), its baseline plan and its NLP (built once per worker)."""
    from ..planners import baseline_plan
    from ..planners.optimizer import build_nlp
    from .speed import study_problem

    problem = study_problem(problem_path, speed, nodes)
    try:
        base = baseline_plan(problem) if problem.platform is not None else None
    except OmniWMRError:
        base = None  # the given path cannot reach: chains begin at automatic placements
    return problem, base, build_nlp(problem.with_mount(problem.mount_offset, free=True))


def _metrics(summary: dict) -> dict:
    """The flat per-point row of ``points.csv`` from a plan summary."""
    row = {}
    for j in JOINTS:
        row[f"peak_{j}_Nm"] = summary["joints"][j]["peak_torque_Nm"]
        row[f"peak_{j}_norm"] = summary["joints"][j]["peak_torque_normalized"]
        row[f"rms_{j}_Nm"] = summary["joints"][j]["rms_torque_Nm"]
    for w in WHEELS:
        row[f"peak_{w}_Nm"] = summary["wheels"][w]["peak_torque_Nm"]
        row[f"peak_{w}_norm"] = summary["wheels"][w]["peak_torque_normalized"]
        row[f"rms_{w}_Nm"] = summary["wheels"][w]["rms_torque_Nm"]
    row["peak_joint_norm"] = summary["peak_joint_torque_normalized"]
    row["peak_wheel_norm"] = summary["peak_wheel_torque_normalized"]
    row["energy_joints_J"] = summary["energy_J"]["joints"]
    row["energy_wheels_J"] = summary["energy_J"]["wheels"]
    row["min_normal_load_N"] = summary["min_normal_load"]["N"]
    row["seam_error_max_m"] = summary["seam_error_m"]["max"]
    row["violations"] = len(summary["limit_violations"])
    return row


def shifted_start(nlp, previous, mount) -> np.ndarray:
    """A neighbour's solution moved to another mount offset: the platform shifted by −R(yaw)·Δm, so the
    arm's base, and with it the whole arm motion and the torch path, stay where they were."""
    values = nlp.unpack(previous.x)
    delta = np.asarray(mount, float) - values["mount"]
    values["q"][:2] -= np.einsum("nij,j->in", rotation(values["q"][2]), delta)
    values["mount"] = np.asarray(mount, float)
    return nlp.pack(values)


def mirrored_start(nlp, solution) -> np.ndarray:
    """A solution for the mount (x, y) as a primal start for (−x, −y): the same platform position with the
    platform turned by 180° and the base joint turned back by 180° (so the arm base and the whole arm
    stay where they were in the world), the wheels' roles swapped (FL↔RR, FR↔RL). The base joint's
    stops are not symmetric about the turned platform, so the start may lie outside them."""
    values = nlp.unpack(solution.x)
    values["q"][2] += np.pi
    q1 = values["q"][3]
    values["q"][3] = q1 - (np.pi if np.mean(q1) >= 0 else -np.pi)  # the turn that stays nearer the stops' middle
    values["mount"] = -values["mount"]
    values["p_wheel"] = values["p_wheel"][[3, 2, 1, 0]]
    return nlp.pack(values)


def cold_start(problem, base, mount, starts: str):
    """The start a chain begins from at ``mount`` (None: the problem's, free): the best-screened basin
    (``auto``) or the given path (``single``; the best placement when it has none)."""
    from ..planners.basins import candidate_starts, require_usable

    fixed = problem if mount is None else problem.with_mount(mount, free=False)
    found = require_usable(fixed, candidate_starts(fixed, base, selection="single" if starts == "single" else "auto"))
    return next(s for s in found if s.feasible)


def _solve_optimized(problem, base, nlp, point: StudyPoint, previous, basin: str | None, starts: str, seeds=()):
    """Solve a point and name its basin: with ``seeds``, warm from each seed shifted to this point's
    mount; else warm from the previous point of the chain (in ``basin``) and, where the point's
    best-screened basin is another one (``auto``) or the chain begins, cold from that basin's start.
    The best solution is kept: a chain follows the better basin across the boundary between two."""
    from ..planners.basins import solution_key, start_plan
    from ..planners.optimizer import initial_guess, solve_nlp

    t0 = time.perf_counter()
    mount = None if point.mount is None else np.asarray(point.mount, float)
    found = []  # (solution, basin, how it started)
    for seed in seeds:
        warm = stored_solution(seed.arrays, nlp)
        if seed.mirror:  # a turned-round start: no multipliers fit it, solve it cold
            found.append((solve_nlp(nlp, mirrored_start(nlp, warm), mount_offset=mount, progress=False,
                                    weights=point.weights), f"{seed.basin} turned round",
                          f"mirrored from point {seed.index}"))
            continue
        x0 = warm.x if mount is None else shifted_start(nlp, warm, mount)
        found.append((solve_nlp(nlp, x0, mount_offset=mount, warm=warm, progress=False, weights=point.weights,
                                max_iter=min(PROPAGATION_MAX_ITER, problem.solver.max_iter)), seed.basin,
                      f"propagated from point {seed.index}"))
    if not seeds and previous is not None:
        x0 = previous.x if mount is None else shifted_start(nlp, previous, mount)
        found.append((solve_nlp(nlp, x0, mount_offset=mount, warm=previous, progress=False, weights=point.weights),
                      basin, "warm from the previous point"))
    if not seeds and (previous is None or starts == "auto"):
        start = cold_start(problem, base, mount, starts)
        if previous is None or start.name != basin:
            x0 = initial_guess(nlp, start_plan(problem, start), start.mount_offset)
            found.append((solve_nlp(nlp, x0, mount_offset=mount, progress=False, weights=point.weights),
                          start.name, f"cold from {start.name}"))
    sol, basin, how = min(found, key=lambda f: solution_key(f[0]))
    summary = plan_summary(sol.plan, problem, "optimized")
    row = {"status": sol.status, "success": sol.success, "iterations": sol.iterations,
           "solve_time_s": time.perf_counter() - t0, "objective": sol.objective,
           "heading_deg": float(np.rad2deg(np.mean(sol.plan.q[:, 2]))), "basin": basin, "start": how,
           "starts_solved": len(found)}
    row.update(_metrics(summary))
    q1 = sol.plan.q[:, 3]
    row["q1_stop_margin_deg"] = float(np.rad2deg(np.min(np.abs(q1[:, None] - problem.limits.joint_position[0][None, :]))))
    row["q1_min_deg"], row["q1_max_deg"] = float(np.rad2deg(q1.min())), float(np.rad2deg(q1.max()))
    return row, sol, basin


def stored_solution(arrays: dict, nlp):
    """A :class:`Solution` (for warm starts only: no plan) from stored primal/dual arrays."""
    from ..planners.optimizer import Solution

    return Solution(None, arrays["x"], arrays["lam_x"], arrays["lam_g"], float(arrays["objective"]), "stored", True, 0,
                    0.0, arrays["mount"], nlp, arrays["weights"], arrays["keepout"])


def load_arrays(npz_path: Path) -> dict:
    with np.load(npz_path) as z:
        return {k: z[k] for k in z.files}


def _solve_baseline(problem, point: StudyPoint):
    """The paper's method at the point's mount (None: the problem's), on the given platform path or the
    automatic placement: the point's row and the plan (None where the path cannot reach the seam)."""
    from ..planners import baseline_plan
    from ..solve import baseline_problem

    start = time.perf_counter()
    mount = problem.mount_offset if point.mount is None else point.mount
    try:
        plan = baseline_plan(baseline_problem(problem.with_mount(mount))[0])
    except OmniWMRError as exc:
        return {"status": "infeasible", "success": False, "iterations": 0, "solve_time_s": 0.0,
                "objective": None, "message": str(exc).split(": ", 1)[-1][:200]}, None
    row = {"status": "baseline", "success": True, "iterations": 0, "solve_time_s": time.perf_counter() - start,
           "objective": None}
    row.update(_metrics(plan_summary(plan, problem, "baseline")))
    return row, plan


def run_task(task: Task) -> list[dict]:
    """Solve a chunk (in this process), storing each point as it is done; returns the chunk's rows."""
    if any(p.speed is not None for p in task.points):  # a speed study: a problem (and NLP) per point
        from .speed import run_speed_task

        return run_speed_task(task)
    store = Path(task.store)
    store.mkdir(parents=True, exist_ok=True)
    if task.seeds:
        return [_propagate_point(task, store)]
    stored = [stored_row(store, p.index) for p in task.points]
    if all(r is not None for r in stored):  # nothing left to solve: no NLP to build
        return stored
    problem, base, nlp = worker_context(task.problem_path)
    rows, previous, basin = [], None, None
    for point, done in zip(task.points, stored):
        json_path, npz_path = point_files(store, point.index)
        if done is not None:
            rows.append(done)
            if task.planner == "optimized" and npz_path.exists():
                previous, basin = stored_solution(load_arrays(npz_path), nlp), done.get("basin")
            continue
        # None (an empty cell) where a value does not apply; NaN would not compare equal to itself
        base_row = {"index": point.index, "label": point.label,
                    "mount_x": None if point.mount is None else point.mount[0],
                    "mount_y": None if point.mount is None else point.mount[1],
                    "w_joints": None if point.weights is None else point.weights[0],
                    "w_wheels": None if point.weights is None else point.weights[1]}
        if task.planner == "baseline":
            row = {**base_row, **_solve_baseline(problem, point)[0]}
        else:
            try:
                result, sol, basin = _solve_optimized(problem, base, nlp, point, previous, basin, task.starts)
            except OmniWMRError as exc:  # no start reaches the seam from this mount: a point of the study all the same
                result, sol = {"status": "infeasible", "success": False, "iterations": 0, "solve_time_s": 0.0,
                               "objective": None, "message": str(exc)[:300]}, None
            row = {**base_row, **result}
            if sol is not None:
                row.update(mount_x=float(sol.mount_offset[0]), mount_y=float(sol.mount_offset[1]))
            # a failed solve is a poor start for its neighbour: restart the chain cold
            previous = sol if sol is not None and sol.success else None
            if previous is not None:
                _store_solution(npz_path, sol)
        rows.append(_store_row(json_path, row))
    return rows


def _store_solution(npz_path: Path, sol) -> None:
    atomic_file(npz_path, lambda tmp: np.savez(str(tmp), x=sol.x, lam_x=sol.lam_x, lam_g=sol.lam_g,
                                               objective=sol.objective, mount=sol.mount_offset, weights=sol.weights,
                                               keepout=sol.keepout))


def _store_row(json_path: Path, row: dict) -> dict:
    row = {k: (float(v) if isinstance(v, (np.floating, np.integer)) else v) for k, v in row.items()}
    atomic_file(json_path, lambda tmp: tmp.write_text(json.dumps(row)))
    return row


BASIN_HEADING_DEG = 45.0  # mean platform headings further apart than this are different basins


def _same_basin(row: dict, own: dict, seed: Seed) -> bool:
    """Whether a point (its row and stored arrays) and a seed are in one basin: the same keep-out side
    and mean heading within ``BASIN_HEADING_DEG``."""
    turn = (row["heading_deg"] - seed.heading_deg + 180.0) % 360.0 - 180.0
    return abs(turn) < BASIN_HEADING_DEG and np.allclose(own["keepout"], seed.arrays["keepout"])


# a neighbour in another basin is tried only if its solution, shifted to the point, intrudes into the
# keep-out by at most this (m); why: docs/decisions/0010-propagation-seeds.md
MAX_REPAIR = 0.05
# IPOPT iterations a propagation solve may take from a neighbour's shifted solution: a warm start that
# has not converged by then has left the neighbour's basin, and the point keeps its own solution;
# why: docs/decisions/0010-propagation-seeds.md
PROPAGATION_MAX_ITER = 25


def _keepout_deficit(nlp, arrays: dict, point: StudyPoint) -> float:
    """How far (m) a neighbour's solution, shifted to ``point``'s mount, comes inside the keep-out."""
    q = nlp.unpack(shifted_start(nlp, stored_solution(arrays, nlp), point.mount))["q"]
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
    f, violation = nlp.assess(x0, arrays["keepout"], weights, point.mount)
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


def tried_seeds(store: Path, index: int) -> list[list]:
    """The seeds the propagation pass has tried on a point: [neighbour index, its objective then, solve
    time of the attempt (s), IPOPT iterations (0: judged not worth a solve)]."""
    path = store / f"{index:05d}.tried.json"
    return json.loads(path.read_text()) if path.exists() else []


def _propagate_point(task: Task, store: Path) -> dict:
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
    result, sol = (_solve_optimized(problem, base, nlp, point, None, None, task.starts, solved)[:2] if solved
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
        _store_solution(npz_path, sol)
        row = _store_row(json_path, {**row, **result, "mount_x": float(sol.mount_offset[0]),
                                     "mount_y": float(sol.mount_offset[1]),
                                     "propagated": int(row.get("propagated") or 0) + 1,
                                     "objective_before_propagation": row.get("objective_before_propagation", own)})
    elif any(s.mirror for s in seeds):
        # the mirror basin, tried and worse: what it gave, for the study's invariance check
        row = _store_row(json_path, {**row, "mirror_attempt": {
            "objective": result["objective"], "peak_joint_norm": result["peak_joint_norm"],
            "q1_stop_margin_deg": result["q1_stop_margin_deg"], "status": result["status"]}})
    return row


@contextmanager
def executor(workers: int | None = None, scheduler: str | None = None):
    """A runner ``run(tasks, progress=True) -> rows`` on a Dask scheduler (``scheduler`` address), a local
    process pool (``workers`` > 1, default: all cores) or in this process (``workers`` = 1). The pool or
    client lives as long as the ``with`` block, so a study's later tasks (the free-mount optimum after
    the grid) reuse workers that have already built the NLP."""
    from tqdm import tqdm

    stack = ExitStack()
    n = workers or os.cpu_count() or 1
    if scheduler is not None:
        from distributed import Client, as_completed

        client = stack.enter_context(Client(scheduler))

        def submit(tasks):
            return as_completed(client.map(run_task, tasks, pure=False))
    elif n > 1:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor, as_completed as done

        pool = []

        def submit(tasks):
            if not pool:
                if len(tasks) == 1:  # nothing to share: not worth spawning a process
                    return None
                # spawn: CasADi/IPOPT state must not be forked from a parent that already used it
                pool.append(stack.enter_context(
                    ProcessPoolExecutor(n, mp_context=multiprocessing.get_context("spawn"))))
            return done([pool[0].submit(run_task, t) for t in tasks])
    else:
        def submit(tasks):
            return None

    def run(tasks: list[Task], progress: bool = True) -> list[dict]:
        """Rows of all points of ``tasks``, in study order."""
        rows = []
        with tqdm(total=sum(len(t.points) for t in tasks), desc="study points", unit="pt",
                  disable=not progress) as bar:
            futures = submit(tasks)
            results = map(run_task, tasks) if futures is None else (fut.result() for fut in futures)
            for result in results:
                rows.extend(result)
                bar.update(len(result))
        return sorted(rows, key=lambda r: r["index"])

    with stack:
        yield run


def write_points_csv(rows: list[dict], path: Path) -> Path:
    """All rows as CSV (columns: the union of the rows' keys, in first-seen order), atomically."""
    columns: list[str] = []
    for r in rows:
        columns += [k for k in r if k not in columns]

    def fmt(v):
        if v is None:
            return ""
        if isinstance(v, float):
            return repr(v)
        return str(v).replace(",", ";")

    def write(tmp: Path):
        with open(tmp, "w") as fh:
            fh.write(",".join(columns) + "\n")
            for r in rows:
                fh.write(",".join(fmt(r.get(c)) for c in columns) + "\n")

    return atomic_file(path, write)


__all__ = ["CHUNK", "PROPAGATION_GAIN", "Seed", "StudyPoint", "Task", "chunks", "executor", "load_arrays",
           "mirrored_start", "point_files", "run_task", "seed_worth_solving", "shifted_start", "stored_row",
           "stored_solution", "tried_seeds", "write_points_csv"]

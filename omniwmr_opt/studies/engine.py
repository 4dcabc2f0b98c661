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
from ..plan import WHEELS
from ..report.output import atomic_file
from ..report.summary import JOINTS, plan_summary

CHUNK = 4  # points per task; a chunk shares one warm-start chain


@dataclass(frozen=True)
class StudyPoint:
    """One design point: where the arm is bolted (m, platform frame; None = free) and the weights."""

    index: int
    mount: tuple[float, float] | None
    weights: tuple[float, float] | None = None  # (w_J, w_W); None: the problem's
    label: str = ""


@dataclass(frozen=True)
class Task:
    """A chunk of points solved in sequence by one worker."""

    problem_path: str
    planner: str
    points: tuple[StudyPoint, ...]
    store: str


def chunks(points: list[StudyPoint], size: int = CHUNK) -> list[tuple[StudyPoint, ...]]:
    return [tuple(points[i:i + size]) for i in range(0, len(points), size)]


def point_files(store: Path, index: int) -> tuple[Path, Path]:
    return store / f"{index:05d}.json", store / f"{index:05d}.npz"


def stored_row(store: Path, index: int) -> dict | None:
    path = point_files(store, index)[0]
    return json.loads(path.read_text()) if path.exists() else None


@lru_cache(maxsize=4)
def _context(problem_path: str):
    """Per-process cache: the problem, its baseline plan and its NLP (built once per worker)."""
    from ..planners import baseline_plan
    from ..planners.optimizer import build_nlp
    from ..problem import load_problem

    problem = load_problem(problem_path)
    base = baseline_plan(problem)
    return problem, base, build_nlp(problem.with_mount(problem.mount_offset, free=True), base)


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


def _rotated(angle, v) -> np.ndarray:
    """The platform-frame vector ``v`` (2,) in the world at headings ``angle`` (N,) rad: (N, 2)."""
    c, s = np.cos(angle), np.sin(angle)
    return np.column_stack([c * v[0] - s * v[1], s * v[0] + c * v[1]])


def reoriented_start(problem, base, mount):
    """The baseline's motion for an arm bolted at ``mount``: the arm base follows the baseline's base
    path, and the platform takes the heading (baseline's + 0, ±90° or 180°) that keeps its footprint
    furthest from the workpiece. An arm bolted at the rear is a front-bolted arm on a platform turned
    round; starting it at the baseline's heading would drive the platform into the workpiece."""
    from dataclasses import replace

    from ..paths.keepout import keepout_clearance

    m_old, m_new = problem.mount_offset, np.asarray(mount, float)
    yaw = base.q[:, 2]
    base_path = base.q[:, :2] + _rotated(yaw, m_old)
    best, best_clear = None, -np.inf
    wp = problem.workpiece
    for turn in (0.0, np.pi / 2, -np.pi / 2, np.pi):
        q = base.q.copy()
        q[:, 2] = yaw + turn
        q[:, :2] = base_path - _rotated(q[:, 2], m_new)
        clear = keepout_clearance(q[:, :3], problem.model.platform.footprint, wp.x, wp.y).min()
        if clear > best_clear + 1e-9:
            best, best_clear = q, clear
    # platform rates follow the base path's; the arm is re-solved by IK in initial_guess
    return replace(base, q=best)


def shifted_start(nlp, previous, mount) -> np.ndarray:
    """A neighbour's solution moved to another mount offset: the platform shifted by −R(yaw)·Δm, so the
    arm's base, and with it the whole arm motion and the torch path, stay where they were."""
    values = nlp.unpack(previous.x)
    delta = np.asarray(mount, float) - values["mount"]
    values["q"][:2] -= _rotated(values["q"][2], delta).T
    values["mount"] = np.asarray(mount, float)
    return nlp.pack(values)


def _solve_optimized(problem, base, nlp, point: StudyPoint, previous):
    from ..planners.optimizer import initial_guess, solve_nlp

    start = time.perf_counter()
    mount = None if point.mount is None else np.asarray(point.mount, float)
    if previous is None:
        start_plan = base if mount is None else reoriented_start(problem, base, mount)
        x0 = initial_guess(nlp, start_plan, mount if mount is not None else problem.mount_offset)
        sol = solve_nlp(nlp, x0, mount_offset=mount, progress=False, weights=point.weights)
    else:
        x0 = previous.x if mount is None else shifted_start(nlp, previous, mount)
        sol = solve_nlp(nlp, x0, mount_offset=mount, warm=previous, progress=False, weights=point.weights)
    summary = plan_summary(sol.plan, problem, "optimized")
    row = {"status": sol.status, "success": sol.success, "iterations": sol.iterations,
           "solve_time_s": time.perf_counter() - start, "objective": sol.objective}
    row.update(_metrics(summary))
    return row, sol


def _solve_baseline(problem, point: StudyPoint):
    from ..planners import baseline_plan

    start = time.perf_counter()
    try:
        plan = baseline_plan(problem.with_mount(point.mount))
    except OmniWMRError as exc:
        return {"status": "infeasible", "success": False, "iterations": 0, "solve_time_s": 0.0,
                "objective": None, "message": str(exc).split(": ", 1)[-1][:200]}
    row = {"status": "baseline", "success": True, "iterations": 0, "solve_time_s": time.perf_counter() - start,
           "objective": None}
    row.update(_metrics(plan_summary(plan, problem, "baseline")))
    return row


def run_task(task: Task) -> list[dict]:
    """Solve a chunk (in this process), storing each point as it is done; returns the chunk's rows."""
    from ..planners.optimizer import Solution

    store = Path(task.store)
    store.mkdir(parents=True, exist_ok=True)
    stored = [stored_row(store, p.index) for p in task.points]
    if all(r is not None for r in stored):  # nothing left to solve: no NLP to build
        return stored
    problem, base, nlp = _context(task.problem_path)
    rows, previous = [], None
    for point, done in zip(task.points, stored):
        json_path, npz_path = point_files(store, point.index)
        if done is not None:
            rows.append(done)
            if task.planner == "optimized" and npz_path.exists():
                with np.load(npz_path) as z:
                    previous = Solution(None, z["x"], z["lam_x"], z["lam_g"], float(z["objective"]), "stored",
                                        True, 0, 0.0, z["mount"], nlp, z["weights"])
            continue
        # None (an empty cell) where a value does not apply; NaN would not compare equal to itself
        base_row = {"index": point.index, "label": point.label,
                    "mount_x": None if point.mount is None else point.mount[0],
                    "mount_y": None if point.mount is None else point.mount[1],
                    "w_joints": None if point.weights is None else point.weights[0],
                    "w_wheels": None if point.weights is None else point.weights[1]}
        if task.planner == "baseline":
            row = {**base_row, **_solve_baseline(problem, point)}
        else:
            result, sol = _solve_optimized(problem, base, nlp, point, previous)
            row = {**base_row, **result, "mount_x": float(sol.mount_offset[0]), "mount_y": float(sol.mount_offset[1])}
            # a failed solve is a poor start for its neighbour: restart the chain cold
            previous = sol if sol.success else None
            if sol.success:
                atomic_file(npz_path, lambda tmp, s=sol: np.savez(
                    str(tmp), x=s.x, lam_x=s.lam_x, lam_g=s.lam_g, objective=s.objective,
                    mount=s.mount_offset, weights=s.weights))
        row = {k: (float(v) if isinstance(v, (np.floating, np.integer)) else v) for k, v in row.items()}
        atomic_file(json_path, lambda tmp, r=row: tmp.write_text(json.dumps(r)))
        rows.append(row)
    return rows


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


__all__ = ["CHUNK", "StudyPoint", "Task", "chunks", "executor", "run_task", "stored_row", "write_points_csv"]

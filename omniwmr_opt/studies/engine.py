"""The study engine: a study's points, their store, where they run and the kinds of study.

A study is a list of points (a mount offset and objective weights each, or a speed factor). Points are
grouped into fixed *chunks* along the study's order (serpentine over a grid, so neighbours follow each
other); a chunk is one task: its first point starts cold from the baseline, every next point warm-starts
from the one before it (primal and dual values). The chunks do not depend on how they are executed, so
the serial, process-pool and Dask runs of a study give the same numbers.

Every solved point is written to ``<study>/points/<index>.json`` (metrics) and ``<index>.npz`` (its
primal/dual values, for warm-starting the next point on resume) as soon as it is done, each by an
atomic rename (:func:`store_row`, :func:`store_solution`). A re-run skips stored points and resumes each
chunk from its last stored point; ``points.csv`` is assembled from the stored points and replaced
atomically, never half-written.

What a study *is* belongs to its kind (:class:`StudyKind`, registered by name with :func:`register_kind`:
the mount and Pareto studies in :mod:`.design`, the speed study in :mod:`.speed`): how its points are
made, how a task of them is solved and what it writes beside ``points.csv``. :func:`run_study` and
:func:`run_task` only look the kind up.
"""

from __future__ import annotations

import importlib
import json
import os
import threading
from collections.abc import Callable
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..errors import OmniWMRError
from ..planners import baseline_plan
from ..planners.nlp import build_nlp
from ..planners.solving import Solution
from ..planners.transits import job_baseline
from ..problem import Job, job_from_dict, load_job, read_yaml_mapping
from ..pool import process_pool
from ..report.output import atomic_file

CHUNK = 4  # points per task; a chunk shares one warm-start chain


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
    kind: str = "mount"  # the study kind whose ``solve`` runs the task (see register_kind)
    simulate: bool = False  # speed study: also run each plan in closed loop under every controller


CRITERIA = {  # column, better, description
    "peak_joint_norm": (min, "largest joint torque peak, of its limit"),
    "peak_wheel_norm": (min, "largest wheel torque peak, of its limit"),
    "min_normal_load_N": (max, "smallest wheel normal load (tip-over margin), N"),
    "energy_joints_J": (min, "joint energy ∫Σ|τω|dt, J"),
    "energy_wheels_J": (min, "wheel energy ∫Σ|τω|dt, J"),
}


@dataclass(frozen=True)
class Study:
    """A design study of one problem: its points, the planner and where results go."""

    problem_path: str
    kind: str  # "mount", "pareto" or "speed"
    points: tuple[StudyPoint, ...]
    planners: tuple[str, ...]
    out: Path
    grid: tuple[np.ndarray, np.ndarray] | None = None  # mount study: the x and y values (m)
    starts: str = "auto"  # "auto": chains begin at the best-screened basin, then basin propagation; "single"
    chunk_size: int = CHUNK  # points per task (a warm chain); 1 where points share no NLP (speed study)
    nodes: int | None = None  # the optimizer's collocation intervals (None: the problem's)
    spacing: str = "linear"  # speed study: how its factors are spaced (log or linear)
    simulate: bool = False  # speed study: also run each plan in closed loop under every controller

    def tasks(self, planner: str) -> list[Task]:
        store = str(self.out / "points" / planner)
        return [Task(self.problem_path, planner, c, store, self.starts, nodes=self.nodes, kind=self.kind,
                     simulate=self.simulate)
                for c in chunks(list(self.points), self.chunk_size)]


@dataclass(frozen=True, eq=False)
class StudyTable:
    """The study's points as rows (dicts); columns by name as numpy arrays."""

    rows: tuple[dict, ...]

    def column(self, name: str, planner: str | None = None) -> np.ndarray:
        return np.array([np.nan if r.get(name) is None else r[name] for r in self.select(planner)], dtype=float)

    def select(self, planner: str | None = None, success_only: bool = False) -> list[dict]:
        return [r for r in self.rows if (planner is None or r.get("planner") == planner)
                and (not success_only or r.get("success"))]

    def best(self, criterion: str, planner: str | None = None) -> dict:
        """The successful point that is best by ``criterion`` (a key of CRITERIA)."""
        better, _ = CRITERIA[criterion]
        rows = [r for r in self.select(planner, success_only=True) if r.get("label") not in ("free", "free-start")]
        if not rows:
            raise ValueError("no successful point in the study")
        return better(rows, key=lambda r: r[criterion])

    def to_csv(self, path: Path) -> Path:
        return write_points_csv(list(self.rows), path)


def chunks(points: list[StudyPoint], size: int = CHUNK) -> list[tuple[StudyPoint, ...]]:
    return [tuple(points[i:i + size]) for i in range(0, len(points), size)]


# ---------------------------------------------------------------------------------------------- the store


def point_files(store: Path, index: int) -> tuple[Path, Path]:
    """A point's row (``.json``) and its primal/dual values (``.npz``) in ``store``."""
    return store / f"{index:05d}.json", store / f"{index:05d}.npz"


def stored_row(store: Path, index: int) -> dict | None:
    """A point's stored row; None when it is not solved yet."""
    path = point_files(store, index)[0]
    return json.loads(path.read_text()) if path.exists() else None


def store_row(json_path: Path, row: dict) -> dict:
    """Write a point's row (numpy scalars as floats), atomically; returns the row as written."""
    row = {k: (float(v) if isinstance(v, (np.floating, np.integer)) else v) for k, v in row.items()}
    atomic_file(json_path, lambda tmp: tmp.write_text(json.dumps(row)))
    return row


def store_solution(npz_path: Path, sol) -> None:
    """Write a solution's primal/dual values (what :func:`stored_solution` warm-starts from), atomically."""
    atomic_file(npz_path, lambda tmp: np.savez(str(tmp), x=sol.x, lam_x=sol.lam_x, lam_g=sol.lam_g,
                                               objective=sol.objective, mount=sol.mount_offset, weights=sol.weights,
                                               keepout=sol.keepout, transit_scales=sol.transit_scales))


def load_arrays(npz_path: Path) -> dict:
    """The arrays of a stored solution (:func:`store_solution`)."""
    with np.load(npz_path) as z:
        return {k: z[k] for k in z.files}


def stored_solution(arrays: dict, nlp) -> Solution:
    """A :class:`~omniwmr_opt.planners.solving.Solution` (for warm starts only: no plan) from stored
    primal/dual arrays."""
    return Solution(None, arrays["x"], arrays["lam_x"], arrays["lam_g"], float(arrays["objective"]), "stored", True, 0,
                    0.0, arrays["mount"], nlp, arrays["weights"], arrays["keepout"],
                    transit_scales=arrays.get("transit_scales", np.zeros(0)))


def tried_seeds(store: Path, index: int) -> list[list]:
    """The seeds the propagation pass has tried on a point: [neighbour index, its objective then, solve
    time of the attempt (s), IPOPT iterations (0: judged not worth a solve)]."""
    path = store / f"{index:05d}.tried.json"
    return json.loads(path.read_text()) if path.exists() else []


# ---------------------------------------------------------------------------------------------- a worker


def study_job(problem_path: str, nodes: int | None = None) -> Job:
    """The problem file of a study as a job (a single seam: a job of one), with ``nodes`` collocation intervals
    per seam (None: the file's)."""
    if nodes is None:
        return load_job(problem_path)
    data = read_yaml_mapping(problem_path)
    data.setdefault("solver", {})["nodes"] = int(nodes)
    return job_from_dict(data, problem_path)


@lru_cache(maxsize=8)
def study_problem(problem_path: str, speed: float | None = None, nodes: int | None = None):
    """The problem of a study point: the file, with ``nodes`` collocation intervals (None: the file's),
    compressed in time by ``speed`` (None: as given): a single seam's :class:`Problem`, or the :class:`Job`
    of several seams."""
    job = study_job(problem_path, nodes)
    if not job.single:
        if speed is not None:
            raise ValueError(f"{problem_path}: the speed study compresses a single seam's time law; this is a job of "
                             f"{len(job.seams)} seams")
        return job
    problem = job.seams[0]
    return problem if speed is None else problem.scaled_in_time(speed)


def worker_context(problem_path: str, speed: float | None = None, nodes: int | None = None):
    """Per-process cache: the problem or job (compressed in time by ``speed``, on ``nodes`` collocation
    intervals; None: as the file says), its baseline plan (a job's: the whole job plan) and its NLP with the
    mount free (built once per worker). A mount or Pareto study's first build compiles the NLP's
    derivatives before it solves (``wait``: its points share the one structure, so the compile pays
    within the study); a worker that found another compiling solves on the VM and takes the library at
    its next task. Each speed of a speed study is a structure of its own, solved once: compiled in the
    background, as ``solve`` does."""
    problem, base, nlp = _built_context(problem_path, speed, nodes)
    nlp.adopt_library()
    return problem, base, nlp


@lru_cache(maxsize=4)
def _built_context(problem_path: str, speed: float | None, nodes: int | None):
    problem = study_problem(problem_path, speed, nodes)
    try:
        if isinstance(problem, Job):
            base = job_baseline(problem)[0]
        else:
            base = baseline_plan(problem) if problem.platform is not None else None
    except OmniWMRError:
        base = None  # the given path cannot reach: chains begin at automatic placements
    return problem, base, build_nlp(problem.with_mount(problem.mount_offset, free=True),
                                    compile_mode="wait" if speed is None else "background")


# ---------------------------------------------------------------------------------------------- kinds


@dataclass(frozen=True)
class StudyKind:
    """A kind of study: how its points are made, how a task of them is solved, and what it writes.

    ``make(problem_path, ...)`` returns the :class:`Study` (its points); ``solve(task)`` solves a task's
    points in this process, storing each as it is done, and returns their rows; ``write(study, table,
    facts)`` writes the kind's plots and ``README.md`` beside ``points.csv``. Optionally ``refine(study,
    planner, run, progress)`` runs after a planner's points are solved (a mount study's basin
    propagation; returns facts for ``write``, or None) and ``extra_rows(study, rows, run)`` adds rows after
    every planner ran (a mount study's free-mount optimum)."""

    name: str
    make: Callable[..., Study]
    solve: Callable[[Task], list[dict]]
    write: Callable[[Study, StudyTable, dict], None]
    refine: Callable | None = None
    extra_rows: Callable | None = None


KINDS: dict[str, StudyKind] = {}


def register_kind(kind: StudyKind) -> StudyKind:
    """Make ``kind`` known by its name to :func:`run_study` and :func:`run_task`."""
    KINDS[kind.name] = kind
    return kind


def study_kind(name: str) -> StudyKind:
    """The registered kind ``name`` (the built-in ones register when :mod:`omniwmr_opt.studies` is imported)."""
    try:
        return KINDS[name]
    except KeyError:
        raise ValueError(f"unknown study kind {name!r}; known: {', '.join(sorted(KINDS))}") from None


def run_task(task: Task) -> list[dict]:
    """Solve a chunk (in this process) as its study kind does, storing each point as it is done; returns
    the chunk's rows."""
    return study_kind(task.kind).solve(task)


def run_study(study: Study, workers: int | None = None, scheduler: str | None = None,
              progress: bool = True) -> StudyTable:
    """Solve every point not yet stored (with the study kind's ``solve``), let the kind refine them and
    add its extra rows (a mount study: basin propagation between neighbours unless ``starts`` is single,
    and the free-mount optimum), then write ``points.csv`` and the kind's plots and ``README.md``."""
    kind = study_kind(study.kind)
    rows, facts = [], {}
    # every kind writes figures: matplotlib's import (about a second) is done while the workers solve and
    # this process only waits for them (inline, it shares the GIL with the solves: no loss either)
    figures = threading.Thread(target=importlib.import_module, args=("..report.figures", __package__), daemon=True)
    figures.start()
    try:
        with executor(workers, scheduler) as run:
            for planner in study.planners:
                tasks = study.tasks(planner)
                run(tasks, progress)
                if kind.refine is not None:
                    found = kind.refine(study, planner, run, progress)
                    if found is not None:
                        facts = found
                rows += [{"planner": planner, **r} for r in run(tasks, False)]  # stored rows: nothing re-solved
            if kind.extra_rows is not None:
                rows += kind.extra_rows(study, rows, run)
    finally:
        figures.join()  # never left importing: a later fork would copy its import lock held
    table = StudyTable(tuple(rows))
    study.out.mkdir(parents=True, exist_ok=True)
    table.to_csv(study.out / "points.csv")
    kind.write(study, table, facts)
    return table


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
        from concurrent.futures import as_completed as done

        pool = []

        def submit(tasks):
            if not pool:
                if len(tasks) == 1:  # nothing to share: not worth spawning a process
                    return None
                pool.append(stack.enter_context(process_pool(n)))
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


__all__ = ["CHUNK", "CRITERIA", "KINDS", "Seed", "Study", "StudyKind", "StudyPoint", "StudyTable", "Task", "chunks",
           "executor", "load_arrays", "point_files", "register_kind", "run_study", "run_task", "store_row",
           "store_solution", "stored_row", "stored_solution", "study_kind", "study_problem", "tried_seeds",
           "worker_context", "write_points_csv"]

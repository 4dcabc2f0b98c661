"""The multi-start on top of :mod:`.solving` and :mod:`.starts`: solve every screened start, keep the best
verified solution, lighten the regularizer where the optimum ends above the user's own plan, and
:func:`optimize` a problem (from a warm solution, or over the basins its ``solver.starts`` selects); a
weld job of several seams from each seam optimized so (:func:`seams_first_start`, :func:`optimize_from`).
"""

from __future__ import annotations

import pickle
import threading
from concurrent.futures import Future
from dataclasses import replace
from functools import lru_cache

import numpy as np

from ..dynamics import prepare_evaluation
from ..errors import InfeasibleError, ReachError
from ..pool import on_prestarted, started_pool, waiting
from ..plan import PhasedPlan, Plan
from ..problem import Job, Problem
from . import compiled
from .baseline import baseline_plan
from .compile_first import compile_first
from .evaluation import limit_violations
from .nlp import CollocationNLP, build_nlp, smoothness_weight, torque_objective
from .transcription import transcription
from .solving import Solution, diagnose, initial_guess, solve_nlp, start_transit_scales, verify
from .starts import Start, candidate_starts, one_start_per_basin, require_usable, start_plan
from .transits import continued_heading, job_with_transits

# factors on the regularizer's weight σ tried in turn when the chosen optimum's torques come out above the
# user's own plan's by more than CONTINUATION_TOLERANCE (relative; the same optimum reached twice differs
# by ~1e-9) (see lighter_regularizer)
CONTINUATION = (0.1, 0.01)
CONTINUATION_TOLERANCE = 1e-3
# a start's first iteration budget, and by how much a start still running after it must be above the best
# converged one to be dropped (every shipped problem's starts converge in at most 70); why:
# docs/decisions/0027-whole-command-speed.md
START_BUDGET = 100
PRUNE_MARGIN = 0.05


def solution_key(sol) -> tuple:
    """Order of preference among solutions: converged, then no limit violated on the fine grid, then
    the lowest objective."""
    return (not sol.success, len(limit_violations(sol.plan, sol.nlp.problem.limits)) > 0, sol.objective)


def solve_start(nlp, st: Start, mount_offset=None, progress: bool = True, weights=None,
                max_iter: int | None = None) -> tuple[Solution, dict]:
    """One feasible start solved on ``nlp`` and its report row. ``mount_offset`` fixes the mount (None: the
    NLP's problem decides). With the mount free, the start is solved with its mount fixed first and then
    freed, warm (from a free start IPOPT can move a side-mounted arm back to the front and end worse:
    docs/decisions/0009-multi-start-screen.md). ``max_iter``: the first solve's iteration budget (None:
    ``solver.max_iter``)."""
    polish = mount_offset is None and nlp.problem.mount_free
    lim = nlp.problem.limits
    row = st.report()
    x0 = initial_guess(nlp, start_plan(nlp.problem, st), st.mount_offset)
    fixed = st.mount_offset if polish else mount_offset
    sol = solve_nlp(nlp, x0, fixed, progress=progress, label=f"start {st.name}", weights=weights, max_iter=max_iter)
    iterations = sol.iterations
    if polish and sol.success:
        row["objective_at_start_mount"] = sol.objective
        sol = solve_nlp(nlp, sol.x, None, warm=sol, progress=progress, label=f"start {st.name}, mount free",
                        weights=weights)
        iterations += sol.iterations
    row.update(status=sol.status, success=sol.success, objective=sol.objective, iterations=iterations,
               time_s=sol.solve_time, peak_joint=float(np.max(np.abs(sol.plan.tau_arm) / lim.joint_torque)),
               peak_wheel=float(np.max(np.abs(sol.plan.tau_wheel)) / lim.wheel_torque),
               mount_offset=[float(v) for v in sol.mount_offset], derivatives=compiled.describe(nlp.functions))
    return sol, row


# what a solution holds besides its NLP and its verified plan: sent back from a worker process
SOLUTION_FIELDS = ("x", "lam_x", "lam_g", "objective", "status", "success", "iterations", "solve_time", "mount_offset",
                   "weights", "keepout", "starts", "smoothness", "time_weight", "transit_scales")


def nlp_source(nlp) -> bytes:
    """What rebuilds ``nlp`` in another process (from the on-disk cache where it is stored), pickled: the
    problem, a single seam's number of intervals and its transcription (:func:`problem_source`)."""
    if nlp.single:
        return problem_source(nlp.problem, len(nlp.nodes) - 1, nlp.method.name)
    return pickle.dumps((nlp.job, None, nlp.method.name))


def problem_source(problem: Problem, n_intervals: int | None = None, method: str | None = None) -> bytes:
    """The pickled source of the NLP :func:`.nlp.build_nlp` makes of a single seam ``problem`` (the defaults:
    its ``solver.nodes`` and ``solver.transcription``): the same bytes as that NLP's :func:`nlp_source`, which a
    worker's :func:`worker_nlp` is keyed by."""
    method = transcription(method or problem.solver.transcription).name
    return pickle.dumps((problem, n_intervals or problem.solver.nodes, method))


@lru_cache(maxsize=2)
def worker_nlp(source: bytes) -> CollocationNLP:
    """A worker's NLP of ``source`` (:func:`nlp_source`), built once per process: every start it solves of
    one multi-start, and the one :func:`prepare_workers` had it build first, are the same NLP (the same
    bytes: built from the same object). With the library if the command's process compiled one; never a
    compile of its own beside the starts (that process queues it for after the command:
    compiled.start_queued)."""
    problem, n_intervals, method = pickle.loads(source)
    return build_nlp(problem, n_intervals, method, compile_mode=compiled.LOAD_ONLY)


def _prepare_worker(source: bytes) -> None:
    """A worker's first task: the NLP of ``source`` and the model's evaluation (a start's plan is evaluated
    before it is solved) built before any start arrives."""
    prepare_evaluation(worker_nlp(source).problem.model)


def prepare_workers(problem: Problem) -> int:
    """Have the worker processes started ahead (:func:`.pool.prestart`) build a single seam ``problem``'s
    NLP (at its own grid and transcription) and its model's evaluation now, while this process plans the
    baseline and builds its own: their first start then begins at once. Returns the number of workers
    asked (0: none were started ahead)."""
    return on_prestarted(_prepare_worker, problem_source(problem))


def _solve_start_remotely(task: tuple) -> tuple[dict, dict]:
    """A worker's :func:`solve_start`: the NLP from its source (:func:`worker_nlp`), the start solved; the
    report row and the solution's fields (:data:`SOLUTION_FIELDS`)."""
    source, st, mount_offset, weights, max_iter = task
    nlp = worker_nlp(source)
    nlp.adopt_library()  # the command's process may have compiled it for the starts (compile_first)
    sol, row = solve_start(nlp, st, mount_offset, False, weights, max_iter)
    return row, {k: getattr(sol, k) for k in SOLUTION_FIELDS}


def solve_in_processes(nlp, starts: list[Start], mount_offset, weights, workers: int,
                       max_iter: int | None = None) -> list[tuple[Solution, dict]]:
    """:func:`solve_start` of every start, ``workers`` at once: this process (which has ``nlp`` already) and
    ``workers`` - 1 worker processes (:func:`.pool.started_pool`; the NLP loaded there from the disk cache,
    or built there when this process has not stored it yet: :func:`.nlp_cache.stores_deferred`) each take
    the next unsolved start as they come free; this process may first compile the derivatives
    (:func:`.compile_first.compile_first`), which the workers then adopt. Every solution is verified here on
    ``nlp``, so it is the one a serial solve gives; the results are in the order of ``starts``."""
    source = nlp_source(nlp)
    n_remote = min(workers, len(starts)) - 1
    pending = iter(range(len(starts)))
    remote: dict[int, Future | BaseException] = {}
    local: dict[int, tuple[Solution, dict]] = {}
    changed = threading.Condition()

    stopping = threading.Event()  # this process's own solve failed: no worker takes another start

    def claim() -> int | None:
        with changed:
            return None if stopping.is_set() else next(pending, None)

    def submit(pool) -> None:  # a worker's next start as soon as it is free (called from the pool's thread)
        i = claim()
        if i is None:
            return
        try:
            future = pool.submit(_solve_start_remotely, (source, starts[i], mount_offset, weights, max_iter))
        except BaseException as exc:  # a broken pool: reported below, not left waiting
            with changed:
                remote[i] = exc
                changed.notify_all()
            return
        future.add_done_callback(lambda f, i=i: finished(pool, i, f))

    def finished(pool, i: int, future: Future) -> None:
        with changed:
            remote[i] = future
            changed.notify_all()
        submit(pool)

    pool = started_pool(n_remote)
    try:
        for _ in range(n_remote):
            submit(pool)
        compile_first(nlp, len(starts), n_remote + 1)  # instead of a start, when the later ones then end sooner
        while (i := claim()) is not None:
            local[i] = solve_start(nlp, starts[i], mount_offset, False, weights, max_iter)
        with changed:
            done = len(remote) + len(local) == len(starts)
        if not done:
            waiting()  # this process's share is done: what it was left to do meanwhile (pool.while_waiting)
        with changed:
            changed.wait_for(lambda: len(remote) + len(local) == len(starts))
    except BaseException:
        stopping.set()
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown()
    solved = []
    for i in range(len(starts)):
        if i in local:
            solved.append(local[i])
            continue
        if isinstance(remote[i], BaseException):
            raise remote[i]
        row, fields = remote[i].result()
        if len(fields["x"]) != nlp.n_x:  # a worker rebuilt another NLP than this one
            raise RuntimeError("a worker's NLP differs from this process's: solve with workers=1")
        solved.append((Solution(verify(nlp, fields["x"], fields["transit_scales"]), nlp=nlp, **fields), row))
    return solved


def solve_each(nlp, starts: list[Start], mount_offset, progress: bool, weights, workers: int,
               max_iter: int | None = None) -> list[tuple[Solution, dict]]:
    """:func:`solve_start` of each of ``starts`` (all feasible), in up to ``workers`` processes at once
    (:func:`solve_in_processes`: the same solutions), in order; the derivatives compiled first where the
    starts then end sooner (:func:`.compile_first.compile_first`: the same numbers)."""
    if workers > 1 and len(starts) > 1:
        return solve_in_processes(nlp, starts, mount_offset, weights, workers, max_iter)
    compile_first(nlp, len(starts), 1)
    return [solve_start(nlp, st, mount_offset, progress, weights, max_iter) for st in starts]


def budget_exhausted(sol: Solution, budget: int) -> bool:
    """Whether ``sol`` stopped at the iteration budget (not converged, not failed for another reason)."""
    return sol.status == "Maximum_Iterations_Exceeded" and sol.iterations >= budget


def solve_starts(nlp, starts: list[Start], mount_offset=None, progress: bool = True, weights=None, workers: int = 1):
    """Solve every feasible start on ``nlp`` (:func:`solve_start`; with ``workers`` > 1 in up to that many
    processes at once: the same solutions); returns (best Solution or None, one report per start).

    Each start first gets :data:`START_BUDGET` iterations. One that converges is done (on every shipped
    problem every start converges well within it, so nothing changes there). One that is still running
    then is dropped if its objective is above the best converged start's by more than
    :data:`PRUNE_MARGIN` (it has spent the budget and is not close: docs/decisions/0027-whole-command-speed.md),
    and otherwise solved again from its start with the full ``solver.max_iter`` (IPOPT repeats its path,
    so the solution is the one an unbudgeted solve gives)."""
    feasible = [st for st in starts if st.feasible]
    max_iter = nlp.problem.solver.max_iter
    budget = START_BUDGET if max_iter > START_BUDGET else None
    solved = solve_each(nlp, feasible, mount_offset, progress, weights, workers, budget)
    if budget is not None:
        converged = [sol.objective for sol, _ in solved if sol.success]
        leader = min(converged, default=np.inf)
        again, pruned = [], []
        for i, (sol, _row) in enumerate(solved):
            if not budget_exhausted(sol, budget):
                continue
            (pruned if sol.objective > leader * (1 + PRUNE_MARGIN) else again).append(i)
        for i in pruned:
            sol, row = solved[i]
            row.update(status="pruned", success=False,
                       reason=f"pruned after {sol.iterations} iterations: objective {sol.objective:.5g}, over the best "
                              f"converged start's {leader:.5g} by more than {PRUNE_MARGIN:.0%}")
        for i, done in zip(again, solve_each(nlp, [feasible[i] for i in again], mount_offset, progress, weights,
                                             workers)):
            sol, row = done
            row["iterations"] += solved[i][1]["iterations"]  # the budgeted attempt's too: what it cost
            solved[i] = (sol, row)
    solved = iter(solved)
    best, reports = None, []
    for st in starts:
        if not st.feasible:
            reports.append(st.report())
            continue
        sol, row = next(solved)
        if row["status"] != "pruned" and (best is None or solution_key(sol) < solution_key(best[0])):
            best = (sol, len(reports))
        reports.append(row)
    if best is None:
        return None, reports
    for i, row in enumerate(reports):
        row["chosen"] = i == best[1]
    return best[0], reports


def solve_twin(nlp, screened: list[Start], starts: list[Start], best: Solution, reports: list[dict],
               progress: bool = True) -> Solution:
    """When the given path's solve failed, the placement in its basin that :func:`.starts.one_start_per_basin`
    set aside (``screened`` before, ``starts`` after it), solved after all: its report replaces the
    set-aside one in ``reports`` (in place) and it is chosen if it is better. Returns the best solution."""
    for i, (before, after) in enumerate(zip(screened, starts)):
        if before.feasible and not after.feasible:
            sol, row = solve_start(nlp, before, None, progress)
            row["reason"] = "solved after all: the given path's solve did not converge"
            reports[i] = row
            if solution_key(sol) < solution_key(best):
                best = sol
                for r in reports:
                    r["chosen"] = r is row
            else:
                row["chosen"] = False
    return best


def lighter_regularizer(nlp, sol, reference: float, progress: bool = True):
    """``sol`` and, when its verified torque objective is above ``reference`` (the user's own plan's, a
    point the optimizer could have stayed at; by more than ``CONTINUATION_TOLERANCE``), the solutions warm
    from it with the regularizer's weight σ lighter by each of ``CONTINUATION`` in turn until one is not
    above: the regularizer makes the optimum unique and the iterations few, and here it has cost torque
    instead. Returns the best converged solution (by verified torque objective) and one report per extra
    solve."""
    lim, steps = nlp.problem.limits, []
    best, best_value = sol, torque_objective(sol.plan, lim, sol.weights)
    sigma = (np.array([smoothness_weight(p) for p in nlp.job.seams]) if sol.smoothness is None
             else np.asarray(sol.smoothness, float))
    current = sol
    for factor in CONTINUATION:
        if best_value <= reference * (1 + CONTINUATION_TOLERANCE):
            break
        current = solve_nlp(nlp, current.x, None, warm=current, progress=progress,
                            label=f"regularizer x{factor:g}", weights=sol.weights, smoothness=sigma * factor)
        value = torque_objective(current.plan, lim, sol.weights)
        steps.append({"smoothness_factor": factor, "status": current.status, "iterations": current.iterations,
                      "torque_objective": value})
        if not current.success:
            break
        if value < best_value and not limit_violations(current.plan, lim):
            best, best_value = current, value
    if steps:
        best = replace(best, iterations=sol.iterations + sum(st["iterations"] for st in steps))
    return best, steps


def multistart(problem: Problem, nlp, given: Plan | None, progress: bool = True, workers: int = 1):
    """The optimizer over the basins ``problem.solver.starts`` selects; returns the best Solution, with
    every start's report in its ``starts``. Raises InfeasibleError when none converges (with the
    diagnosis of the one that came closest) or when no start can reach the seam."""
    screened = require_usable(problem, candidate_starts(problem, given, selection=problem.solver.starts))
    starts = one_start_per_basin(problem, screened) if problem.solver.starts == "auto" else screened
    sol, reports = solve_starts(nlp, starts, progress=progress, workers=workers)
    if not next((r["success"] for r in reports if r["start"] == "given" and "success" in r), True):
        sol = solve_twin(nlp, screened, starts, sol, reports, progress)
    own = next((s for s in starts if s.name == "given" and s.feasible), None)
    if sol.success and own is not None and not limit_violations(own.plan, problem.limits):
        sol, steps = lighter_regularizer(nlp, sol, torque_objective(own.plan, problem.limits, sol.weights), progress)
        if steps:
            chosen = next(r for r in reports if r.get("chosen"))
            chosen["continuation"] = steps
            chosen.update(objective=sol.objective, iterations=chosen["iterations"] + sum(st["iterations"] for st in steps))
    if not sol.success:
        raise InfeasibleError(failure(problem, sol, " from every start"))
    return replace(sol, starts=tuple(reports))


def failure(problem, sol: Solution, where: str = "") -> str:
    """The message of a failed solve: status, iterations and the binding constraints (:func:`.solving.diagnose`)."""
    reasons = diagnose(sol.nlp, sol.x, sol.keepout, sol.transit_scales)
    detail = "; ".join(reasons) if reasons else "no constraint violated at the last iterate"
    return (f"{problem.source or problem.name}: optimizer stopped with {sol.status} after {sol.iterations} "
            f"iterations{where}: {detail}")


def optimize(problem: Problem, initial: Plan | None, warm: Solution | None = None, nlp: CollocationNLP | None = None,
             progress: bool = True, verbose: bool = False, workers: int = 1) -> Solution:
    """Optimize ``problem``: from ``warm`` (a previous solution) if given, else over the basins
    ``solver.starts`` selects (:func:`multistart`), ``initial`` being the user's own plan (the
    baseline on the given platform path; None when there is none), the starts solved in up to ``workers``
    processes at once (the same solution whatever their number). Raises :class:`InfeasibleError` with
    a diagnosis naming the binding constraint when IPOPT fails."""
    nlp = nlp or build_nlp(problem, verbose=verbose)
    if warm is None:
        return multistart(problem, nlp, initial, progress, workers)
    sol = solve_nlp(nlp, warm.x, warm=warm, progress=progress)
    if not sol.success:
        raise InfeasibleError(failure(problem, sol))
    return sol


def seams_first_start(job: Job, progress: bool = True, workers: int = 1) -> tuple[PhasedPlan, list[dict]]:
    """The start of a job of several seams and, per seam, the report of its basins: every seam optimized on
    its own over the basins its ``solver.starts`` selects (the given platform path and the automatic
    placements of every side and heading, screened, as a single seam is; in up to ``workers`` processes),
    in the best of them, joined
    by the baseline's ruckig transits between those plans. Each seam then starts at its own optimum
    and the job optimizer only trades the seams against the transits. Optimize from it with
    ``on_seam`` (the seams already hold the torch on the seam)."""
    seams, reports = [], []
    last_yaw = None
    for problem in job.seams:
        # every seam at the job's mount: the transits join them there (a free mount is the job NLP's choice)
        problem = problem.with_mount(job.mount_offset, free=False)
        try:
            given = baseline_plan(problem) if problem.platform is not None else None
        except ReachError:
            given = None  # the given path does not reach: the placements still may
        sol = optimize(problem, given, progress=progress, workers=workers)
        plan = continued_heading(sol.plan, last_yaw)
        last_yaw = plan.q[-1, 2]
        seams.append((problem, plan))
        reports.append({"seam": problem.name, "starts": list(sol.starts)})
    return job_with_transits(job, seams), reports


def optimize_from(job: Job | Problem, start: PhasedPlan | Plan, nlp: CollocationNLP | None = None, progress: bool = True,
                  verbose: bool = False, weights=None, time_weight: float | None = None, on_seam: bool = False) -> Solution:
    """Optimize a single seam or a job from one ``start`` (no multi-start: e.g. :func:`seams_first_start` with
    ``on_seam``, or the baseline: any plan with the problem's phases); the transits' reference durations are
    the start's. Raises :class:`InfeasibleError` naming the binding constraint when IPOPT fails."""
    nlp = nlp or build_nlp(job, verbose=verbose)
    sol = solve_nlp(nlp, initial_guess(nlp, start, on_seam=on_seam), progress=progress, label=f"optimizing {job.name}",
                    weights=weights, time_weight=time_weight, transit_scales=start_transit_scales(nlp, start))
    if not sol.success:
        raise InfeasibleError(failure(job, sol))
    return sol


__all__ = ["CONTINUATION", "CONTINUATION_TOLERANCE", "failure", "lighter_regularizer", "multistart", "optimize",
           "optimize_from", "prepare_workers", "seams_first_start", "solution_key", "solve_starts"]

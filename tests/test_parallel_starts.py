"""The multi-start in worker processes: the same solution as in one process, start by start."""

import numpy as np

from omniwmr_opt import pool
from omniwmr_opt import solve as solve_module
from omniwmr_opt.pool import prestart
from omniwmr_opt.problem import problem_from_dict
from omniwmr_opt.solve import plan_problem

from .conftest import problem_data


def test_starts_in_two_processes_give_the_plan_of_one(tmp_path, monkeypatch):
    """Case 1a on a coarse grid over every basin: solved in two worker processes (the NLP loaded there from
    the disk cache) and in this one, every start reports the same status, iterations and objective, and the
    chosen plan is the same to the last bit; so does a multi-start on a pool started ahead (``solve``'s
    workers import while it prepares the problem), which it takes although it was started larger than
    the one worker the multi-start needs (a command starts one per core but one)."""
    monkeypatch.setenv("OMNIWMR_OPT_CACHE", str(tmp_path / "cache"))
    problem = problem_from_dict(problem_data("case1_straight_440", {"solver.nodes": 20}))
    serial, pooled = (plan_problem(problem, "optimized", progress=False, workers=w)["optimized"] for w in (1, 2))
    prestart(2, "omniwmr_opt.planners.multistart")
    prepared = []
    real_prepare = solve_module.prepare_workers
    monkeypatch.setattr(solve_module, "prepare_workers", lambda p: prepared.append(p) or real_prepare(p))
    ahead = plan_problem(problem, "optimized", progress=False, workers=2)["optimized"]
    assert len(prepared) == 1 and prepared[0] is problem  # the object the multi-start's tasks pickle
    assert not pool._prestarted  # taken (and shut down) by the multi-start
    solved = [r for r in serial.summary["starts"] if r.get("objective") is not None]
    assert len(solved) >= 2  # the pool had work to share
    for other in (pooled, ahead):
        for a, b in zip(serial.summary["starts"], other.summary["starts"]):
            assert (a["start"], a.get("status"), a.get("iterations"), a.get("objective"), a.get("chosen")) == \
                   (b["start"], b.get("status"), b.get("iterations"), b.get("objective"), b.get("chosen"))
        for field in ("q", "qd", "qdd", "tau_arm", "tau_wheel"):
            np.testing.assert_array_equal(getattr(serial.plan, field), getattr(other.plan, field))


def test_an_iteration_budget_drops_only_lagging_starts_and_keeps_the_plan(tmp_path, monkeypatch):
    """Case 1a on a coarse grid, every basin: with a first iteration budget that some starts need more
    than, the starts that converge within it are what an unbudgeted solve gives, a start dropped at it is
    above the best converged objective by more than the margin, every other one is re-solved to the
    unbudgeted solve's objective exactly, and the chosen plan is the same to the last bit."""
    from omniwmr_opt.planners import multistart

    monkeypatch.setenv("OMNIWMR_OPT_CACHE", str(tmp_path / "cache"))
    problem = problem_from_dict(problem_data("case1_straight_440", {"solver.nodes": 20}))
    monkeypatch.setattr(multistart, "START_BUDGET", 10_000)
    free = plan_problem(problem, "optimized", progress=False)["optimized"]
    rows = {r["start"]: r for r in free.summary["starts"] if r.get("objective") is not None}
    needed = sorted(r["iterations"] for r in rows.values())
    budget = needed[0] + 1  # the quickest converges within it, the slower ones do not
    assert budget < needed[-1]
    monkeypatch.setattr(multistart, "START_BUDGET", budget)
    budgeted = plan_problem(problem, "optimized", progress=False)["optimized"]
    got = {r["start"]: r for r in budgeted.summary["starts"] if r["start"] in rows}
    leader = min(r["objective"] for name, r in got.items() if r["status"] != "pruned" and rows[name]["iterations"] <= budget)
    for name, row in got.items():
        if rows[name]["iterations"] <= budget:  # converged within the budget: untouched
            assert (row["objective"], row["iterations"]) == (rows[name]["objective"], rows[name]["iterations"])
        elif row["status"] == "pruned":
            assert row["objective"] > leader * (1 + multistart.PRUNE_MARGIN)
        else:  # re-solved from its start: IPOPT's unbudgeted path, the budget's iterations added
            assert row["objective"] == rows[name]["objective"]
            assert row["iterations"] == rows[name]["iterations"] + budget
    statuses = {row["status"] for row in got.values()}
    assert "pruned" in statuses and any(r["iterations"] > rows[n]["iterations"] for n, r in got.items())  # both paths
    for field in ("q", "qd", "qdd", "tau_arm", "tau_wheel"):
        np.testing.assert_array_equal(getattr(free.plan, field), getattr(budgeted.plan, field))


def _worker_nlp_cache_after(source: bytes):
    """In a worker: its NLP of ``source``, and the cache's counts after it was asked for."""
    from omniwmr_opt.planners import multistart

    nlp = multistart.worker_nlp(source)
    info = multistart.worker_nlp.cache_info()
    return nlp.n_x, (info.hits, info.misses)


def test_workers_started_ahead_build_the_nlp_their_starts_use(tmp_path, monkeypatch):
    """``prepare_workers`` has a worker started ahead build the NLP of the problem at its own grid, under the
    same key as the NLP the multi-start then hands it (:func:`nlp_source` of the NLP this process builds):
    the starts find it built (a hit), and a problem at another grid does not (a miss)."""
    from omniwmr_opt.planners.multistart import nlp_source, prepare_workers, problem_source
    from omniwmr_opt.planners.nlp import build_nlp

    monkeypatch.setenv("OMNIWMR_OPT_CACHE", str(tmp_path / "cache"))
    problem = problem_from_dict(problem_data("case1_straight_440", {"solver.nodes": 12}))
    nlp = build_nlp(problem)
    assert problem_source(problem) == nlp_source(nlp)
    assert problem_source(problem, 16) == nlp_source(build_nlp(problem, 16)) != nlp_source(nlp)
    assert prepare_workers(problem) == 0  # nothing started ahead: nothing asked
    prestart(1, "omniwmr_opt.planners.multistart")
    assert prepare_workers(problem) == 1
    workers = pool.started_pool(1)
    try:
        n_x, info = workers.submit(_worker_nlp_cache_after, nlp_source(nlp)).result()
        assert (n_x, info) == (nlp.n_x, (1, 1))  # built by the preparation, found by the start
        _, info = workers.submit(_worker_nlp_cache_after, problem_source(problem, 16)).result()
        assert info == (1, 2)
    finally:
        workers.shutdown()


def test_one_start_prepares_no_worker(tmp_path, monkeypatch):
    """With ``solver.starts: single`` the one start is solved in the command's process: no worker is asked
    to build an NLP it would never use (the exit would wait for it)."""
    monkeypatch.setenv("OMNIWMR_OPT_CACHE", str(tmp_path / "cache"))
    prepared = []
    monkeypatch.setattr(solve_module, "prepare_workers", prepared.append)
    problem = problem_from_dict(problem_data("case1_straight_440", {"solver.nodes": 20, "solver.starts": "single"}))
    assert plan_problem(problem, "optimized", progress=False, workers=2)["optimized"].plan is not None
    assert prepared == []


def test_workers_forked_at_a_commands_start_give_the_plan_of_one_process(tmp_path):
    """The CLI starts its workers before CasADi is loaded, so on Linux they are forked
    (:func:`omniwmr_opt.pool.fork_safe`): a solve in two processes started so writes the plan one process
    writes, to the last digit."""
    import os
    import subprocess
    import sys

    import yaml

    problem = tmp_path / "case1.yaml"
    problem.write_text(yaml.safe_dump(problem_data("case1_straight_440", {"solver.nodes": 20, "output.plots": False})))
    # the child reports how each pool it starts is started, then runs the command as the script does
    code = ("import sys; from omniwmr_opt import pool; from omniwmr_opt.cli import main\n"
            "real = pool.process_pool\n"
            "def recorded(workers=None, start_method='spawn'):\n"
            "    print('pool', start_method, flush=True)\n"
            "    return real(workers, start_method)\n"
            "pool.process_pool = recorded\n"
            "sys.exit(main(sys.argv[1:]))")
    env = {**os.environ, "OMNIWMR_OPT_CACHE": str(tmp_path / "cache"), "MPLBACKEND": "Agg"}
    pools = {}
    for workers in (1, 2):
        out = subprocess.run([sys.executable, "-c", code, "solve", str(problem), "--planner", "optimized", "--quiet",
                              "--workers", str(workers), "--out", str(tmp_path / f"w{workers}")],
                             env=env, check=True, capture_output=True, text=True).stdout
        pools[workers] = [line.split()[1] for line in out.splitlines() if line.startswith("pool ")]
    assert pools == {1: [], 2: ["fork" if sys.platform.startswith("linux") else "spawn"]}
    plans = [(tmp_path / f"w{w}" / "optimized" / "plan.csv").read_text() for w in (1, 2)]
    assert plans[0] == plans[1]


def test_forking_is_safe_only_before_casadi_and_beside_no_thread():
    import subprocess
    import sys

    code = ("import threading, time; from omniwmr_opt import pool; a = pool.fork_safe(); "
            "t = threading.Thread(target=time.sleep, args=(0.5,)); t.start(); b = pool.fork_safe(); t.join(); "
            "import casadi; print(a, b, pool.fork_safe())")
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True).stdout.split()
    assert out == [str(sys.platform.startswith("linux")), "False", "False"]

"""What a command imports before it starts its worker processes, and the work left for a wait.

The CLI starts the optimizer's worker processes as soon as it runs, and those import the package while the
command does; anything heavy imported before that start (CasADi, pydantic, the model) delays every start
of the multi-start. matplotlib is not needed before the figures, so the solve imports it while it waits for
its last starts (:func:`omniwmr_opt.pool.while_waiting`).
"""

import subprocess
import sys
import threading

import pytest

import omniwmr_opt
from omniwmr_opt import pool


def loaded_after(statement: str) -> set[str]:
    """The top-level modules loaded in a fresh interpreter after ``statement``."""
    code = f"{statement}\nimport sys\nprint(' '.join(sorted({{m.split('.')[0] for m in sys.modules}})))"
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True).stdout
    return set(out.split())


def test_the_cli_module_loads_no_casadi_pydantic_or_matplotlib():
    loaded = loaded_after("import omniwmr_opt.cli")
    assert not loaded & {"casadi", "pydantic", "matplotlib", "yaml"}


def test_the_solve_module_loads_no_matplotlib():
    loaded = loaded_after("import omniwmr_opt.solve")
    assert "casadi" in loaded and "matplotlib" not in loaded


def test_every_public_name_resolves_from_its_module():
    for name in omniwmr_opt.__all__:
        value = getattr(omniwmr_opt, name)
        assert getattr(value, "__module__", "").startswith(f"omniwmr_opt.{omniwmr_opt._EXPORTS[name]}")
    assert set(omniwmr_opt.__all__) <= set(dir(omniwmr_opt))
    with pytest.raises(AttributeError, match="no attribute 'plan_from_nothing'"):
        omniwmr_opt.plan_from_nothing  # noqa: B018


def test_work_left_for_a_wait_runs_once_and_only_within_its_block():
    ran = []
    with pool.while_waiting(lambda: ran.append("a")):
        with pool.while_waiting(lambda: 1 / 0):  # an error is dropped: the caller does the work again
            pool.waiting()
            pool.waiting()
        assert ran == ["a"]
    with pool.while_waiting(lambda: ran.append("b")):
        pass
    pool.waiting()  # left after its block: not run
    assert ran == ["a"]


def test_a_multistart_that_waits_for_its_workers_does_the_work_left(monkeypatch):
    """``solve_in_processes`` runs the work left once its own share of starts is done and a worker's is
    not (here: the one worker's start outlasts this process's, which has no start left to take)."""
    from concurrent.futures import Future

    from omniwmr_opt.planners import multistart

    order = []

    class OneWorker:
        def submit(self, fn, task):
            self.future = Future()
            order.append("submitted")
            # the start ends in 5 s whatever happens: a multi-start that does not do the work fails, not hangs
            self.timer = threading.Timer(5.0, finish, args=("worker done alone",))
            self.timer.start()
            return self.future

        def shutdown(self, wait=True, cancel_futures=False):
            pass

    worker = OneWorker()
    monkeypatch.setattr(multistart, "started_pool", lambda n: worker)
    monkeypatch.setattr(multistart, "nlp_source", lambda nlp: b"")
    monkeypatch.setattr(multistart, "compile_first", lambda *a: None)
    monkeypatch.setattr(multistart, "solve_start", lambda *a: order.append("local start") or ("sol", {}))

    def finish(event):
        if not worker.future.done():
            order.append(event)
            worker.future.set_result(({}, {"x": [], "transit_scales": []}))

    def left_work():
        order.append("waited")
        worker.timer.cancel()
        finish("worker done")  # the worker's start ends while this process waits

    class NLP:
        n_x = 0

    monkeypatch.setattr(multistart, "verify", lambda nlp, x, scales: "verified")
    monkeypatch.setattr(multistart, "Solution", lambda verified, nlp, **fields: ("remote", verified))
    with pool.while_waiting(left_work):
        solved = multistart.solve_in_processes(NLP(), ["s0", "s1"], None, None, workers=2)
    assert order == ["submitted", "local start", "waited", "worker done"]
    assert solved[1] == ("sol", {}) and solved[0] == (("remote", "verified"), {})


def test_the_heap_is_frozen_only_while_writing_and_a_callers_freeze_is_kept():
    import gc

    from omniwmr_opt.solve import heap_frozen

    assert gc.get_freeze_count() == 0
    with heap_frozen():
        assert gc.get_freeze_count() > 0
    assert gc.get_freeze_count() == 0  # everything collectable again
    gc.freeze()
    try:
        frozen = gc.get_freeze_count()
        with heap_frozen():
            pass
        assert gc.get_freeze_count() == frozen  # the caller's freeze left as it was
    finally:
        gc.unfreeze()

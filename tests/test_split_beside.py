"""Figures rendered half beside, half here (pool.split_beside): the results in order, the errors raised, the
plots the same files as rendered in turn."""

import filecmp
import os
import sys
import threading
from pathlib import Path

import pytest

from omniwmr_opt import pool
from omniwmr_opt.pool import split_beside
from omniwmr_opt.problem import load_problem
from omniwmr_opt.report.plots import plan_plots, plot_tasks
from omniwmr_opt.solve import as_job, run_baseline


def _pid_and(value):
    return os.getpid(), value


def _fail(message):
    raise ValueError(message)


def test_results_in_the_order_of_the_tasks_the_odd_ones_from_a_child():
    out = split_beside([(_pid_and, (k,)) for k in range(5)])
    assert [v for _, v in out] == list(range(5))
    assert {pid for pid, _ in out[::2]} == {os.getpid()}
    if sys.platform.startswith("linux"):  # forked there; elsewhere inline
        assert os.getpid() not in {pid for pid, _ in out[1::2]}


@pytest.mark.parametrize("failing", [0, 1])
def test_an_error_in_either_half_is_raised_here(failing):
    tasks = [(_pid_and, (0,)), (_pid_and, (1,)), (_pid_and, (2,))]
    tasks[failing] = (_fail, (f"task {failing}",))
    with pytest.raises(ValueError, match=f"task {failing}"):
        split_beside(tasks)


def test_one_task_runs_here():
    assert split_beside([(_pid_and, ("only",))]) == [(os.getpid(), "only")]
    assert split_beside([]) == []


def test_the_plots_rendered_half_beside_are_the_files_rendered_in_turn(tmp_path):
    problem = load_problem(Path(__file__).resolve().parents[1] / "problems" / "case2_zigzag_offset.yaml")
    result = run_baseline(problem)
    job = as_job(problem)
    (tmp_path / "turn").mkdir()
    (tmp_path / "split").mkdir()
    in_turn = plan_plots(result.job_plan, job, tmp_path / "turn", "baseline")
    split = split_beside(plot_tasks(result.job_plan, job, tmp_path / "split", "baseline"))
    assert [p.name for p in split] == [p.name for p in in_turn] and len(split) >= 6
    for a, b in zip(in_turn, split):
        assert filecmp.cmp(a, b, shallow=False), a.name


def _write_after(path, seconds):
    import time

    time.sleep(seconds)
    Path(path).write_text("done")
    return path


def test_an_error_here_is_raised_once_the_child_has_ended(tmp_path):
    marker = tmp_path / "child.txt"
    with pytest.raises(ValueError, match="here"):
        split_beside([(_fail, ("here",)), (_write_after, (marker, 0.5))])
    assert marker.read_text() == "done"


def test_where_nothing_forks_a_failed_half_leaves_the_other_unrun(tmp_path, monkeypatch):
    monkeypatch.setattr(pool.sys, "platform", "darwin")
    marker = tmp_path / "never.txt"
    with pytest.raises(ValueError, match="here"):
        split_beside([(_fail, ("here",)), (_write_after, (marker, 0.0))])
    assert not marker.exists()
    assert split_beside([(_pid_and, (0,)), (_pid_and, (1,))]) == [(os.getpid(), 0), (os.getpid(), 1)]


def test_a_child_beside_leaves_no_helper_thread_here(tmp_path):
    """A second child forked while the first renders copies no thread of this process (Python warns of forks
    from a multi-threaded process, and a lock held by a thread stays held in the child)."""
    before = threading.active_count()
    first = pool.beside(_write_after, tmp_path / "a.txt", 0.5)
    assert threading.active_count() == before
    second = pool.beside(_write_after, tmp_path / "b.txt", 0.0)
    assert second.result() == tmp_path / "b.txt" and first.result() == tmp_path / "a.txt"


def test_a_child_that_dies_is_an_error_here():
    with pytest.raises(RuntimeError, match="exited with code 3"):
        pool.beside(os._exit, 3).result()

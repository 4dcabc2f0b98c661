"""The multi-start in worker processes: the same solution as in one process, start by start."""

import numpy as np

from omniwmr_opt.problem import problem_from_dict
from omniwmr_opt.solve import plan_problem

from .conftest import problem_data


def test_starts_in_two_processes_give_the_plan_of_one(tmp_path, monkeypatch):
    """Case 1a on a coarse grid over every basin: solved in two worker processes (the NLP loaded there from
    the disk cache) and in this one, every start reports the same status, iterations and objective, and the
    chosen plan is the same to the last bit."""
    monkeypatch.setenv("OMNIWMR_OPT_CACHE", str(tmp_path / "cache"))
    problem = problem_from_dict(problem_data("case1_straight_440", {"solver.nodes": 20}))
    serial, pooled = (plan_problem(problem, "optimized", progress=False, workers=w)["optimized"] for w in (1, 2))
    solved = [r for r in serial.summary["starts"] if r.get("objective") is not None]
    assert len(solved) >= 2  # the pool had work to share
    for a, b in zip(serial.summary["starts"], pooled.summary["starts"]):
        assert (a["start"], a.get("status"), a.get("iterations"), a.get("objective"), a.get("chosen")) == \
               (b["start"], b.get("status"), b.get("iterations"), b.get("objective"), b.get("chosen"))
    for field in ("q", "qd", "qdd", "tau_arm", "tau_wheel"):
        np.testing.assert_array_equal(getattr(serial.plan, field), getattr(pooled.plan, field))

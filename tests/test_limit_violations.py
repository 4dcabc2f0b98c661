"""The limit detector behind every "0 limit violations": shown plans that break each kind of limit
once, at a known time and actuator, in either direction, it reports exactly that and nothing else."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from omniwmr_opt.planners import baseline_plan
from omniwmr_opt.problem import load_problem
from omniwmr_opt.report.summary import limit_violations, plan_summary

PROBLEM = Path(__file__).resolve().parents[1] / "problems" / "case1_straight_440.yaml"


@pytest.fixture(scope="module")
def legal():
    """The paper's case 1a baseline, which holds every limit, with the clearance columns the optimizer
    adds (reach margin, keep-out clearance) set to safe values."""
    problem = load_problem(PROBLEM)
    plan = baseline_plan(problem)
    n = len(plan.t)
    lim = problem.limits
    extras = {**plan.extras, "reach_margin": np.full(n, lim.reach_margin + 0.05),
              "keepout_clearance": np.full(n, lim.keepout_clearance + 0.05)}
    plan = replace(plan, extras=extras)
    assert limit_violations(plan, lim) == []
    return problem, plan


def _with(plan, field, column, k, value):
    """A copy of ``plan`` whose ``field`` (array name, or extras key) has ``value`` at sample k."""
    if field in plan.extras:
        col = plan.extras[field].copy()
        col[k] = value
        return replace(plan, extras={**plan.extras, field: col})
    arr = getattr(plan, field).copy()
    arr[k, column] = value
    return replace(plan, **{field: arr})


# (limit name, where, plan field, column, value from the limits: (limits, sign) -> value, reported value)
CASES = {
    "joint position above": ("joint position", "q3", "q", 5, lambda lim: lim.joint_position[2, 1] + 0.01),
    "joint position below": ("joint position", "q2", "q", 4, lambda lim: lim.joint_position[1, 0] - 0.01),
    "joint speed forward": ("joint speed", "q4", "qd", 6, lambda lim: 1.05 * lim.joint_speed[3]),
    "joint speed backward": ("joint speed", "q1", "qd", 3, lambda lim: -1.05 * lim.joint_speed[0]),
    "joint torque positive": ("joint torque", "q5", "tau_arm", 4, lambda lim: 1.02 * lim.joint_torque[4]),
    "joint torque negative": ("joint torque", "q2", "tau_arm", 1, lambda lim: -1.02 * lim.joint_torque[1]),
    "wheel speed": ("wheel speed", "RL", "omega_wheel", 2, lambda lim: -1.1 * lim.wheel_speed),
    "wheel torque": ("wheel torque", "FR", "tau_wheel", 1, lambda lim: 1.1 * lim.wheel_torque),
    "normal load": ("normal load", "RR", "normal_loads", 3, lambda lim: lim.min_normal_load - 1.0),
    "reach margin": ("reach margin", "wrist", "reach_margin", None, lambda lim: lim.reach_margin - 0.002),
    "keep-out": ("keep-out clearance", "platform", "keepout_clearance", None,
                 lambda lim: lim.keepout_clearance - 0.003),
}


@pytest.mark.parametrize("case", CASES)
def test_each_broken_limit_is_reported_once_with_its_time(legal, case):
    problem, plan = legal
    limit, where, field, column, value = CASES[case]
    lim = problem.limits
    k = int(0.37 * len(plan.t))  # an interior sample, neither end nor a knot by design
    broken = _with(plan, field, column, k, value(lim))
    found = limit_violations(broken, lim)
    assert [(v.limit, v.where) for v in found] == [(limit, where)], found
    v = found[0]
    assert v.time == pytest.approx(plan.t[k], abs=1e-12)
    reported = np.rad2deg(value(lim)) if limit == "joint position" else value(lim)
    assert v.value == pytest.approx(reported, rel=1e-12)
    assert f"t = {plan.t[k]:.2f} s" in v.describe()
    # and the summary every report is written from carries it
    assert len(plan_summary(broken, problem, "test")["limit_violations"]) == 1


def test_worst_sample_is_the_one_reported(legal):
    """Two excursions of one actuator: the larger one's time is reported."""
    problem, plan = legal
    lim = problem.limits
    n = len(plan.t)
    broken = _with(plan, "tau_arm", 1, n // 5, 1.01 * lim.joint_torque[1])
    broken = _with(broken, "tau_arm", 1, 3 * n // 4, -1.2 * lim.joint_torque[1])
    (v,) = limit_violations(broken, lim)
    assert v.time == pytest.approx(plan.t[3 * n // 4]) and v.value == pytest.approx(-1.2 * lim.joint_torque[1])


def test_values_at_the_limit_are_not_violations(legal):
    problem, plan = legal
    lim = problem.limits
    k = len(plan.t) // 2
    at = _with(plan, "tau_wheel", 0, k, -lim.wheel_torque)
    at = _with(at, "q", 3, k, lim.joint_position[0, 0])
    at = _with(at, "normal_loads", 2, k, lim.min_normal_load)
    assert limit_violations(at, lim) == []

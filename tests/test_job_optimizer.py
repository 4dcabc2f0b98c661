"""The multi-phase job optimizer: free phase durations against a closed-form minimum time, and jobs
planned end to end (fine-grid clearance, seam error, limits)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from omniwmr_opt.dynamics import evaluate_coupled
from omniwmr_opt.planners.job_nlp import Phase, build_job_nlp
from omniwmr_opt.planners.job_optimizer import solve_job_nlp
from omniwmr_opt.planners.nlp import LIMIT_MARGIN
from omniwmr_opt.problem import problem_from_dict
from omniwmr_opt.problem.job import Job, TransitLimits, TransitSpec

ROOT = Path(__file__).resolve().parents[1]
POSTURE = np.array([0.0, 0.5, -1.2, -0.8, 0.0])  # rad: a comfortable elbow-up posture
FAR = np.array([-2.0, 0.0, 0.0])  # platform pose (m, m, rad) well clear of the workpiece


def _base_inertia(model) -> float:
    """M11 (kg·m²): the base joint's torque per rad/s² of its own acceleration, the platform held."""
    q = np.concatenate([FAR, POSTURE])[None]
    zero = np.zeros_like(q)
    unit = zero.copy()
    unit[0, 3] = 1.0
    tau0 = evaluate_coupled(model, q, zero, zero, np.array([0.125, 0.0]))["tau_arm"][0, 0]
    assert abs(tau0) < 1e-9  # the base axis is vertical: gravity puts no torque on it
    return float(evaluate_coupled(model, q, zero, unit, np.array([0.125, 0.0]))["tau_arm"][0, 0])


def _single_joint_job(torque_q1: float) -> Job:
    data = yaml.safe_load((ROOT / "problems" / "case1_straight_440.yaml").read_text())
    data["limits"] = {**data.get("limits", {}), "joint_torque": [torque_q1, 50.0, 50.0, 50.0, 50.0],
                      "wheel_torque": 100.0}
    data.pop("platform", None)
    problem = problem_from_dict(data)
    fast = np.full(5, 100.0)  # rad/s, rad/s², rad/s³: no kinematic limit binds, only the torque
    limits = TransitLimits(fast, fast, fast, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 1000.0)
    transit = TransitSpec(lift_height=0.05, retract_distance=0.1, min_duration=0.1, max_duration=20.0, nodes=20,
                          limits=limits)
    return Job("single_joint", "", None, (problem,), transit, None)


@pytest.mark.parametrize("swing", [0.6, 1.2])
def test_free_duration_matches_bang_bang_minimum_time(swing):
    """One free-duration phase in which only the base joint turns by ``swing`` rad from rest to rest
    under |τ1| <= τ_max, everything else held: with only the time weighted, the optimum is bang-bang,
    T* = 2 sqrt(swing · M11 / τ_max) (M11 constant: it does not depend on q1). The collocation's
    continuous q̈ needs one interval to switch and the limit holds 0.5 % inside, so T* <= T <= 1.02 T*."""
    scratch = _single_joint_job(1.0)
    m11 = _base_inertia(scratch.model)
    t_star_target = 2.5  # s: choose τ_max so that the answer is of this order
    tau_max = 4 * swing * m11 / t_star_target**2
    job = _single_joint_job(tau_max)
    t_ref = 5.0
    # 21 intervals: the switch falls on an interval's midpoint, where the quadratic q̈ through (+, 0, -)
    # is a straight line (on a node, the quadratics beside it would overshoot the limit by 12 %)
    n_pts = 43
    nodes = np.linspace(0.0, 1.0, 22)
    phase = Phase("move", 0, job.seams[0], nodes, np.arange(n_pts), t_ref, duration_var=0, free=True)
    tau = np.linspace(0.0, 1.0, n_pts)
    q = np.tile(np.concatenate([FAR, POSTURE])[:, None], (1, n_pts))
    q[3] = swing * (3 * tau**2 - 2 * tau**3)  # a smooth start, far from the optimum's shape
    nlp = build_job_nlp(job, q, [t_ref], phases=[phase])
    lbx, ubx = nlp.mount_bounds()

    def pin(name, rows, cols, value):
        s, shape = nlp.layout[name]
        lo, hi = lbx[s].reshape(shape, order="F"), ubx[s].reshape(shape, order="F")
        lo[np.ix_(rows, cols)] = hi[np.ix_(rows, cols)] = value
        lbx[s], ubx[s] = lo.ravel(order="F"), hi.ravel(order="F")

    held = [0, 1, 2, 4, 5, 6, 7]
    every = np.arange(n_pts)
    pin("q", held, every, q[held][:, :1])
    pin("v", held, every, 0.0)
    pin("a", held, every, 0.0)
    pin("q", [3], [0], 0.0)
    pin("q", [3], [n_pts - 1], swing)
    pin("v", [3], [0, n_pts - 1], 0.0)  # from rest to rest; the acceleration may jump at both ends (bang-bang)
    v = swing * (6 * tau - 6 * tau**2)  # normalized time: d/dτ
    a = swing * (6 - 12 * tau)
    x0 = nlp.pack({"q": q, "v": np.vstack([np.zeros((3, n_pts)), v, np.zeros((4, n_pts))]),
                   "a": np.vstack([np.zeros((3, n_pts)), a, np.zeros((4, n_pts))]), "r": [1.0],
                   "mount": [0.125, 0.0], "p_joint": np.ones(5) * 0.5, "p_wheel": np.ones(4) * 0.5, "P": [0.5, 0.5]})
    sol = solve_job_nlp(nlp, x0, (lbx, ubx), progress=False, weights=(0.0, 0.0), time_weight=1.0)
    assert sol.success, sol.status
    duration = sol.job_plan.cycle_time
    t_star = 2 * np.sqrt(swing * m11 / tau_max)
    t_star_held = 2 * np.sqrt(swing * m11 / (tau_max * (1 - LIMIT_MARGIN)))
    assert t_star * (1 - 1e-3) <= duration <= 1.02 * t_star_held, (duration, t_star)
    plan = sol.job_plan.plan
    # on the fine grid: the turn is complete, the torque within its limit, the others at rest
    assert plan.q[-1, 3] == pytest.approx(swing, abs=1e-6)
    assert np.abs(plan.tau_arm[:, 0]).max() <= tau_max * (1 + 1e-6)
    assert np.abs(plan.qd[:, [0, 1, 2, 4, 5, 6, 7]]).max() < 1e-9

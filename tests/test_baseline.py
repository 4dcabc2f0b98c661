"""The paper's baseline planner: physics of its plans, and agreement with the `torques` command."""

from pathlib import Path

import numpy as np
import pytest

from omniwmr_opt.cli import main
from omniwmr_opt.dynamics import wheel_torque_parts
from omniwmr_opt.dynamics.mecanum import traction_torques
from omniwmr_opt.plan import ACCELERATIONS, COORDINATES, VELOCITIES, plan_from_csv
from omniwmr_opt.planners import baseline_plan
from omniwmr_opt.planners.baseline import knot_times
from omniwmr_opt.problem import load_problem

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"


@pytest.fixture(scope="module")
def case440():
    problem = load_problem(PROBLEMS / "case1_straight_440.yaml")
    return problem, baseline_plan(problem)


@pytest.fixture(scope="module")
def zigzag():
    problem = load_problem(PROBLEMS / "case2_zigzag_cg.yaml")
    return problem, baseline_plan(problem)


def test_stationary_platform_wheels_only_hold_the_chassis(case440):
    problem, plan = case440
    model = problem.model
    np.testing.assert_array_equal(plan.qd[:, :3], 0.0)
    np.testing.assert_array_equal(plan.omega_wheel, 0.0)
    parts = wheel_torque_parts(model, plan.q, plan.qd, plan.qdd, plan.mount_offset)
    np.testing.assert_array_equal(parts["rolling_resistance"], 0.0)
    traction = np.array([np.asarray(traction_torques(model.platform, f)).ravel() for f in plan.planar_wrench])
    np.testing.assert_allclose(plan.tau_wheel, traction, rtol=0, atol=1e-15)
    # the loads carry the weight plus the arm's vertical momentum rate (a few mN at 6 mm/s)
    weight = model.total_mass * model.gravity
    np.testing.assert_allclose(plan.normal_loads.sum(1), weight, rtol=1e-5)


def test_time_law_respects_its_limits(zigzag):
    problem, plan = zigzag
    t = np.linspace(0, problem.duration, 20001)
    s, sd, sdd = problem.seam_law.sample(t)
    timing = problem.spec.timing
    assert np.abs(sd).max() <= timing.max_speed * (1 + 1e-9)
    assert np.abs(sdd).max() <= timing.max_acceleration * (1 + 1e-9)
    jerk = np.diff(sdd) / np.diff(t)
    assert np.abs(jerk).max() <= timing.max_jerk * (1 + 1e-6)
    assert s[0] == 0 and s[-1] == pytest.approx(problem.seam.length, abs=1e-12)
    # at rest at every corner and the cruise speed is the welding speed everywhere
    _, sd_corner, _ = problem.seam_law.sample(problem.seam_law.segment_times)
    np.testing.assert_allclose(sd_corner, 0.0, atol=1e-12)
    assert problem.seam_law.segment_peak_speeds == pytest.approx(problem.seam_law.cruise_speed, rel=1e-9)


def test_torch_on_the_seam_at_knots_and_off_between(zigzag):
    problem, plan = zigzag
    knots = np.isin(plan.t, knot_times(problem))
    assert knots.sum() == len(knot_times(problem))
    assert plan.extras["tracking_error"][knots].max() < 1e-9  # IK is exact at the knots
    between = plan.extras["seam_error"][~knots].max()
    assert between > 1e-6  # the spline leaves the seam between knots, and the plan says so
    assert plan.extras["seam_error"].max() == between


def test_plan_sampled_ten_times_finer_than_knots(zigzag):
    problem, plan = zigzag
    assert len(plan.t) == 10 * (len(knot_times(problem)) - 1) + 1


def test_baseline_torques_equal_torques_command(case440, tmp_path):
    problem, plan = case440
    traj = tmp_path / "traj.csv"
    cols = {"t": plan.t}
    for names, arr in ((COORDINATES, plan.q), (VELOCITIES, plan.qd), (ACCELERATIONS, plan.qdd)):
        cols.update({n: arr[:, i] for i, n in enumerate(names)})
    with open(traj, "w") as fh:
        fh.write(",".join(cols) + "\n")
        np.savetxt(fh, np.column_stack(list(cols.values())), delimiter=",", fmt="%.17g")
    out = tmp_path / "torques.csv"
    assert main(["torques", str(traj), "--problem", str(PROBLEMS / "case1_straight_440.yaml"), "-o", str(out)]) == 0
    again = plan_from_csv(out)
    np.testing.assert_allclose(again.tau_arm, plan.tau_arm, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(again.tau_wheel, plan.tau_wheel, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(again.normal_loads, plan.normal_loads, rtol=1e-12)


def test_offset_case_runs_the_same_arm_trajectory():
    cg = baseline_plan(load_problem(PROBLEMS / "case2_zigzag_cg.yaml"))
    off = baseline_plan(load_problem(PROBLEMS / "case2_zigzag_offset.yaml"))
    np.testing.assert_allclose(off.q[:, 3:], cg.q[:, 3:], atol=1e-12)
    # the arm forward moves load onto the front wheels; the total is unchanged
    np.testing.assert_allclose(off.normal_loads.sum(1), cg.normal_loads.sum(1), rtol=1e-9)
    assert (off.normal_loads[:, :2] > cg.normal_loads[:, :2]).all()


def test_solve_writes_results(tmp_path):
    assert main(["solve", str(PROBLEMS / "case1_straight_440.yaml"), "--planner", "baseline",
                 "--out", str(tmp_path / "r")]) == 0
    folder = tmp_path / "r" / "baseline"
    for name in ("plan.csv", "summary.json", "top_view.png", "joint_angles.png", "joint_torques.png",
                 "wheels.png", "normal_loads.png", "animation.gif"):
        assert (folder / name).stat().st_size > 0
    assert not any(p.name.startswith(".") for p in (tmp_path / "r").iterdir())  # no temporary folder left

"""Plans of arms of any joint count downstream of the planners (issue 24, items 4 and 5): the plan table,
the trajectory reader, the summary, the comparison and the plots for the UR5 (6 joints) and the Panda (7).

The plans are made here without the planners: the torch tip on a short line seam at 13 knots by the
numerical IK (each knot's solution the reference of the next, so the branch stays put), a cubic spline per
joint in time, evaluated with ``evaluate_motion`` on a fine grid as every planner's plan is.
"""

from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.interpolate import CubicSpline

from omniwmr_opt.dynamics import arm_skeletons, skeleton_points, world_torch_ik
from omniwmr_opt.plan import PhasedPlan, PhaseSpan, plan_columns, plan_from_csv
from omniwmr_opt.planners.baseline import seam_targets
from omniwmr_opt.planners.evaluation import evaluate_motion
from omniwmr_opt.problem import load_problem
from omniwmr_opt.report.comparison import comparison_markdown, comparison_plot
from omniwmr_opt.report.plots import joint_labels, plan_plots
from omniwmr_opt.report.summary import plan_summary
from omniwmr_opt.trajectory import read_trajectory

ROOT = Path(__file__).resolve().parents[1]
ARMS = ROOT / "problems" / "arms"
TOOL = {"tip": [0.0, 0.0, 0.15], "axis": [0.0, 0.0, 1.0], "mass": 0.8, "com": [0.0, 0.0, 0.07]}
ARM_SPECS = {
    "ur5": {"urdf": str(ARMS / "ur5.urdf"), "base_link": "base_link", "tip_link": "tool0"},
    "panda": {"urdf": str(ARMS / "panda.urdf"), "base_link": "panda_link0", "tip_link": "panda_link8"},
}
JOINT_COUNT = {"ur5": 6, "panda": 7}
KNOTS = 13
SAMPLES = 121


def arm_problem_file(directory: Path, arm: str, duration: float = 6.0) -> Path:
    """Case 1a with the arm of ``arm`` (robot.arm), a 100 mm seam in ``duration`` s, the platform still."""
    data = yaml.safe_load((ROOT / "problems" / "case1_straight_440.yaml").read_text())
    data["name"] = f"{arm}_short_line"
    data["robot"] = {"arm": {**ARM_SPECS[arm], "tool": TOOL}}
    data["seam"] = {"type": "line", "start": [0.485, -0.05], "end": [0.485, 0.05]}
    data["timing"] = {"duration": duration, "max_acceleration": 0.05, "max_jerk": 0.5}
    path = Path(directory) / f"{arm}.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def ik_plan(problem, knots: int = KNOTS, samples: int = SAMPLES):
    """The arm's plan of the problem's seam (see module doc); the platform on the problem's path."""
    tk = np.linspace(0.0, problem.duration, knots)
    tip, axis, _ = seam_targets(problem, tk)
    pose, _, _ = problem.platform.pose(tk)
    q_arm, q_ref = [], None
    for k in range(knots):
        sol = world_torch_ik(problem.model, pose[k:k + 1], problem.mount_offset, tip[k:k + 1], axis[k:k + 1], q_ref=q_ref)
        assert sol.tip_error[0] < 1e-9
        q_ref = sol.q[0]
        q_arm.append(q_ref)
    spline = CubicSpline(tk, np.column_stack([pose, np.array(q_arm)]), axis=0)
    t = np.linspace(0.0, problem.duration, samples)
    return evaluate_motion(problem, t, spline(t), spline(t, 1), spline(t, 2), problem.mount_offset)


def arm_case_with_table(arm: str, directory: Path, table=("plan.csv",)):
    """(arm name, problem file, problem, plan, its plan.csv at ``directory``/``table``) of a test arm."""
    path = arm_problem_file(directory, arm)
    problem = load_problem(path)
    plan = ik_plan(problem)
    out = directory.joinpath(*table)
    out.parent.mkdir(parents=True, exist_ok=True)
    return arm, path, problem, plan, plan.to_csv(out)


@pytest.fixture(scope="module", params=sorted(ARM_SPECS))
def arm_case(request, tmp_path_factory):
    """(arm name, its problem, its plan)."""
    problem = load_problem(arm_problem_file(tmp_path_factory.mktemp(request.param), request.param))
    return request.param, problem, ik_plan(problem)


def test_the_plan_is_of_the_arms_joint_count(arm_case):
    arm, problem, plan = arm_case
    n = JOINT_COUNT[arm]
    assert problem.model.arm.n_joints == n and plan.n_joints == n
    assert plan.q.shape == (SAMPLES, 3 + n) and plan.tau_arm.shape == (SAMPLES, n)
    assert plan.joint_names == tuple(f"q{i}" for i in range(1, n + 1))
    assert plan.extras["seam_error"].max() < 2e-4  # the spline between the knots leaves the line a little


def test_csv_round_trip_keeps_every_column_and_value(arm_case, tmp_path):
    arm, _, plan = arm_case
    n = JOINT_COUNT[arm]
    path = plan.to_csv(tmp_path / "plan.csv")
    header = path.read_text().splitlines()[0].split(",")
    expected = plan_columns(n)
    assert tuple(header[:len(expected)]) == expected
    for group in ("q", "dq", "ddq", "tau"):
        assert [h for h in header if h.startswith(group) and h[len(group):].isdigit()] == \
            [f"{group}{i}" for i in range(1, n + 1)]
    back = plan_from_csv(path)
    assert back.n_joints == n
    before, after = plan.columns(), back.columns()
    assert list(after) == list(before)
    for name, values in before.items():
        np.testing.assert_array_equal(after[name], values, err_msg=name)
    motion = read_trajectory(path)
    for attr in ("q", "qd", "qdd"):
        np.testing.assert_array_equal(getattr(motion, attr), getattr(plan, attr))


def test_a_table_missing_one_joint_is_refused_naming_it(arm_case, tmp_path):
    arm, _, plan = arm_case
    n = JOINT_COUNT[arm]
    cols = plan.columns()
    del cols[f"tau{n - 1}"]
    path = tmp_path / "broken.csv"
    path.write_text(",".join(cols) + "\n" + "\n".join(",".join(f"{v:.17g}" for v in row)
                                                     for row in np.column_stack(list(cols.values()))) + "\n")
    from omniwmr_opt.errors import ProblemError

    with pytest.raises(ProblemError, match=rf"missing column\(s\) \['tau{n - 1}'\]"):
        plan_from_csv(path)


def test_summary_has_one_row_per_joint_with_the_plans_own_peaks(arm_case):
    arm, problem, plan = arm_case
    n = JOINT_COUNT[arm]
    s = plan_summary(plan, problem, "baseline")
    assert list(s["joints"]) == [f"q{i}" for i in range(1, n + 1)]
    peaks = np.abs(plan.tau_arm).max(axis=0)
    limits = problem.model.arm.torque_limits
    assert len(limits) == n
    for j, row in enumerate(s["joints"].values()):
        assert row["peak_torque_Nm"] == peaks[j]
        assert row["torque_limit_Nm"] == limits[j]
        assert row["peak_torque_normalized"] == pytest.approx(peaks[j] / limits[j], rel=1e-15)
        assert row["peak_speed_rad_s"] == np.abs(plan.qd[:, 3 + j]).max()
    assert s["peak_joint_torque_normalized"] == pytest.approx(np.max(peaks / limits), rel=1e-15)
    assert s["limit_violations"] == []
    assert s["min_reach_margin_m"] > 0  # the URDF arm's reach measure (m/rad), away from a singularity


def test_a_violated_seventh_joint_is_named(arm_case):
    """limit_violations names the last joint of the plan's own arm when only that one is over its limit."""
    arm, problem, plan = arm_case
    from dataclasses import replace

    n = JOINT_COUNT[arm]
    peaks = np.abs(plan.tau_arm).max(axis=0)
    torque = problem.limits.joint_torque.copy()
    torque[-1] = 0.5 * peaks[-1]
    s = plan_summary(plan, replace(problem, limits=replace(problem.limits, joint_torque=torque)), "baseline")
    torques = [v for v in s["limit_violations"] if v["limit"] == "joint torque"]
    assert [v["where"] for v in torques] == [f"q{n}"]


def test_comparison_lists_every_joint(arm_case, tmp_path):
    arm, problem, plan = arm_case
    n = JOINT_COUNT[arm]
    s = plan_summary(plan, problem, "baseline")
    text = comparison_markdown(problem.name, s, s)
    for i in range(1, n + 1):
        assert f"\n| q{i} | " in text
    assert f"\n| q{n + 1} | " not in text
    assert comparison_plot(problem.name, s, s, tmp_path / "comparison.png").stat().st_size > 0


def test_plots_name_the_urdf_joints(arm_case, tmp_path):
    arm, problem, plan = arm_case
    labels = joint_labels(plan, problem.model)
    assert labels == tuple(f"q{i + 1} {name}" for i, name in enumerate(problem.model.arm.joint_names))
    assert joint_labels(plan) == plan.joint_names  # no model at hand: the plan's own names
    job = load_job_of(problem)
    span = PhaseSpan("weld", 0, float(plan.t[0]), float(plan.t[-1]))
    paths = plan_plots(PhasedPlan(plan, (span,)), job, tmp_path, "baseline")
    assert all(p.stat().st_size > 0 for p in paths)


def test_skeleton_has_n_plus_two_points(arm_case):
    arm, problem, plan = arm_case
    n = JOINT_COUNT[arm]
    pts = arm_skeletons(problem.model, plan.q, plan.mount_offset)
    assert pts.shape == (SAMPLES, n + 2, 3)
    assert skeleton_points(problem.model) == ("mount", *(f"J{i}" for i in range(1, n + 1)), "tcp")
    np.testing.assert_allclose(pts[:, -1], plan.ee, atol=1e-12)


def load_job_of(problem):
    from omniwmr_opt.problem import load_job

    return load_job(problem.source)


def test_read_table_of_a_plan_is_finite_checked_on_every_joint(arm_case, tmp_path):
    """A NaN in the last joint's torque is refused (the plan table's columns of n joints are checked)."""
    arm, _, plan = arm_case
    n = JOINT_COUNT[arm]
    path = plan.to_csv(tmp_path / "plan.csv")
    lines = path.read_text().splitlines()
    header = lines[0].split(",")
    row = lines[3].split(",")
    row[header.index(f"tau{n}")] = "nan"
    lines[3] = ",".join(row)
    path.write_text("\n".join(lines) + "\n")
    from omniwmr_opt.errors import ProblemError

    with pytest.raises(ProblemError, match=rf"row 4, column 'tau{n}': NaN"):
        plan_from_csv(path)
    # a trajectory needs only its motion columns finite, of all n joints
    assert read_trajectory(path).q.shape == (SAMPLES, 3 + n)
    row[header.index(f"ddq{n}")] = "nan"
    lines[3] = ",".join(row)
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(ProblemError, match=rf"row 4, column 'ddq{n}': NaN"):
        read_trajectory(path)


def test_check_reads_a_urdf_arms_reach_along_the_seam(arm_case, tmp_path):
    """``check``'s reach along the seam: a URDF arm's reach measure (m/rad) at its IK solution, > 0 on this
    seam, the same measure as the plan's own column; -inf where the seam is out of reach."""
    from omniwmr_opt.report.check import reach_along_seam

    arm, problem, plan = arm_case
    t, s, margin = reach_along_seam(problem, samples=5)
    assert len(t) == 5 and np.all(np.isfinite(margin)) and margin.min() > 0
    assert margin.min() == pytest.approx(plan.extras["reach_margin"].min(), rel=0.05)
    data = yaml.safe_load(Path(problem.source).read_text())
    data["seam"] = {"type": "line", "start": [1.6, -0.05], "end": [1.6, 0.05]}
    data["workpiece"]["x"] = [1.5, 1.7]
    far = tmp_path / "far.yaml"
    far.write_text(yaml.safe_dump(data))
    _, _, margin = reach_along_seam(load_problem(far), samples=3)
    assert np.all(margin == -np.inf)


def test_speed_study_rows_cover_every_joint(arm_case):
    """The speed study's per-plan metrics: a coupling share and a limit use for each of the n joints, the
    decomposition's parts adding up to the plan's torques."""
    from omniwmr_opt.studies.speed import coupling_metrics, limit_use, loaded_joints

    arm, problem, plan = arm_case
    n = JOINT_COUNT[arm]
    row = coupling_metrics(problem, plan)
    assert sorted(k for k in row if k.startswith("coupling_share_")) == sorted(f"coupling_share_q{i}"
                                                                                 for i in range(1, n + 1))
    use = limit_use(problem, plan)
    worst = int(np.argmax((np.abs(plan.tau_arm) / problem.limits.joint_torque).max(axis=0)))
    assert use["use_joint_torque_where"] == f"q{worst + 1}"
    assert use["use_joint_torque"] == pytest.approx(np.max(np.abs(plan.tau_arm) / problem.limits.joint_torque))
    assert set(loaded_joints([row], problem.limits.joint_torque)) <= {f"q{i}" for i in range(1, n + 1)}

"""Weld jobs of several seams with an arm from its URDF: the transit joint limits, one per joint, checked
against the arm when the file is read, in SI by joint kind (degrees for a revolute joint, m for a prismatic
one); the UR5 job's ruckig transits within those limits."""

from pathlib import Path

import numpy as np
import pytest
import yaml

from omniwmr_opt.errors import ProblemError
from omniwmr_opt.problem import load_job
from omniwmr_opt.problem.job import ACCELERATION_RISE_TIME, SPEED_RISE_TIME
from omniwmr_opt.simulation.run import divergence_reason, divergence_limits, linear_coordinates
from omniwmr_opt.simulation.settings import load_settings

from .test_cli_commands import cli

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"
UR5_JOB = PROBLEMS / "ur5_two_seams.yaml"


def ur5_job_file(tmp_path: Path, transit_limits: dict | None = None, **solver) -> Path:
    """The shipped UR5 job written to ``tmp_path`` (the URDF path made absolute), with ``transit.limits``
    set to ``transit_limits`` and ``solver`` keys overridden."""
    data = yaml.safe_load(UR5_JOB.read_text())
    data["robot"]["arm"]["urdf"] = str(PROBLEMS / "arms" / "ur5.urdf")
    if transit_limits is not None:
        data["transit"]["limits"] = transit_limits
    data["solver"].update(solver)
    data["output"] = {"plots": False}
    path = tmp_path / "ur5_job.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.parametrize("key", ["joint_speed_deg_s", "joint_acceleration_deg_s2", "joint_jerk_deg_s3"])
def test_transit_joint_limits_of_other_than_one_per_joint_are_refused_naming_key_and_counts(tmp_path, key, capsys):
    """Five values (the SCORBOT's count) for the UR5's six joints: one line naming the key and both counts,
    and the command line exits 2 with it."""
    path = ur5_job_file(tmp_path, {key: [30.0] * 5})
    with pytest.raises(ProblemError, match=rf"transit\.limits\.{key}: 5 values for an arm of 6 joints"):
        load_job(path)
    code, _ = cli("check", path)
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and f"transit.limits.{key}: 5 values" in err


def test_a_urdf_arms_default_transit_limits_follow_its_speed_limits():
    """No transit joint limits given: the speeds are the UR5's URDF velocity limits, each reached in
    SPEED_RISE_TIME, that acceleration in ACCELERATION_RISE_TIME."""
    job = load_job(UR5_JOB)
    lim = job.transit.limits
    speed = job.model.arm.speed_limits
    assert len(speed) == 6
    np.testing.assert_allclose(lim.joint_speed, speed)
    np.testing.assert_allclose(lim.joint_acceleration, speed / SPEED_RISE_TIME)
    np.testing.assert_allclose(lim.joint_jerk, speed / SPEED_RISE_TIME / ACCELERATION_RISE_TIME)


def test_the_scorbot_jobs_keep_their_transit_limits():
    """The SCORBOT's defaults, written before the keys took n values: 30, 30, 30, 60, 60 deg/s² and 150,
    150, 150, 300, 300 deg/s³, its joint speed limits."""
    job = load_job(PROBLEMS / "stiffener_both_sides.yaml")
    lim = job.transit.limits
    np.testing.assert_array_equal(lim.joint_acceleration, np.deg2rad([30.0, 30.0, 30.0, 60.0, 60.0]))
    np.testing.assert_array_equal(lim.joint_jerk, np.deg2rad([150.0, 150.0, 150.0, 300.0, 300.0]))
    np.testing.assert_array_equal(lim.joint_speed, job.limits.joint_speed)


# Transit joint limits distinct per joint (deg/s, deg/s², deg/s³), low enough that the speeds bind: a limit
# given to the wrong joint lets the joint that binds exceed its own.
SPEEDS = [5.0, 6.0, 7.0, 8.0, 9.0, 10.0]
ACCELERATIONS = [10.0, 12.0, 14.0, 16.0, 18.0, 20.0]
JERKS = [50.0, 60.0, 70.0, 80.0, 90.0, 100.0]


def test_the_ur5_jobs_ruckig_transits_keep_each_joints_own_limits(tmp_path):
    """The baseline's transits of the UR5 job with per-joint limits: on every transit sample each joint's
    |q̇| and |q̈| are within its own speed and acceleration, and each move is time-optimal (some joint
    reaches its speed or acceleration limit). The welds are the seam plans untouched (within 0.1 mm)."""
    from omniwmr_opt.planners.transits import job_baseline

    path = ur5_job_file(tmp_path, {"joint_speed_deg_s": SPEEDS, "joint_acceleration_deg_s2": ACCELERATIONS,
                                   "joint_jerk_deg_s3": JERKS})
    job = load_job(path)
    job_plan, _ = job_baseline(job)
    plan = job_plan.plan
    v, a = np.deg2rad(SPEEDS), np.deg2rad(ACCELERATIONS)
    assert plan.q.shape[1] == 3 + 6
    for stage in ("retract", "move", "approach"):
        k = job_plan.stage_mask(stage, 0)
        qd, qdd = np.abs(plan.qd[k, 3:]), np.abs(plan.qdd[k, 3:])
        assert np.all(qd <= v * (1 + 1e-9)), (stage, qd.max(0) / v)
        assert np.all(qdd <= a * (1 + 1e-9)), (stage, qdd.max(0) / a)
        # time-optimal: the move's slowest joint runs at one of its limits (50 Hz samples of a jerk-limited
        # profile see at least 95 % of it)
        assert max((qd.max(0) / v).max(), (qdd.max(0) / a).max()) >= 0.95, stage
    weld = job_plan.samples("weld")
    assert np.nanmax(plan.extras["seam_error"][weld]) <= 1e-4


def test_the_ur5_job_optimized_at_small_n_keeps_the_transit_joint_limits(tmp_path):
    """The job NLP (two welds and a transit, a few intervals each) with the UR5: it solves, its transit's
    joint speeds and accelerations keep the per-joint limits on the plan, and no limit is violated."""
    from omniwmr_opt.problem import job_from_dict, read_yaml_mapping
    from omniwmr_opt.solve import plan_problem

    path = ur5_job_file(tmp_path, {"joint_speed_deg_s": SPEEDS, "joint_acceleration_deg_s2": ACCELERATIONS},
                        nodes=12, starts="single")
    data = read_yaml_mapping(path)
    data["transit"]["nodes"] = 8
    job = job_from_dict(data, path)
    result = plan_problem(job, "optimized", progress=False)["optimized"]
    summary, plan = result.summary, result.plan
    assert summary["solver"]["status"] == "Solve_Succeeded"
    assert plan.q.shape[1] == 3 + 6
    assert not summary["limit_violations"]
    transit = result.job_plan.samples("transit")
    assert np.all(np.abs(plan.qd[transit, 3:]) <= np.deg2rad(SPEEDS) * (1 + 1e-6))
    assert np.all(np.abs(plan.qdd[transit, 3:]) <= np.deg2rad(ACCELERATIONS) * (1 + 1e-6))


def test_the_checks_postures_reproduce_the_seam_continuously():
    """``check``'s postures of a URDF arm along the zig-zag seam (corners included): forward kinematics puts
    the torch tip on each seam point (1e-6 m) with the torch axis as requested, and they are the baseline's
    continuous IK (each nearest the one before), not independent solutions nearest the middle of the
    limits: the roll joint, free for the tip, stays where the first posture put it."""
    from omniwmr_opt.dynamics import tool_poses
    from omniwmr_opt.planners.baseline import knot_ik, seam_targets
    from omniwmr_opt.problem import load_problem
    from omniwmr_opt.report.check import seam_postures

    problem = load_problem(PROBLEMS / "ur5_zigzag.yaml")
    t = np.linspace(0.0, problem.duration, 13)
    q = seam_postures(problem, t)
    pose, _, _ = problem.platform.pose(t)
    tip, axis = tool_poses(problem.model, np.column_stack([pose, q]), problem.mount_offset)
    want_tip, want_axis, _ = seam_targets(problem, t)
    np.testing.assert_allclose(tip, want_tip, atol=1e-6)
    np.testing.assert_allclose(axis, want_axis, atol=1e-6)
    np.testing.assert_allclose(q, knot_ik(problem, t), atol=1e-9)  # the baseline's IK at the same times
    steps = np.abs(np.diff(q, axis=0)).max()
    assert steps < 0.5, steps  # rad between samples ~5 s apart: no branch jump


def test_the_check_marks_the_unreached_seam_points_and_continues_after_them():
    """A platform path that drives the UR5 away from the seam and back: the reach measure is -inf where the
    seam is out of reach, finite (above 0) before and after, and the postures on both sides reproduce the
    seam (the IK continues after the gap from the last posture reached)."""
    from omniwmr_opt.dynamics import tool_poses
    from omniwmr_opt.planners.baseline import seam_targets
    from omniwmr_opt.problem import problem_from_dict, read_yaml_mapping
    from omniwmr_opt.report.check import reach_along_seam, seam_postures

    data = read_yaml_mapping(PROBLEMS / "ur5_zigzag.yaml")
    data["robot"]["arm"]["urdf"] = str(PROBLEMS / "arms" / "ur5.urdf")
    data["platform"].update(motion="polyline", path=[[-0.125, -0.1], [-1.4, 0.0], [-0.125, 0.1]])  # away, back
    problem = problem_from_dict(data)
    t, _, reach = reach_along_seam(problem, samples=11)
    lost = ~np.isfinite(reach)
    assert lost.any() and not lost[0] and not lost[-1], reach
    assert np.all(reach[~lost] > 0)
    q = seam_postures(problem, t)
    assert np.array_equal(np.isnan(q).any(axis=1), lost)
    pose, _, _ = problem.platform.pose(t)
    tip, _ = tool_poses(problem.model, np.column_stack([pose, q])[~lost], problem.mount_offset)
    np.testing.assert_allclose(tip, seam_targets(problem, t)[0][~lost], atol=1e-6)


@pytest.fixture(scope="module")
def prismatic_problem(tmp_path_factory):
    """Case 1a with tests/test_urdf_arm.py's test arm (continuous, prismatic, revolute, revolute joints),
    its limits overridden: speeds 90 deg/s for the rotary joints, 0.2 m/s for the slide."""
    from omniwmr_opt.problem import problem_from_dict

    from .test_urdf_arm import ARM_SPECS, TEST_ARM, TOOLS

    d = tmp_path_factory.mktemp("prismatic")
    (d / "test_arm.urdf").write_text(TEST_ARM)
    data = yaml.safe_load((PROBLEMS / "case1_straight_440.yaml").read_text())
    data["robot"] = {"arm": {**ARM_SPECS["test_arm"], "urdf": str(d / "test_arm.urdf"), "tool": TOOLS["test_arm"]}}
    data["limits"] = {"joint_speed_deg_s": [90.0, 0.2, 90.0, 90.0]}
    return problem_from_dict(data)


def test_a_prismatic_joints_deg_keyed_limits_are_in_m(prismatic_problem):
    """``limits.joint_speed_deg_s``: degrees for the rotary joints, m/s (not converted) for the slide."""
    assert prismatic_problem.model.arm.joint_kinds == ("continuous", "prismatic", "revolute", "revolute")
    np.testing.assert_allclose(prismatic_problem.limits.joint_speed, [np.pi / 2, 0.2, np.pi / 2, np.pi / 2])


def test_a_prismatic_joint_is_plotted_in_mm_and_n(prismatic_problem, tmp_path):
    """The joint plots of an arm with a slide: the rotary joints' angles in degrees and the slide's travel in
    mm, in panels of their own; its force in N beside the torques in N·m; the check's transit line gives
    the slide's limits in m/s."""
    from omniwmr_opt.planners.evaluation import evaluate_motion
    from omniwmr_opt.report.check import per_joint
    from omniwmr_opt.report.plots import joint_effort_panels, joint_position_panels, plot_joint_angles

    problem = prismatic_problem
    t = np.linspace(0.0, 2.0, 21)
    q_arm = np.column_stack([0.3 * t, 0.05 + 0.02 * t, 0.4 - 0.1 * t, 0.2 * t])  # rad, m, rad, rad
    q = np.column_stack([np.zeros((len(t), 3)), q_arm])
    qd = np.gradient(q, t, axis=0)
    plan = evaluate_motion(problem, t, q, qd, np.gradient(qd, t, axis=0), problem.mount_offset)
    rotary, linear = joint_position_panels(plan, problem.model)
    assert rotary.joints == (0, 2, 3) and rotary.ylabel == "joint angle [deg]"
    assert linear.joints == (1,) and linear.ylabel == "joint position [mm]"
    np.testing.assert_allclose(linear.values[:, 0], 1e3 * q_arm[:, 1])
    np.testing.assert_allclose(rotary.values, np.rad2deg(q_arm[:, [0, 2, 3]]))
    torque, force = joint_effort_panels(plan, problem.model)
    assert torque.ylabel == "joint torque [N·m]" and force.ylabel == "joint force [N]"
    np.testing.assert_allclose(force.values[:, 0], plan.tau_arm[:, 1])
    assert plot_joint_angles(plan, tmp_path / "angles.png", model=problem.model).stat().st_size > 0
    text = per_joint(problem.limits.joint_speed, problem.model.arm.joint_kinds, 1)
    assert text == "[90 deg/s, 0.2 m/s, 90 deg/s, 90 deg/s]"


def test_a_prismatic_joints_violations_are_in_m_m_s_and_n(prismatic_problem):
    """The slide run past its stop (0.15 m) and its speed limit (0.2 m/s): the violations give its position
    in m and its speed in m/s, the rotary joints' in deg and rad/s."""
    from omniwmr_opt.planners.evaluation import evaluate_motion, limit_violations

    problem = prismatic_problem
    t = np.linspace(0.0, 1.0, 11)
    q_arm = np.column_stack([2.0 * t, 0.3 * t, 0.0 * t, 0.0 * t])  # 2 rad/s on q1 (limit 90 deg/s), 0.3 m/s
    q = np.column_stack([np.zeros((len(t), 3)), q_arm])
    qd = np.column_stack([np.zeros((len(t), 3)), np.tile([2.0, 0.3, 0.0, 0.0], (len(t), 1))])
    plan = evaluate_motion(problem, t, q, qd, np.zeros_like(q), problem.mount_offset)
    found = {(v.limit, v.where): v for v in limit_violations(plan, problem.limits)}
    slide_speed, base_speed = found[("joint speed", "q2")], found[("joint speed", "q1")]
    assert slide_speed.unit == "m/s" and slide_speed.value == pytest.approx(0.3) and slide_speed.bound == 0.2
    assert base_speed.unit == "rad/s" and base_speed.value == pytest.approx(2.0)
    stop = found[("joint position", "q2")]
    assert stop.unit == "m" and stop.value == pytest.approx(0.3) and stop.bound == pytest.approx(0.15)


def test_a_prismatic_joints_divergence_is_judged_and_reported_in_m(prismatic_problem):
    """In closed loop a prismatic joint's tracking error is a length: held to the platform's limits in m
    and m/s (not the joints' in rad), and a divergence names it in mm; a revolute joint stays in degrees."""
    linear = linear_coordinates(prismatic_problem.model)
    np.testing.assert_array_equal(linear, [True, True, False, False, True, False, False])
    div = load_settings().divergence
    err_limit, rate_limit = divergence_limits(div, linear)
    assert err_limit[4] == div.platform_error_m and rate_limit[4] == div.platform_rate_error_m_s
    assert err_limit[5] == div.joint_error_rad and rate_limit[2] == div.joint_rate_error_rad_s
    err = np.zeros(7)
    err[4] = 0.25  # m: over the 0.2 m limit
    message = divergence_reason(1.0, err, np.zeros(7), err_limit, rate_limit, linear)
    assert "q2 250.0 mm" in message and "(200 mm)" in message
    err[4], err[5] = 0.0, 0.6  # rad
    assert "q3 34.4 deg" in divergence_reason(1.0, err, np.zeros(7), err_limit, rate_limit, linear)


def test_a_prismatic_joints_tracking_error_is_plotted_in_mm(prismatic_problem, tmp_path, monkeypatch):
    """The closed loop's tracking-error panel: the platform's x, y and the slide in mm, yaw and the rotary
    joints in mrad (the values are the errors times 1e3 either way)."""
    from types import SimpleNamespace

    import matplotlib.pyplot as plt

    from omniwmr_opt.report.tracking import tracking_plot

    n, t = 4, np.linspace(0.0, 1.0, 5)
    zeros = np.zeros(len(t))
    side = SimpleNamespace(distance=zeros, across=zeros, height=zeros, along=zeros)
    tr = SimpleNamespace(actual=side, plan=side, tracking_error=zeros)
    result = SimpleNamespace(t=t, q_ref=np.zeros((len(t), 3 + n)), q=np.zeros((len(t), 3 + n)), n_joints=n,
                             controller="computed-torque", diverged=False, divergence=None)
    shown = []
    monkeypatch.setattr(plt, "close", lambda fig: shown.append(fig))
    tracking_plot(prismatic_problem, result, tr, tmp_path / "tracking.png")
    labels = [line.get_label() for line in shown[0].axes[2].get_lines()]
    units = [label.rsplit("[", 1)[1].rstrip("]") for label in labels]
    assert units == ["mm", "mm", "mrad", "mrad", "mm", "mrad", "mrad"]

"""The 3-D views of a plan of a URDF arm (UR5, 6 joints; Panda, 7): the scene, the HTML viewer and the
animation draw the arm from its joint frames, n + 2 points (mount, J1..Jn, torch tip), the dynamics' own
``arm_skeletons``; the commands that read plan tables (animate, view, torques) take them."""

import contextlib
import io
import json
import re

import numpy as np
import pytest

from omniwmr_opt.cli import main
from omniwmr_opt.dynamics import arm_skeletons, skeleton_points
from omniwmr_opt.plan import plan_from_csv
from omniwmr_opt.report.animation import animation_figure, animation_scenes
from omniwmr_opt.report.scene import plan_scene
from omniwmr_opt.report.viewer import viewer_data, viewer_scene

from .test_ndof_plans import ARM_SPECS, JOINT_COUNT, arm_case_with_table


@pytest.fixture(scope="module", params=sorted(ARM_SPECS))
def arm_case(request, tmp_path_factory):
    """(arm name, problem file, problem, plan, plan.csv in a baseline/ folder)."""
    return arm_case_with_table(request.param, tmp_path_factory.mktemp(request.param), ("baseline", "plan.csv"))


def run_cli(*args) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in args])
    return code, out.getvalue(), err.getvalue()


def test_scene_draws_the_arms_skeleton(arm_case):
    arm, _, problem, plan, _ = arm_case
    n = JOINT_COUNT[arm]
    scene = plan_scene(plan, problem.model, problem)
    assert scene.arm.shape == (len(plan.t), n + 2, 3)
    np.testing.assert_array_equal(scene.arm, arm_skeletons(problem.model, plan.q, plan.mount_offset))
    assert scene.arm_points == skeleton_points(problem.model) and len(scene.arm_points) == n + 2
    np.testing.assert_allclose(scene.arm[:, -1], plan.ee, atol=1e-12)
    limits = problem.limits.joint_torque
    np.testing.assert_array_equal(scene.peak_joint, np.maximum.accumulate((np.abs(plan.tau_arm) / limits).max(1)))


def test_viewer_names_and_draws_n_plus_two_points(arm_case):
    arm, _, problem, plan, _ = arm_case
    n = JOINT_COUNT[arm]
    scene = viewer_scene(plan, problem.model, problem, max_frames=30)
    data = viewer_data({"baseline": scene})
    p = data["plots"][0]
    pts = np.array(p["arm"])
    assert pts.shape == (scene.n_frames, n + 2, 3)
    np.testing.assert_allclose(pts, arm_skeletons(problem.model, plan.q[p["index"]], plan.mount_offset), atol=1e-5)
    arm_trace = p["figure"]["data"][p["moving"][2]]
    assert arm_trace["name"] == "arm" and arm_trace["text"] == list(skeleton_points(problem.model))


def test_animation_draws_the_arm_through_every_joint(arm_case):
    arm, _, problem, plan, _ = arm_case
    n = JOINT_COUNT[arm]
    scenes = animation_scenes({"baseline": plan}, problem.model, problem, fps=2.0)
    drawn = animation_figure(scenes, title="test", fps=2.0)
    scene = scenes["baseline"]
    for k in (0, drawn.n_frames - 1):
        drawn.update(k)
        art = drawn.artists["baseline"]
        line = np.array(art["arm"].get_data_3d(), float)
        assert line.shape == (3, n + 1)  # mount, J1..Jn; the torch Jn -> tip drawn apart
        np.testing.assert_allclose(line.T, scene.arm[k, :-1], atol=1e-12)
        np.testing.assert_allclose(np.array(art["torch"].get_data_3d(), float).T, scene.arm[k, -2:], atol=1e-12)


def test_view_and_animate_commands_take_the_plan(arm_case, tmp_path):
    arm, path, _, _, csv = arm_case
    n = JOINT_COUNT[arm]
    code, out, err = run_cli("view", csv, "--problem", path, "-o", tmp_path / "v.html", "--max-frames", "20")
    assert code == 0, err
    page = (tmp_path / "v.html").read_text(encoding="utf-8")
    data = json.loads(re.search(r'<script type="application/json" id="viewer-data">(.*?)</script>', page, re.S)
                      .group(1).replace("<\\/", "</"))
    assert np.array(data["plots"][0]["arm"]).shape[1] == n + 2
    code, out, err = run_cli("animate", csv, "--problem", path, "-o", tmp_path / "a.gif", "--fps", "1", "--quiet")
    assert code == 0, err
    assert (tmp_path / "a.gif").stat().st_size > 0


def test_view_without_the_problem_names_what_is_missing(arm_case, tmp_path):
    """Without --problem the robot is the SCORBOT: a plan of another arm is refused in one line."""
    arm, _, _, _, csv = arm_case
    n = JOINT_COUNT[arm]
    code, out, err = run_cli("view", csv, "-o", tmp_path / "v.html")
    assert code == 2 and err.count("\n") == 1
    assert f"{n} arm joints" in err and "has 5" in err and "--problem" in err
    assert not (tmp_path / "v.html").exists()


def test_torques_command_recomputes_the_plans_torques(arm_case, tmp_path):
    arm, path, _, plan, csv = arm_case
    code, out, err = run_cli("torques", csv, "--problem", path, "-o", tmp_path / "torques.csv")
    assert code == 0, err
    again = plan_from_csv(tmp_path / "torques.csv")
    np.testing.assert_allclose(again.tau_arm, plan.tau_arm, rtol=1e-12, atol=1e-12)
    assert f"q{JOINT_COUNT[arm]} " in out

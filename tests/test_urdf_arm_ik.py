"""Numerical torch IK of URDF arms: IK then FK round trip, limits, the redundancy rule; the reach measure."""

import numpy as np
import pytest

from omniwmr_opt.dynamics.kinematics import ArmGeometry, wrist_reach
from omniwmr_opt.dynamics.numerical_ik import arm_kinematics, default_reference, reach_margin, torch_ik
from omniwmr_opt.errors import ReachError
from omniwmr_opt.model import default_robot_model, load_robot_model

from .test_urdf_arm import ARM_SPECS, TOOL


@pytest.fixture(scope="module", params=["ur5", "panda"])
def arm(request):
    return load_robot_model(arm={**ARM_SPECS[request.param], "tool": TOOL})


def forward(model, q):
    kin = arm_kinematics(model)
    out = [kin(qk) for qk in np.atleast_2d(q)]
    return (np.array([np.asarray(o[0]).ravel() for o in out]), np.array([np.asarray(o[1]).ravel() for o in out]))


def test_ik_then_fk_round_trip(arm):
    rng = np.random.default_rng(7)
    lim = np.clip(arm.arm.position_limits, -np.pi, np.pi)
    postures = rng.uniform(lim[:, 0], lim[:, 1], (6, arm.arm.n_joints))  # reachable targets by construction
    tips, axes = forward(arm, postures)
    sol = torch_ik(arm, tips, axes)
    tip_fk, axis_fk = forward(arm, sol.q)
    assert np.max(np.linalg.norm(tip_fk - tips, axis=1)) < 1e-9
    assert np.max(np.linalg.norm(axis_fk - axes, axis=1)) < 1e-9
    lim = arm.arm.position_limits
    assert np.all(sol.q >= lim[:, 0]) and np.all(sol.q <= lim[:, 1])


def test_reference_posture_wins_when_it_solves_the_task(arm):
    """The redundancy rule: the solution closest to q_ref; q_ref itself if it puts the torch there."""
    q_ref = default_reference(arm) + 0.1
    tip, axis = forward(arm, q_ref)
    sol = torch_ik(arm, tip, axis, q_ref=q_ref)
    np.testing.assert_allclose(sol.q[0], q_ref, atol=1e-12)


def test_unreachable_target_is_a_reach_error(arm):
    with pytest.raises(ReachError, match="target 0"):
        torch_ik(arm, [[3.0, 0.0, 0.3]], [[0.0, 0.0, -1.0]], seeds=4)


def test_reach_margin_vanishes_at_full_stretch_like_the_elbow_bound():
    """The SCORBOT stretched out (elbow and wrist straight): no tip speed along the arm, margin 0; bending
    the elbow raises the margin as it raises the annulus margin of wrist_reach."""
    model = default_robot_model()
    q3 = np.array([0.0, 0.05, 0.1, 0.2, 0.4])
    postures = np.column_stack([np.zeros(5), np.full(5, 0.3), -q3, q3 * 0.5, np.zeros(5)])
    sigma = reach_margin(model, postures)
    assert sigma[0] < 1e-9
    assert np.all(np.diff(sigma) > 0)
    tip, axis = forward(model, postures)
    pitch = np.arcsin(axis[:, 2])
    annulus = wrist_reach(model, tip, pitch)
    assert annulus[0] == pytest.approx(0.0, abs=1e-12)
    assert np.all(np.diff(annulus) > 0)
    assert ArmGeometry.of(model).max_reach > 0


def test_world_targets_from_a_moved_platform(arm):
    """World tip and axis of a posture with the platform turned and moved: IK from the world finds a posture
    whose world tool pose is the target."""
    from omniwmr_opt.dynamics import tool_poses, world_torch_ik

    rng = np.random.default_rng(3)
    lim = np.clip(arm.arm.position_limits, -np.pi, np.pi)
    q = np.column_stack([rng.uniform(-2, 2, (4, 2)), rng.uniform(-np.pi, np.pi, 4),
                         rng.uniform(lim[:, 0], lim[:, 1], (4, arm.arm.n_joints))])
    mount = (0.1, -0.05)
    tip, axis = tool_poses(arm, q, mount)
    sol = world_torch_ik(arm, q[:, :3], mount, tip, axis)
    tip2, axis2 = tool_poses(arm, np.column_stack([q[:, :3], sol.q]), mount)
    assert np.max(np.abs(tip2 - tip)) < 1e-9 and np.max(np.abs(axis2 - axis)) < 1e-9


def test_closed_form_geometry_is_the_dh_arms_only(arm):
    from omniwmr_opt.errors import ModelError

    with pytest.raises(ModelError, match="torch_ik"):
        ArmGeometry.of(arm)

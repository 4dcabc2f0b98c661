"""Forward kinematics against an independent DH product, IK∘FK identity, reach errors, Jacobian."""

import numpy as np
import pytest

from omniwmr_opt.dynamics import arm_ik, dynamics_functions, tool_poses, world_ik, world_to_mount
from omniwmr_opt.errors import ReachError


def dh(theta, d, a, alpha):
    ct, st, ca_, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    return np.array([[ct, -st * ca_, st * sa, a * ct], [st, ct * ca_, -ct * sa, a * st], [0, sa, ca_, d], [0, 0, 0, 1]])


def fk_reference(model, q, mount):
    """Textbook standard-DH product, written independently of the package."""
    x, y, yaw = q[:3]
    t = np.eye(4)
    t[:2, :2] = [[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]]
    t[:3, 3] = [x, y, 0]
    m = np.eye(4)
    m[:3, 3] = [mount[0], mount[1], model.platform.deck_height]
    t = t @ m
    for qi, row in zip(q[3:], model.arm.dh):
        t = t @ dh(qi + row.theta_offset, row.d, row.a, row.alpha)
    tool = np.eye(4)
    tool[2, 3] = model.torch.tcp_from_flange
    t = t @ tool
    return t[:3, 3], t[:3, 2]


def random_arm(rng, model, n, elbow):
    lim = model.arm.position_limits
    q = rng.uniform(lim[:, 0], lim[:, 1], (n, 5))
    q[:, 2] = -np.abs(q[:, 2]) if elbow == "up" else np.abs(q[:, 2])
    q[:, 2] = np.sign(q[:, 2]) * np.clip(np.abs(q[:, 2]), 0.2, 2.0)  # away from the stretched singularity
    return q


def test_fk_matches_textbook_dh(model, rng):
    q = np.column_stack([rng.normal(size=(30, 3)), random_arm(rng, model, 30, "up")])
    mount = (0.07, -0.03)
    tcp, axis = tool_poses(model, q, mount)
    for k in range(len(q)):
        p_ref, a_ref = fk_reference(model, q[k], mount)
        np.testing.assert_allclose(tcp[k], p_ref, atol=1e-12)
        np.testing.assert_allclose(axis[k], a_ref, atol=1e-12)


@pytest.mark.parametrize("elbow", ["up", "down"])
def test_ik_inverts_fk(model, rng, elbow):
    qa = random_arm(rng, model, 300, elbow)
    q = np.column_stack([np.zeros((300, 3)), qa])
    q[:, 2] = rng.uniform(-np.pi, np.pi, 300)
    q[:, 0:2] = rng.normal(size=(300, 2))
    mount = (0.125, 0.0)
    tcp, axis = tool_poses(model, q, mount)
    # the IK returns the solution facing the target; drop configurations reaching over the back
    tcp_m = np.asarray(world_to_mount(model, q[:, :3], mount, tcp))
    front = tcp_m[:, 0] * np.cos(qa[:, 0]) + tcp_m[:, 1] * np.sin(qa[:, 0]) > 0.02
    assert front.sum() > 100
    q, qa, tcp, axis = q[front], qa[front], tcp[front], axis[front]
    pitch = np.angle(np.exp(1j * (qa[:, 1] + qa[:, 2] + qa[:, 3])))
    sol = world_ik(model, q[:, :3], mount, tcp, pitch, qa[:, 4], elbow, margin=0.0, check_limits=False)
    tcp2, axis2 = tool_poses(model, np.column_stack([q[:, :3], sol]), mount)
    np.testing.assert_allclose(tcp2, tcp, atol=1e-9)
    np.testing.assert_allclose(axis2, axis, atol=1e-9)
    # every sampled joint lies inside its limits, and those lie inside (-pi, pi] for q1..q4 (base ±155°,
    # shoulder −35..130°, elbow and pitch ±130°): so the IK must give back the very angles fed to the FK,
    # not merely the same angles modulo 2π, and the elbow on the requested branch (up: q3 < 0)
    lim = model.arm.position_limits
    assert np.all(np.abs(lim[:4]) < np.pi)
    np.testing.assert_allclose(sol, qa, atol=1e-8)
    assert np.all(np.sign(sol[:, 2]) == (-1.0 if elbow == "up" else 1.0))


def test_reach_error_names_target_and_distance(model):
    geo_reach = model.arm.dh[1].a + model.arm.dh[2].a
    wrist_to_tcp = model.arm.dh[4].d + model.torch.tcp_from_flange
    shoulder = np.array([model.arm.dh[0].a, 0, model.arm.dh[0].d])
    good = shoulder + [0.3, 0, -wrist_to_tcp]  # torch pointing down
    far = shoulder + [geo_reach + 0.05, 0, -wrist_to_tcp]
    with pytest.raises(ReachError) as err:
        arm_ik(model, np.array([good, good, far]), pitch=-np.pi / 2, margin=0.0)
    assert err.value.index == 2
    assert err.value.distance == pytest.approx(0.05, abs=1e-9)
    assert "target 2" in str(err.value) and "50.0 mm beyond" in str(err.value)


def test_joint_limit_error_names_joint(model):
    qa = np.array([0.0, 0.6, -0.9, 2.5, 0.0])  # pitch joint at 143 deg, beyond its 130 deg
    tcp, _ = tool_poses(model, np.concatenate([np.zeros(3), qa]), (0.0, 0.0))
    tcp_m = world_to_mount(model, np.zeros(3), (0.0, 0.0), tcp)
    with pytest.raises(ReachError, match=r"target 0: joint q4 = 143.2 deg is 13.2 deg outside its limits"):
        arm_ik(model, tcp_m, pitch=qa[1] + qa[2] + qa[3], elbow="up")


def test_tool_jacobian_matches_finite_differences(model, rng):
    fns = dynamics_functions(model)
    q = np.concatenate([rng.normal(size=3), random_arm(rng, model, 1, "up")[0]])
    mount = np.array([0.1, 0.02])
    j_tcp, j_axis = (np.asarray(m) for m in fns.tool_jacobian(q, mount))
    h = 1e-7
    for i in range(8):
        dq = np.zeros(8)
        dq[i] = h
        p1, a1 = (np.asarray(v).ravel() for v in fns.tool_pose(q + dq, mount))
        p0, a0 = (np.asarray(v).ravel() for v in fns.tool_pose(q - dq, mount))
        np.testing.assert_allclose(j_tcp[:, i], (p1 - p0) / (2 * h), atol=1e-7)
        np.testing.assert_allclose(j_axis[:, i], (a1 - a0) / (2 * h), atol=1e-7)


def test_angle_wrapping_and_nearest_turn():
    """wrapped_angle keeps sin and cos and lands in [-π, π]; nearest_turn moves an angle by whole turns to
    within π of its reference (the same pose on the reference's revolution)."""
    from omniwmr_opt.dynamics.kinematics import nearest_turn, turn_shift, wrapped_angle

    rng = np.random.default_rng(3)
    angle = rng.uniform(-40.0, 40.0, 500)
    reference = rng.uniform(-40.0, 40.0, 500)
    w = wrapped_angle(angle)
    assert np.all(np.abs(w) <= np.pi)
    assert np.allclose(np.cos(w), np.cos(angle), atol=1e-12) and np.allclose(np.sin(w), np.sin(angle), atol=1e-12)
    assert wrapped_angle(3 * np.pi / 2) == pytest.approx(-np.pi / 2)
    near = nearest_turn(angle, reference)
    turns = (near - angle) / (2 * np.pi)
    assert np.allclose(turns, np.round(turns), atol=1e-9)
    assert np.all(np.abs(near - reference) <= np.pi + 1e-9)
    # the expressions they replaced, to the bit (cached solves and committed results depend on it)
    assert np.array_equal(w, np.angle(np.exp(1j * angle)))
    assert np.array_equal(turn_shift(angle, reference), 2 * np.pi * np.round((reference - angle) / (2 * np.pi)))
    assert nearest_turn(0.1, 0.1 + 6 * np.pi) == pytest.approx(0.1 + 6 * np.pi)

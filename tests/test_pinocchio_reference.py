"""Our CasADi dynamics against Pinocchio (an independent rigid-body engine) on the exported URDF."""

import numpy as np
import pinocchio as pin
import pytest

from omniwmr_opt.dynamics import dynamics_functions, evaluate_coupled, tool_poses
from omniwmr_opt.urdf import robot_urdf

from .conftest import random_states

MOUNTS = [(0.125, 0.0), (0.0, 0.0), (-0.2, 0.13)]


def pin_model(model, mount):
    pm = pin.buildModelFromXML(robot_urdf(model, mount))
    pm.gravity.linear[:] = [0.0, 0.0, -model.gravity]
    return pm


def pin_q(q):
    """Pinocchio's configuration: the continuous yaw joint is stored as (cos, sin)."""
    return np.concatenate([q[:2], [np.cos(q[2]), np.sin(q[2])], q[3:]])


def rel_err(ours, ref):
    return np.max(np.abs(ours - ref) / (np.abs(ref) + 1e-6))


def test_exported_joints_are_our_coordinates(model):
    pm = pin_model(model, model.mount_offset)
    assert [pm.names[i] for i in range(1, pm.njoints)] == ["x", "y", "yaw", "q1", "q2", "q3", "q4", "q5"]
    lim = model.arm.position_limits
    np.testing.assert_allclose(pm.lowerPositionLimit[-5:], lim[:, 0])
    np.testing.assert_allclose(pm.upperPositionLimit[-5:], lim[:, 1])
    np.testing.assert_allclose(pm.effortLimit[-5:], model.arm.torque_limits)
    np.testing.assert_allclose(pm.velocityLimit[-5:], model.arm.speed_limits)
    total = sum(inertia.mass for inertia in pm.inertias)
    assert total == pytest.approx(model.total_mass, rel=1e-12)


@pytest.mark.parametrize("mount", MOUNTS)
def test_rnea_matches_pinocchio(model, rng, mount):
    q, qd, qdd = random_states(rng, model, 200)
    out = evaluate_coupled(model, q, qd, qdd, mount)
    pm = pin_model(model, mount)
    data = pm.createData()
    yaw_joint = pm.getJointId("yaw")
    ref_tau, ref_planar, ref_ground = [], [], []
    for k in range(len(q)):
        tau = pin.rnea(pm, data, pin_q(q[k]), qd[k], qdd[k])
        c, s = np.cos(q[k, 2]), np.sin(q[k, 2])
        # x, y rows are world-frame forces; the plan table reports them in the platform frame
        ref_planar.append([c * tau[0] + s * tau[1], -s * tau[0] + c * tau[1], tau[2]])
        ref_tau.append(tau[3:])
        # wrench transmitted through the yaw joint = ground wrench on the robot, chassis frame
        ref_ground.append(np.concatenate([data.f[yaw_joint].linear, data.f[yaw_joint].angular]))
    assert rel_err(out["tau_arm"], np.array(ref_tau)) < 1e-8
    assert rel_err(out["planar_wrench"], np.array(ref_planar)) < 1e-8
    assert rel_err(out["ground_wrench"], np.array(ref_ground)) < 1e-8


@pytest.mark.parametrize("mount", MOUNTS[:2])
def test_mass_matrix_and_tool_frame_match_pinocchio(model, rng, mount):
    fns = dynamics_functions(model)
    pm = pin_model(model, mount)
    data = pm.createData()
    tcp_frame = pm.getFrameId("tcp")
    q, _, _ = random_states(rng, model, 50)
    tcp, axis = tool_poses(model, q, mount)
    for k in range(len(q)):
        m_ref = pin.crba(pm, data, pin_q(q[k]))
        m_ref = np.triu(m_ref) + np.triu(m_ref, 1).T
        m_ours = np.asarray(fns.mass_matrix(q[k], mount))
        assert rel_err(m_ours, m_ref) < 1e-8
        pin.framesForwardKinematics(pm, data, pin_q(q[k]))
        placement = data.oMf[tcp_frame]
        np.testing.assert_allclose(tcp[k], placement.translation, atol=1e-12)
        np.testing.assert_allclose(axis[k], placement.rotation[:, 2], atol=1e-12)

"""The exported URDF loads in MuJoCo as it is, and MuJoCo's inverse dynamics agree with ours."""

import numpy as np
import pytest

from omniwmr_opt.dynamics import evaluate_coupled
from omniwmr_opt.urdf import robot_urdf

from .conftest import random_states

mujoco = pytest.importorskip("mujoco")


def test_mujoco_inverse_dynamics_agree(model, rng, tmp_path):
    mount = (0.125, 0.0)
    path = tmp_path / "robot.urdf"
    path.write_text(robot_urdf(model, mount))
    mj = mujoco.MjModel.from_xml_path(str(path))
    mj.opt.gravity[:] = [0, 0, -model.gravity]
    assert [mj.joint(i).name for i in range(mj.njnt)] == ["x", "y", "yaw", "q1", "q2", "q3", "q4", "q5"]
    data = mujoco.MjData(mj)
    q, qd, qdd = random_states(rng, model, 50)
    ours = evaluate_coupled(model, q, qd, qdd, mount)
    for k in range(len(q)):
        data.qpos[:], data.qvel[:], data.qacc[:] = q[k], qd[k], qdd[k]
        mujoco.mj_inverse(mj, data)
        tau = data.qfrc_inverse.copy()
        np.testing.assert_allclose(tau[3:], ours["tau_arm"][k], rtol=1e-8, atol=1e-8)
        c, s = np.cos(q[k, 2]), np.sin(q[k, 2])
        planar = [c * tau[0] + s * tau[1], -s * tau[0] + c * tau[1], tau[2]]
        np.testing.assert_allclose(planar, ours["planar_wrench"][k], rtol=1e-8, atol=1e-8)

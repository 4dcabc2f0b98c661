"""The exported URDF loads in MuJoCo as it is, and MuJoCo's inverse dynamics agree with ours."""

import numpy as np
import pytest

from omniwmr_opt.dynamics import evaluate_coupled

from .conftest import random_states

mujoco = pytest.importorskip("mujoco")

from omniwmr_opt.simulation.plant import JOINTS, inverse_dynamics, mujoco_model  # noqa: E402


def test_mujoco_inverse_dynamics_agree(model, rng):
    mount = (0.125, 0.0)
    mj = mujoco_model(model, mount)
    assert tuple(mj.joint(i).name for i in range(mj.njnt)) == JOINTS
    q, qd, qdd = random_states(rng, model, 50)
    ours = evaluate_coupled(model, q, qd, qdd, mount)
    tau = inverse_dynamics(mj, q, qd, qdd)
    np.testing.assert_allclose(tau[:, 3:], ours["tau_arm"], rtol=1e-8, atol=1e-8)
    c, s = np.cos(q[:, 2]), np.sin(q[:, 2])
    planar = np.column_stack([c * tau[:, 0] + s * tau[:, 1], -s * tau[:, 0] + c * tau[:, 1], tau[:, 2]])
    np.testing.assert_allclose(planar, ours["planar_wrench"], rtol=1e-8, atol=1e-8)

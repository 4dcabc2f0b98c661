"""The simulated robot: the tool's exported URDF loaded in MuJoCo (the same masses and inertias).

Generalized coordinates are MuJoCo's ``qpos = (x, y, yaw, q1..qn)``, exactly the plan's (n the arm's joint
count: the SCORBOT's 5). Nothing is
added to the URDF: no joint damping, friction or armature, no contacts (the URDF has no collision
geometry); the platform's x, y, yaw are joints of the world, so the ground holds the robot up without a
tyre or roller model. Actuation goes through ``qfrc_applied``.
"""

from __future__ import annotations

import numpy as np

from ..model import RobotModel
from ..plan import coordinates
from ..urdf import robot_urdf

JOINTS = coordinates(5)  # the SCORBOT's; an arm of n joints: plan.coordinates(n)


def mujoco_model(model: RobotModel, mount_offset, timestep: float | None = None, integrator: str = "RK4"):
    """``mujoco.MjModel`` of the robot with the arm at ``mount_offset`` (m, platform frame) and the model's
    gravity; ``timestep`` (s) and ``integrator`` (a ``mujoco.mjtIntegrator`` name) set its options."""
    import mujoco

    mj = mujoco.MjModel.from_xml_string(robot_urdf(model, mount_offset))
    names = tuple(mj.joint(i).name for i in range(mj.njnt))
    expected = coordinates(model.arm.n_joints)
    if names != expected:  # the URDF export and this module must agree on the coordinates
        raise RuntimeError(f"MuJoCo loaded joints {names}, expected {expected}")
    mj.opt.gravity[:] = [0.0, 0.0, -model.gravity]
    if timestep is not None:
        mj.opt.timestep = timestep
    mj.opt.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{integrator.upper()}")
    return mj


def inverse_dynamics(mj, q, qd, qdd) -> np.ndarray:
    """MuJoCo's generalized forces (N, 3 + n) for states (N, 3 + n): world force rows for x, y."""
    import mujoco

    data = mujoco.MjData(mj)
    q, qd, qdd = (np.atleast_2d(np.asarray(a, float)) for a in (q, qd, qdd))
    out = np.empty_like(q)
    for k in range(len(q)):
        data.qpos[:], data.qvel[:], data.qacc[:] = q[k], qd[k], qdd[k]
        mujoco.mj_inverse(mj, data)
        out[k] = data.qfrc_inverse
    return out

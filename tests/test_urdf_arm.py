"""Arms from their URDF on the platform: our CasADi dynamics against Pinocchio and MuJoCo.

Two references: Pinocchio and MuJoCo on the URDF we export (platform x, y, yaw + the arm's chain), for
the whole coupled robot; and Pinocchio on the arm's *original* URDF (fixed base, the torch appended),
which checks our reading of the file (fixed joints lumped, axes, rpy) independently of our export.
"""

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from omniwmr_opt.dynamics import dynamics_functions, evaluate_coupled, tool_poses
from omniwmr_opt.dynamics.chain import n_dof
from omniwmr_opt.model import load_robot_model
from omniwmr_opt.urdf import robot_urdf

ARMS = Path(__file__).resolve().parents[1] / "problems" / "arms"
TOOL = {"tip": [0.0, 0.0, 0.15], "axis": [0.0, 0.0, 1.0], "mass": 0.8, "com": [0.0, 0.0, 0.07]}
MOUNTS = [(0.125, 0.0), (-0.2, 0.13)]

# A small arm with every feature the reader must handle: a world link above the base, a continuous
# joint, a prismatic one along y, an unnormalized oblique axis, a -z axis, fixed joints inside the chain
# (with mass) and off it, rpy everywhere, a tip link without <inertial>.
TEST_ARM = """<?xml version="1.0"?>
<robot name="test_arm">
  <link name="world"/>
  <joint name="world_fixed" type="fixed"><parent link="world"/><child link="base"/>
    <origin xyz="1 2 3" rpy="0.3 0.2 0.1"/></joint>
  <link name="base"><inertial><origin xyz="0.01 0 0.05" rpy="0 0 0.4"/><mass value="2.0"/>
    <inertia ixx="0.02" ixy="0.001" ixz="0" iyy="0.03" iyz="0" izz="0.04"/></inertial></link>
  <joint name="turn" type="continuous"><parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0.12" rpy="0.1 -0.2 0.3"/><axis xyz="0 0 1"/><limit effort="40" velocity="2.0"/></joint>
  <link name="l1"><inertial><origin xyz="0.02 0.01 0.08" rpy="0.5 0.1 -0.3"/><mass value="1.5"/>
    <inertia ixx="0.012" ixy="0.001" ixz="0.0005" iyy="0.015" iyz="-0.001" izz="0.009"/></inertial></link>
  <joint name="sensor_fixed" type="fixed"><parent link="l1"/><child link="sensor"/>
    <origin xyz="-0.05 0 0.1" rpy="0 0.7 0"/></joint>
  <link name="sensor"><inertial><origin xyz="0 0 0.01"/><mass value="0.3"/>
    <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.0015"/></inertial></link>
  <joint name="slide" type="prismatic"><parent link="l1"/><child link="l2"/>
    <origin xyz="0.05 0 0.2" rpy="0 0.3 0"/><axis xyz="0 1 0"/>
    <limit lower="-0.1" upper="0.15" effort="300" velocity="0.5"/></joint>
  <link name="l2"><inertial><origin xyz="0 0.1 0"/><mass value="1.2"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.004" iyz="0" izz="0.01"/></inertial></link>
  <joint name="adapter" type="fixed"><parent link="l2"/><child link="l2b"/>
    <origin xyz="0 0.2 0.03" rpy="-0.4 0 0.2"/></joint>
  <link name="l2b"><inertial><origin xyz="0 0 0.02"/><mass value="0.4"/>
    <inertia ixx="0.0004" ixy="0" ixz="0" iyy="0.0004" iyz="0" izz="0.0006"/></inertial></link>
  <joint name="tilt" type="revolute"><parent link="l2b"/><child link="l3"/>
    <origin xyz="0.1 0 0.05" rpy="0.2 0.1 0"/><axis xyz="1 1 0"/>
    <limit lower="-2" upper="2.5" effort="30" velocity="3"/></joint>
  <link name="l3"><inertial><origin xyz="0.1 0 0" rpy="0 0.2 0"/><mass value="0.8"/>
    <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.006" iyz="0" izz="0.006"/></inertial></link>
  <joint name="roll" type="revolute"><parent link="l3"/><child link="l4"/>
    <origin xyz="0.2 0 0" rpy="0 1.5707963267948966 0"/><axis xyz="0 0 -1"/>
    <limit lower="-3" upper="3" effort="10" velocity="4"/></joint>
  <link name="l4"><inertial><origin xyz="0 0 0.03"/><mass value="0.3"/>
    <inertia ixx="0.0003" ixy="0" ixz="0" iyy="0.0003" iyz="0" izz="0.0002"/></inertial></link>
  <joint name="flange_fixed" type="fixed"><parent link="l4"/><child link="flange"/>
    <origin xyz="0 0 0.05" rpy="0 0 0.5"/></joint>
  <link name="flange"/>
</robot>
"""

ARM_SPECS = {
    "ur5": {"urdf": str(ARMS / "ur5.urdf"), "base_link": "base_link", "tip_link": "tool0"},
    "panda": {"urdf": str(ARMS / "panda.urdf"), "base_link": "panda_link0", "tip_link": "panda_link8"},
    "test_arm": {"urdf": "test_arm.urdf", "base_link": "base", "tip_link": "flange"},
}
TOOLS = {"ur5": TOOL, "panda": TOOL,
         "test_arm": {"tip": [0.01, -0.02, 0.12], "axis": [0.1, 0.2, 1.0], "mass": 0.6, "com": [0.0, 0.01, 0.05],
                      "inertia": [0.002, 0.002, 0.0003, 0.0, 0.0, 0.0001]}}


@pytest.fixture(scope="module")
def arm_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("arms")
    (d / "test_arm.urdf").write_text(TEST_ARM)
    return d


def arm_model(name, arm_dir):
    return load_robot_model(arm={**ARM_SPECS[name], "tool": TOOLS[name]}, arm_base_dir=arm_dir)


@pytest.fixture(scope="module", params=sorted(ARM_SPECS))
def case(request, arm_dir):
    name = request.param
    return name, arm_model(name, arm_dir)


def random_arm_states(rng, model, n):
    """n random states (N, 3 + n_joints): arm joints inside their limits (continuous: any angle)."""
    lim = np.clip(model.arm.position_limits, -np.pi, np.pi)
    k = model.arm.n_joints
    q = np.empty((n, 3 + k))
    q[:, 0:2] = rng.uniform(-3, 3, (n, 2))
    q[:, 2] = rng.uniform(-np.pi, np.pi, n)
    q[:, 3:] = rng.uniform(lim[:, 0], lim[:, 1], (n, k))
    return q, rng.normal(0, 1, (n, 3 + k)), rng.normal(0, 2, (n, 3 + k))


def pin_q(pm, q):
    """Pinocchio's configuration of our coordinates q (one value per joint, in its joint order): a
    continuous joint is stored as (cos, sin)."""
    out = []
    for joint, value in zip(pm.joints[1:], q):
        out += [np.cos(value), np.sin(value)] if joint.nq == 2 else [value]
    return np.array(out)


def rel_err(ours, ref):
    """Largest relative error; entries below 1e-5 (N·m, N, kg·m²) count as absolute (round-off of 0)."""
    return np.max(np.abs(ours - ref) / (np.abs(ref) + 1e-5))


def test_chain_read_from_the_urdf(case):
    name, model = case
    arm = model.arm
    assert arm.n_joints == {"ur5": 6, "panda": 7, "test_arm": 4}[name]
    assert n_dof(model) == 3 + arm.n_joints
    if name == "test_arm":
        assert arm.joint_kinds == ("continuous", "prismatic", "revolute", "revolute")
        assert np.all(np.isinf(arm.position_limits[0]))
        # the sensor (0.3 kg, fixed off the chain) is in l1's body, l2b (0.4 kg) in l2's
        assert [j.link.mass for j in arm.joints] == pytest.approx([1.8, 1.6, 0.8, 0.3])
        assert arm.base.mass == 2.0
    if name == "panda":
        np.testing.assert_allclose(arm.torque_limits, [87, 87, 87, 87, 12, 12, 12])
        np.testing.assert_allclose(arm.speed_limits, [2.175] * 4 + [2.61] * 3)


@pytest.mark.parametrize("mount", MOUNTS)
def test_rnea_matches_pinocchio_on_the_export(case, rng, mount):
    name, model = case
    pm = pin.buildModelFromXML(robot_urdf(model, mount))
    pm.gravity.linear[:] = [0.0, 0.0, -model.gravity]
    assert [pm.names[i] for i in range(1, pm.njoints)] == ["x", "y", "yaw"] + [f"q{i}" for i in
                                                                                 range(1, model.arm.n_joints + 1)]
    assert sum(inertia.mass for inertia in pm.inertias) == pytest.approx(model.total_mass, rel=1e-12)
    data = pm.createData()
    q, qd, qdd = random_arm_states(rng, model, 100)
    out = evaluate_coupled(model, q, qd, qdd, mount)
    yaw_joint = pm.getJointId("yaw")
    ref_tau, ref_planar, ref_ground = [], [], []
    for k in range(len(q)):
        tau = pin.rnea(pm, data, pin_q(pm, q[k]), qd[k], qdd[k])
        c, s = np.cos(q[k, 2]), np.sin(q[k, 2])
        ref_planar.append([c * tau[0] + s * tau[1], -s * tau[0] + c * tau[1], tau[2]])
        ref_tau.append(tau[3:])
        ref_ground.append(np.concatenate([data.f[yaw_joint].linear, data.f[yaw_joint].angular]))
    assert rel_err(out["tau_arm"], np.array(ref_tau)) < 1e-9
    assert rel_err(out["planar_wrench"], np.array(ref_planar)) < 1e-9
    assert rel_err(out["ground_wrench"], np.array(ref_ground)) < 1e-9


def test_mass_matrix_and_tool_frame_match_pinocchio(case, rng):
    name, model = case
    mount = MOUNTS[1]
    fns = dynamics_functions(model)
    pm = pin.buildModelFromXML(robot_urdf(model, mount))
    data = pm.createData()
    q, _, _ = random_arm_states(rng, model, 30)
    tcp, axis = tool_poses(model, q, mount)
    tcp_frame = pm.getFrameId("tcp")
    for k in range(len(q)):
        m_ref = pin.crba(pm, data, pin_q(pm, q[k]))
        m_ref = np.triu(m_ref) + np.triu(m_ref, 1).T
        assert rel_err(np.asarray(fns.mass_matrix(q[k], mount)), m_ref) < 1e-9
        pin.framesForwardKinematics(pm, data, pin_q(pm, q[k]))
        np.testing.assert_allclose(tcp[k], data.oMf[tcp_frame].translation, atol=1e-12)
        np.testing.assert_allclose(axis[k], data.oMf[tcp_frame].rotation[:, 2], atol=1e-12)


def original_with_tool(model, arm_dir, name):
    """Pinocchio on the arm's own URDF file (fixed base), with the torch appended to the tip link."""
    path = Path(ARM_SPECS[name]["urdf"])
    path = path if path.is_absolute() else arm_dir / path
    pm = pin.buildModelFromUrdf(str(path))
    pm.gravity.linear[:] = [0.0, 0.0, -model.gravity]
    tip = pm.frames[pm.getFrameId(ARM_SPECS[name]["tip_link"])]
    tool = model.arm.tool
    parent = tip.parentJoint if hasattr(tip, "parentJoint") else tip.parent
    pm.appendBodyToJoint(parent, pin.Inertia(tool.mass, np.array(tool.com), tool.body.inertia_matrix), tip.placement)
    base = pm.frames[pm.getFrameId(ARM_SPECS[name]["base_link"])]
    return pm, tip, base


def test_arm_torques_and_tool_match_pinocchio_on_the_original_urdf(case, rng, arm_dir):
    """Platform at rest: the arm's torques are a fixed-base arm's; the tool pose is the file's tip link
    frame carrying the torch tip (mount frame = base_link frame, at deck height)."""
    name, model = case
    pm, tip, base = original_with_tool(model, arm_dir, name)
    data = pm.createData()
    q, qd, qdd = random_arm_states(rng, model, 60)
    qd[:, :3] = qdd[:, :3] = 0.0
    q[:, :3] = 0.0  # the base link of the test arm is tilted in its world: compare in the base frame below
    mount = np.array(MOUNTS[0])
    out = evaluate_coupled(model, q, qd, qdd, mount)
    tcp, axis = tool_poses(model, q, mount)
    deck = np.array([mount[0], mount[1], model.platform.deck_height])
    tool = model.arm.tool
    if name == "test_arm":  # Pinocchio's gravity is along its world's z: tilt it into the base frame
        pm.gravity.linear[:] = base.placement.rotation @ np.array([0.0, 0.0, -model.gravity])
    for k in range(len(q)):
        qp = pin_q(pm, q[k, 3:])
        tau = pin.rnea(pm, data, qp, qd[k, 3:], qdd[k, 3:])
        assert rel_err(out["tau_arm"][k], tau) < 1e-9
        pin.framesForwardKinematics(pm, data, qp)
        world_base = data.oMf[pm.getFrameId(ARM_SPECS[name]["base_link"])]
        tip_in_base = world_base.actInv(data.oMf[pm.getFrameId(ARM_SPECS[name]["tip_link"])])
        np.testing.assert_allclose(tcp[k], deck + tip_in_base.act(np.array(tool.tip)), atol=1e-12)
        np.testing.assert_allclose(axis[k], tip_in_base.rotation @ (np.array(tool.axis) / np.linalg.norm(tool.axis)),
                                   atol=1e-12)


def test_mujoco_inverse_dynamics_agree(case, rng):
    mujoco = pytest.importorskip("mujoco")
    name, model = case
    mount = MOUNTS[0]
    mj = mujoco.MjModel.from_xml_string(robot_urdf(model, mount))
    mj.opt.gravity[:] = [0.0, 0.0, -model.gravity]
    n = model.arm.n_joints
    assert tuple(mj.joint(i).name for i in range(mj.njnt)) == ("x", "y", "yaw", *(f"q{i}" for i in range(1, n + 1)))
    q, qd, qdd = random_arm_states(rng, model, 40)
    ours = evaluate_coupled(model, q, qd, qdd, mount)
    data = mujoco.MjData(mj)
    tau = np.empty_like(q)
    for k in range(len(q)):
        data.qpos[:], data.qvel[:], data.qacc[:] = q[k], qd[k], qdd[k]
        mujoco.mj_inverse(mj, data)
        tau[k] = data.qfrc_inverse
    np.testing.assert_allclose(tau[:, 3:], ours["tau_arm"], rtol=1e-8, atol=1e-8)
    c, s = np.cos(q[:, 2]), np.sin(q[:, 2])
    planar = np.column_stack([c * tau[:, 0] + s * tau[:, 1], -s * tau[:, 0] + c * tau[:, 1], tau[:, 2]])
    np.testing.assert_allclose(planar, ours["planar_wrench"], rtol=1e-8, atol=1e-8)

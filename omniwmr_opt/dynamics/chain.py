"""The kinematic tree as numbers: joint placements and lumped link inertias.

One description (:class:`ArmChain`, from :func:`arm_chain`) serves both the CasADi dynamics and the
URDF export, so the two cannot drift apart. The tree is

    world -> (x, y, yaw) -> chassis P -> mount M (fixed, at the mount offset) -> J_1 ... J_n -> tool T

Joint i turns about (revolute, continuous) or slides along (prismatic) the z axis of its frame J_i.
The SCORBOT's DH rows give J_i directly; a URDF joint's frame is its link frame turned by a constant
rotation A_i that takes z onto the joint's axis (J_i = L_i A_i), so one recursion serves every arm.

All rigid bodies fixed to the same frame are lumped into one composite inertia here (wheels into the
chassis, motors into their links, the torch into the last link), which is also what a URDF parser
does with fixed joints.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..model import RobotModel, UrdfArm


@dataclass(frozen=True, eq=False)
class Inertia:
    """Rigid-body inertia: mass (kg), CoM (m) and 3x3 inertia about the CoM (kg·m²), one frame's axes."""

    mass: float
    com: np.ndarray
    inertia: np.ndarray


@dataclass(frozen=True, eq=False)
class Placement:
    """Fixed transform parent frame -> child frame: rotation (3x3) and origin (3,), parent coordinates."""

    rotation: np.ndarray
    translation: np.ndarray


def rot_x(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_z(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def combine(parts: list[tuple[float, np.ndarray, np.ndarray]]) -> Inertia:
    """Lump (mass, com, inertia-about-com) parts given in one frame into one composite inertia."""
    mass = sum(m for m, _, _ in parts)
    com = sum(m * np.asarray(c, float) for m, c, _ in parts) / mass
    inertia = np.zeros((3, 3))
    for m, c, i_c in parts:
        d = np.asarray(c, float) - com
        inertia += np.asarray(i_c, float) + m * (d @ d * np.eye(3) - np.outer(d, d))
    return Inertia(mass, com, inertia)


def dh_link_transform(model: RobotModel, i: int) -> Placement:
    """Transform J_i -> DH frame i: Tz(d_i) Tx(a_i) Rx(alpha_i) (i = 1..5)."""
    row = model.arm.dh[i - 1]
    return Placement(rot_x(row.alpha), np.array([row.a, 0.0, row.d]))


def joint_placements(model: RobotModel) -> tuple[Placement, ...]:
    """Placement of joint frame J_i (before its rotation q_i) in its parent frame, i = 1..5.

    The parent of J_1 is the mount frame M; the parent of J_i is J_{i-1}. The DH theta offset is part of
    the placement, so the joint coordinate is exactly q_i (no hidden offsets, as in the URDF).
    """
    out = []
    for i in range(1, 6):
        off = rot_z(model.arm.dh[i - 1].theta_offset)
        if i == 1:
            out.append(Placement(off, np.zeros(3)))
        else:
            prev = dh_link_transform(model, i - 1)
            out.append(Placement(prev.rotation @ off, prev.translation))
    return tuple(out)


def tool_placement(model: RobotModel) -> Placement:
    """Tool-centre frame T in J_5: DH frame 5 moved ``tcp_from_flange`` along its z (torch axis)."""
    f5 = dh_link_transform(model, 5)
    return Placement(f5.rotation, f5.translation + f5.rotation @ np.array([0, 0, model.torch.tcp_from_flange]))


def flange_placement(model: RobotModel) -> Placement:
    """DH frame 5 (the roll flange) in J_5."""
    return dh_link_transform(model, 5)


def torch_inertia_in_flange(model: RobotModel) -> tuple[float, np.ndarray, np.ndarray]:
    """The torch as (mass, com, inertia) in the flange frame (DH frame 5, z = torch axis)."""
    t = model.torch
    return t.mass, np.array([0.0, 0.0, t.com_from_flange]), np.diag(t.inertia)


def _in_parent(part: tuple[float, np.ndarray, np.ndarray], place: Placement):
    m, c, i_c = part
    r = place.rotation
    return m, place.translation + r @ c, r @ i_c @ r.T


@lru_cache(maxsize=32)
def arm_link_inertias(model: RobotModel) -> tuple[Inertia, ...]:
    """Composite inertia of links 1..5 in their joint frames J_i (motors added, torch lumped into 5)."""
    arm = model.arm
    out = []
    for i, link in enumerate(arm.links, start=1):
        parts = [(link.mass, np.array(link.com), link.inertia_matrix)]
        parts += [(mo.mass, np.array(mo.position), np.zeros((3, 3))) for mo in arm.motors if mo.frame == i]
        if i == 5:
            parts.append(_in_parent(torch_inertia_in_flange(model), flange_placement(model)))
        out.append(combine(parts))
    return tuple(out)


@lru_cache(maxsize=32)
def arm_base_inertia(model: RobotModel) -> Inertia:
    """The arm's fixed base with its motor(s), in the mount frame M."""
    arm = model.arm
    parts = [(arm.base.mass, np.array(arm.base.com), arm.base.inertia_matrix)]
    parts += [(mo.mass, np.array(mo.position), np.zeros((3, 3))) for mo in arm.motors if mo.frame == "base"]
    return combine(parts)


def wheel_inertia(model: RobotModel) -> np.ndarray:
    """One wheel's inertia about its centre, platform axes (spin axis = y): solid disc of width w."""
    p = model.platform
    transverse = p.wheel_mass * (3 * p.wheel_radius**2 + p.wheel_width**2) / 12
    return np.diag([transverse, p.wheel_spin_inertia, transverse])


@lru_cache(maxsize=32)
def chassis_inertia(model: RobotModel) -> Inertia:
    """Chassis plus the four wheels as rigid masses (no spin), in the platform frame P."""
    p = model.platform
    ixx, iyy = p.chassis_inertia_xy
    parts = [(p.chassis_mass, np.array(p.chassis_com), np.diag([ixx, iyy, p.chassis_inertia_z]))]
    for wx, wy in p.wheel_positions:
        parts.append((p.wheel_mass, np.array([wx, wy, p.wheel_radius]), wheel_inertia(model)))
    return combine(parts)


@dataclass(frozen=True, eq=False)
class ArmChain:
    """The arm as the dynamics see it: n joints, each placed in its parent's joint frame (J_0 = M) and
    moving along its own z; the link inertias in the joint frames (torch lumped into the last); the
    fixed base in M; the tool frame T (z = torch axis) and the tip link's frame in J_n.

    ``kinds`` are ``revolute`` / ``continuous`` / ``prismatic``; ``names`` the arm's own joint names.
    """

    placements: tuple[Placement, ...]
    kinds: tuple[str, ...]
    names: tuple[str, ...]
    links: tuple[Inertia, ...]
    base: Inertia
    tool: Placement
    tip_link: Placement

    @property
    def n_joints(self) -> int:
        return len(self.placements)

    @property
    def prismatic(self) -> tuple[bool, ...]:
        return tuple(k == "prismatic" for k in self.kinds)


def axis_alignment(axis) -> np.ndarray:
    """A rotation A whose z column is the unit ``axis``: exact (entries 0, ±1) for ±x, ±y, ±z, else the
    smallest rotation taking z onto it."""
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    z = np.array([0.0, 0.0, 1.0])
    if np.allclose(a, z, rtol=0, atol=1e-15):
        return np.eye(3)
    if np.allclose(a, -z, rtol=0, atol=1e-15):
        return np.diag([1.0, -1.0, -1.0])
    v, c = np.cross(z, a), float(z @ a)
    vx = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    return np.eye(3) + vx + vx @ vx / (1.0 + c)


def _matrix(rows) -> np.ndarray:
    return np.array(rows, dtype=float)


def _body_inertia(body) -> Inertia:
    return Inertia(body.mass, np.array(body.com, float), body.inertia_matrix)


def _rotated(inertia: Inertia, r: np.ndarray) -> Inertia:
    """The same body in axes turned by r^T (r: new axes in old coordinates)."""
    return Inertia(inertia.mass, r.T @ inertia.com, r.T @ inertia.inertia @ r)


def _urdf_chain(arm: UrdfArm) -> ArmChain:
    """J_i = L_i A_i: placement_i = A_{i-1}^T origin_i A_i (A_0 = I, the base link frame is M)."""
    align = [axis_alignment(j.axis) for j in arm.joints]
    placements, links = [], []
    prev = np.eye(3)
    for joint, a in zip(arm.joints, align):
        origin = _matrix(joint.origin)
        placements.append(Placement(prev.T @ origin[:3, :3] @ a, prev.T @ origin[:3, 3]))
        links.append(_rotated(_body_inertia(joint.link), a))
        prev = a
    last = align[-1]
    tip = _matrix(arm.tip_from_last)
    tip_link = Placement(last.T @ tip[:3, :3], last.T @ tip[:3, 3])
    tool = arm.tool
    tip_r = tip_link.rotation
    tool_rotation = tip_r @ axis_alignment(tool.axis)
    tool_frame = Placement(tool_rotation, tip_link.translation + tip_r @ np.array(tool.tip, float))
    torch = (tool.mass, tip_link.translation + tip_r @ np.array(tool.com, float),
             tip_r @ tool.body.inertia_matrix @ tip_r.T)
    last_link = links[-1]
    links[-1] = combine([(last_link.mass, last_link.com, last_link.inertia), torch])
    return ArmChain(tuple(placements), arm.joint_kinds, arm.joint_names, tuple(links), _body_inertia(arm.base),
                    tool_frame, tip_link)


def _dh_chain(model: RobotModel) -> ArmChain:
    n = model.arm.n_joints
    return ArmChain(joint_placements(model), ("revolute",) * n, model.arm.joint_names, arm_link_inertias(model),
                    arm_base_inertia(model), tool_placement(model), flange_placement(model))


@lru_cache(maxsize=32)
def arm_chain(model: RobotModel) -> ArmChain:
    """The arm of ``model`` as an :class:`ArmChain`, whichever way it is described (DH rows or URDF)."""
    return _urdf_chain(model.arm) if isinstance(model.arm, UrdfArm) else _dh_chain(model)


def n_dof(model: RobotModel) -> int:
    """Generalized coordinates of the robot: x, y, yaw and the arm's n joints."""
    return 3 + model.arm.n_joints


def mount_translation(model: RobotModel, mount_offset) -> list:
    """Origin of the mount frame M in P: (mount x, mount y, deck height). Works with numbers or SX."""
    return [mount_offset[0], mount_offset[1], model.platform.deck_height]

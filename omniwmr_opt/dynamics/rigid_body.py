"""Rigid-body kinematics and recursive Newton–Euler dynamics of the whole robot, as CasADi SX expressions.

Generalized coordinates (3 + n): ``q = (x, y, yaw, q1, ..., qn)``; x, y in the world frame (m), yaw
about world z (rad), q1..qn the arm joints in chain order (rad; m for a prismatic joint), n =
``model.arm.n_joints`` (5 for the SCORBOT, for which :data:`N_ARM` and :data:`N_DOF` are kept).
Every function here takes and returns CasADi SX (or
anything CasADi accepts) and builds expressions only; :mod:`omniwmr_opt.dynamics.coupled` wraps them
into ``casadi.Function`` objects.

The platform is a planar floating base: its pose is given, and the recursion returns the full 6-D
wrench the ground must apply to the robot (about the platform origin, which lies on the ground). That
single wrench yields both the traction force/moment (x, y, yaw rows) and the normal loads (z force and
the moments about the horizontal axes).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
from ..model import RobotModel
from .chain import Inertia, arm_chain, chassis_inertia, mount_translation, n_dof

N_PLATFORM = 3
N_ARM = 5  # the SCORBOT's; any model's is model.arm.n_joints
N_DOF = N_PLATFORM + N_ARM  # the SCORBOT's; any model's is chain.n_dof(model)
PLATFORM = slice(0, N_PLATFORM)
ARM = slice(N_PLATFORM, None)  # the arm rows of a generalized vector, whatever n


def rz(angle):
    """Rotation about z, 3x3 SX."""
    c, s = ca.cos(angle), ca.sin(angle)
    return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))


@dataclass(frozen=True)
class FrameMotion:
    """Pose and motion of one body frame. Velocities/accelerations are in the frame's own axes.

    ``acc`` is the origin's acceleration *minus gravity* (the usual RNEA trick), so a body at rest has
    ``acc = +g`` upward, and forces computed from it include the weight.
    """

    rotation: ca.SX  # body -> world
    origin: ca.SX  # world coordinates, m
    omega: ca.SX  # rad/s
    alpha: ca.SX  # rad/s^2
    vel: ca.SX  # m/s, origin
    acc: ca.SX  # m/s^2, origin, gravity shifted


def _shift(parent: FrameMotion, rotation, translation) -> FrameMotion:
    """Frame rigidly attached to ``parent`` at (rotation, translation) in parent coordinates."""
    rt = rotation.T
    w, al = parent.omega, parent.alpha
    return FrameMotion(
        rotation=ca.mtimes(parent.rotation, rotation),
        origin=parent.origin + ca.mtimes(parent.rotation, translation),
        omega=ca.mtimes(rt, w),
        alpha=ca.mtimes(rt, al),
        vel=ca.mtimes(rt, parent.vel + ca.cross(w, translation)),
        acc=ca.mtimes(rt, parent.acc + ca.cross(al, translation) + ca.cross(w, ca.cross(w, translation))),
    )


def _revolute(frame: FrameMotion, q, qd, qdd) -> FrameMotion:
    """Rotate ``frame`` by q about its own z axis (joint rate qd, acceleration qdd)."""
    r = rz(q)
    moved = _shift(frame, r, ca.DM.zeros(3))
    z = ca.DM([0, 0, 1])
    return FrameMotion(
        rotation=moved.rotation,
        origin=moved.origin,
        omega=moved.omega + z * qd,
        alpha=moved.alpha + ca.cross(moved.omega, z * qd) + z * qdd,
        vel=moved.vel,
        acc=moved.acc,
    )


def _prismatic(frame: FrameMotion, q, qd, qdd) -> FrameMotion:
    """Slide ``frame`` by q along its own z axis (joint rate qd, acceleration qdd)."""
    z = ca.DM([0, 0, 1])
    d = z * q
    w, al = frame.omega, frame.alpha
    return FrameMotion(
        rotation=frame.rotation,
        origin=frame.origin + ca.mtimes(frame.rotation, d),
        omega=w,
        alpha=al,
        vel=frame.vel + ca.cross(w, d) + z * qd,
        acc=frame.acc + ca.cross(al, d) + ca.cross(w, ca.cross(w, d)) + 2 * ca.cross(w, z * qd) + z * qdd,
    )


def _joint_in_parent(placement, prismatic: bool, q):
    """Rotation and origin of joint frame J_i (moved by q) in its parent frame."""
    if prismatic:
        return ca.DM(placement.rotation), ca.DM(placement.translation) + ca.DM(placement.rotation[:, 2]) * q
    return ca.mtimes(ca.DM(placement.rotation), rz(q)), ca.DM(placement.translation)


@dataclass(frozen=True)
class RobotMotion:
    """Frames of the platform P, the mount M and the arm joint frames J_1..J_n."""

    platform: FrameMotion
    mount: FrameMotion
    links: tuple[FrameMotion, ...]


def forward_pass(model: RobotModel, q, qd, qdd, mount_offset, gravity=None) -> RobotMotion:
    """Poses, velocities and (gravity-shifted) accelerations of every frame.

    ``gravity`` defaults to the model's; pass 0 for the velocity-product terms alone.
    """
    g = model.gravity if gravity is None else gravity
    yaw = q[2]
    r_wp = rz(yaw)
    platform = FrameMotion(
        rotation=r_wp,
        origin=ca.vertcat(q[0], q[1], 0),
        omega=ca.vertcat(0, 0, qd[2]),
        alpha=ca.vertcat(0, 0, qdd[2]),
        vel=ca.mtimes(r_wp.T, ca.vertcat(qd[0], qd[1], 0)),
        acc=ca.mtimes(r_wp.T, ca.vertcat(qdd[0], qdd[1], 0)) + ca.vertcat(0, 0, g),
    )
    mount = _shift(platform, ca.DM.eye(3), ca.vertcat(*mount_translation(model, mount_offset)))
    links = []
    parent = mount
    chain = arm_chain(model)
    for i, (place, prismatic) in enumerate(zip(chain.placements, chain.prismatic)):
        placed = _shift(parent, ca.DM(place.rotation), ca.DM(place.translation))
        j = N_PLATFORM + i
        parent = (_prismatic if prismatic else _revolute)(placed, q[j], qd[j], qdd[j])
        links.append(parent)
    return RobotMotion(platform, mount, tuple(links))


def _body_wrench(frame: FrameMotion, body: Inertia):
    """Force and moment about the frame origin (frame axes) that accelerate ``body`` and hold its weight."""
    c = ca.DM(body.com)
    i_c = ca.DM(body.inertia)
    w, al = frame.omega, frame.alpha
    f = body.mass * (frame.acc + ca.cross(al, c) + ca.cross(w, ca.cross(w, c)))
    n = ca.mtimes(i_c, al) + ca.cross(w, ca.mtimes(i_c, w)) + ca.cross(c, f)
    return f, n


def rnea(model: RobotModel, q, qd, qdd, mount_offset, gravity=None, include_arm: bool = True):
    """Recursive Newton–Euler inverse dynamics of the rigid robot (wheels as rigid masses, no spin).

    Returns
    -------
    tau_arm : SX (n,)
        Arm joint torques, N·m, link side (a prismatic joint's force, N).
    ground_force : SX (3,)
        Force the ground applies to the robot, platform frame P (N); z includes the weight.
    ground_moment : SX (3,)
        Moment of that wrench about the platform origin (on the ground), P axes (N·m).
    """
    motion = forward_pass(model, q, qd, qdd, mount_offset, gravity)
    f_p, n_p = _body_wrench(motion.platform, chassis_inertia(model))
    chain = arm_chain(model)
    n_arm = chain.n_joints
    if not include_arm:
        return ca.SX.zeros(n_arm), f_p, n_p

    tau = [None] * n_arm
    f_child = ca.SX.zeros(3)
    n_child = ca.SX.zeros(3)
    for i in reversed(range(n_arm)):
        f_i, n_i = _body_wrench(motion.links[i], chain.links[i])
        if i + 1 < n_arm:
            # child J_{i+1} sits at placement * Rz(q_{i+1}) (revolute) or * Tz(q_{i+1}) (prismatic) in J_i
            r, p = _joint_in_parent(chain.placements[i + 1], chain.prismatic[i + 1], q[N_PLATFORM + i + 1])
            f_c = ca.mtimes(r, f_child)
            f_i = f_i + f_c
            n_i = n_i + ca.mtimes(r, n_child) + ca.cross(p, f_c)
        # what the joint's drive transmits along (force) or about (moment) its z axis
        tau[i] = f_i[2] if chain.prismatic[i] else n_i[2]
        f_child, n_child = f_i, n_i

    # J_1 sits in M at its placement moved by q1
    r1, p1 = _joint_in_parent(chain.placements[0], chain.prismatic[0], q[N_PLATFORM])
    f_m, n_m = _body_wrench(motion.mount, chain.base)
    f_c = ca.mtimes(r1, f_child)
    f_m = f_m + f_c
    n_m = n_m + ca.mtimes(r1, n_child) + ca.cross(p1, f_c)

    t_m = ca.vertcat(*mount_translation(model, mount_offset))
    f_p = f_p + f_m
    n_p = n_p + n_m + ca.cross(t_m, f_m)
    return ca.vertcat(*tau), f_p, n_p


def generalized_forces(model: RobotModel, q, qd, qdd, mount_offset, gravity=None, include_arm=True):
    """The 3 + n generalized forces ``(F_x^W, F_y^W, M_z, tau_1..tau_n)`` of the Lagrangian system.

    The first two are the traction force in *world* axes (the generalized force of the world x, y
    coordinates); rotate by -yaw for the platform frame.
    """
    tau, f_p, n_p = rnea(model, q, qd, qdd, mount_offset, gravity, include_arm)
    f_w = ca.mtimes(rz(q[2]), f_p)
    return ca.vertcat(f_w[0], f_w[1], n_p[2], tau)


def _bodies(model: RobotModel, motion: RobotMotion, include_arm=True):
    yield motion.platform, chassis_inertia(model)
    if include_arm:
        chain = arm_chain(model)
        yield motion.mount, chain.base
        yield from zip(motion.links, chain.links)


def kinetic_energy(model: RobotModel, q, qd, mount_offset, include_arm=True):
    """Rigid-body kinetic energy (J), wheels counted as rigid masses without spin."""
    zeros = ca.SX.zeros(n_dof(model))
    motion = forward_pass(model, q, qd, zeros, mount_offset, gravity=0.0)
    total = 0
    for frame, body in _bodies(model, motion, include_arm):
        c = ca.DM(body.com)
        v_c = frame.vel + ca.cross(frame.omega, c)
        total += 0.5 * body.mass * ca.dot(v_c, v_c) + 0.5 * ca.dot(frame.omega, ca.mtimes(ca.DM(body.inertia), frame.omega))
    return total


def potential_energy(model: RobotModel, q, mount_offset, include_arm=True):
    """Gravitational potential energy (J), zero at ground level."""
    zeros = ca.SX.zeros(n_dof(model))
    motion = forward_pass(model, q, zeros, zeros, mount_offset, gravity=0.0)
    total = 0
    for frame, body in _bodies(model, motion, include_arm):
        com_w = frame.origin + ca.mtimes(frame.rotation, ca.DM(body.com))
        total += body.mass * model.gravity * com_w[2]
    return total


def centre_of_mass(model: RobotModel, q, mount_offset, include_arm=True):
    """Whole-robot centre of mass in the world frame (m)."""
    zeros = ca.SX.zeros(n_dof(model))
    motion = forward_pass(model, q, zeros, zeros, mount_offset, gravity=0.0)
    num, mass = 0, 0.0
    for frame, body in _bodies(model, motion, include_arm):
        num += body.mass * (frame.origin + ca.mtimes(frame.rotation, ca.DM(body.com)))
        mass += body.mass
    return num / mass


def tool_pose(model: RobotModel, q, mount_offset):
    """Torch tip (TCP) position and torch axis (unit, pointing out of the torch), world frame."""
    zeros = ca.SX.zeros(n_dof(model))
    last = forward_pass(model, q, zeros, zeros, mount_offset, gravity=0.0).links[-1]
    tool = arm_chain(model).tool
    tip = last.origin + ca.mtimes(last.rotation, ca.DM(tool.translation))
    axis = ca.mtimes(last.rotation, ca.DM(tool.rotation[:, 2]))
    return tip, axis


SKELETON_POINTS = ("mount", "J1", "J2", "J3", "J4", "J5", "tcp")  # the SCORBOT's; see skeleton_points


def skeleton_points(model: RobotModel) -> tuple[str, ...]:
    """Names of the points of :func:`arm_skeleton`: mount, J1..Jn, tcp."""
    return ("mount", *(f"J{i}" for i in range(1, model.arm.n_joints + 1)), "tcp")


def arm_skeleton(model: RobotModel, q, mount_offset):
    """The arm as a chain of points, world frame (3, n + 2): the mount on the deck, the origins of the
    joint frames J1..Jn from the dynamics' own forward pass (where each joint's axis sits; for the
    SCORBOT base (at the mount), shoulder, elbow, wrist pitch, wrist roll) and the torch tip. Straight
    links between them draw the arm's stick figure."""
    zeros = ca.SX.zeros(n_dof(model))
    motion = forward_pass(model, q, zeros, zeros, mount_offset, gravity=0.0)
    tip, _ = tool_pose(model, q, mount_offset)
    return ca.horzcat(motion.mount.origin, *[link.origin for link in motion.links], tip)


__all__ = [
    "ARM", "N_ARM", "N_DOF", "N_PLATFORM", "PLATFORM", "SKELETON_POINTS", "FrameMotion", "RobotMotion",
    "arm_skeleton", "n_dof", "skeleton_points", "centre_of_mass", "forward_pass", "generalized_forces", "kinetic_energy",
    "potential_energy",
    "rnea", "rz", "tool_pose",
]

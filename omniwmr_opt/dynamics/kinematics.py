"""Closed-form inverse kinematics of the 5-axis arm, and frame changes between world and mount.

Torch orientation for a 5-axis SCORBOT: the torch axis always lies in the arm's vertical plane (the
plane through the base axis at azimuth q1), so it is described by its *pitch* ψ = q2 + q3 + q4, the
angle of the torch axis above the horizontal (ψ = -π/2 points straight down), and by the roll q5,
which spins the (axisymmetric) torch about its own axis without moving the tip. Forward kinematics is
in :func:`omniwmr_opt.dynamics.rigid_body.tool_pose` (CasADi); this module is plain numpy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ModelError, ReachError
from ..model import Arm, RobotModel


def wrapped_angle(angle):
    """``angle`` (rad) wrapped into [-π, π] (±π as the rounding of e^{iθ} falls)."""
    return np.angle(np.exp(1j * np.asarray(angle, float)))


def turn_shift(angle, reference):
    """The whole turns (rad, a multiple of 2π) that bring ``angle`` (rad) within π of ``reference`` (rad)."""
    return 2 * np.pi * np.round((np.asarray(reference, float) - np.asarray(angle, float)) / (2 * np.pi))


def nearest_turn(angle, reference):
    """``angle`` (rad) shifted by whole turns to lie within π of ``reference`` (rad): the same pose, on the
    revolution of the posture it joins."""
    return np.asarray(angle, float) + turn_shift(angle, reference)


@dataclass(frozen=True)
class ArmGeometry:
    """The numbers the IK needs (m): shoulder height d1, shoulder offset a1, link lengths a2, a3, and
    the wrist-centre-to-TCP distance (d5 + torch)."""

    d1: float
    a1: float
    a2: float
    a3: float
    wrist_to_tcp: float

    @classmethod
    def of(cls, model: RobotModel) -> ArmGeometry:
        if not isinstance(model.arm, Arm):
            raise ModelError(f"{model.name}: the closed-form IK and the annulus reach are the 5-axis DH arm's; "
                             "an arm from a URDF uses dynamics.torch_ik and dynamics.reach_margin")
        dh = model.arm.dh
        return cls(dh[0].d, dh[0].a, dh[1].a, dh[2].a, dh[4].d + model.torch.tcp_from_flange)

    @property
    def max_reach(self) -> float:
        """Largest shoulder-to-wrist-centre distance (m)."""
        return self.a2 + self.a3

    @property
    def min_reach(self) -> float:
        """Smallest shoulder-to-wrist-centre distance (m)."""
        return abs(self.a2 - self.a3)


def world_to_mount(model: RobotModel, pose, mount_offset, points_w) -> np.ndarray:
    """Express world points (N, 3) in the mount frame M, for platform poses (N, 3) = (x, y, yaw)."""
    pose = np.atleast_2d(pose)
    pts = np.atleast_2d(points_w)
    c, s = np.cos(pose[:, 2]), np.sin(pose[:, 2])
    dx, dy = pts[:, 0] - pose[:, 0], pts[:, 1] - pose[:, 1]
    xp, yp = c * dx + s * dy, -s * dx + c * dy
    return np.stack([xp - mount_offset[0], yp - mount_offset[1], pts[:, 2] - model.platform.deck_height], axis=1)


def world_to_mount_directions(pose, directions_w) -> np.ndarray:
    """Express world directions (N, 3) in the mount frame M (axes of P: turned by -yaw), for poses (N, 3)."""
    pose = np.atleast_2d(pose)
    d = np.atleast_2d(directions_w)
    c, s = np.cos(pose[:, 2]), np.sin(pose[:, 2])
    return np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1], d[:, 2]], axis=1)


def torch_pitch(axis_w) -> np.ndarray:
    """Pitch ψ (rad) of unit torch axes (N, 3): angle above the horizontal."""
    axis_w = np.atleast_2d(axis_w)
    return np.arcsin(np.clip(axis_w[:, 2] / np.linalg.norm(axis_w, axis=1), -1.0, 1.0))


def wrist_reach(model: RobotModel, tcp_m, pitch) -> np.ndarray:
    """Signed reach margin (m) of the wrist centre, > 0 inside the two-link annulus (N,).

    ``tcp_m`` (N, 3) in the mount frame, ``pitch`` (N,) rad. The margin is the distance to the nearer
    boundary of the annulus |a2 - a3| <= D <= a2 + a3 of shoulder-to-wrist-centre distances D.
    """
    tcp_m = np.atleast_2d(tcp_m)
    geo = ArmGeometry.of(model)
    rho, h = _wrist_in_arm_plane(geo, tcp_m, np.broadcast_to(pitch, (len(tcp_m),)))
    dist = np.hypot(rho, h)
    return np.minimum(geo.max_reach - dist, dist - geo.min_reach)


def _wrist_in_arm_plane(geo: ArmGeometry, tcp_m: np.ndarray, pitch: np.ndarray):
    """Wrist centre in the arm plane relative to the shoulder: (radial rho, height h), m."""
    radial = np.hypot(tcp_m[:, 0], tcp_m[:, 1])
    rho = radial - geo.wrist_to_tcp * np.cos(pitch) - geo.a1
    h = tcp_m[:, 2] - geo.wrist_to_tcp * np.sin(pitch) - geo.d1
    return rho, h


def arm_ik(model: RobotModel, tcp_m, pitch, roll=0.0, elbow: str = "up", margin: float | None = None,
           check_limits: bool = True) -> np.ndarray:
    """Joint angles (N, 5) rad that put the TCP at ``tcp_m`` (N, 3; mount frame, m) with torch pitch ψ.

    Parameters
    ----------
    pitch, roll : float or (N,)
        Torch pitch above horizontal and roll q5 (rad).
    elbow : {"up", "down"}
        Elbow-up has q3 < 0 (elbow above the shoulder–wrist line).
    margin : float, optional
        Required reach margin (m); defaults to the model's ``arm.reach_margin``.
    check_limits : bool
        Also raise :class:`ReachError` if a solution leaves the joint position limits.

    Raises
    ------
    ReachError
        Naming the first target that is out of reach (or off limits) and by how much.
    """
    if elbow not in ("up", "down"):
        raise ValueError(f"elbow must be 'up' or 'down', got {elbow!r}")
    tcp_m = np.atleast_2d(np.asarray(tcp_m, float))
    n = len(tcp_m)
    pitch = np.broadcast_to(np.asarray(pitch, float), (n,))
    roll = np.broadcast_to(np.asarray(roll, float), (n,))
    geo = ArmGeometry.of(model)
    margin = model.arm.reach_margin if margin is None else margin

    radial = np.hypot(tcp_m[:, 0], tcp_m[:, 1])
    on_axis = np.flatnonzero(radial < 1e-9)
    if on_axis.size:
        i = int(on_axis[0])
        raise ReachError(f"target {i}: the torch tip lies on the arm's base axis, base angle undefined", i, 0.0)
    q1 = np.arctan2(tcp_m[:, 1], tcp_m[:, 0])
    rho, h = _wrist_in_arm_plane(geo, tcp_m, pitch)
    dist = np.hypot(rho, h)
    beyond = dist - (geo.max_reach - margin)
    inside = (geo.min_reach + margin) - dist
    for excess, what in ((beyond, "beyond the arm's reach"), (inside, "too close to the shoulder")):
        bad = np.flatnonzero(excess > 0)
        if bad.size:
            i = int(bad[np.argmax(excess[bad])])
            raise ReachError(
                f"target {i} at {np.round(tcp_m[i], 4).tolist()} m (mount frame): wrist centre "
                f"{excess[i] * 1000:.1f} mm {what} (margin {margin * 1000:.0f} mm); "
                f"{bad.size} of {n} targets out of reach",
                i, float(excess[i]))

    c3 = np.clip((dist**2 - geo.a2**2 - geo.a3**2) / (2 * geo.a2 * geo.a3), -1.0, 1.0)
    q3 = np.arccos(c3) * (-1.0 if elbow == "up" else 1.0)
    q2 = np.arctan2(h, rho) - np.arctan2(geo.a3 * np.sin(q3), geo.a2 + geo.a3 * np.cos(q3))
    q4 = pitch - q2 - q3
    q = np.stack([q1, q2, q3, q4, roll], axis=1)
    # wrap q2..q4 into (-pi, pi] so limits compare against the principal value
    q[:, 1:4] = wrapped_angle(q[:, 1:4])
    if check_limits:
        check_joint_limits(model, q)
    return q


def joint_limit_excess(model: RobotModel, q_arm) -> np.ndarray:
    """How far (rad, > 0 if violated) each arm joint (N, 5) is outside its position limits."""
    lim = model.arm.position_limits
    q_arm = np.atleast_2d(q_arm)
    return np.maximum(lim[:, 0] - q_arm, q_arm - lim[:, 1])


def check_joint_limits(model: RobotModel, q_arm) -> None:
    """Raise :class:`ReachError` naming the worst joint-limit violation in ``q_arm`` (N, 5), if any."""
    excess = joint_limit_excess(model, q_arm)
    if np.any(excess > 1e-12):
        i, j = np.unravel_index(np.argmax(excess), excess.shape)
        lim = np.rad2deg(model.arm.position_limits[j])
        raise ReachError(
            f"target {i}: joint q{j + 1} = {np.rad2deg(q_arm[i, j]):.1f} deg is {np.rad2deg(excess[i, j]):.1f} deg "
            f"outside its limits [{lim[0]:.0f}, {lim[1]:.0f}] deg", int(i), float(excess[i, j]))


def world_ik(model: RobotModel, pose, mount_offset, tcp_w, pitch, roll=0.0, elbow="up", **kw) -> np.ndarray:
    """Arm joints (N, 5) for world TCP targets (N, 3) with the platform at ``pose`` (N, 3)."""
    return arm_ik(model, world_to_mount(model, pose, mount_offset, tcp_w), pitch, roll, elbow, **kw)

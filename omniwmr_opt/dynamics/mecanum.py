"""Mecanum wheels: kinematics, normal loads and wheel torques (CasADi expressions; numpy works too).

Conventions: wheel order FL, FR, RL, RR at (±lx, ±ly) in the platform frame P (x forward, y left);
45° rollers in the X layout, as ROS 2 ``mecanum_drive_controller``:

    ω_FL = (vx − vy − kω)/r,  ω_FR = (vx + vy + kω)/r,  ω_RL = (vx + vy − kω)/r,  ω_RR = (vx − vy + kω)/r,

k = lx + ly, (vx, vy, ω) the platform twist in P. A positive wheel speed/torque drives the platform
forward. Wheel torques are motor torques at the wheel axle (N·m).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..model import Platform


def wheel_matrix(platform: Platform) -> np.ndarray:
    """(4, 3) matrix J with ω_wheels = J (vx, vy, ω) / r."""
    k = platform.k
    return np.array([[1.0, -1.0, -k], [1.0, 1.0, k], [1.0, 1.0, -k], [1.0, -1.0, k]])


def platform_twist(yaw, qd_platform):
    """Twist (vx, vy, ω) in P from world rates (ẋ, ẏ, ẏaw)."""
    c, s = ca.cos(yaw), ca.sin(yaw)
    return ca.vertcat(c * qd_platform[0] + s * qd_platform[1], -s * qd_platform[0] + c * qd_platform[1], qd_platform[2])


def platform_twist_rate(yaw, qd_platform, qdd_platform):
    """Time derivative of :func:`platform_twist` (the body-frame components' rates)."""
    c, s = ca.cos(yaw), ca.sin(yaw)
    v = platform_twist(yaw, qd_platform)
    w = qd_platform[2]
    return ca.vertcat(
        c * qdd_platform[0] + s * qdd_platform[1] + w * v[1],
        -s * qdd_platform[0] + c * qdd_platform[1] - w * v[0],
        qdd_platform[2],
    )


def wheel_speeds(platform: Platform, twist):
    """Wheel spin rates (rad/s) for a platform twist (vx, vy, ω) in P."""
    return ca.mtimes(ca.DM(wheel_matrix(platform)), twist) / platform.wheel_radius


def traction_torques(platform: Platform, planar_wrench):
    """Minimum-norm wheel torques (N·m) whose traction delivers (Fx, Fy, Mz) in P.

    With τ the wheel torques the platform receives F = Jᵀ τ / r (virtual power), and JᵀJ =
    diag(4, 4, 4k²), so the minimum-norm solution is τ = r J diag(1/4, 1/4, 1/(4k²)) F.
    """
    j = wheel_matrix(platform)
    gain = platform.wheel_radius * j @ np.diag([0.25, 0.25, 0.25 / platform.k**2])
    return ca.mtimes(ca.DM(gain), planar_wrench)


def normal_loads(platform: Platform, ground_force, ground_moment):
    """Normal loads (N) on the four wheels from the ground wrench on the robot (P frame, about the
    platform origin on the ground): rigid chassis on four equal vertical springs, i.e. the
    minimum-norm solution of  ΣN = Fz,  Σ y_i N_i = Mx,  −Σ x_i N_i = My.  Negative means lift-off."""
    fz, mx, my = ground_force[2], ground_moment[0], ground_moment[1]
    pos = platform.wheel_positions
    return ca.vertcat(*[
        fz / 4 + y * mx / (4 * platform.ly**2) - x * my / (4 * platform.lx**2) for x, y in pos
    ])


WHEEL_TORQUE_PARTS = ("traction", "spin_inertia", "rolling_resistance", "viscous")


def wheel_torque_parts(platform: Platform, planar_wrench, wheel_speed, wheel_acceleration, loads,
                       sign_speed=None) -> dict:
    """The four parts of each wheel's motor torque (N·m), named as WHEEL_TORQUE_PARTS.

    Rolling resistance is C_rr · N_i · r per wheel, signed with a smooth tanh(ω/ω_s) so it vanishes on
    a wheel at rest (a stationary platform needs only the traction that holds it). ω_s (rad/s) is the
    platform's ``smooth_sign_speed`` unless ``sign_speed`` (a number or a symbol) overrides it.
    """
    r = platform.wheel_radius
    omega_s = platform.smooth_sign_speed if sign_speed is None else sign_speed
    return {
        "traction": traction_torques(platform, planar_wrench),
        "spin_inertia": platform.wheel_spin_inertia * wheel_acceleration,
        "rolling_resistance": platform.rolling_resistance * loads * r * ca.tanh(wheel_speed / omega_s),
        "viscous": platform.viscous_damping * wheel_speed,
    }


def wheel_torques(platform: Platform, planar_wrench, wheel_speed, wheel_acceleration, loads):
    """Motor torque at each wheel (N·m): the sum of :func:`wheel_torque_parts`."""
    return sum(wheel_torque_parts(platform, planar_wrench, wheel_speed, wheel_acceleration, loads).values())

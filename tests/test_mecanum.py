"""Mecanum kinematics and traction distribution (wheel order FL, FR, RL, RR)."""

import numpy as np
import pytest

from omniwmr_opt.dynamics import evaluate_coupled
from omniwmr_opt.dynamics.mecanum import traction_torques, wheel_matrix, wheel_speeds


def speeds(model, vx, vy, wz):
    return np.asarray(wheel_speeds(model.platform, np.array([vx, vy, wz]))).ravel()


def test_forward_lateral_diagonal_rotation(model):
    r, k = model.platform.wheel_radius, model.platform.k
    np.testing.assert_allclose(speeds(model, 0.2, 0, 0), [0.2 / r] * 4)
    np.testing.assert_allclose(speeds(model, 0, 0.2, 0), np.array([-1, 1, 1, -1]) * 0.2 / r)
    diag = speeds(model, 0.2, 0.2, 0)  # the paper's Table 1: two wheels stand still
    np.testing.assert_allclose(diag, [0, 0.4 / r, 0.4 / r, 0], atol=1e-15)
    np.testing.assert_allclose(speeds(model, 0, 0, 0.5), np.array([-1, 1, -1, 1]) * 0.5 * k / r)


def test_forward_kinematics_inverts(model, rng):
    """The reference's forward kinematics v = (r/4) Jᵀ ω, ω_z = r(−ω1+ω2−ω3+ω4)/(4k) undoes ours."""
    r, k = model.platform.wheel_radius, model.platform.k
    for twist in rng.normal(size=(20, 3)):
        w = speeds(model, *twist)
        vx, vy = r / 4 * (wheel_matrix(model.platform)[:, :2].T @ w)
        wz = r * (-w[0] + w[1] - w[2] + w[3]) / (4 * k)
        np.testing.assert_allclose([vx, vy, wz], twist, atol=1e-12)


def test_traction_is_minimum_norm(model, rng):
    p = model.platform
    for wrench in rng.normal(size=(20, 3)) * 20:
        tau = np.asarray(traction_torques(p, wrench)).ravel()
        np.testing.assert_allclose(wheel_matrix(p).T @ tau / p.wheel_radius, wrench, atol=1e-12)
        # Jᵀ has the null vector (1, 1, -1, -1): front against rear wheels; min-norm puts nothing in it
        assert abs(wheel_matrix(p).T @ np.array([1, 1, -1, -1])).max() < 1e-15
        assert abs(tau @ np.array([1, 1, -1, -1])) < 1e-12


# Hand numbers for the default model (omniwmr_opt/model/scorbot_er4_mecanum.yaml, parameters.md 2):
# r = 0.076 m, lx = 0.25 m, ly = 0.20 m, k = lx + ly = 0.45 m, I_w = 0.003 kg·m², C_rr = 0.025,
# viscous 0.01 N·m·s/rad, g = 9.81 m/s². Mass: chassis 30 + wheels 4·1.5 + arm 10.8 + torch 0.8 = 47.6 kg,
# weight W = 47.6·9.81 = 466.956 N, W/4 = 116.739 N.
# Whole-robot centre of mass with the arm at q = 0 (stretched horizontally along the platform's +x,
# base 0.125 m ahead of the centre), from the YAML's masses and CoMs (x, y in the mount frame, m):
#   fixed to the base: base 5.644·0.0006 + motor M1 0.6108·(−0.06)                    = −0.0332616 kg·m
#   turning with q1:   body 0.761·(−0.0393) + M2, M3 2·0.6108·(−0.07)
#                      + upper arm 0.451·(0.016 + 0.1054) + M4, M5 2·0.6108·(0.016 + 0.04)
#                      + forearm 0.335·(0.237 + 0.1036) + wrist 0.440·(0.458 + 0.085)
#                      + flange 0.115·(0.458 + 0.120) + torch 0.8·(0.458 + 0.145125 + 0.06) = 0.9577327 kg·m
#   y (the motor pairs cancel): upper arm 0.451·(−0.0162) + forearm 0.335·(−0.0125)       = −0.0114937 kg·m
#   q1 = 0: x_c = (11.6·0.125 − 0.0332616 + 0.9577327)/47.6 = 0.04988385 m, y_c = −0.0114937/47.6 = −0.00024146 m
#   q1 = π: x_c = (11.6·0.125 − 0.0332616 − 0.9577327)/47.6 = 0.00964298 m, y_c = +0.00024146 m
# Normal loads at rest or at constant velocity, N_i = W/4·(1 + x_i x_c/lx² + y_i y_c/ly²) with the
# wheels at (±lx, ±ly):  q1 = 0: (139.8916, 140.1735, 93.3045, 93.5864) N  (FL, FR, RL, RR)
#                        q1 = π: (121.3828, 121.1009, 112.3771, 112.0952) N
LOADS_ARM_FORWARD = np.array([139.8916, 140.1735, 93.3045, 93.5864])
LOADS_ARM_BACK = np.array([121.3828, 121.1009, 112.3771, 112.0952])
MOUNT = (0.125, 0.0)


def state(q1=0.0):
    q = np.zeros(8)
    q[3] = q1
    return q


def test_hand_computed_normal_loads(model):
    """The loads the rolling-resistance numbers below rest on, from the hand-computed centre of mass."""
    zero = np.zeros(8)
    for q1, loads in ((0.0, LOADS_ARM_FORWARD), (np.pi, LOADS_ARM_BACK)):
        out = evaluate_coupled(model, state(q1), zero, zero, MOUNT)
        np.testing.assert_allclose(out["normal_loads"][0], loads, rtol=2e-6)
    assert LOADS_ARM_FORWARD.sum() == pytest.approx(466.956, abs=1e-3)


def test_diagonal_acceleration_loads_two_wheels(model):
    """From rest, accelerating diagonally at (0.1, 0.1) m/s² with the arm still at q = 0.

    The whole robot translates as one rigid body: F = 47.6·0.1 = 4.76 N along x and along y, and the
    yaw moment about the platform centre Mz = x_c F_y − y_c F_x = 4.76·(0.04988385 + 0.00024146)
    = 0.23859648 N·m. Minimum-norm traction τ = r J diag(¼, ¼, 1/(4k²)) (Fx, Fy, Mz):
        FL = r(Fx − Fy)/4 − r Mz/(4k) = −0.076·0.23859648/1.8            = −0.01007407 N·m
        FR = r(Fx + Fy)/4 + r Mz/(4k) = 0.076·(2.38 + 0.13255360)        =  0.19095407 N·m
        RL = r(Fx + Fy)/4 − r Mz/(4k) = 0.076·(2.38 − 0.13255360)        =  0.17080593 N·m
        RR = −FL                                                        =  0.01007407 N·m
    Wheel accelerations J (0.1, 0.1, 0)/r = (0, 0.2, 0.2, 0)/0.076 = (0, 2.6315789, 2.6315789, 0) rad/s²;
    spin torque I_w ω̇ = 0.003·2.6315789 = 0.00789474 N·m on FR and RL only (FL and RR stand still).
    At rest there is no rolling resistance or viscous torque.
    """
    qdd = np.zeros(8)
    qdd[:2] = [0.1, 0.1]
    out = evaluate_coupled(model, state(), np.zeros(8), qdd, MOUNT)
    np.testing.assert_allclose(out["planar_wrench"][0], [4.76, 4.76, 0.23859648], rtol=1e-6)
    np.testing.assert_allclose(out["omega_wheel"][0], 0.0, atol=1e-15)
    tau = out["tau_wheel"][0]
    np.testing.assert_allclose(tau, [-0.01007407, 0.19095407 + 0.00789474, 0.17080593 + 0.00789474, 0.01007407],
                               rtol=1e-6, atol=1e-8)
    # the two standing wheels only balance the yaw moment; the two rolling ones push
    assert tau[0] + tau[3] == pytest.approx(0.0, abs=1e-12)
    assert tau[1] + tau[2] == pytest.approx(0.076 * 47.6 * 0.1 + 2 * 0.003 * 0.2 / 0.076, rel=1e-9)


def test_diagonal_cruise_turns_two_wheels(model):
    """At a constant diagonal (0.1, 0.1) m/s: wheel speeds (0, 0.2/r, 0.2/r, 0) = (0, 2.6315789, 2.6315789, 0)
    rad/s (the paper's Table 1). No force is needed, so FL and RR give exactly zero torque, and FR, RL
    only overcome rolling resistance C_rr N r and viscous damping c ω:
        FR = 0.025·140.1735·0.076 + 0.01·2.6315789 = 0.26632965 + 0.02631579 = 0.29264544 N·m
        RL = 0.025·93.3045·0.076  + 0.01·2.6315789 = 0.17727855 + 0.02631579 = 0.20359434 N·m
    """
    qd = np.zeros(8)
    qd[:2] = [0.1, 0.1]
    out = evaluate_coupled(model, state(), qd, np.zeros(8), MOUNT)
    np.testing.assert_allclose(out["omega_wheel"][0], [0.0, 2.6315789, 2.6315789, 0.0], rtol=1e-7, atol=1e-15)
    np.testing.assert_allclose(out["planar_wrench"][0], 0.0, atol=1e-12)
    np.testing.assert_allclose(out["tau_wheel"][0], [0.0, 0.29264544, 0.20359434, 0.0], rtol=2e-6, atol=1e-12)


@pytest.mark.parametrize("direction", [1.0, -1.0])
@pytest.mark.parametrize("q1, loads", [(0.0, LOADS_ARM_FORWARD), (np.pi, LOADS_ARM_BACK)], ids=["arm_forward", "arm_back"])
def test_rolling_resistance_opposes_motion_and_scales_with_load(model, direction, q1, loads):
    """Steady straight drive at ±0.05 m/s (all wheels at ±0.05/0.076 = ±0.65789474 rad/s, tanh(65.8) = 1):
    no traction is needed, so each wheel's torque is ±(C_rr N_i r + c ω) = ±(0.025·0.076·N_i + 0.00657895),
    e.g. arm forward, FL: 0.0019·139.8916 + 0.00657895 = 0.27237299 N·m. The resistance follows each
    wheel's own load (front wheels more with the arm leaning forward) and always opposes the motion."""
    qd = np.zeros(8)
    qd[0] = 0.05 * direction
    out = evaluate_coupled(model, state(q1), qd, np.zeros(8), MOUNT)
    np.testing.assert_allclose(out["omega_wheel"][0], direction * 0.65789474, rtol=1e-8)
    tau = out["tau_wheel"][0]
    expected = {0.0: [0.27237299, 0.27290860, 0.18385750, 0.18439311],
                np.pi: [0.23720627, 0.23667066, 0.22009544, 0.21955983]}[q1]
    np.testing.assert_allclose(tau, direction * np.array(expected), rtol=2e-6)
    # the motor torque has the sign of the speed (the resistance it overcomes opposes the motion), and its
    # magnitude minus the viscous part is C_rr · N_i · r for each wheel's own load
    resistance = direction * tau - 0.01 * 0.05 / 0.076
    np.testing.assert_allclose(resistance, 0.025 * 0.076 * loads, rtol=2e-6)

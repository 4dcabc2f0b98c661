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


def test_diagonal_motion_loads_two_wheels(model):
    """Accelerating diagonally, the two stationary wheels (FL, RR) deliver no spin-inertia torque and
    the two active ones take the whole wheel-spin share."""
    q = np.zeros(8)
    qdd = np.zeros(8)
    qdd[:2] = [0.1, 0.1]
    out = evaluate_coupled(model, q, np.zeros(8), qdd, model.mount_offset)
    p = model.platform
    spin = p.wheel_spin_inertia * speeds(model, 0.1, 0.1, 0)
    tau = out["tau_wheel"][0]
    expected = np.asarray(traction_torques(p, out["planar_wrench"][0])).ravel() + spin
    np.testing.assert_allclose(tau, expected, atol=1e-12)
    assert spin[0] == pytest.approx(0.0, abs=1e-15) and spin[3] == pytest.approx(0.0, abs=1e-15)


def test_rolling_resistance_opposes_motion_and_scales_with_load(model):
    p = model.platform
    qd = np.zeros(8)
    qd[0] = 0.05  # steady forward drive, no acceleration
    q = np.zeros(8)
    out = evaluate_coupled(model, q, qd, np.zeros(8), model.mount_offset)
    tau, loads, omega = out["tau_wheel"][0], out["normal_loads"][0], out["omega_wheel"][0]
    traction = np.asarray(traction_torques(p, out["planar_wrench"][0])).ravel()
    resist = tau - traction - p.viscous_damping * omega
    np.testing.assert_allclose(resist, p.rolling_resistance * loads * p.wheel_radius, rtol=1e-9)

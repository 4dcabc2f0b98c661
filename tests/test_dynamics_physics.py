"""Physical truths of the coupled dynamics: power balance, mass matrix, decomposition, normal loads."""

import casadi as ca
import numpy as np
import pytest

from omniwmr_opt.dynamics import (
    PAPER_TERMS,
    dynamics_functions,
    evaluate_coupled,
    torque_decomposition,
)
from omniwmr_opt.dynamics.mecanum import traction_torques, wheel_matrix

from .conftest import random_states


def smooth_trajectory(rng, model, t):
    """A random smooth trajectory (sums of sines) with exact derivatives."""
    lim = model.arm.position_limits
    centre = np.concatenate([[0.3, -0.2, 0.4], lim.mean(axis=1)])
    amp = np.concatenate([[0.5, 0.4, 1.0], 0.3 * (lim[:, 1] - lim[:, 0]) / 2])
    freq = rng.uniform(0.3, 1.5, (3, 8))
    phase = rng.uniform(0, 2 * np.pi, (3, 8))
    w = 2 * np.pi * freq
    arg = t[:, None, None] * w + phase
    q = centre + amp * np.sin(arg).mean(axis=1)
    qd = amp * (w * np.cos(arg)).mean(axis=1)
    qdd = -amp * (w**2 * np.sin(arg)).mean(axis=1)
    return q, qd, qdd


def generalized_forces(model, q, qd, qdd, mount):
    f = dynamics_functions(model).generalized_forces
    return np.array([np.asarray(f(q[k], qd[k], qdd[k], mount)).ravel() for k in range(len(q))])


def test_power_balance_along_smooth_trajectory(model, rng):
    """d(T+V)/dt = Q·q̇: pointwise with exact (AD) derivatives of the energy, and integrated over time."""
    mount = np.array([0.1, -0.05])
    t = np.linspace(0.0, 2.0, 2001)
    q, qd, qdd = smooth_trajectory(rng, model, t)
    fns = dynamics_functions(model)
    qs, qds, ms = ca.SX.sym("q", 8), ca.SX.sym("qd", 8), ca.SX.sym("m", 2)
    kin, pot = fns.energy(qs, qds, ms)
    energy = kin + pot
    qdds = ca.SX.sym("qdd", 8)
    e_dot = ca.Function("e_dot", [qs, qds, qdds, ms],
                        [ca.jtimes(energy, qs, qds) + ca.jtimes(energy, qds, qdds)])
    power = np.einsum("ij,ij->i", generalized_forces(model, q, qd, qdd, mount), qd)
    e_rate = np.array([float(e_dot(q[k], qd[k], qdd[k], mount)) for k in range(len(t))])
    assert np.max(np.abs(power - e_rate)) < 1e-9 * max(1.0, np.max(np.abs(power)))
    e = np.array([float(sum(fns.energy(q[k], qd[k], mount))) for k in range(len(t))])
    work = np.concatenate([[0.0], np.cumsum(0.5 * (power[1:] + power[:-1]) * np.diff(t))])
    assert np.max(np.abs(work - (e - e[0]))) < 1e-4 * np.ptp(e)  # trapezoid error O(dt²)


def test_wheel_power_balance(model, rng):
    """Σ τ_w ω_w = traction power + spin-energy rate + dissipation (rolling + viscous)."""
    p = model.platform
    q, qd, qdd = random_states(rng, model, 100)
    out = evaluate_coupled(model, q, qd, qdd, model.mount_offset)
    c, s = np.cos(q[:, 2]), np.sin(q[:, 2])
    twist = np.column_stack([c * qd[:, 0] + s * qd[:, 1], -s * qd[:, 0] + c * qd[:, 1], qd[:, 2]])
    traction_power = np.einsum("ij,ij->i", out["planar_wrench"], twist)
    omega = out["omega_wheel"]
    # spin-energy rate from a finite difference of ½ I_w Σω² along the state's own motion
    h = 1e-6
    q2, qd2 = q + h * qd, qd + h * qdd
    omega2 = evaluate_coupled(model, q2, qd2, qdd, model.mount_offset)["omega_wheel"]
    spin_rate = 0.5 * p.wheel_spin_inertia * ((omega2**2).sum(1) - (omega**2).sum(1)) / h
    loads = out["normal_loads"]
    dissipation = (p.rolling_resistance * loads * p.wheel_radius * np.tanh(omega / p.smooth_sign_speed) * omega
                   + p.viscous_damping * omega**2).sum(1)
    motor_power = np.einsum("ij,ij->i", out["tau_wheel"], omega)
    np.testing.assert_allclose(motor_power, traction_power + spin_rate + dissipation, rtol=1e-5, atol=1e-5)


def test_mass_matrix_symmetric_positive_definite(model, rng):
    fns = dynamics_functions(model)
    q, _, _ = random_states(rng, model, 100)
    for k in range(len(q)):
        m = np.asarray(fns.mass_matrix(q[k], model.mount_offset))
        np.testing.assert_allclose(m, m.T, atol=1e-14)
        assert np.linalg.eigvalsh(m).min() > 1e-6
        # the platform block carries the whole mass in translation
        np.testing.assert_allclose(np.diag(m)[:2], model.total_mass, rtol=1e-12)


def test_arm_mass_matrix_independent_of_platform_pose(model, rng):
    fns = dynamics_functions(model)
    q, qd, _ = random_states(rng, model, 10)
    for k in range(len(q)):
        moved = q[k].copy()
        moved[:3] = rng.normal(size=3) * 5
        a = np.asarray(fns.terms["M_r"](q[k], qd[k], model.mount_offset))
        b = np.asarray(fns.terms["M_r"](moved, qd[k], model.mount_offset))
        np.testing.assert_allclose(a, b, atol=1e-13)


def test_decomposition_adds_up_to_total(model, rng):
    q, qd, qdd = random_states(rng, model, 200)
    mount = np.array([0.05, 0.1])
    parts = torque_decomposition(model, q, qd, qdd, mount)
    total = sum(parts.values())
    out = evaluate_coupled(model, q, qd, qdd, mount)
    np.testing.assert_allclose(total[:, 3:], out["tau_arm"], rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(total[:, :3], out["planar_wrench"], rtol=1e-10, atol=1e-10)
    # gravity is vertical: it loads no planar row
    np.testing.assert_array_equal(parts["gravity"][:, :3], 0.0)


def test_paper_terms_structure(model, rng):
    fns = dynamics_functions(model)
    q, qd, _ = random_states(rng, model, 20)
    mount = model.mount_offset
    for k in range(len(q)):
        terms = {n: np.asarray(fns.terms[n](q[k], qd[k], mount)) for n in PAPER_TERMS}
        np.testing.assert_allclose(terms["R_p"], terms["R_r"].T, atol=1e-12)  # Maxwell reciprocity
        # platform alone: a rigid box with wheels, M_p = diag(m, m, I) about its own centre
        np.testing.assert_allclose(np.diag(terms["M_p"])[:2], model.platform.mass, rtol=1e-12)
        # with the yaw rate zero, the platform's translation cannot produce velocity forces on the arm
        still = qd[k].copy()
        still[2] = 0.0
        c_r1 = np.asarray(fns.terms["C_r1"](q[k], still, mount))
        np.testing.assert_allclose(c_r1, 0.0, atol=1e-12)


def test_normal_loads_at_rest_sum_to_weight_and_follow_the_centre_of_mass(model, rng):
    fns = dynamics_functions(model)
    weight = model.total_mass * model.gravity
    q, _, _ = random_states(rng, model, 100)
    zero = np.zeros_like(q)
    mount = np.array([0.125, 0.0])
    loads = evaluate_coupled(model, q, zero, zero, mount)["normal_loads"]
    np.testing.assert_allclose(loads.sum(1), weight, rtol=1e-12)
    np.testing.assert_allclose(loads[:, 0] + loads[:, 3], loads[:, 1] + loads[:, 2], rtol=1e-10)
    p = model.platform
    for k in range(len(q)):
        com_w = np.asarray(fns.centre_of_mass(q[k], mount)).ravel()
        c, s = np.cos(q[k, 2]), np.sin(q[k, 2])
        dx, dy = com_w[0] - q[k, 0], com_w[1] - q[k, 1]
        xc, yc = c * dx + s * dy, -s * dx + c * dy
        expected = [weight / 4 * (1 + x * xc / p.lx**2 + y * yc / p.ly**2) for x, y in p.wheel_positions]
        np.testing.assert_allclose(loads[k], expected, rtol=1e-10)


def test_normal_loads_shift_toward_where_the_arm_leans(model):
    zero = np.zeros(8)
    stretched = np.zeros(8)  # q = 0: arm straight out along the base's x axis
    forward = evaluate_coupled(model, stretched, zero, zero, [0.0, 0.0])["normal_loads"][0]
    left = stretched.copy()
    left[3] = np.pi / 2  # base turned to face +y
    sideways = evaluate_coupled(model, left, zero, zero, [0.0, 0.0])["normal_loads"][0]
    fl, fr, rl, rr = forward
    assert fl > rl and fr > rr  # front wheels carry more
    fl, fr, rl, rr = sideways
    assert fl > fr and rl > rr  # left wheels carry more


def test_stationary_platform_wheel_torque_is_pure_traction(model, rng):
    q, qd, qdd = random_states(rng, model, 50)
    qd[:, :3] = 0.0
    qdd[:, :3] = 0.0
    out = evaluate_coupled(model, q, qd, qdd, model.mount_offset)
    np.testing.assert_array_equal(out["omega_wheel"], 0.0)
    expected = np.array([np.asarray(traction_torques(model.platform, f)).ravel() for f in out["planar_wrench"]])
    np.testing.assert_allclose(out["tau_wheel"], expected, rtol=1e-12, atol=1e-12)
    # and that traction reproduces the force/moment the arm's reaction needs
    j = wheel_matrix(model.platform)
    np.testing.assert_allclose(out["tau_wheel"] @ j / model.platform.wheel_radius, out["planar_wrench"], atol=1e-10)


@pytest.mark.parametrize("compiled", [True, False])
def test_compiled_and_virtual_machine_agree(model, rng, compiled):
    q, qd, qdd = random_states(rng, model, 64)
    fns = dynamics_functions(model)
    out = evaluate_coupled(model, q, qd, qdd, model.mount_offset, compiled=compiled)
    for k in (0, 31, 63):
        ref = fns.coupled(q[k], qd[k], qdd[k], model.mount_offset)
        np.testing.assert_allclose(out["tau_wheel"][k], np.asarray(ref[1]).ravel(), rtol=1e-12, atol=1e-12)

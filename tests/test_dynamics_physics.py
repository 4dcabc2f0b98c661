"""Physical truths of the coupled dynamics: power balance, mass matrix, decomposition, normal loads."""

import os

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from omniwmr_opt.dynamics import (
    COUPLED_OUTPUTS,
    PAPER_TERMS,
    dynamics_functions,
    evaluate_coupled,
    torque_decomposition,
)
from omniwmr_opt.dynamics import batch
from omniwmr_opt.dynamics.mecanum import traction_torques, wheel_matrix
from omniwmr_opt.urdf import robot_urdf

from .conftest import needs_compiler, random_states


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


def pinocchio_model(model, mount):
    """Pinocchio's model of the exported URDF (as in test_pinocchio_reference)."""
    pm = pin.buildModelFromXML(robot_urdf(model, mount))
    pm.gravity.linear[:] = [0.0, 0.0, -model.gravity]
    return pm, pm.createData()


def pinocchio_q(q):
    """Pinocchio's configuration: the continuous yaw joint is stored as (cos, sin)."""
    return np.concatenate([q[:2], [np.cos(q[2]), np.sin(q[2])], q[3:]])


def to_platform_frame(yaw, generalized):
    """Rotate the world force rows (x, y) of an 8-vector into the platform frame."""
    c, s = np.cos(yaw), np.sin(yaw)
    g = np.array(generalized, dtype=float)
    g[0], g[1] = c * generalized[0] + s * generalized[1], -s * generalized[0] + c * generalized[1]
    return g


def test_coupling_part_vanishes_with_the_platform_at_rest(model, rng):
    """Platform still (q̇_p = q̈_p = 0): the arm's joints feel exactly the fixed-base arm, so the
    coupling part of every arm row is zero; the platform rows, on which the bare platform (at rest)
    needs nothing, carry the arm's whole reaction in the coupling part."""
    q, qd, qdd = random_states(rng, model, 100)
    qd[:, :3] = 0.0
    qdd[:, :3] = 0.0
    mount = np.array([0.05, 0.1])
    parts = torque_decomposition(model, q, qd, qdd, mount)
    scale = np.abs(parts["inertia"][:, 3:]).max()
    assert scale > 0.1  # the arm rows are loaded, so zero is a real statement
    np.testing.assert_allclose(parts["coupling"][:, 3:], 0.0, atol=1e-12)
    for name in ("inertia", "coriolis", "gravity"):
        np.testing.assert_allclose(parts[name][:, :3], 0.0, atol=1e-12)
    out = evaluate_coupled(model, q, qd, qdd, mount)
    assert np.abs(out["planar_wrench"]).max() > 0.1
    np.testing.assert_allclose(parts["coupling"][:, :3], out["planar_wrench"], rtol=1e-10, atol=1e-10)


def test_coriolis_part_vanishes_at_zero_velocity(model, rng):
    """Velocity-product (Coriolis/centrifugal) forces are quadratic in q̇: zero at q̇ = 0 in every row,
    for any q and q̈; and they scale with the square of the rates."""
    q, qd, qdd = random_states(rng, model, 100)
    mount = np.array([0.05, 0.1])
    still = torque_decomposition(model, q, np.zeros_like(qd), qdd, mount)
    np.testing.assert_allclose(still["coriolis"], 0.0, atol=1e-12)
    # the coupling part keeps no velocity term either: only the inertial couplings R q̈, M_p1 q̈_p
    zero_acc = torque_decomposition(model, q, np.zeros_like(qd), np.zeros_like(qdd), mount)
    np.testing.assert_allclose(zero_acc["coupling"], 0.0, atol=1e-12)
    once = torque_decomposition(model, q, qd, np.zeros_like(qdd), mount)
    twice = torque_decomposition(model, q, 2 * qd, np.zeros_like(qdd), mount)
    assert np.abs(once["coriolis"]).max() > 0.01
    np.testing.assert_allclose(twice["coriolis"], 4 * once["coriolis"], rtol=1e-9, atol=1e-12)


def test_decomposition_parts_match_pinocchio(model, rng):
    """Each part against an independent engine (Pinocchio on the exported URDF) and hand numbers:

    - gravity = ``computeGeneralizedGravity`` in every row;
    - arm rows: inertia = M_rr q̈_r (CRBA's arm block), Coriolis = the fixed-base arm's velocity
      terms (RNEA with the platform's rates zeroed, q̈ = 0, minus gravity), coupling = what the
      platform's motion adds (full RNEA minus RNEA with the platform's rates and accelerations zeroed);
    - platform rows (platform frame): the bare platform is a rigid body whose centre of mass lies on
      its yaw axis, so inertia = (m ẍ_P, m ÿ_P, I_z ψ̈) with m = 30 + 4·1.5 = 36 kg and
      I_z = 1.40625 + 4·(1.5·(3·0.076² + 0.05²)/12 + 1.5·(0.25² + 0.20²)) = 2.0311640 kg·m²
      (chassis, four wheels as discs, moved to (±lx, ±ly)), and Coriolis = 0; the coupling is the
      rest of Pinocchio's planar force.
    """
    mount = np.array([0.05, 0.1])
    pm, data = pinocchio_model(model, mount)
    q, qd, qdd = random_states(rng, model, 40)
    parts = torque_decomposition(model, q, qd, qdd, mount)
    m_p, i_p = 36.0, 1.40625 + 4 * (1.5 * (3 * 0.076**2 + 0.05**2) / 12 + 1.5 * (0.25**2 + 0.20**2))
    assert i_p == pytest.approx(2.0311640, abs=1e-7)
    for k in range(len(q)):
        pq = pinocchio_q(q[k])
        arm_only_v = np.concatenate([np.zeros(3), qd[k, 3:]])
        arm_only_a = np.concatenate([np.zeros(3), qdd[k, 3:]])
        g = pin.computeGeneralizedGravity(pm, data, pq).copy()
        np.testing.assert_allclose(parts["gravity"][k], to_platform_frame(q[k, 2], g), rtol=1e-9, atol=1e-9)
        m_full = pin.crba(pm, data, pq)
        m_full = np.triu(m_full) + np.triu(m_full, 1).T
        np.testing.assert_allclose(parts["inertia"][k, 3:], m_full[3:, 3:] @ qdd[k, 3:], rtol=1e-9, atol=1e-9)
        coriolis_arm = pin.rnea(pm, data, pq, arm_only_v, np.zeros(8)) - g
        np.testing.assert_allclose(parts["coriolis"][k, 3:], coriolis_arm[3:], rtol=1e-9, atol=1e-9)
        full = pin.rnea(pm, data, pq, qd[k], qdd[k]).copy()
        fixed_base = pin.rnea(pm, data, pq, arm_only_v, arm_only_a)
        np.testing.assert_allclose(parts["coupling"][k, 3:], (full - fixed_base)[3:], rtol=1e-9, atol=1e-9)
        # platform rows, platform frame
        acc_p = to_platform_frame(q[k, 2], qdd[k])[:3]
        np.testing.assert_allclose(parts["inertia"][k, :3], [m_p * acc_p[0], m_p * acc_p[1], i_p * acc_p[2]],
                                   rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(parts["coriolis"][k, :3], 0.0, atol=1e-12)
        planar = to_platform_frame(q[k, 2], full)[:3]
        np.testing.assert_allclose(parts["coupling"][k, :3], planar - parts["inertia"][k, :3], rtol=1e-9, atol=1e-9)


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


@pytest.fixture(scope="module")
def many_states(model):
    """600 states: more than two CHUNK-sample kernels, so padding and chunk order matter; with the
    per-state reference values of every output of ``coupled`` (one VM call per state)."""
    q, qd, qdd = random_states(np.random.default_rng(7), model, 600)
    mounts = np.random.default_rng(8).uniform([-0.2, -0.13], [0.2, 0.13], (600, 2))  # one mount per state
    f = dynamics_functions(model).coupled
    ref = [f(q[k], qd[k], qdd[k], mounts[k]) for k in range(len(q))]
    ref = {name: np.array([np.asarray(r[i]).ravel() for r in ref]) for i, name in enumerate(COUPLED_OUTPUTS)}
    return q, qd, qdd, mounts, ref


def test_kernel_compiled_once_it_pays(monkeypatch):
    """By default a function is evaluated on the VM until its samples in this process reach
    COMPILE_AFTER_SAMPLES, and with the compiled kernel from the batch that reaches it on, compiled once."""
    x = ca.SX.sym("x", 2)
    f = ca.Function("pays_test", [x], [ca.vertcat(ca.sin(x[0]) * x[1], x[0] * x[1] + 1.0)])
    monkeypatch.setattr(batch, "COMPILE_AFTER_SAMPLES", 1000)
    compiled = []
    monkeypatch.setattr(batch, "jit_compiled", lambda g, samples=1: compiled.append(g) or None)
    rng = np.random.default_rng(3)
    for n in (400, 500):  # 900 samples: below the bound, on the VM
        batch.batch_call(f, rng.normal(size=(n, 2)))
    assert compiled == []
    batch.batch_call(f, rng.normal(size=(100, 2)))  # 1000: from this batch on, the compiled kernel
    batch.batch_call(f, rng.normal(size=(10, 2)))
    assert compiled == [f, f]  # asked each time (jit_compiled compiles once: it is cached)
    assert batch.batch_call(f, rng.normal(size=(5, 2)), compiled=False) and compiled == [f, f]  # False: the VM


@needs_compiler
def test_one_output_function_compiles(recwarn):
    """A function of one output is compiled too (not left on the VM with a warning), and the kernel gives
    the VM's numbers to the bit at every sample, the padded last chunk's included."""
    x = ca.SX.sym("x", 3)
    f = ca.Function("one_output_test", [x], [ca.vertcat(ca.sin(x[0]) * x[1], ca.exp(x[2]) / (1.0 + x[0] ** 2))])
    assert batch.jit_compiled(f, batch.CHUNK) is not None
    states = np.random.default_rng(5).normal(size=(batch.CHUNK + 7, 3))
    (compiled,) = batch.batch_call(f, states, compiled=True)
    (vm,) = batch.batch_call(f, states, compiled=False)
    assert compiled.shape == (batch.CHUNK + 7, 2) and np.array_equal(compiled, vm)
    assert not [w for w in recwarn if issubclass(w.category, RuntimeWarning)]


def _compile_in_worker(_) -> tuple[str, bool]:
    x = ca.SX.sym("x", 2)
    f = ca.Function("worker_kernel_test", [x], [ca.vertcat(ca.sin(x[0]) * x[1], x[0] - x[1])])
    assert batch.jit_compiled(f, batch.CHUNK) is not None
    folder = batch.kernel_folder()
    return str(folder), any(folder.glob("*.so"))


@needs_compiler
def test_kernels_leave_no_files_behind(tmp_path, monkeypatch):
    """A forked pool worker (which leaves by os._exit) and a process that exits normally each compile their
    kernels in a folder of their own, which is gone once they have exited, while the parent's stays; a killed
    process's folder is removed by the next process's first compile, a running one's kept."""
    import multiprocessing
    import shutil
    import subprocess
    import sys
    import tempfile
    from pathlib import Path
    from concurrent.futures import ProcessPoolExecutor

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))  # inherited by the forked workers
    monkeypatch.setattr(batch, "_kernel_folders", {})
    own, _ = _compile_in_worker(None)  # this process's folder, made before the workers fork
    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("fork")) as pool:
        made = list(pool.map(_compile_in_worker, range(2)))
    assert all(had_library for _, had_library in made)
    assert all(folder.startswith(str(tmp_path)) and folder != own for folder, _ in made)
    assert [p.name for p in tmp_path.iterdir()] == [Path(own).name]  # the workers' gone, this process's kept
    shutil.rmtree(own)
    script = ("import casadi as ca; from omniwmr_opt.dynamics import batch; x = ca.SX.sym('x', 2); "
              "f = ca.Function('exit_kernel_test', [x], [x * 2.0]); assert batch.jit_compiled(f, 8) is not None; "
              "assert any(batch.kernel_folder().glob('*.so'))")
    orphan = tmp_path / f"{batch.KERNEL_PREFIX}killed"  # a killed process's: its exit function never ran
    alive = tmp_path / f"{batch.KERNEL_PREFIX}running"  # a running process's: its owner file locked
    for folder in (orphan, alive):
        folder.mkdir()
        (folder / "kernel.so").write_bytes(b"")
    (orphan / batch.OWNER_FILE).write_bytes(b"")
    held = batch._hold(alive)
    try:
        subprocess.run([sys.executable, "-c", script], check=True, env={**os.environ, "TMPDIR": str(tmp_path)})
    finally:
        os.close(held)
    assert [p.name for p in tmp_path.iterdir()] == [alive.name]  # the orphan removed by the next process's first compile


@needs_compiler
def test_a_forked_child_leaves_its_parents_kernels(tmp_path, monkeypatch):
    """A child forked without multiprocessing inherits the parent's exit functions; when it runs the kernel
    folder's (as a normal exit would), the parent's folder stays, and the parent's kernel still evaluates."""
    import multiprocessing.util
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    monkeypatch.setattr(batch, "_kernel_folders", {})
    x = ca.SX.sym("x", 2)
    f = ca.Function("fork_kernel_test", [x], [x * 3.0])
    kernel = batch.jit_compiled(f, 4)
    folder = batch.kernel_folder()
    child = os.fork()
    if child == 0:  # the child: the kernel folders' exit functions (a normal exit runs them), then out
        try:
            for finalizer in list(multiprocessing.util._finalizer_registry.values()):
                if getattr(finalizer, "_callback", None) is batch._remove_kernel_folder:
                    finalizer()
        finally:
            os._exit(0)
    os.waitpid(child, 0)
    assert folder.is_dir() and any(folder.glob("*.so"))
    assert np.array_equal(np.asarray(kernel(np.ones((2, 4)))), np.full((2, 4), 3.0))


@pytest.mark.parametrize("compiled, threads", [(True, 1), (True, 2), (False, 1)])
def test_compiled_and_virtual_machine_agree(model, many_states, compiled, threads):
    """Batch evaluation (compiled chunks with padding, threads, or the VM) equals the per-state function in
    every output at every state, in the same order."""
    q, qd, qdd, mounts, ref = many_states
    assert len(q) > 2 * batch.CHUNK and len(q) % batch.CHUNK  # three chunks, the last one padded
    if compiled:
        assert batch.jit_compiled(dynamics_functions(model).coupled, batch.CHUNK) is not None  # really compiled
    out = evaluate_coupled(model, q, qd, qdd, mounts, compiled=compiled, threads=threads)
    assert set(out) == set(COUPLED_OUTPUTS)
    for name in COUPLED_OUTPUTS:
        assert out[name].shape == ref[name].shape, name
        np.testing.assert_allclose(out[name], ref[name], rtol=1e-11, atol=1e-11, err_msg=name)
    # the compiled kernel gives the VM's numbers to the bit (no fused multiply-adds), so which of the two
    # evaluates a batch changes nothing
    if compiled:
        vm = evaluate_coupled(model, q, qd, qdd, mounts, compiled=False)
        for name in COUPLED_OUTPUTS:
            assert np.array_equal(out[name], vm[name]), name
    # a shared mount (broadcast to every row) gives the same numbers as that mount repeated
    shared = evaluate_coupled(model, q[-300:], qd[-300:], qdd[-300:], mounts[-1], compiled=compiled, threads=threads)
    repeated = evaluate_coupled(model, q[-300:], qd[-300:], qdd[-300:], np.tile(mounts[-1], (300, 1)),
                                compiled=False)
    for name in COUPLED_OUTPUTS:
        np.testing.assert_allclose(shared[name], repeated[name], rtol=1e-11, atol=1e-11, err_msg=name)

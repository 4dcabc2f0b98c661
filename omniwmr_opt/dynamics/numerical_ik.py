"""Numerical inverse kinematics of any arm (the torch task) and a reach measure that means the same for
every arm.

Torch task: the torch tip on a point and the torch axis on a direction, both in the mount frame M; the
roll about the torch axis is free (a 6- or 7-axis arm has it to spare; the 5-axis SCORBOT, whose axis
stays in its vertical plane, keeps its closed form, :func:`.kinematics.arm_ik`). Solved by damped
Gauss–Newton (Levenberg–Marquardt) on the dynamics' own forward kinematics (CasADi, exact Jacobians),
projected onto the joint limits at every step and started from several seeds, so that each of the arm's
branches (shoulder left/right, elbow up/down, wrist flip) is tried.

Redundancy rule: among the seeds' converged solutions within the limits, the one closest to the
reference posture ``q_ref`` (Euclidean in joint space, rad; default the middle of the limits, or the
previous knot for continuity along a seam); every step also moves in the task's null space toward
``q_ref``, so a redundant arm (7 joints, or 6 with the free roll) settles on the locally closest
posture rather than wherever the seed happened to be.

Reach measure (:func:`reach_margin`): the smallest singular value of the tip-position Jacobian in M,
m/rad — how fast the tip can still be moved in its worst direction per radian of joint motion. It
vanishes at full stretch (and at every other position singularity) for any arm, so a lower bound on it
keeps a plan away from the boundary of the workspace the same way for every arm. For a two-link
shoulder/elbow pair (the SCORBOT's q2, q3) it depends on the elbow angle alone, as the SCORBOT's
annulus margin :func:`.kinematics.wrist_reach` does: the two are monotone in each other near full
stretch, so the elbow bound is this measure's special case up to a change of units.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from ..errors import ReachError
from ..model import RobotModel, joints_of_kind
from .batch import batch_call
from .chain import arm_chain
from .kinematics import world_to_mount, world_to_mount_directions, wrapped_angle
from .rigid_body import tool_pose

SEEDS = 16  # starts per target: the reference, then a fixed pseudo-random spread over the limits
MAX_ITER = 100
TOL = 1e-12  # m and unit-vector components: the task residual to stop at
ROW_BLOCK = 32  # the batched kinematics evaluates a multiple of this many rows


@dataclass(frozen=True)
class IKSolution:
    """Joint positions (N, n) and, per target, the residuals reached: tip (m) and axis (unit vector)."""

    q: np.ndarray
    tip_error: np.ndarray
    axis_error: np.ndarray


@lru_cache(maxsize=16)
def arm_kinematics(model: RobotModel) -> ca.Function:
    """(q_arm) -> tip (3, m, mount frame M), axis (3, unit, M), J_tip (3 x n), J_axis (3 x n)."""
    n = model.arm.n_joints
    q_arm = ca.SX.sym("q_arm", n)
    q = ca.vertcat(ca.SX.zeros(3), q_arm)
    tip_w, axis = tool_pose(model, q, ca.DM.zeros(2))
    tip = tip_w - ca.DM([0.0, 0.0, model.platform.deck_height])
    return ca.Function("arm_kinematics", [q_arm], [tip, axis, ca.jacobian(tip, q_arm), ca.jacobian(axis, q_arm)],
                       ["q_arm"], ["tip", "axis", "J_tip", "J_axis"])


@lru_cache(maxsize=16)
def _task_function(model: RobotModel) -> ca.Function:
    """(q_arm) -> tip, axis, vec(J_tip), vec(J_axis): column vectors, for a batched call."""
    f = arm_kinematics(model)
    q = ca.SX.sym("q_arm", model.arm.n_joints)
    tip, axis, jt, ja = f(q)
    # dense: the batched call reads whole columns (structural zeros included)
    return ca.Function("arm_task", [q], [ca.densify(tip), ca.densify(axis), ca.densify(ca.vec(jt)), ca.densify(ca.vec(ja))])


def _task(model: RobotModel, q: np.ndarray):
    """Tip (S, 3), axis (S, 3) and the task Jacobian (S, 6, n) of postures (S, n)."""
    n, rows = q.shape[1], len(q)
    # rows padded to a multiple of ROW_BLOCK: batch_call maps the function once per row count (a new map costs
    # about as much as evaluating a few hundred rows), and LM batches shrink by a few rows at every step
    padded = -(-rows // ROW_BLOCK) * ROW_BLOCK
    if padded > rows:
        q = np.concatenate([q, np.broadcast_to(q[-1], (padded - rows, n))])
    tip, axis, jt, ja = (a[:rows] for a in batch_call(_task_function(model), q, compiled=False))
    # vec() is column-major: entry (r, c) of a 3 x n matrix sits at c * 3 + r
    jac = np.concatenate([jt.reshape(-1, n, 3), ja.reshape(-1, n, 3)], axis=2).transpose(0, 2, 1)
    return tip, axis, jac


def _bounds(model: RobotModel) -> tuple[np.ndarray, np.ndarray]:
    lim = model.arm.position_limits
    return lim[:, 0], lim[:, 1]


def default_reference(model: RobotModel) -> np.ndarray:
    """The middle of each joint's limits (0 for a continuous joint), rad or m."""
    lo, hi = _bounds(model)
    mid = 0.5 * (lo + hi)
    return np.where(np.isfinite(mid), mid, 0.0)


def _seeds(model: RobotModel, q_ref: np.ndarray, count: int) -> np.ndarray:
    """(count, n): the reference, then a fixed pseudo-random spread over the limits (revolute ones
    clipped to one turn)."""
    lo, hi = _bounds(model)
    lo, hi = np.maximum(lo, -np.pi), np.minimum(hi, np.pi)
    rng = np.random.default_rng(24)  # fixed: the same targets give the same postures
    return np.vstack([q_ref, rng.uniform(lo, hi, (count - 1, len(q_ref)))])


def ik_seeds(model: RobotModel, q_ref, count: int) -> np.ndarray:
    """(count, n) cold starts: ``q_ref``, then the fixed pseudo-random spread :func:`torch_ik` uses."""
    return _seeds(model, np.asarray(q_ref, float), count)


def _wrap(model: RobotModel, q: np.ndarray) -> np.ndarray:
    """Continuous joints into (-pi, pi]."""
    cont = joints_of_kind(model.arm, "continuous")
    out = q.copy()
    out[..., cont] = wrapped_angle(out[..., cont])
    return out


def _levenberg_marquardt(model, q0, tip_t, axis_t, q_ref, null_gain=0.2, max_iter=MAX_ITER, give_up=None, tol=TOL):
    """Projected LM for S rows at once (each row a start and its target); returns q (S, n) and the
    residual norms of the tip (S,) and of the axis (S,). ``give_up`` = (steps, residual): a row whose
    residual norm is still above ``residual`` after ``steps`` steps stops there (a warm start that far
    off after a few steps is not converging)."""
    lo, hi = _bounds(model)
    n = q0.shape[1]
    eye = np.eye(n)

    def residual(q, rows=slice(None)):
        tip, axis, jac = _task(model, q)
        return np.hstack([tip - tip_t[rows], axis - axis_t[rows]]), jac

    q = q0.copy()
    lam = np.full(len(q), 1e-3)
    r, jac = residual(q)
    for it in range(max_iter):
        if give_up is not None and it == give_up[0]:
            lam[np.linalg.norm(r, axis=1) > give_up[1]] = np.inf
        # rows still working: not converged, damping not blown up (a start stuck at a limit or a local minimum)
        active = np.flatnonzero(((np.linalg.norm(r[:, :3], axis=1) >= tol) | (np.linalg.norm(r[:, 3:], axis=1) >= tol))
                                & (lam <= 1e8))
        if active.size == 0:
            break
        qa, ra, ja, la = q[active], r[active], jac[active], lam[active]
        jt = ja.transpose(0, 2, 1)
        step = -np.linalg.solve(jt @ ja + la[:, None, None] * eye, jt @ ra[:, :, None])[:, :, 0]
        if null_gain:
            # a step toward the reference inside the task's null space (rank from the singular values)
            _, sv, vt = np.linalg.svd(ja)
            rank_rows = sv > 1e-9 * np.maximum(sv[:, :1], 1e-300)
            v_range = vt[:, : sv.shape[1], :] * rank_rows[:, :, None]
            null = eye - v_range.transpose(0, 2, 1) @ v_range
            step += null_gain * (null @ (q_ref[active] - qa)[:, :, None])[:, :, 0]
        trial = np.clip(qa + step, lo, hi)
        r_trial, jac_trial = residual(trial, active)
        better = np.einsum("ij,ij->i", r_trial, r_trial) <= np.einsum("ij,ij->i", ra, ra)
        take = active[better]
        q[take], r[take], jac[take] = trial[better], r_trial[better], jac_trial[better]
        lam[active] = np.where(better, np.maximum(la * 0.3, 1e-12), la * 10.0)
    return q, np.linalg.norm(r[:, :3], axis=1), np.linalg.norm(r[:, 3:], axis=1)


def torch_ik(model: RobotModel, tip_m, axis_m, q_ref=None, seeds: int = SEEDS, tol: float = 1e-9) -> IKSolution:
    """Arm joints (N, n) putting the torch tip on ``tip_m`` (N, 3; mount frame, m) with the torch axis on
    ``axis_m`` (N, 3; normalized here), roll free, within the joint limits.

    ``q_ref`` ((n,) or (N, n)) is the reference posture of the redundancy rule (module doc); default the
    middle of the limits. Raises :class:`ReachError` naming the first target no seed reaches within
    ``tol`` (m; unit-vector components for the axis). All targets and seeds are solved in one batch.
    """
    tip_m = np.atleast_2d(np.asarray(tip_m, float))
    n_targets, n = len(tip_m), model.arm.n_joints
    axis_m = np.broadcast_to(np.atleast_2d(np.asarray(axis_m, float)), (n_targets, 3))
    axis_m = axis_m / np.linalg.norm(axis_m, axis=1, keepdims=True)
    q_ref = default_reference(model) if q_ref is None else np.asarray(q_ref, float)
    q_refs = np.broadcast_to(q_ref, (n_targets, n))
    starts = np.concatenate([_seeds(model, q_refs[i], seeds) for i in range(n_targets)])
    rep = lambda a: np.repeat(a, seeds, axis=0)  # noqa: E731
    q, e_tip, e_axis = _levenberg_marquardt(model, starts, rep(tip_m), rep(axis_m), rep(q_refs))
    q = _wrap(model, q).reshape(n_targets, seeds, n)
    e_tip, e_axis = e_tip.reshape(n_targets, seeds), e_axis.reshape(n_targets, seeds)
    ok = (e_tip <= tol) & (e_axis <= tol)
    dist = np.where(ok, np.linalg.norm(q - q_refs[:, None, :], axis=2), np.inf)
    missed = np.flatnonzero(~ok.any(axis=1))
    if missed.size:
        i = int(missed[0])
        k = int(np.argmin(e_tip[i] + e_axis[i]))
        raise ReachError(f"target {i} at {np.round(tip_m[i], 4).tolist()} m (mount frame): no posture within the "
                         f"joint limits reaches it (closest: tip {e_tip[i, k] * 1000:.1f} mm off, axis "
                         f"{e_axis[i, k]:.2g}); {missed.size} of {n_targets} targets out of reach", i, float(e_tip[i, k]))
    best = np.argmin(dist, axis=1)
    pick = np.arange(n_targets)
    return IKSolution(q[pick, best], e_tip[pick, best], e_axis[pick, best])


def world_torch_ik(model: RobotModel, pose, mount_offset, tip_w, axis_w, q_ref=None, **kw) -> IKSolution:
    """:func:`torch_ik` for world targets: tips (N, 3, m) and torch axes (N, 3) with the platform at
    ``pose`` (N, 3) = (x, y, yaw) and the arm at ``mount_offset`` (m, platform frame)."""
    pose = np.atleast_2d(np.asarray(pose, float))
    tip_w = np.atleast_2d(np.asarray(tip_w, float))
    pose = np.broadcast_to(pose, (len(tip_w), 3))
    axis_w = np.broadcast_to(np.atleast_2d(np.asarray(axis_w, float)), tip_w.shape)
    return torch_ik(model, world_to_mount(model, pose, mount_offset, tip_w), world_to_mount_directions(pose, axis_w),
                    q_ref, **kw)


def refine_torch_ik(model: RobotModel, tip_m, axis_m, q0, q_ref=None, max_iter: int = MAX_ITER,
                    null_gain: float = 0.2, give_up: tuple[int, float] | None = None, tol: float = TOL
                    ) -> IKSolution:
    """The torch task of :func:`torch_ik` solved from one given start per target: ``q0`` (N, n) for tips
    (N, 3, m) and axes (N, 3; normalized here) in the mount frame, at most ``max_iter`` LM steps. Never
    raises: the residuals say which targets it reached (tip m, axis unit-vector components). For a grid of
    nearby targets warm-started from a neighbour's posture, where 16 cold seeds per target would cost
    16 times the rows and several times the steps; ``q_ref`` (default ``q0``) as in :func:`torch_ik`, its
    null-space pull ``null_gain`` (0: none, and no SVD per step; damped steps are near minimum-norm, so a
    warm start stays near its neighbour's posture without it) and ``give_up`` = (steps, residual): stop a
    target still that far off (m and unit-vector components) after that many steps; ``tol`` the residual
    to stop at (default ``TOL``)."""
    tip_m = np.atleast_2d(np.asarray(tip_m, float))
    axis_m = np.broadcast_to(np.atleast_2d(np.asarray(axis_m, float)), tip_m.shape)
    axis_m = axis_m / np.linalg.norm(axis_m, axis=1, keepdims=True)
    q0 = np.broadcast_to(np.atleast_2d(np.asarray(q0, float)), (len(tip_m), model.arm.n_joints)).copy()
    q_ref = q0 if q_ref is None else np.broadcast_to(np.asarray(q_ref, float), q0.shape)
    if len(tip_m) == 0:
        return IKSolution(q0, np.zeros(0), np.zeros(0))
    q, e_tip, e_axis = _levenberg_marquardt(model, q0, tip_m, axis_m, q_ref, null_gain, max_iter, give_up, tol)
    return IKSolution(_wrap(model, q), e_tip, e_axis)


def task_pose(model: RobotModel, q_arm) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Torch tip (N, 3, m, mount frame), torch axis (N, 3) and reach measure (N, m/rad, as
    :func:`reach_margin`) of postures (N, n), in one batched call."""
    q_arm = np.atleast_2d(np.asarray(q_arm, float))
    if len(q_arm) == 0:
        return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0)
    tip, axis, jac = _task(model, q_arm)
    return tip, axis, np.linalg.svd(jac[:, :3, :], compute_uv=False)[:, -1]


def reach_bound(model: RobotModel) -> tuple[np.ndarray, float]:
    """A ball in the mount frame M no torch tip leaves: its centre (3,), m, the first joint's origin (on its
    axis, fixed in M), and its radius, m: the distances between consecutive joint origins (constant for a
    revolute joint, whose origin is fixed in both links it joins), from the last joint to the tip, and the
    travel of every prismatic joint, summed (the triangle inequality along the chain). A target outside it
    is out of reach by at least its distance beyond the radius, whatever the posture."""
    chain = arm_chain(model)
    lim = model.arm.position_limits
    links = sum(float(np.linalg.norm(p.translation)) for p in chain.placements[1:])
    slides = sum(float(np.max(np.abs(lim[i]))) for i, slide in enumerate(chain.prismatic) if slide)
    return np.asarray(chain.placements[0].translation, float), links + float(np.linalg.norm(chain.tool.translation)) + slides


def reach_margin(model: RobotModel, q_arm) -> np.ndarray:
    """The reach measure of postures (N, n): smallest singular value of the tip-position Jacobian in the
    mount frame, m/rad (N,); 0 at full stretch or any other position singularity (module doc)."""
    q_arm = np.atleast_2d(np.asarray(q_arm, float))
    kin = arm_kinematics(model)
    return np.array([np.linalg.svd(np.asarray(kin(q)[2]), compute_uv=False)[-1] for q in q_arm])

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
from ..model import RobotModel
from .rigid_body import tool_pose

SEEDS = 12  # starts per target: the reference, then a fixed pseudo-random spread over the limits
MAX_ITER = 200
TOL = 1e-12  # m and unit-vector components: the task residual to stop at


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


def _bounds(model: RobotModel) -> tuple[np.ndarray, np.ndarray]:
    lim = model.arm.position_limits
    return lim[:, 0], lim[:, 1]


def default_reference(model: RobotModel) -> np.ndarray:
    """The middle of each joint's limits (0 for a continuous joint), rad or m."""
    lo, hi = _bounds(model)
    mid = 0.5 * (lo + hi)
    return np.where(np.isfinite(mid), mid, 0.0)


def _seeds(model: RobotModel, q_ref: np.ndarray, count: int) -> np.ndarray:
    lo, hi = _bounds(model)
    lo, hi = np.maximum(lo, -np.pi), np.minimum(hi, np.pi)
    rng = np.random.default_rng(24)  # fixed: the same targets give the same postures
    return np.vstack([q_ref, rng.uniform(lo, hi, (count - 1, len(q_ref)))])


def _wrap(model: RobotModel, q: np.ndarray) -> np.ndarray:
    """Continuous joints into (-pi, pi]."""
    cont = np.array([k == "continuous" for k in model.arm.joint_kinds])
    out = q.copy()
    out[..., cont] = np.angle(np.exp(1j * out[..., cont]))
    return out


def _solve_one(kin, lo, hi, q0, tip_t, axis_t, q_ref, null_gain=0.2):
    """Projected Levenberg–Marquardt from q0; returns q and the final tip / axis residual norms."""
    q, lam = q0.copy(), 1e-3
    n = len(q)

    def residual(qq):
        tip, axis, jt, ja = (np.asarray(v) for v in kin(qq))
        r = np.concatenate([tip.ravel() - tip_t, axis.ravel() - axis_t])
        return r, np.vstack([jt, ja])

    r, jac = residual(q)
    for _ in range(MAX_ITER):
        if np.linalg.norm(r[:3]) < TOL and np.linalg.norm(r[3:]) < TOL:
            break
        jtj = jac.T @ jac
        step = -np.linalg.solve(jtj + lam * np.eye(n), jac.T @ r)
        # a step toward the reference inside the task's null space (numerically rank-aware)
        u, s, vt = np.linalg.svd(jac)
        rank = int(np.sum(s > 1e-9 * max(s[0], 1e-300)))
        null = np.eye(n) - vt[:rank].T @ vt[:rank]
        step += null_gain * null @ (q_ref - q)
        trial = np.clip(q + step, lo, hi)
        r_trial, jac_trial = residual(trial)
        if r_trial @ r_trial <= r @ r or np.linalg.norm(r_trial) < TOL:
            q, r, jac = trial, r_trial, jac_trial
            lam = max(lam * 0.3, 1e-12)
        else:
            lam *= 10.0
            if lam > 1e8:
                break
    return q, float(np.linalg.norm(r[:3])), float(np.linalg.norm(r[3:]))


def torch_ik(model: RobotModel, tip_m, axis_m, q_ref=None, seeds: int = SEEDS, tol: float = 1e-9) -> IKSolution:
    """Arm joints (N, n) putting the torch tip on ``tip_m`` (N, 3; mount frame, m) with the torch axis on
    ``axis_m`` (N, 3; normalized here), roll free, within the joint limits.

    ``q_ref`` ((n,) or (N, n)) is the reference posture of the redundancy rule (module doc); default the
    middle of the limits. Raises :class:`ReachError` naming the first target no seed reaches within
    ``tol`` (m; unit-vector components for the axis).
    """
    tip_m = np.atleast_2d(np.asarray(tip_m, float))
    axis_m = np.atleast_2d(np.asarray(axis_m, float))
    axis_m = axis_m / np.linalg.norm(axis_m, axis=1, keepdims=True)
    n_targets = len(tip_m)
    axis_m = np.broadcast_to(axis_m, (n_targets, 3))
    q_ref = default_reference(model) if q_ref is None else np.asarray(q_ref, float)
    q_refs = np.broadcast_to(q_ref, (n_targets, model.arm.n_joints))
    kin = arm_kinematics(model)
    lo, hi = _bounds(model)
    out = np.empty((n_targets, model.arm.n_joints))
    tip_err, axis_err = np.empty(n_targets), np.empty(n_targets)
    for i in range(n_targets):
        best = None
        for q0 in _seeds(model, q_refs[i], seeds):
            q, et, ea = _solve_one(kin, lo, hi, q0, tip_m[i], axis_m[i], q_refs[i])
            if et <= tol and ea <= tol:
                dist = np.linalg.norm(_wrap(model, q) - q_refs[i])
                if best is None or dist < best[0]:
                    best = (dist, q, et, ea)
            elif best is None or (best[0] == np.inf and et + ea < best[2] + best[3]):
                best = (np.inf, q, et, ea)
        _, q, et, ea = best
        if not (et <= tol and ea <= tol):
            raise ReachError(f"target {i} at {np.round(tip_m[i], 4).tolist()} m (mount frame): no posture within the "
                             f"joint limits reaches it (closest: tip {et * 1000:.1f} mm, axis {ea:.2g} off)", i, et)
        out[i], tip_err[i], axis_err[i] = _wrap(model, q), et, ea
    return IKSolution(out, tip_err, axis_err)


def reach_margin(model: RobotModel, q_arm) -> np.ndarray:
    """The reach measure of postures (N, n): smallest singular value of the tip-position Jacobian in the
    mount frame, m/rad (N,); 0 at full stretch or any other position singularity (module doc)."""
    q_arm = np.atleast_2d(np.asarray(q_arm, float))
    kin = arm_kinematics(model)
    return np.array([np.linalg.svd(np.asarray(kin(q)[2]), compute_uv=False)[-1] for q in q_arm])

"""The paper's method for a weld job: each seam as the single-seam baseline, each transit three
rest-to-rest ruckig moves at the transit limits.

A transit from seam i to seam i + 1 is

* **retract**: the arm, in joint space, from its last welding posture to the posture (IK, within the
  joint limits and reach margin) that puts the tip ``retract_distance`` back along the torch axis; the
  platform stays where seam i ended unless that posture is out of the arm's range, and then backs off
  the workpiece along a straight line just far enough;
* **move**: the platform along straight legs from seam i's last pose to seam i + 1's first (one leg when
  the straight line keeps the keep-out clearance; else it backs off the workpiece, drives round the
  workpiece's expanded corners and comes in again), the arm in joint space from the retract posture to
  the approach posture of seam i + 1, each leg one synchronized move over all 3 + n coordinates (n arm joints);
* **approach**: the mirror of the retract onto seam i + 1's first posture.

Every move is ruckig's time-optimal, phase-synchronized profile from rest to rest (state to state, no
intermediate waypoints: the Community edition would send those to a remote service), so all axes of a
move start and stop together and the platform's centre moves on a straight line.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from ruckig import InputParameter, Result, Ruckig, RuckigError, Synchronization, Trajectory

from ..dynamics.kinematics import nearest_turn, turn_shift
from ..errors import ReachError
from ..model import UrdfArm, joints_of_kind
from ..paths.keepout import furthest_edge, keepout_clearance
from ..plan import PhasedPlan, PhaseSpan, Plan
from ..problem import Problem
from ..problem.job import Job
from .baseline import baseline_plan, seam_targets, torch_postures
from .starts import baseline_platform
from .evaluation import evaluate_transit_motion, join_phases

SAMPLE_RATE = 50.0  # Hz, samples of the baseline's transit moves (their profiles are exact between)
ROUTE_MARGIN = 0.02  # m beyond the keep-out clearance that the drive-round route keeps the footprint's circle


@dataclass(frozen=True, eq=False)
class Move:
    """A rest-to-rest ruckig move of some coordinates: exact samples at any time in [0, duration]."""

    trajectory: Trajectory
    duration: float

    def sample(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Positions, velocities, accelerations (len(t), dofs) at times t (s) from the move's start."""
        out = [self.trajectory.at_time(float(tk)) for tk in np.clip(t, 0.0, self.duration)]
        return tuple(np.array([o[i] for o in out]) for i in range(3))


def ruckig_move(start, target, v_max, a_max, j_max) -> Move:
    """Time-optimal, phase-synchronized rest-to-rest move from ``start`` to ``target`` (per-coordinate
    limits, SI). Coordinates that do not move take no part."""
    start, target = np.asarray(start, float), np.asarray(target, float)
    n = len(start)
    inp = InputParameter(n)
    inp.current_position, inp.target_position = start.tolist(), target.tolist()
    inp.current_velocity = inp.current_acceleration = inp.target_velocity = inp.target_acceleration = [0.0] * n
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = (np.broadcast_to(np.asarray(v, float), (n,)).tolist()
                                                           for v in (v_max, a_max, j_max))
    inp.synchronization = Synchronization.Phase
    traj = Trajectory(n)
    try:
        result = Ruckig(n).calculate(inp, traj)
    except RuckigError as exc:
        raise ValueError(f"ruckig rejected the move: {str(exc).strip()}") from exc
    if result not in (Result.Working, Result.Finished):
        raise ValueError(f"ruckig could not plan the move ({result})")
    return Move(traj, float(traj.duration))


def transit_point(problem: Problem, distance: float, end: bool) -> tuple[np.ndarray, np.ndarray]:
    """The torch tip ``distance`` back along the torch axis from the seam's end (``end``) or start, and the
    torch axis there (world, m)."""
    t = np.array([problem.duration if end else 0.0])
    tip, axis, _ = seam_targets(problem, t)
    return tip[0] - distance * axis[0], axis[0]


BACK_OFF_STEP = 0.01  # m, platform back-off tried per step when a transit posture is out of the arm's range
BACK_OFF_MAX = 0.40  # m


def posture_at(problem: Problem, pose, tip, axis, mount, q_ref=None) -> np.ndarray:
    """Arm joints (n,) putting the tip at ``tip`` with torch axis ``axis`` from platform ``pose``, within
    the joint limits and the reach margin (an arm from its URDF: the posture nearest ``q_ref``); a
    :class:`ReachError` when there is none."""
    return torch_postures(problem, np.atleast_2d(pose), np.atleast_2d(tip), np.atleast_2d(axis), mount, q_ref=q_ref,
                          margin=problem.limits.reach_margin, check_limits=True)[0]


def reachable_pose(problem: Problem, pose, tip, axis, mount, q_ref=None) -> tuple[np.ndarray, np.ndarray]:
    """The platform pose nearest ``pose`` along the outward normal of the workpiece side it stands beyond
    (backing off in BACK_OFF_STEP steps) from which the arm reaches ``tip`` within its joint limits and
    reach margin, and that posture (an arm from its URDF: the one nearest ``q_ref``, rad). Retracting a torch
    that leans toward the platform folds the elbow past its stop: the platform then backs off as the torch
    lifts."""
    pose = np.asarray(pose, float)
    edge = furthest_edge(pose, problem.model.platform.footprint, problem.workpiece)
    last = None
    for step in np.arange(0.0, BACK_OFF_MAX + 1e-9, BACK_OFF_STEP):
        moved = pose.copy()
        moved[:2] += step * edge.normal
        try:
            return moved, posture_at(problem, moved, tip, axis, mount, q_ref)
        except ReachError as exc:
            last = exc
    raise ReachError(f"{problem.source or problem.name}: the torch cannot reach the transit point "
                     f"{np.round(tip, 3).tolist()} m within {BACK_OFF_MAX:g} m of the platform's pose "
                     f"{np.round(pose, 3).tolist()}: {last}")


def _crosses_box(a, b, lo, hi) -> bool:
    """Whether segment a-b passes through the open box lo < p < hi (Liang-Barsky clipping)."""
    t0, t1 = 0.0, 1.0
    d = b - a
    for k in range(2):
        if abs(d[k]) < 1e-12:
            if not lo[k] < a[k] < hi[k]:
                return False
            continue
        u0, u1 = sorted(((lo[k] - a[k]) / d[k], (hi[k] - a[k]) / d[k]))
        t0, t1 = max(t0, u0), min(t1, u1)
        if t0 >= t1:
            return False
    return t1 - t0 > 1e-9


def platform_route(problem: Problem, pose_a, pose_b) -> list[np.ndarray]:
    """Waypoint poses (x, y, yaw) of the baseline's platform move from ``pose_a`` to ``pose_b``: straight
    when that keeps the keep-out clearance (the yaw turning evenly on the way), else back off the
    workpiece until the footprint's circumscribed circle clears it, round the corners of the workpiece
    grown by that circle (the shorter way), and in again (turning only on the way round)."""
    wp, lim = problem.workpiece, problem.limits
    footprint = problem.model.platform.footprint
    pose_a, pose_b = np.asarray(pose_a, float), np.asarray(pose_b, float)
    u = np.linspace(0.0, 1.0, 101)[:, None]
    straight = pose_a + u * (pose_b - pose_a)
    if keepout_clearance(straight, footprint, wp.x, wp.y).min() >= lim.keepout_clearance:
        return [pose_a, pose_b]
    grow = lim.keepout_clearance + ROUTE_MARGIN + 0.5 * float(np.hypot(*footprint))
    lo, hi = np.array([wp.x[0], wp.y[0]]) - grow, np.array([wp.x[1], wp.y[1]]) + grow

    def backed_off(pose):
        # along the normal of the workpiece side the footprint is furthest beyond, out of the grown box
        edge = furthest_edge(pose, footprint, wp)
        gap = float(pose[:2] @ edge.normal - edge.offset)
        out = pose.copy()
        out[:2] += edge.normal * max(0.0, grow + 1e-6 - gap)
        return out

    a, b = backed_off(pose_a), backed_off(pose_b)
    corners = [np.array([lo[0], lo[1]]), np.array([hi[0], lo[1]]), np.array([hi[0], hi[1]]), np.array([lo[0], hi[1]])]
    candidates = [[]] + [[c] for c in corners] + [[corners[k], corners[(k + s) % 4]] for k in range(4) for s in (1, 3)]
    best, best_len = None, np.inf
    for via in candidates:
        points = [a[:2]] + via + [b[:2]]
        if any(_crosses_box(p, q, lo + 1e-7, hi - 1e-7) for p, q in zip(points[:-1], points[1:])):
            continue
        length = sum(float(np.linalg.norm(q - p)) for p, q in zip(points[:-1], points[1:]))
        if length < best_len:
            best, best_len = points, length
    if best is None:
        raise ReachError(f"{problem.source or problem.name}: no platform route round the workpiece from "
                         f"{np.round(pose_a, 3).tolist()} to {np.round(pose_b, 3).tolist()}")
    steps = np.cumsum([0.0] + [float(np.linalg.norm(q - p)) for p, q in zip(best[:-1], best[1:])])
    share = steps / steps[-1] if steps[-1] > 0 else np.linspace(0, 1, len(best))
    waypoints = [pose_a]
    for xy, f in zip(best, share):
        waypoints.append(np.array([xy[0], xy[1], pose_a[2] + f * (pose_b[2] - pose_a[2])]))
    waypoints.append(pose_b)
    # drop legs of zero length (a pose already beyond the grown box needs no backing off)
    out = [waypoints[0]]
    for w in waypoints[1:]:
        if np.linalg.norm(w - out[-1]) > 1e-9:
            out.append(w)
    return out


def _move_limits(job: Job) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Speed, acceleration and jerk limits (3 + n,) of a transit move: platform x, y, yaw, then the n arm
    joints (SI: rad or, for a prismatic joint, m)."""
    lim = job.transit.limits
    return (np.concatenate([[lim.platform_speed] * 2, [lim.yaw_rate], lim.joint_speed]),
            np.concatenate([[lim.platform_acceleration] * 2, [lim.yaw_acceleration], lim.joint_acceleration]),
            np.concatenate([[lim.platform_jerk] * 2, [lim.yaw_jerk], lim.joint_jerk]))


def _sampled(moves: list[tuple[np.ndarray, Move]], t0: float = 0.0):
    """Consecutive moves (each with its start state) sampled at SAMPLE_RATE: t (job time), q, qd, qdd
    (N, 3 + n), and the end time."""
    ts, qs, vs, accs = [], [], [], []
    offset = t0
    for k, (_, move) in enumerate(moves):
        n = max(2, int(np.ceil(move.duration * SAMPLE_RATE)) + 1)
        local = np.linspace(0.0, move.duration, n)
        if k + 1 < len(moves):
            local = local[:-1]
        p, v, a = move.sample(local)
        ts.append(offset + local)
        qs.append(p), vs.append(v), accs.append(a)
        offset += move.duration
    return np.concatenate(ts), np.concatenate(qs), np.concatenate(vs), np.concatenate(accs), offset


def continued_heading(plan: Plan, last_yaw: float | None) -> Plan:
    """``plan`` with its yaw shifted by whole turns to start nearest ``last_yaw`` (rad; None: as it is), so
    that a job's headings are continuous from seam to seam (the same poses, the dynamics unchanged)."""
    if last_yaw is None:
        return plan
    shift = turn_shift(plan.q[0, 2], last_yaw)
    if not shift:
        return plan
    q = plan.q.copy()
    q[:, 2] += shift
    return replace(plan, q=q)


def seam_baselines(job: Job) -> list[tuple[Problem, Plan, str]]:
    """Each seam planned the paper's way on its given platform path or automatic placement: (the problem
    with that platform motion, its plan, how the path came about). Headings are made continuous: a
    seam's yaw is shifted by whole turns to lie nearest the previous seam's."""
    out, last_yaw = [], None
    for problem in job.seams:
        planned, path = baseline_platform(problem)
        plan = continued_heading(baseline_plan(planned), last_yaw)
        last_yaw = plan.q[-1, 2]
        out.append((planned, plan, path))
    return out


def transit_moves(job: Job, i: int, before: tuple[Problem, Plan], after: tuple[Problem, Plan]) -> dict:
    """The retract, move legs and approach of transit i (from seam i to i + 1): ruckig moves with their
    start states, and the postures they join."""
    (prob_a, plan_a), (prob_b, plan_b) = before, after
    mount = job.mount_offset
    d = job.transit.retract_distance
    pose_a, pose_b = plan_a.q[-1, :3], plan_b.q[0, :3]
    tip_r, axis_a = transit_point(prob_a, d, end=True)
    tip_p, axis_b = transit_point(prob_b, d, end=False)
    # an arm from its URDF: the retract and approach postures nearest the welding postures they join (its
    # numerical IK would otherwise pick the one nearest the middle of its limits, maybe on another branch)
    pose_r, q_retract = reachable_pose(prob_a, pose_a, tip_r, axis_a, mount, q_ref=plan_a.q[-1, 3:])
    pose_p, q_approach = reachable_pose(prob_b, pose_b, tip_p, axis_b, mount, q_ref=plan_b.q[0, 3:])
    # the SCORBOT's closed-form base angle and a URDF arm's continuous joints come out of the IK wrapped
    # into (-π, π]: keep each on the turn of the welding posture it joins, not a revolution away
    wrapped = (joints_of_kind(job.model.arm, "continuous") if isinstance(job.model.arm, UrdfArm)
               else np.arange(job.model.arm.n_joints) == 0)
    q_retract[wrapped] = nearest_turn(q_retract[wrapped], plan_a.q[-1, 3:][wrapped])
    q_approach[wrapped] = nearest_turn(q_approach[wrapped], plan_b.q[0, 3:][wrapped])
    full = _move_limits(job)
    retract = ruckig_move(plan_a.q[-1], np.concatenate([pose_r, q_retract]), *full)
    approach = ruckig_move(np.concatenate([pose_p, q_approach]), plan_b.q[0], *full)
    waypoints = platform_route(prob_a, pose_r, pose_p)
    steps = np.cumsum([0.0] + [float(np.linalg.norm(w1[:2] - w0[:2])) for w0, w1 in zip(waypoints[:-1], waypoints[1:])])
    share = steps / steps[-1] if steps[-1] > 0 else np.linspace(0.0, 1.0, len(waypoints))
    states = [np.concatenate([w, q_retract + f * (q_approach - q_retract)]) for w, f in zip(waypoints, share)]
    legs = [(s0, ruckig_move(s0, s1, *full)) for s0, s1 in zip(states[:-1], states[1:])]
    return {"retract": [(plan_a.q[-1], retract)], "move": legs, "approach": [(np.concatenate([pose_p, q_approach]), approach)],
            "waypoints": waypoints}


def job_with_transits(job: Job, seams: list[tuple[Problem, Plan]]) -> PhasedPlan:
    """A job plan of the seam plans ``seams`` (problem with its platform motion, plan from t = 0, at rest at
    both ends) joined by the baseline's ruckig transits."""
    pieces, t = [], 0.0
    mount = job.mount_offset
    for i, (problem, plan) in enumerate(seams):
        pieces.append((PhaseSpan("weld", i, t, t + plan.duration), replace(plan, t=plan.t + t)))
        t += plan.duration
        if i + 1 == len(seams):
            break
        moves = transit_moves(job, i, (problem, plan), seams[i + 1])
        for stage in ("retract", "move", "approach"):
            ts, q, qd, qdd, t_end = _sampled(moves[stage], t)
            pieces.append((PhaseSpan(stage, i, t, t_end), evaluate_transit_motion(problem, ts, q, qd, qdd, mount)))
            t = t_end
    # the seam plans carry their own marks (the baseline's knots); keep the columns every phase has
    keep = set(pieces[1][1].extras) if len(pieces) > 1 else set(pieces[0][1].extras)
    pieces = [(s, replace(p, extras={k: v for k, v in p.extras.items() if k in keep})) for s, p in pieces]
    return join_phases(pieces, job.workpiece.height)


def job_baseline(job: Job) -> tuple[PhasedPlan, list[str]]:
    """The job planned the paper's way: the job plan and, per seam, how its platform path came about."""
    seams = seam_baselines(job)
    return job_with_transits(job, [(problem, plan) for problem, plan, _ in seams]), [path for _, _, path in seams]

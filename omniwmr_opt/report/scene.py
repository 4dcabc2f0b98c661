"""What a 3-D picture of a plan shows, frame by frame, as plain arrays (world frame, m).

One :class:`Scene` serves every renderer (the GIF/MP4 animation, the HTML viewer): the platform's
deck and wheels from its pose, the arm's stick figure from the dynamics' own forward kinematics
(:func:`..dynamics.arm_skeletons`, so the drawing and the torques describe the same arm), the torch
tip, the seam with the part welded so far, the workpiece, and the largest normalized joint and wheel
torque reached so far. Without a problem (a bare plan table), the workpiece and seam are absent and
the torch's own path stands in for the seam.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..dynamics import arm_skeletons, skeleton_points
from ..model import RobotModel
from ..plan import Plan
from ..problem import Problem

SEAM_SAMPLES = 400  # points along the drawn seam


@dataclass(frozen=True, eq=False)
class Scene:
    """Geometry of F frames of a plan (world frame, m; times in s).

    ``deck`` (F, 4, 3): the platform's top corners (FL, FR, RR, RL, drawing order) at deck height;
    ``wheels`` (F, 4, 4, 3): each wheel (FL, FR, RL, RR) as the square of its side view (vertical, in
    the platform's x–z plane, 2 r long and 2 r high, from the floor); ``arm`` (F, n + 2, 3): mount, joint
    frames J1..Jn and torch tip, named by ``arm_points`` (:func:`..dynamics.skeleton_points` of the
    model: the SCORBOT's 7); ``seam`` (S, 3) with ``seam_s``
    (S,) its arclength (m) and ``welded_s`` (F,) the arclength welded by each frame (NaN: no seam);
    ``workpiece`` (8, 3) box corners or None; ``torch_path`` (N, 3) the whole torch-tip trace;
    ``platform_path`` (N, 2) the platform centre; ``peak_joint``/``peak_wheel`` (F,) the largest
    |τ|/τ_max of any joint / wheel up to each frame.
    """

    t: np.ndarray
    index: np.ndarray
    deck: np.ndarray
    wheels: np.ndarray
    arm: np.ndarray
    seam: np.ndarray | None
    seam_s: np.ndarray | None
    welded_s: np.ndarray
    workpiece: np.ndarray | None
    torch_path: np.ndarray
    platform_path: np.ndarray
    peak_joint: np.ndarray
    peak_wheel: np.ndarray
    arm_points: tuple[str, ...] = ()  # names of the arm's points; () : mount, J1..Jn, tcp by their count

    def __post_init__(self):
        if not self.arm_points:
            n = np.shape(self.arm)[1] - 2
            object.__setattr__(self, "arm_points", ("mount", *(f"J{i}" for i in range(1, n + 1)), "tcp"))
        if len(self.arm_points) != np.shape(self.arm)[1]:
            raise ValueError(f"{len(self.arm_points)} arm point names for {np.shape(self.arm)[1]} points")

    @property
    def n_frames(self) -> int:
        return len(self.t)

    def bounds(self, margin: float = 0.1) -> np.ndarray:
        """(3, 2) world box holding everything drawn, with ``margin`` (m) around it, z from 0."""
        pts = [self.deck.reshape(-1, 3), self.arm.reshape(-1, 3), self.torch_path]
        if self.seam is not None:
            pts.append(self.seam[np.isfinite(self.seam).all(axis=1)])  # a job's seams have NaN gaps
        if self.workpiece is not None:
            pts.append(self.workpiece)
        allp = np.concatenate(pts)
        lo, hi = allp.min(0) - margin, allp.max(0) + margin
        lo[2] = 0.0
        return np.column_stack([lo, hi])


def common_bounds(scenes, margin: float = 0.1) -> np.ndarray:
    """(3, 2) world box (m) holding every scene: one scale for plans shown side by side."""
    b = np.stack([s.bounds(margin) for s in scenes])
    return np.column_stack([b[:, :, 0].min(0), b[:, :, 1].max(0)])


def welded_cut(scene: Scene) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """The welded part of every frame as a cut of one line: the line (P, 3), how many of its points
    frame f shows (F,), and the point its welded part ends at (F, 3; None when the line's own points
    are the ends). With a seam: the seam samples with arclength below the welded arclength, then the
    seam point at that arclength (linear between samples: at most ~1 mm off at a corner). Without
    one: the torch path up to the frame's own plan sample."""
    if scene.seam is None or scene.seam_s is None:
        return scene.torch_path, scene.index + 1, None
    w = np.clip(np.nan_to_num(scene.welded_s), scene.seam_s[0], scene.seam_s[-1])
    n = np.searchsorted(scene.seam_s, w, side="left")
    drawn = np.isfinite(scene.seam).all(axis=1)  # not the NaN gaps between a job's seams
    end = np.column_stack([np.interp(w, scene.seam_s[drawn], scene.seam[drawn, k]) for k in range(3)])
    return scene.seam, n, end


def welded_part(cut, f: int) -> np.ndarray:
    """(k, 3) polyline welded by frame ``f`` of a :func:`welded_cut`."""
    line, n, end = cut
    return line[: n[f]] if end is None else np.vstack([line[: n[f]], end[f]])


def frame_indices(t: np.ndarray, fps: float, speed: float) -> np.ndarray:
    """Plan samples shown by a clip at ``fps`` frames per second that plays the plan ``speed`` times
    faster than real time: frame k shows the sample nearest plan time t0 + k·speed/fps, and the last
    frame the plan's end. A sample may repeat (a plan sampled coarser than the clip holds its frame),
    so that every frame k of every plan in one clip is at the same plan time."""
    if fps <= 0 or speed <= 0:
        raise ValueError(f"fps and speed must be positive, got fps = {fps}, speed = {speed}")
    t = np.asarray(t, float)
    if len(t) == 1:
        return np.zeros(1, int)
    step = speed / fps
    # The tolerance keeps a plan that ends within rounding of its duration (49.99999999999955 s for
    # 50 s) from losing its last frame: 50 s at 5x and 10 fps is 101 frames, one every 0.5 s.
    n = max(2, int(np.floor((t[-1] - t[0]) / step + 1e-9)) + 1)
    times = np.minimum(t[0] + step * np.arange(n), t[-1])
    if t[-1] - times[-1] > 1e-9 * max(1.0, abs(t[-1])):
        times = np.append(times, t[-1])  # the plan's end, less than a step after the last frame
    return nearest_samples(t, times)


def nearest_samples(t: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Index of the sample of ``t`` (increasing, s) nearest each of ``times`` (s)."""
    t = np.asarray(t, float)
    if len(t) == 1:
        return np.zeros(len(times), int)
    # searchsorted gives the first sample at or after each time; step back where the one before is nearer
    i = np.clip(np.searchsorted(t, times), 1, len(t) - 1)
    i -= (times - t[i - 1]) < (t[i] - times)
    return i


def plan_scene(plan: Plan, model: RobotModel, problem: Problem | None = None,
               index: np.ndarray | None = None) -> Scene:
    """The scene of ``plan`` at samples ``index`` (default: every sample). ``problem`` (a problem or a
    job) adds the workpiece, the seam (a job's seams) and its welded part, and the torque limits (else
    the model's)."""
    idx = np.arange(len(plan.t)) if index is None else np.asarray(index, int)
    p = model.platform
    q = plan.q[idx]
    yaw = q[:, 2]
    c, s = np.cos(yaw), np.sin(yaw)
    rot = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)  # (F, 2, 2) platform -> world

    def to_world(local_xy, z):
        """Platform-frame points (k, 2) at heights z (k,) -> world (F, k, 3)."""
        xy = q[:, None, :2] + np.einsum("fij,kj->fki", rot, local_xy)
        return np.concatenate([xy, np.broadcast_to(z, xy.shape[:2])[..., None]], axis=-1)

    half = np.asarray(p.footprint, float) / 2
    deck_local = np.array([[half[0], half[1]], [half[0], -half[1]], [-half[0], -half[1]], [-half[0], half[1]]])
    deck = to_world(deck_local, np.full(4, p.deck_height))
    r = p.wheel_radius
    rect_x, rect_z = np.array([-r, r, r, -r]), np.array([0.0, 0.0, 2 * r, 2 * r])
    wheels = np.stack([to_world(np.column_stack([wx + rect_x, np.full(4, wy)]), rect_z)
                       for wx, wy in p.wheel_positions], axis=1)
    arm = arm_skeletons(model, q, plan.mount_offset)

    limits_joint = problem.limits.joint_torque if problem is not None else model.arm.torque_limits
    limits_wheel = problem.limits.wheel_torque if problem is not None else model.platform.wheel_torque_limit
    running_joint = np.maximum.accumulate((np.abs(plan.tau_arm) / limits_joint).max(1))
    running_wheel = np.maximum.accumulate((np.abs(plan.tau_wheel) / limits_wheel).max(1))

    seam = seam_s = workpiece = None
    welded = np.full(len(idx), np.nan)
    if problem is not None and len(getattr(problem, "seams", ())) > 1:
        seam, seam_s, welded = _job_seams(problem, plan, plan.t[idx])
        workpiece = _box(problem.workpiece)
    elif problem is not None:
        problem = problem.seams[0] if hasattr(problem, "seams") else problem
        seam_s = np.linspace(0.0, problem.seam.length, SEAM_SAMPLES)
        seam = problem.seam.point(seam_s)
        welded = problem.seam_law.sample(plan.t[idx])[0]
        workpiece = _box(problem.workpiece)
    return Scene(t=plan.t[idx], index=idx, deck=deck, wheels=wheels, arm=arm, seam=seam, seam_s=seam_s,
                 welded_s=welded, workpiece=workpiece, torch_path=plan.ee, platform_path=plan.q[:, :2],
                 peak_joint=running_joint[idx], peak_wheel=running_wheel[idx], arm_points=skeleton_points(model))


SEAM_GAP = 1e-6  # m of arclength between two seams of a job on the drawn line (a NaN point in it)


def _job_seams(job, plan: Plan, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A job's seams as one drawn line: every seam's samples in welding order with a NaN point between
    seams (so no line joins them), their arclengths along that line (each seam offset by the ones
    before it), and the arclength welded at ``times`` (s): during seam i's weld its time law, between
    seams the end of the last one welded. The phases come from the plan's ``stage``/``phase`` columns."""
    from ..plan import PhasedPlan

    spans = [p for p in PhasedPlan.from_plan(plan).phases if p.stage == "weld"]
    points, arclength, offsets, offset = [], [], [], 0.0
    for problem in job.seams:
        s = np.linspace(0.0, problem.seam.length, SEAM_SAMPLES)
        points += [problem.seam.point(s), np.full((1, 3), np.nan)]
        arclength += [offset + s, [offset + problem.seam.length + SEAM_GAP / 2]]
        offsets.append(offset)
        offset += problem.seam.length + SEAM_GAP
    welded = np.zeros(len(times))
    for span in spans:
        problem, start = job.seams[span.index], offsets[span.index]
        during = times >= span.t0
        welded[during] = start + problem.seam_law.sample(np.clip(times[during] - span.t0, 0.0, problem.duration))[0]
    return np.concatenate(points[:-1]), np.concatenate(arclength[:-1]), welded


def _box(workpiece) -> np.ndarray:
    """The workpiece as a box (8, 3): its footprint from the floor (or from ``height − thickness``) to
    its top. Corner order: bottom (x0y0, x1y0, x1y1, x0y1), then top in the same order."""
    (x0, x1), (y0, y1) = workpiece.x, workpiece.y
    top = workpiece.height
    bottom = top - workpiece.thickness if workpiece.thickness else 0.0
    ring = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
    return np.concatenate([np.column_stack([ring, np.full(4, bottom)]), np.column_stack([ring, np.full(4, top)])])


BOX_EDGES = ((0, 1), (1, 2), (2, 3), (3, 0), (4, 5), (5, 6), (6, 7), (7, 4), (0, 4), (1, 5), (2, 6), (3, 7))

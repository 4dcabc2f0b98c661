"""Weld jobs: several seams welded in order, with torch-off transits between them.

A job file is a problem file whose ``seams`` list replaces the single ``seam`` / ``torch`` / ``timing``
/ ``platform`` keys, plus a ``transit`` section. Every seam becomes an ordinary single-seam
:class:`Problem` (same robot, mount, workpiece, limits and solver settings), so everything that plans
one seam plans each seam of a job. A single-seam problem file is a job of one seam.

Frames and units: world (m), seams at the workpiece top; angles in radians.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import ProblemError
from ..model import UrdfArm
from ..paths import torch_axis
from .loader import (Limits, Problem, check_joint_count, entry_problem, joint_si, problem_from_dict, read_yaml_mapping,
                     validate_problem_file)
from .schema import TransitSection


@dataclass(frozen=True, eq=False)
class TransitLimits:
    """Kinematic limits of the moves between seams (SI). The baseline's ruckig moves run at them; the
    optimizer holds the speeds and accelerations (not the jerks, which the collocation leaves free)."""

    joint_speed: np.ndarray  # (n,) rad/s (m/s if prismatic), n the arm's joints
    joint_acceleration: np.ndarray  # (n,) rad/s² (m/s²)
    joint_jerk: np.ndarray  # (n,) rad/s³ (m/s³)
    platform_speed: float  # m/s, per world axis (x, y)
    platform_acceleration: float  # m/s², per world axis
    platform_jerk: float  # m/s³, per world axis
    yaw_rate: float  # rad/s
    yaw_acceleration: float  # rad/s²
    yaw_jerk: float  # rad/s³
    wheel_speed: float  # rad/s


@dataclass(frozen=True, eq=False)
class TransitSpec:
    """How the torch leaves one seam and reaches the next.

    After a seam the torch retracts ``retract_distance`` back along its axis, moves with its tip at least
    ``lift_height`` above the workpiece top, and approaches the next seam's start along that seam's
    torch axis over the same distance. ``nodes`` collocation intervals per transit (shared by retract,
    move and approach); each transit's duration is free in [``min_duration``, ``max_duration``] s."""

    lift_height: float  # m
    retract_distance: float  # m
    min_duration: float  # s
    max_duration: float  # s
    nodes: int
    limits: TransitLimits


@dataclass(frozen=True, eq=False)
class Job:
    """A resolved weld job: ``seams`` in welding order (each a complete single-seam problem) and the
    transit settings (None for a job of one seam)."""

    name: str
    description: str
    source: Path | None
    seams: tuple[Problem, ...]
    transit: TransitSpec | None
    spec: object  # the validated ProblemFile

    @property
    def single(self) -> bool:
        """A job of one seam: planned exactly as that seam's problem."""
        return len(self.seams) == 1

    @property
    def model(self):
        return self.seams[0].model

    @property
    def limits(self):
        return self.seams[0].limits

    @property
    def workpiece(self):
        return self.seams[0].workpiece

    @property
    def solver(self):
        return self.seams[0].solver

    @property
    def mount_offset(self) -> np.ndarray:
        return self.seams[0].mount_offset

    @property
    def welding_time(self) -> float:
        """s, the seams' fixed time laws summed."""
        return float(sum(p.duration for p in self.seams))

    def with_mount(self, offset, free: bool | None = None) -> Job:
        """The same job with another mount offset (m) for every seam, e.g. for a design study."""
        from dataclasses import replace

        return replace(self, seams=tuple(p.with_mount(offset, free) for p in self.seams))


def torch_axis_at(problem: Problem, s: float) -> np.ndarray:
    """The requested torch axis (3,), body to tip, at arclength ``s`` (m) of the problem's seam."""
    tangent = problem.seam.tangent(np.array([float(s)]))[0]
    return torch_axis(tangent, problem.surface_normal, problem.torch.work_angle, problem.torch.travel_angle)[0]


def retract_point(problem: Problem, distance: float) -> np.ndarray:
    """Torch tip (3,) m after retracting ``distance`` (m) back along the torch axis from the seam's end."""
    end = problem.seam.point(np.array([problem.seam.length]))[0]
    return end - distance * torch_axis_at(problem, problem.seam.length)


def approach_point(problem: Problem, distance: float) -> np.ndarray:
    """Torch tip (3,) m ``distance`` (m) back along the torch axis from the seam's start, where the
    approach to the seam begins."""
    start = problem.seam.point(np.array([0.0]))[0]
    return start - distance * torch_axis_at(problem, 0.0)


def transit_endpoints(job: Job) -> list[tuple[np.ndarray, np.ndarray]]:
    """For each transit i (seam i to seam i + 1): the retract point after seam i and the approach point
    before seam i + 1 (torch tip, world, m). Empty for a job of one seam."""
    if job.transit is None:
        return []
    d = job.transit.retract_distance
    return [(retract_point(a, d), approach_point(b, d)) for a, b in zip(job.seams[:-1], job.seams[1:])]


# The SCORBOT's transit joint limits when the file gives none, q1..q5 [E] (no source gives them).
SCORBOT_TRANSIT_ACCELERATION_DEG_S2 = (30.0, 30.0, 30.0, 60.0, 60.0)
SCORBOT_TRANSIT_JERK_DEG_S3 = (150.0, 150.0, 150.0, 300.0, 300.0)
# Any other arm's, derived from its transit joint speeds [E]: a joint reaches its speed in RISE_TIME and
# its acceleration in RISE_TIME / 5 (the SCORBOT's jerk-to-acceleration ratio, 5 /s).
SPEED_RISE_TIME = 1.0  # s
ACCELERATION_RISE_TIME = 0.2  # s


def joint_unit(kind: str, power: int) -> str:
    """The unit of a joint's position (``power`` 0) or its ``power``-th time derivative in a message:
    degrees for a revolute or continuous joint, m for a prismatic one."""
    base = "m" if kind == "prismatic" else "deg"
    return base if power == 0 else f"{base}/s" if power == 1 else f"{base}/s^{power}"


def _transit_joints(values, key: str, model, kinds, where) -> np.ndarray | None:
    """Per-joint transit limits given under ``transit.limits.<key>`` in SI (None when not given); one a joint."""
    if values is None:
        return None
    try:
        check_joint_count(values, f"transit.limits.{key}", model)
    except ProblemError as exc:
        raise ProblemError(f"{where}: {exc}") from None
    return joint_si(values, kinds)


def default_transit_joint_limits(model, joint_speed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Joint accelerations and jerks (n,) (rad/s², rad/s³; m/s², m/s³ if prismatic) of the transits when the
    file gives none: the SCORBOT's [E]; an arm from its URDF, derived from its transit ``joint_speed`` (n,)
    by :data:`SPEED_RISE_TIME` and :data:`ACCELERATION_RISE_TIME` [E]."""
    if not isinstance(model.arm, UrdfArm):
        return (np.deg2rad(np.array(SCORBOT_TRANSIT_ACCELERATION_DEG_S2)),
                np.deg2rad(np.array(SCORBOT_TRANSIT_JERK_DEG_S3)))
    acceleration = np.asarray(joint_speed, float) / SPEED_RISE_TIME
    return acceleration, acceleration / ACCELERATION_RISE_TIME


def build_transit(spec: TransitSection, limits: Limits, where, model) -> TransitSpec:
    """The transit settings in SI (radians; m for a prismatic joint), defaults from the problem's limits
    (the robot ``model``'s, with the ``limits`` section's overrides); a per-joint key with other than one
    value per arm joint, or a speed above those limits, is an error naming the key."""
    lim = spec.limits
    kinds = model.arm.joint_kinds
    robot_speed = np.asarray(limits.joint_speed, float)
    joint_speed = _transit_joints(lim.joint_speed_deg_s, "joint_speed_deg_s", model, kinds, where)
    if joint_speed is None:
        joint_speed = robot_speed.copy()
    else:
        for j in range(len(joint_speed)):
            if joint_speed[j] > robot_speed[j] * (1 + 1e-12):
                unit = joint_unit(kinds[j], 1)
                shown = robot_speed[j] if kinds[j] == "prismatic" else np.rad2deg(robot_speed[j])
                raise ProblemError(
                    f"{where}: transit.limits.joint_speed_deg_s[{j}]: {lim.joint_speed_deg_s[j]:g} {unit} exceeds "
                    f"q{j + 1}'s joint speed limit {shown:.4g} {unit}")
    default_acc, default_jerk = default_transit_joint_limits(model, joint_speed)
    acceleration = _transit_joints(lim.joint_acceleration_deg_s2, "joint_acceleration_deg_s2", model, kinds, where)
    jerk = _transit_joints(lim.joint_jerk_deg_s3, "joint_jerk_deg_s3", model, kinds, where)
    acceleration = default_acc if acceleration is None else acceleration
    if jerk is None:  # an arm from its URDF: reached in the rise time from the acceleration in force
        jerk = default_jerk if not isinstance(model.arm, UrdfArm) else acceleration / ACCELERATION_RISE_TIME
    if lim.wheel_speed is None:
        wheel_speed = float(limits.wheel_speed)
    else:
        wheel_speed = float(lim.wheel_speed)
        if wheel_speed > limits.wheel_speed * (1 + 1e-12):
            raise ProblemError(f"{where}: transit.limits.wheel_speed: {wheel_speed:g} rad/s exceeds the wheel speed "
                               f"limit {limits.wheel_speed:.4g} rad/s")
    return TransitSpec(
        lift_height=float(spec.lift_height), retract_distance=float(spec.retract_distance),
        min_duration=float(spec.min_duration), max_duration=float(spec.max_duration), nodes=int(spec.nodes),
        limits=TransitLimits(
            joint_speed=joint_speed,
            joint_acceleration=acceleration,
            joint_jerk=jerk,
            platform_speed=float(lim.platform_speed), platform_acceleration=float(lim.platform_acceleration),
            platform_jerk=float(lim.platform_jerk), yaw_rate=float(np.deg2rad(lim.yaw_rate_deg_s)),
            yaw_acceleration=float(np.deg2rad(lim.yaw_acceleration_deg_s2)),
            yaw_jerk=float(np.deg2rad(lim.yaw_jerk_deg_s3)), wheel_speed=wheel_speed,
        ),
    )


def seam_label(spec, index: int) -> str:
    """``seams[i]`` with the entry's name, for messages."""
    name = spec.seams[index].name if spec.seams is not None else None
    return f"seams[{index}]" + (f" ({name})" if name else "")


def check_lift(job: Job, where) -> None:
    """Every retract (after each seam but the last) and approach (before each seam but the first) of
    ``retract_distance`` along the torch axis must raise the tip by at least ``lift_height``."""
    tr = job.transit
    if tr is None:
        return
    n = len(job.seams)
    for i, problem in enumerate(job.seams):
        ends = ([("start", 0.0)] if i > 0 else []) + ([("end", problem.seam.length)] if i < n - 1 else [])
        for end, s in ends:
            axis = torch_axis_at(problem, s)
            lift = -float(axis[2])  # tip rise per metre moved back along the axis
            rise = tr.retract_distance * lift
            if rise >= tr.lift_height * (1 - 1e-9):
                continue
            tilt = np.rad2deg(np.arccos(np.clip(lift, -1.0, 1.0)))
            move = "retract from" if end == "end" else "approach to"
            if lift <= 1e-9:
                need = "no retract distance lifts the tip (the torch axis does not point down)"
            else:
                need = f"transit.retract_distance must be at least {tr.lift_height / lift:.4g} m"
            raise ProblemError(
                f"{where}: {seam_label(job.spec, i)}: at its {end} the torch is tilted {tilt:.1f} deg from vertical, "
                f"so the {move} it along the torch axis over transit.retract_distance {tr.retract_distance:g} m "
                f"raises the tip {rise:.4g} m, less than transit.lift_height {tr.lift_height:g} m; {need}")


def job_from_dict(data: dict, source: str | Path | None = None) -> Job:
    """Validate and resolve a job mapping (``seams``) or a single-seam problem mapping (a job of one
    seam, whose problem is exactly :func:`~omniwmr_opt.problem.problem_from_dict`'s). ``source`` names
    it in error messages and is the folder relative paths are read from."""
    where = source if source is not None else "problem"
    spec = validate_problem_file(data, source)
    src = Path(source) if source is not None else None
    if spec.seams is None or len(spec.seams) == 1:
        # a job of one seam: that seam's problem, planned as a problem (no transits)
        problem = problem_from_dict(data, source)
        if spec.seams is not None:
            build_transit(spec.transit or TransitSection(), problem.limits, where, problem.model)  # still checked
        return Job(name=spec.name, description=spec.description, source=src, seams=(problem,), transit=None,
                   spec=spec)
    n = len(spec.seams)
    seams = []
    for i, entry in enumerate(spec.seams):
        label = f"seam {i} of {n}" + (f": {entry.name}" if entry.name else "")
        description = f"{spec.description} ({label})" if spec.description else label
        seams.append(entry_problem(data, i, source, name=f"{spec.name}.seam{i}", description=description))
    transit = build_transit(spec.transit or TransitSection(), seams[0].limits, where, seams[0].model)
    job = Job(name=spec.name, description=spec.description, source=src, seams=tuple(seams), transit=transit,
              spec=spec)
    check_lift(job, where)
    elbows = sorted({p.torch.elbow for p in seams})
    if len(elbows) > 1:  # a transit cannot flip the elbow through its straight posture on the way
        raise ProblemError(f"{where}: every seam of a job must weld with the same torch.elbow; got {elbows}")
    check_job_transcription(seams[0].solver.transcription, where)
    return job


def check_job_transcription(transcription: str, where: str) -> None:
    """Raise :class:`ProblemError` unless ``transcription`` (``solver.transcription``) is one a job of
    several seams can be transcribed by: Hermite–Simpson only."""
    if transcription != "hermite_simpson":
        raise ProblemError(f"{where}: solver.transcription: a job of several seams is transcribed by Hermite–Simpson "
                           f"only (its transits' free durations); got {transcription!r}")


def load_job(path: str | Path) -> Job:
    """Read, validate and resolve a job (or single-seam problem) YAML file."""
    return job_from_dict(read_yaml_mapping(path), source=path)

"""Read problem files: YAML -> validated :class:`ProblemFile` -> resolved :class:`Problem`.

Every failure is a one-line :class:`ProblemError` naming the file, the field and what was expected.
A file with ``seams`` (a job) resolves here only when it lists one seam; :func:`omniwmr_opt.problem.load_job`
resolves jobs of several.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml
from pydantic import ValidationError

from ..errors import ModelError, ProblemError, format_validation_error
from ..model import DEFAULT_MODEL_PATH, RobotModel, load_robot_model
from ..paths import Seam, TimeLaw, arc_seam, line_seam, polyline_seam, rest_to_rest, stationary
from ..paths.seam import CONNECT_TOL, CORNER_TOL
from ..plan import read_table
from .schema import SEAM_KEYS, ProblemFile, SolverSection, angle_value


@dataclass(frozen=True, eq=False)
class Limits:
    """Limits a plan must respect (SI): the robot model's, with the problem's overrides applied."""

    joint_position: np.ndarray  # (n, 2) rad (m if prismatic; ±inf for continuous joints); n = 5 for the SCORBOT
    joint_speed: np.ndarray  # (n,) rad/s (m/s if prismatic)
    joint_torque: np.ndarray  # (n,) N·m (N if prismatic)
    wheel_speed: float  # rad/s
    wheel_torque: float  # N·m
    reach_margin: float  # m
    min_normal_load: float  # N
    keepout_clearance: float  # m
    joint_kinds: tuple[str, ...] = ()  # the arm's, chain order (revolute / continuous / prismatic); () all revolute


@dataclass(frozen=True, eq=False)
class Workpiece:
    """Top surface at ``height`` (m); footprint ``x`` × ``y`` in the world (m)."""

    height: float
    x: tuple[float, float]
    y: tuple[float, float]
    thickness: float | None = None


@dataclass(frozen=True, eq=False)
class TorchSpec:
    """Requested torch orientation (rad) and arm configuration."""

    work_angle: float
    travel_angle: float
    roll: float
    elbow: str


@dataclass(frozen=True, eq=False)
class PlatformMotion:
    """The baseline's platform motion: a path of the platform centre (z = 0), a law along it, a heading."""

    path: Seam | None  # None: stationary at ``start``
    start: np.ndarray  # (2,) m
    law: TimeLaw
    yaw: float  # rad

    def describe(self) -> str:
        if self.path is None:
            return f"given: stationary at {self.start.tolist()} m, yaw {np.rad2deg(self.yaw):.1f} deg"
        return (f"given: {self.path.n_segments}-segment path of {self.path.length * 1e3:.1f} mm, "
                f"yaw {np.rad2deg(self.yaw):.1f} deg")

    def pose(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Pose (x, y, yaw) and its first/second derivatives at times t: three (N, 3) arrays."""
        t = np.atleast_1d(np.asarray(t, float))
        pose = np.zeros((len(t), 3))
        rate, acc = np.zeros_like(pose), np.zeros_like(pose)
        pose[:, 2] = self.yaw
        if self.path is None:
            pose[:, :2] = self.start
            return pose, rate, acc
        s, sd, sdd = self.law.sample(t)
        tangent = self.path.tangent(s)[:, :2]
        pose[:, :2] = self.path.point(s)[:, :2]
        # the law stops at every corner, so the path's curvature never meets a non-zero speed there;
        # on straight segments the tangent is constant and these are exact
        rate[:, :2] = sd[:, None] * tangent
        acc[:, :2] = sdd[:, None] * tangent
        return pose, rate, acc


@dataclass(frozen=True, eq=False)
class Problem:
    """A resolved weld job. ``seam`` is in the world (m) at the workpiece height."""

    name: str
    description: str
    source: Path | None
    model: RobotModel
    mount_offset: np.ndarray  # (2,) m, platform frame
    mount_free: bool
    mount_bounds: np.ndarray  # (2, 2) m: [[x_lo, x_hi], [y_lo, y_hi]]
    workpiece: Workpiece
    seam: Seam
    surface_normal: np.ndarray  # (3,)
    torch: TorchSpec
    seam_law: TimeLaw
    platform: PlatformMotion | None  # None: no given path, the platform is placed automatically
    limits: Limits
    baseline_knots: int
    solver: SolverSection
    output_directory: str | None
    plots: bool
    export_rate: float | None
    spec: ProblemFile

    @property
    def duration(self) -> float:
        """s."""
        return float(self.seam_law.duration)

    def with_mount(self, offset, free: bool | None = None) -> Problem:
        """The same problem with another mount offset (m), e.g. for a design study."""
        from dataclasses import replace

        return replace(self, mount_offset=np.asarray(offset, float),
                       mount_free=self.mount_free if free is None else free)

    def scaled_in_time(self, factor: float) -> Problem:
        """The same weld ``factor`` = s times faster: every time law compressed by s in time.

        The seam's timing becomes duration/s (or travel_speed·s), max_speed·s, max_acceleration·s²,
        max_jerk·s³, and the given platform path's law the same (max_speed·s, max_acceleration·s²,
        max_jerk·s³, its duration being the seam's). A time-optimal or duration-stretched ruckig profile
        under limits scaled like this is the original profile with t → s·t, so the scaled laws are
        s'(t) = s(s·t): every path (torch, platform, and the baseline's arm joints, splined through the
        same IK postures at the knot times t/s) is the same, every velocity is ·s, every acceleration ·s².
        Limits, tolerances and the geometry are the robot's and the problem's, unchanged; s = 1 is the
        problem as given.

        ``solver.smoothness`` needs no scaling: the optimizer divides it by the torch tip's own mean
        square acceleration, which grows as s⁴ like the regularizer it weighs."""
        s = float(factor)
        if not np.isfinite(s) or s <= 0:
            raise ValueError(f"time-scaling factor must be a finite number > 0, got {factor}")
        spec = self.spec
        # the file as written (unset fields keep their defaults), so the scaled problem re-validates and
        # resolves exactly as the original did
        data = spec.model_dump(exclude_unset=True)
        timing = data["timing"]
        if spec.timing.duration is not None:
            timing["duration"] = spec.timing.duration / s
        else:
            timing["travel_speed"] = spec.timing.travel_speed * s
        timing.update(max_speed=spec.timing.max_speed * s, max_acceleration=spec.timing.max_acceleration * s**2,
                      max_jerk=spec.timing.max_jerk * s**3)
        if spec.platform.path is not None:
            # the given platform path's own law (a stationary platform's one-point path is scaled too, to
            # no effect); without a path the platform is placed automatically, with no limits of its own
            data["platform"].update(max_speed=spec.platform.max_speed * s,
                                    max_acceleration=spec.platform.max_acceleration * s**2,
                                    max_jerk=spec.platform.max_jerk * s**3)
        if s != 1.0:
            data["description"] = f"{spec.description} (time laws {s:g}x faster)".strip()
        return problem_from_dict(data, self.source)


def read_yaml_mapping(path: str | Path) -> dict:
    """Parse a YAML file that must hold a mapping; one-line :class:`ProblemError` otherwise."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ProblemError(f"{path}: cannot read ({exc.strerror})") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or "syntax error"
        raise ProblemError(f"{path}: malformed YAML{where}: {problem}") from None
    if not isinstance(data, dict):
        raise ProblemError(f"{path}: expected a mapping of problem keys at the top level")
    return data


def resolve_robot(spec, source: str | Path | None) -> RobotModel:
    """The robot model a problem names: the default or a YAML path (relative to the problem file), its
    arm replaced by ``robot.arm`` (a URDF, relative to the problem file) when that is given."""
    base = Path(source).parent if source is not None else Path.cwd()
    model_path = DEFAULT_MODEL_PATH if spec.model == "default" else base / spec.model
    arm = None
    if spec.arm is not None:
        for key in ("arm", "torch"):
            if key in spec.overrides:
                raise ProblemError(f"{source}: robot.overrides.{key}: robot.arm replaces the model's arm and torch; "
                                   "give the arm's limits, inertias and tool under robot.arm")
        arm = spec.arm.model_dump(exclude_unset=True)
    try:
        return load_robot_model(model_path, spec.overrides, arm=arm, arm_base_dir=base)
    except ModelError as exc:
        raise ProblemError(f"{source}: robot: {exc}") from None


def simplify_points(points, min_distance: float = CONNECT_TOL, min_turn: float = CORNER_TOL) -> np.ndarray:
    """A polyline's vertices (M, k) without repeats and straight-through vertices.

    A point closer than ``min_distance`` (m) to the last kept one is dropped; a kept vertex where the
    direction turns by less than ``min_turn`` (rad) is merged into one segment with the next (the
    direction compared is that of the merged segment, so a slow drift cannot accumulate). Reversals
    (a turn of π) are kept: the seam's validation reports them."""
    pts = np.asarray(points, float)
    kept = [pts[0]]
    for p in pts[1:]:
        if np.linalg.norm(p - kept[-1]) < min_distance:
            continue
        if len(kept) >= 2:
            a, b = kept[-1] - kept[-2], p - kept[-1]
            turn = np.arctan2(np.linalg.norm(np.cross(a, b)) if len(a) == 3 else abs(a[0] * b[1] - a[1] * b[0]),
                              np.dot(a, b))
            if turn < min_turn:
                kept[-1] = p
                continue
        kept.append(p)
    return np.array(kept)


def read_seam_points(path: str | Path, columns: tuple[str, str] = ("x", "y")) -> np.ndarray:
    """The world x, y (m) of a CSV seam (columns named ``columns``), simplified by :func:`simplify_points`:
    an (M, 2) array, M >= 2. Errors are one-line :class:`ProblemError` naming the file."""
    path = Path(path)
    table = read_table(path)
    for axis, col in zip("xy", columns):
        if col not in table:
            raise ProblemError(f"{path}: no column {col!r} for the seam's world {axis} "
                               f"(columns: {', '.join(repr(c) for c in table)})")
    raw = np.column_stack([table[columns[0]], table[columns[1]]])
    pts = simplify_points(raw)
    if len(pts) < 2:
        raise ProblemError(f"{path}: a seam needs at least 2 distinct points, got {len(pts)} "
                           f"(of {len(raw)} rows, repeated points dropped)")
    return pts


def _seam_piece(spec, height: float, base_dir: Path) -> Seam:
    lift = lambda p: (p[0], p[1], height)  # noqa: E731
    if spec.type == "line":
        return line_seam(lift(spec.start), lift(spec.end))
    if spec.type == "polyline":
        return polyline_seam([lift(p) for p in spec.points])
    if spec.type == "csv":
        return polyline_seam([lift(p) for p in read_seam_points(base_dir / spec.file, spec.columns)])
    return arc_seam(lift(spec.center), spec.radius, angle_value(spec, "start_angle"), angle_value(spec, "sweep"))


def base_directory(source: str | Path | None) -> Path:
    """The folder relative paths of a problem are read from: its file's, or the working directory."""
    return Path(source).parent if source is not None else Path.cwd()


def build_seam(spec, height: float, base_dir: str | Path | None = None) -> Seam:
    """The seam a problem describes, in the world at the workpiece height; CSV files are read relative
    to ``base_dir`` (default: the working directory)."""
    base = Path(base_dir) if base_dir is not None else Path.cwd()
    if spec.type != "sequence":
        return _seam_piece(spec, height, base)
    pieces = [_seam_piece(p, height, base) for p in spec.parts]
    return Seam(tuple(seg for piece in pieces for seg in piece.segments))


def check_joint_count(values, key: str, model: RobotModel) -> None:
    """Raise :class:`ProblemError` unless the per-joint ``values`` given under ``key`` (its full name, e.g.
    ``limits.joint_speed_deg_s``) are one per arm joint; None (not given) passes."""
    n = model.arm.n_joints
    if values is not None and len(values) != n:
        raise ProblemError(f"{key}: {len(values)} values for an arm of {n} joints "
                           f"({', '.join(model.arm.joint_names)})")


def joint_si(values, kinds) -> np.ndarray:
    """Per-joint values (n,) or (n, 2) written under a ``_deg`` key, in SI: degrees to radians for the revolute
    and continuous joints of ``kinds`` (the arm's joint kinds); a prismatic joint's are already in m (m/s,
    m/s², m/s³) and are kept as written."""
    v = np.array(values, float)
    prismatic = np.array([k == "prismatic" for k in kinds]).reshape((-1,) + (1,) * (v.ndim - 1))
    return np.where(prismatic, v, np.deg2rad(v))


def _check_joint_count(spec, model: RobotModel) -> None:
    """Per-joint overrides must give one value per arm joint."""
    for key in ("joint_position_deg", "joint_speed_deg_s", "joint_torque"):
        check_joint_count(getattr(spec, key), f"limits.{key}", model)


def build_limits(spec, model: RobotModel) -> Limits:
    _check_joint_count(spec, model)
    arm, plat = model.arm, model.platform
    return Limits(
        joint_position=joint_si(spec.joint_position_deg, arm.joint_kinds) if spec.joint_position_deg else arm.position_limits,
        joint_speed=joint_si(spec.joint_speed_deg_s, arm.joint_kinds) if spec.joint_speed_deg_s else arm.speed_limits,
        joint_torque=np.array(spec.joint_torque) if spec.joint_torque else arm.torque_limits,
        wheel_speed=spec.wheel_speed or plat.wheel_speed_limit,
        wheel_torque=spec.wheel_torque or plat.wheel_torque_limit,
        reach_margin=arm.reach_margin if spec.reach_margin is None else spec.reach_margin,
        min_normal_load=spec.min_normal_load,
        keepout_clearance=spec.keepout_clearance,
        joint_kinds=tuple(arm.joint_kinds),
    )


def _limits_of(spec, model: RobotModel, where) -> Limits:
    try:
        return build_limits(spec, model)
    except ProblemError as exc:
        raise ProblemError(f"{where}: {exc}") from None


def build_platform_motion(spec, duration: float) -> PlatformMotion | None:
    """The given platform motion; None when the file gives no path (automatic placement)."""
    if spec.path is None:
        return None
    yaw = angle_value(spec, "yaw", 0.0)
    start = np.array(spec.path[0], float)
    if spec.motion == "stationary":
        return PlatformMotion(None, start, stationary(duration), yaw)
    path = polyline_seam([(p[0], p[1], 0.0) for p in spec.path])
    law = rest_to_rest(path.segment_lengths, spec.max_speed, spec.max_acceleration, spec.max_jerk, duration)
    return PlatformMotion(path, start, law, yaw)


def _entry_location(loc: tuple) -> tuple:
    """An error location that reads ``seams[2].timing`` instead of ``seams.2.timing``."""
    return (f"seams[{loc[1]}]",) + loc[2:] if len(loc) >= 2 and loc[0] == "seams" and isinstance(loc[1], int) else loc


def validate_problem_file(data: dict, source: str | Path | None = None) -> ProblemFile:
    """The validated :class:`ProblemFile` of a mapping; one-line :class:`ProblemError` naming ``source``."""
    where = source if source is not None else "problem"
    try:
        return ProblemFile(**data)
    except ValidationError as exc:
        raise ProblemError(format_validation_error(exc, where, _entry_location)) from None


def entry_data(data: dict, index: int, name: str | None = None, description: str | None = None) -> dict:
    """The single-seam problem mapping of seam ``index`` of a job mapping: the file's shared sections with
    that entry's seam, torch, timing and platform at the top level (``name``/``description`` replace the
    file's when given)."""
    entry = data["seams"][index]
    out = {k: v for k, v in data.items() if k not in ("seams", "transit")}
    out.update({k: entry[k] for k in SEAM_KEYS if k in entry})
    if name is not None:
        out["name"] = name
    if description is not None:
        out["description"] = description
    return out


def entry_message(message: str, where, index: int) -> str:
    """A single-seam problem's error message as one of a job's: its per-seam keys (seam, torch, timing,
    platform) become ``seams[index].<key>``; messages about the shared sections stay as they are."""
    pattern = rf"(^|; ){re.escape(str(where))}: ({'|'.join(SEAM_KEYS)})\b(?=[.:])"
    return re.sub(pattern, lambda m: f"{m.group(1)}{where}: seams[{index}].{m.group(2)}", message)


def entry_problem(data: dict, index: int, source: str | Path | None = None, name: str | None = None,
                  description: str | None = None) -> Problem:
    """The resolved single-seam problem of seam ``index`` of a (validated) job mapping; its errors name
    the entry (``seams[index].timing: ...``)."""
    where = source if source is not None else "problem"
    try:
        return problem_from_dict(entry_data(data, index, name, description), source)
    except ProblemError as exc:
        raise ProblemError(entry_message(str(exc), where, index)) from None


def problem_from_dict(data: dict, source: str | Path | None = None) -> Problem:
    """Validate and resolve a problem mapping; ``source`` names it in error messages.

    A job mapping (``seams``) of one seam gives that seam's problem, exactly as if its keys were written
    at the top level; a job of several seams is an error (plan it with :func:`~omniwmr_opt.problem.load_job`)."""
    where = source if source is not None else "problem"
    spec = validate_problem_file(data, source)
    if spec.seams is not None:
        if len(spec.seams) > 1:
            raise ProblemError(f"{where}: a job of {len(spec.seams)} seams; plan it as a job "
                               "(omniwmr_opt.problem.load_job)")
        return entry_problem(data, 0, source)
    model = resolve_robot(spec.robot, source)
    mount = np.array(spec.mount.offset if spec.mount.offset is not None else model.mount_offset, float)
    bounds_spec = spec.mount.bounds or model.platform.mount_bounds
    bounds = np.array([bounds_spec.x, bounds_spec.y], float)
    if np.any(mount < bounds[:, 0]) or np.any(mount > bounds[:, 1]):
        raise ProblemError(f"{where}: mount.offset {mount.tolist()} m lies outside the mount bounds "
                           f"x {bounds[0].tolist()}, y {bounds[1].tolist()} m")
    try:
        seam = build_seam(spec.seam, spec.workpiece.height, base_directory(source))
    except (ValueError, ProblemError) as exc:
        raise ProblemError(f"{where}: seam: {exc}") from None
    timing = spec.timing
    try:
        if timing.duration is not None:
            law = rest_to_rest(seam.segment_lengths, timing.max_speed, timing.max_acceleration, timing.max_jerk,
                               timing.duration)
        else:
            law = rest_to_rest(seam.segment_lengths, timing.travel_speed, timing.max_acceleration, timing.max_jerk)
    except ValueError as exc:
        raise ProblemError(f"{where}: timing: {exc}") from None
    try:
        platform = build_platform_motion(spec.platform, law.duration)
    except ValueError as exc:
        raise ProblemError(f"{where}: platform: {exc}") from None
    torch = TorchSpec(angle_value(spec.torch, "work_angle", np.pi / 2),
                      angle_value(spec.torch, "travel_angle", 0.0), spec.torch.roll, spec.torch.elbow)
    return Problem(
        name=spec.name, description=spec.description, source=Path(source) if source is not None else None,
        model=model, mount_offset=mount, mount_free=spec.mount.free, mount_bounds=bounds,
        workpiece=Workpiece(spec.workpiece.height, spec.workpiece.x, spec.workpiece.y, spec.workpiece.thickness),
        seam=seam, surface_normal=np.array([0.0, 0.0, 1.0]), torch=torch, seam_law=law, platform=platform,
        limits=_limits_of(spec.limits, model, where), baseline_knots=spec.baseline.knots, solver=spec.solver,
        output_directory=spec.output.directory, plots=spec.output.plots, export_rate=spec.output.export_rate,
        spec=spec,
    )


def load_problem(path: str | Path) -> Problem:
    """Read, validate and resolve a problem YAML file."""
    return problem_from_dict(read_yaml_mapping(path), source=path)

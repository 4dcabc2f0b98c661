"""The problem file format (YAML), as pydantic models: what a user may write, with types and bounds.

Validation only; :mod:`omniwmr_opt.problem.loader` turns a validated file into model objects.
SI units (m, s, rad, N, N·m). Angles are radians unless the key ends in ``_deg``; each angle may be
given either way, not both. ``python -m omniwmr_opt.problem.schema`` prints the JSON Schema (shipped
as ``problems/problem.schema.json``) so editors can check problem files as they are typed.
"""

from __future__ import annotations

import json
import math
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator
from pydantic_core import PydanticCustomError

from ..model import UrdfArmSpec

Positive = Annotated[float, Field(gt=0)]
NonNegative = Annotated[float, Field(ge=0)]
Vec2 = tuple[float, float]
Interval = tuple[float, float]

# An angle in radians larger than this is almost surely degrees written under a radian key.
_MAX_PLAUSIBLE_RAD = 2 * math.pi + 1e-9


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


def _one_angle(obj, key: str, required: bool = True, default: float | None = None,
               limit: float = _MAX_PLAUSIBLE_RAD) -> None:
    """Check that exactly one of ``key`` (rad) / ``key_deg`` is given and that radians look like radians."""
    rad, deg = getattr(obj, key), getattr(obj, key + "_deg")
    if rad is not None and deg is not None:
        raise ValueError(f"give {key} (rad) or {key}_deg (degrees), not both")
    if rad is None and deg is None and required and default is None:
        raise ValueError(f"{key} is required, in radians ({key}) or degrees ({key}_deg)")
    if rad is not None and abs(rad) > limit:
        raise ValueError(f"{key} = {rad} is in radians and looks like degrees; write {key}_deg: {rad}")


def angle_value(obj, key: str, default: float | None = None) -> float | None:
    """The angle ``key`` of a validated section, in radians."""
    rad, deg = getattr(obj, key), getattr(obj, key + "_deg")
    if rad is not None:
        return float(rad)
    if deg is not None:
        return math.radians(deg)
    return default


def _ordered(interval: Interval, what: str) -> None:
    if not interval[0] < interval[1]:
        raise ValueError(f"{what} must be [low, high] with low < high, got {list(interval)}")


def _ordered_xy(section):
    """Validate a section's ``x`` and ``y`` intervals; returns the section."""
    _ordered(section.x, "x")
    _ordered(section.y, "y")
    return section


class RobotSection(_Section):
    """Which robot: a model YAML (``default`` = the shipped SCORBOT-on-Mecanum) plus overrides, and
    optionally another arm from its URDF on that model's platform."""

    model: str = Field("default", description="'default' or a model YAML path, relative to the problem file")
    overrides: dict = Field(default_factory=dict, description="nested keys of the model YAML to replace")
    arm: UrdfArmSpec | None = Field(None, description="an arm from its URDF (path relative to the problem file) "
                                                      "replacing the model's arm and torch")


class BoundsSection(_Section):
    x: Interval = Field(description="m, platform frame")
    y: Interval = Field(description="m, platform frame")

    @model_validator(mode="after")
    def _check(self):
        return _ordered_xy(self)


class MountSection(_Section):
    """The arm's mount offset on the deck (m, platform frame): fixed, or free within bounds."""

    offset: Vec2 | None = Field(None, description="m; default: the robot model's mount_offset")
    free: bool = Field(False, description="let the optimizer choose the offset within bounds")
    bounds: BoundsSection | None = Field(None, description="m; default: the model's mount_bounds")


class WorkpieceSection(_Section):
    """The plates: top surface at ``height`` above the floor, footprint [x] x [y] in the world (m)."""

    height: Positive = Field(description="m, seam plane above the floor")
    x: Interval = Field(description="m, world footprint of the workpiece (for the platform keep-out)")
    y: Interval = Field(description="m, world footprint of the workpiece")
    thickness: Positive | None = Field(None, description="m, plate thickness (informative)")

    @model_validator(mode="after")
    def _check(self):
        return _ordered_xy(self)


class LineSeamSpec(_Section):
    type: Literal["line"]
    start: Vec2 = Field(description="m, world x, y")
    end: Vec2 = Field(description="m, world x, y")


class PolylineSeamSpec(_Section):
    type: Literal["polyline"]
    points: list[Vec2] = Field(min_length=2, description="m, world x, y, in welding order")


class ArcSeamSpec(_Section):
    type: Literal["arc"]
    center: Vec2 = Field(description="m, world x, y")
    radius: Positive = Field(description="m")
    start_angle: float | None = Field(None, description="rad about +z from world +x")
    start_angle_deg: float | None = None
    sweep: float | None = Field(None, description="rad, signed (+ = counter-clockwise)")
    sweep_deg: float | None = None

    @model_validator(mode="after")
    def _check(self):
        _one_angle(self, "start_angle")
        _one_angle(self, "sweep")
        return self


class CsvSeamSpec(_Section):
    """A polyline read from a CSV table (header row, one point per row), e.g. exported from CAD.

    Repeated consecutive points are dropped and consecutive collinear points merged, so a straight run
    of points is one segment (the time law stops at every polyline vertex)."""

    type: Literal["csv"]
    file: str = Field(description="CSV path, relative to the problem file's folder (the working directory when "
                                  "the problem has no file)")
    columns: tuple[str, str] = Field(("x", "y"), description="names of the columns holding world x and y, m, "
                                                             "in welding order")


SimpleSeamSpec = Annotated[LineSeamSpec | PolylineSeamSpec | ArcSeamSpec | CsvSeamSpec, Field(discriminator="type")]


class SequenceSeamSpec(_Section):
    type: Literal["sequence"]
    parts: list[SimpleSeamSpec] = Field(min_length=1, description="pieces welded one after the other")


SeamSpec = Annotated[LineSeamSpec | PolylineSeamSpec | ArcSeamSpec | CsvSeamSpec | SequenceSeamSpec,
                     Field(discriminator="type")]


class TorchSection(_Section):
    """Torch orientation relative to the seam and the arm configuration."""

    work_angle: float | None = Field(None, description="rad between torch and plate, across the seam")
    work_angle_deg: float | None = Field(None, description="degrees; 90 = perpendicular to the plate")
    travel_angle: float | None = Field(None, description="rad, push (+) / drag (-) along the seam")
    travel_angle_deg: float | None = None
    roll: float = Field(0.0, description="rad, arm roll joint q5 (the torch is axisymmetric)")
    elbow: Literal["up", "down"] = "up"

    @model_validator(mode="after")
    def _check(self):
        _one_angle(self, "work_angle", default=math.pi / 2)
        _one_angle(self, "travel_angle", default=0.0)
        return self


class TimingSection(_Section):
    """Progress along the seam: jerk-limited, rest-to-rest (ruckig), constant speed while welding."""

    duration: Positive | None = Field(None, description="s, total welding time")
    travel_speed: Positive | None = Field(None, description="m/s, welding speed (instead of duration)")
    max_speed: Positive = Field(0.6, description="m/s, cap on the travel speed; SCORBOT manual path speed")
    max_acceleration: Positive = Field(0.05, description="m/s^2 along the seam")
    max_jerk: Positive = Field(0.5, description="m/s^3 along the seam")

    @model_validator(mode="after")
    def _check(self):
        if (self.duration is None) == (self.travel_speed is None):
            raise ValueError("give exactly one of duration (s) or travel_speed (m/s)")
        if self.travel_speed is not None and self.travel_speed > self.max_speed:
            raise ValueError(f"travel_speed {self.travel_speed} m/s exceeds max_speed {self.max_speed} m/s")
        return self


class PlatformSection(_Section):
    """The platform's motion for the baseline planner (the optimizer chooses its own). Without ``path``
    the platform is placed automatically (a base path along the seam, clear of the workpiece)."""

    motion: Literal["stationary", "line", "polyline"] = "stationary"
    path: list[Vec2] | None = Field(None, min_length=1,
                                    description="m, world x, y of the platform centre: 1 point if stationary, 2 "
                                                "for a line, >= 2 for a polyline; omit for automatic placement")
    yaw: float | None = Field(None, description="rad, constant heading (x forward)")
    yaw_deg: float | None = None
    max_speed: Positive = Field(0.5, description="m/s, cap for the platform's time law")
    max_acceleration: Positive = Field(0.1, description="m/s^2")
    max_jerk: Positive = Field(1.0, description="m/s^3")

    @model_validator(mode="after")
    def _check(self):
        _one_angle(self, "yaw", default=0.0)
        if self.path is None:
            if "motion" in self.model_fields_set or self.yaw is not None or self.yaw_deg is not None:
                raise ValueError("motion and yaw describe a given path; give path too, or omit all three for "
                                 "automatic placement")
            return self
        need = {"stationary": (1, 1), "line": (2, 2), "polyline": (2, 10**6)}[self.motion]
        if not need[0] <= len(self.path) <= need[1]:
            want = "1 point" if self.motion == "stationary" else "2 points" if self.motion == "line" else ">= 2 points"
            raise ValueError(f"motion '{self.motion}' needs path with {want}, got {len(self.path)}")
        return self


class BaselineSection(_Section):
    """The paper's method: IK at knots along the seam, a cubic spline per joint through them."""

    knots: int = Field(25, ge=4, description="IK samples, uniform in time (every seam corner is added)")


class LimitsSection(_Section):
    """Limits a plan must respect; unset ones come from the robot model."""

    reach_margin: NonNegative | None = Field(None, description="m, wrist centre inside the annulus")
    min_normal_load: float = Field(20.0, description="N, smallest allowed wheel load (tip-over margin)")
    keepout_clearance: NonNegative = Field(0.05, description="m, platform footprint to the workpiece")
    joint_position_deg: list[Interval] | None = Field(
        None, min_length=1, description="[low, high] per arm joint q1..qn (as many as the arm has): deg; m for a "
                                        "prismatic joint (not converted)")
    joint_speed_deg_s: list[Positive] | None = Field(
        None, min_length=1, description="per arm joint q1..qn: deg/s; m/s for a prismatic joint (not converted)")
    joint_torque: list[Positive] | None = Field(
        None, min_length=1, description="per arm joint q1..qn: N·m, link side; N for a prismatic joint")
    wheel_speed: Positive | None = Field(None, description="rad/s")
    wheel_torque: Positive | None = Field(None, description="N·m")

    @model_validator(mode="after")
    def _check(self):
        for i, lim in enumerate(self.joint_position_deg or ()):
            _ordered(lim, f"joint_position_deg[{i}]")
        return self


class WeightsSection(_Section):
    joints: NonNegative = 1.0
    wheels: NonNegative = 1.0
    time: NonNegative = Field(0.0, description="1/s: weight of the cycle time (the transits' free durations) beside "
                                               "the torque peaks; jobs only (a single seam's time is fixed)")


class SolverSection(_Section):
    """Settings of the direct-collocation optimizer."""

    transcription: Literal["hermite_simpson", "trapezoidal"] = "hermite_simpson"
    nodes: int = Field(60, ge=4, description="collocation intervals")
    seam_tolerance: Positive = Field(5e-5, description="m, torch tip to the scheduled seam point at every "
                                                      "collocation point; between points the error grows, and "
                                                      "the 10x verification grid must stay within 0.1 mm")
    angle_tolerance_deg: Positive = Field(5.0, description="deg, torch work/travel angle error")
    weights: WeightsSection = WeightsSection()
    smoothness: NonNegative = Field(0.0386748, description="share σ' of the regularizer σ'·(1/T)∫|q̈|²dt / (1/T)∫|p̈|²dt "
                                                        "(q̈ of all coordinates in SI, p̈ the scheduled torch tip's "
                                                        "acceleration): its value for a plan that accelerates as much "
                                                        "as the tip must, so it keeps its share of the torque "
                                                        "objective at every speed and size [E] (on a seam longer than "
                                                        "the arm's reach radius R, p̈ averaged over its densest "
                                                        "stretch of R/v); it makes the optimum unique "
                                                        "(docs/decisions/0021-smoothness-share.md, 0028)")
    max_iter: int = Field(500, ge=1)
    tol: Positive = 1e-6
    starts: Literal["auto", "single"] | list[Literal["given", "front", "left", "right", "rear"]] = Field(
        "auto", description="basins the optimizer starts from: 'auto' = the given platform path and an automatic "
                            "placement for every side of the workpiece and heading (front, left, right, rear facing "
                            "the work), screened by their static torques, the placement in the given path's own "
                            "basin not solved when the mount is fixed; 'single' = the given path only (else the "
                            "best placement); or a list of those names, each solved")
    branches: int = Field(1, ge=1, le=16, description="an arm from its URDF: IK branches tried per automatic "
                                                       "placement; 1 = the branch nearest the reference posture (the "
                                                       "one the screen ranks); more = each further distinct branch at "
                                                       "the first knot, continued along the seam, is a start of its "
                                                       "own, all solved (docs/decisions/0026-urdf-arm-placement.md). "
                                                       "The SCORBOT's branch is torch.elbow")


class OutputSection(_Section):
    directory: str | None = Field(None, description="default results/<name>")
    plots: bool = True
    export_rate: Positive | None = Field(None, description="Hz, also write the optimized plan resampled")
    animation: bool = Field(True, description="with plots: also write animation.gif, the plan in 3-D (both planners "
                                              "side by side when both run)")
    animation_fps: Positive = Field(10.0, description="frames per second of the animation")
    animation_speed: Positive | None = Field(None, description="playback speed-up over real time (default: the plan "
                                                               "plays in at most 10 s)")
    viewer: bool = Field(False, description="also write viewer.html, an interactive 3-D view that opens from disk "
                                            "(embeds plotly.js, about 5 MB per file)")
    simulate: bool = Field(False, description="single seam: also run each plan in closed loop in MuJoCo under every "
                                              "controller (<planner>/simulation/<controller>/) and put the path "
                                              "accuracy beside the torque peaks in comparison.md")


class SeamEntry(_Section):
    """One seam of a job: its geometry, torch, timing and the baseline's platform motion while welding it."""

    name: str | None = Field(None, description="optional label of the seam (reports and messages)")
    seam: SeamSpec
    torch: TorchSection = TorchSection()
    timing: TimingSection
    platform: PlatformSection = PlatformSection()


# Per-joint values of the arm, q1..qn: as many as the arm has joints (checked when the robot is known).
_Joints = Annotated[list[Positive], Field(min_length=1)]


class TransitLimitsSection(_Section):
    """Kinematic limits of the torch-off moves between seams. [E] marks estimates (no source gives them).

    The joint keys give one value per arm joint q1..qn (5 for the SCORBOT, an arm from its URDF as many as
    it has moving joints). Their names say degrees; a prismatic joint's entry is in m/s, m/s², m/s³ (SI,
    as its URDF limits; not converted)."""

    joint_speed_deg_s: _Joints | None = Field(None, description="deg/s per arm joint q1..qn (m/s if prismatic); "
                                                                "default: the robot's joint speed limits (limits "
                                                                "section)")
    joint_acceleration_deg_s2: _Joints | None = Field(
        None, description="deg/s^2 per arm joint q1..qn (m/s^2 if prismatic); default: the SCORBOT's "
                          "30, 30, 30, 60, 60 [E]; an arm from its URDF: its transit joint speed reached in 1 s [E]")
    joint_jerk_deg_s3: _Joints | None = Field(
        None, description="deg/s^3 per arm joint q1..qn (m/s^3 if prismatic); default: the SCORBOT's "
                          "150, 150, 150, 300, 300 [E]; an arm from its URDF: its transit joint acceleration "
                          "reached in 0.2 s [E] (the SCORBOT's ratio)")
    platform_speed: Positive = Field(0.2, description="m/s per world axis (x, y) [E]")
    platform_acceleration: Positive = Field(0.2, description="m/s^2 per world axis [E]")
    platform_jerk: Positive = Field(1.0, description="m/s^3 per world axis [E]")
    yaw_rate_deg_s: Positive = Field(30.0, description="deg/s, platform heading [E]")
    yaw_acceleration_deg_s2: Positive = Field(30.0, description="deg/s^2 [E]")
    yaw_jerk_deg_s3: Positive = Field(150.0, description="deg/s^3 [E]")
    wheel_speed: Positive | None = Field(None, description="rad/s; default: the robot's wheel speed limit "
                                                           "(limits section)")


class TransitSection(_Section):
    """How the torch leaves a seam and reaches the next: retract along its axis, a move with the tip lifted
    above the workpiece, an approach along the next seam's torch axis. [E]: estimates."""

    lift_height: Positive = Field(0.05, description="m, torch tip above the workpiece top between retract and "
                                                    "approach [E]")
    retract_distance: Positive = Field(0.06, description="m along the torch axis, for the retract and for the "
                                                         "approach [E]")
    min_duration: Positive = Field(1.0, description="s, shortest transit (retract, move and approach)")
    max_duration: Positive = Field(20.0, description="s, longest transit; each transit's duration is free between")
    nodes: int = Field(24, ge=6, description="collocation intervals per transit")
    limits: TransitLimitsSection = TransitLimitsSection()

    @model_validator(mode="after")
    def _check(self):
        if not self.max_duration > self.min_duration:
            raise ValueError(f"max_duration {self.max_duration} s must exceed min_duration {self.min_duration} s")
        return self


# The keys a job gives per seam (in each entry of ``seams``) instead of at the top level.
SEAM_KEYS = ("seam", "torch", "timing", "platform")


def _key_error(kind: str, key: str, message: str, value) -> dict:
    """A pydantic line error located at the top-level ``key`` (``value``: the section as written)."""
    if isinstance(value, BaseModel):
        value = value.model_dump(exclude_unset=True)
    return {"type": PydanticCustomError(kind, message), "loc": (key,), "input": value}


class ProblemFile(_Section):
    """A weld job: robot, seam (or seams, with transits between them), timing, the baseline's platform
    motion, limits and settings."""

    name: str = Field(pattern=r"^[A-Za-z0-9_.-]+$", description="used as the results folder name")
    description: str = ""
    robot: RobotSection = RobotSection()
    mount: MountSection = MountSection()
    workpiece: WorkpieceSection
    seam: SeamSpec | None = Field(None, description="the seam of a single-seam problem (or give seams)")
    torch: TorchSection = TorchSection()
    timing: TimingSection | None = Field(None, description="required with seam")
    platform: PlatformSection = PlatformSection()
    seams: list[SeamEntry] | None = Field(None, min_length=1, description="a job: seams welded in this order, each "
                                                                          "with its own torch, timing and platform")
    transit: TransitSection | None = Field(None, description="moves between the seams of a job (defaults apply "
                                                             "when omitted)")
    baseline: BaselineSection = BaselineSection()
    limits: LimitsSection = LimitsSection()
    solver: SolverSection = SolverSection()
    output: OutputSection = OutputSection()

    @model_validator(mode="after")
    def _check(self):
        errors = []
        given = self.model_fields_set
        if self.seams is None:
            if self.seam is None:
                errors.append(_key_error("missing", "seam", "Field required (or seams, for a job of several seams)",
                                         None))
            elif self.timing is None:
                errors.append({"type": "missing", "loc": ("timing",), "input": None})
            if self.transit is not None:
                errors.append(_key_error("transit_without_seams", "transit",
                                         "allowed only with seams (a job); a single seam has no transits", self.transit))
        else:
            if self.seam is not None:
                errors.append(_key_error("seam_and_seams", "seam", "give seam (one seam) or seams (a job), not both",
                                         self.seam))
            for key in SEAM_KEYS[1:]:
                if key in given:
                    errors.append(_key_error("per_seam_key", key, f"with seams, put {key} in each entry of seams",
                                             getattr(self, key)))
        if errors:
            raise ValidationError.from_exception_data(type(self).__name__, errors)
        return self


def json_schema() -> dict:
    """The JSON Schema of problem files."""
    schema = ProblemFile.model_json_schema()
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    schema["title"] = "omniwmr-opt problem"
    # exactly one of seam (with timing) or seams; the per-seam keys and transit go with one of them
    schema["oneOf"] = [
        {"required": ["seam", "timing"], "not": {"anyOf": [{"required": ["seams"]}, {"required": ["transit"]}]}},
        {"required": ["seams"], "not": {"anyOf": [{"required": [k]} for k in SEAM_KEYS]}},
    ]
    return schema


if __name__ == "__main__":  # pragma: no cover
    print(json.dumps(json_schema(), indent=2))

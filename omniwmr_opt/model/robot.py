"""Robot model description: the SCORBOT ER-IV arm, its welding torch and the Mecanum platform.

Plain, frozen dataclasses (validated by pydantic) that hold numbers only; the CasADi kinematics and
dynamics are built from them in :mod:`omniwmr_opt.dynamics`. SI units, radians inside; YAML keys that
hold degrees say so (``*_deg``).

Frames
------
* world W: z up, gravity along -z.
* platform P: origin on the ground below the platform's geometric centre, x forward, y left, z up;
  pose (x, y, yaw) in W.
* mount M: P translated to ``(mount_offset[0], mount_offset[1], deck_height)``, axes parallel to P;
  the arm's DH frame 0.
* joint frames J_i = DH frame (i-1) * Rz(q_i + theta_offset_i): link i's frame (as in the URDF).
* tool T: DH frame 5 translated ``tcp_from_flange`` along its z (the torch axis, pointing out of the
  torch toward the work).
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
import yaml
from pydantic import ConfigDict, Field, ValidationError, field_validator, model_validator
from pydantic.dataclasses import dataclass

from ..errors import ModelError, format_validation_error

DEFAULT_MODEL_PATH = Path(__file__).with_name("scorbot_er4_mecanum.yaml")

_STRICT = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

Positive = Annotated[float, Field(gt=0)]
NonNegative = Annotated[float, Field(ge=0)]
Vec2 = tuple[float, float]
Vec3 = tuple[float, float, float]
Interval = tuple[float, float]


def _check_interval(lo_hi: Interval, what: str) -> Interval:
    if not lo_hi[0] < lo_hi[1]:
        raise ValueError(f"{what} must be [low, high] with low < high")
    return lo_hi


@dataclass(config=_STRICT)
class RigidBody:
    """Mass (kg), centre of mass (m, body frame) and inertia about the CoM (kg·m², body axes).

    ``inertia`` is ``[ixx, iyy, izz, ixy, ixz, iyz]``.
    """

    mass: Positive
    com: Vec3
    inertia: tuple[float, float, float, float, float, float]
    name: str = ""

    @field_validator("inertia")
    @classmethod
    def _physical_inertia(cls, v):
        ixx, iyy, izz, ixy, ixz, iyz = v
        mat = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        eig = np.linalg.eigvalsh(mat)
        if eig.min() < 0:
            raise ValueError("inertia matrix must be positive semi-definite")
        # Principal moments of a real body obey the triangle inequality.
        e = np.sort(eig)
        if e[0] + e[1] < e[2] * (1 - 1e-9):
            raise ValueError("principal moments violate the triangle inequality (not a physical body)")
        return v

    @property
    def inertia_matrix(self) -> np.ndarray:
        """3x3 inertia about the CoM, body axes (kg·m²)."""
        ixx, iyy, izz, ixy, ixz, iyz = self.inertia
        return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


@dataclass(config=_STRICT)
class PointMass:
    """A lumped mass (motor) fixed to the base (``frame: base``) or to joint frame J_1..J_5."""

    frame: Literal["base"] | Annotated[int, Field(ge=1, le=5)]
    mass: Positive
    position: Vec3


@dataclass(config=_STRICT)
class DHRow:
    """One row of the standard DH table, Rz(theta) Tz(d) Tx(a) Rx(alpha), theta = q + theta_offset."""

    d: float
    a: float
    alpha: float
    theta_offset: float = 0.0


@dataclass(config=_STRICT)
class ArmDrives:
    """Motor and gear data from which joint torque limits follow (link side)."""

    motor_stall_torque: Positive  # N·m at the motor shaft
    efficiency: Annotated[float, Field(gt=0, le=1)]
    gear_ratios: tuple[Positive, Positive, Positive, Positive, Positive]
    differential_joints: tuple[int, ...] = ()


@dataclass(config=_STRICT)
class Arm:
    """The 5-axis SCORBOT: DH geometry, limits, drives and link inertias (see module doc for frames)."""

    dh: tuple[DHRow, DHRow, DHRow, DHRow, DHRow]
    position_limits_deg: tuple[Interval, Interval, Interval, Interval, Interval]
    speed_limits_deg_s: tuple[Positive, Positive, Positive, Positive, Positive]
    drives: ArmDrives
    base: RigidBody
    links: tuple[RigidBody, RigidBody, RigidBody, RigidBody, RigidBody]
    motors: tuple[PointMass, ...] = ()
    reach_margin: NonNegative = 0.0

    @field_validator("position_limits_deg")
    @classmethod
    def _ordered_limits(cls, v):
        for i, lim in enumerate(v):
            _check_interval(lim, f"position limit of joint {i + 1}")
        return v

    @property
    def position_limits(self) -> np.ndarray:
        """(5, 2) joint position limits, rad."""
        return np.deg2rad(np.array(self.position_limits_deg, dtype=float))

    @property
    def speed_limits(self) -> np.ndarray:
        """(5,) joint speed limits, rad/s."""
        return np.deg2rad(np.array(self.speed_limits_deg_s, dtype=float))

    @property
    def torque_limits(self) -> np.ndarray:
        """(5,) joint torque limits, N·m (link side): stall torque x ratio x efficiency.

        Differential (wrist) joints are limited to one motor's share, which keeps both motors within
        their limit for any combination of pitch and roll torque.
        """
        d = self.drives
        return d.motor_stall_torque * np.array(d.gear_ratios) * d.efficiency

    @property
    def mass(self) -> float:
        """Arm mass without the tool (kg): base, links and motors."""
        return self.base.mass + sum(link.mass for link in self.links) + sum(m.mass for m in self.motors)


@dataclass(config=_STRICT)
class Torch:
    """Straight welding torch on the roll flange, its axis along the approach axis (z of DH frame 5)."""

    mass: Positive
    com_from_flange: float
    inertia: Vec3  # transverse, transverse, axial about its CoM (kg·m²)
    tcp_from_flange: Positive
    rated_payload: Positive


@dataclass(config=_STRICT)
class MountBounds:
    """Where the arm base may be bolted on the deck: x and y intervals in the platform frame (m)."""

    x: Interval
    y: Interval

    @field_validator("x", "y")
    @classmethod
    def _ordered(cls, v, info):
        return _check_interval(v, f"mount_bounds.{info.field_name}")


@dataclass(config=_STRICT)
class Platform:
    """Four-wheel Mecanum platform (45° rollers, X layout). Wheel order FL, FR, RL, RR."""

    chassis_mass: Positive
    footprint: tuple[Positive, Positive]
    chassis_inertia_z: Positive
    chassis_inertia_xy: tuple[Positive, Positive]
    chassis_com: Vec3
    deck_height: Positive
    wheel_radius: Positive
    lx: Positive
    ly: Positive
    wheel_mass: Positive
    wheel_spin_inertia: Positive
    wheel_width: Positive
    rolling_resistance: NonNegative
    viscous_damping: NonNegative
    smooth_sign_speed: Positive
    wheel_torque_limit: Positive
    wheel_speed_limit: Positive
    mount_bounds: MountBounds

    @property
    def k(self) -> float:
        """lx + ly (m), the Mecanum kinematic lever."""
        return self.lx + self.ly

    @property
    def wheel_positions(self) -> np.ndarray:
        """(4, 2) wheel contact points in the platform frame (m), order FL, FR, RL, RR."""
        lx, ly = self.lx, self.ly
        return np.array([[lx, ly], [lx, -ly], [-lx, ly], [-lx, -ly]])

    @property
    def mass(self) -> float:
        """Chassis plus wheels (kg)."""
        return self.chassis_mass + 4 * self.wheel_mass


@dataclass(config=_STRICT)
class RobotModel:
    """The whole robot. ``mount_offset`` (m, platform frame) is a default only: every dynamics function
    takes the mount offset as an argument so that the optimizer can choose it."""

    name: str
    gravity: Positive
    arm: Arm
    torch: Torch
    platform: Platform
    mount_offset: Vec2

    @model_validator(mode="after")
    def _mount_on_deck(self):
        b = self.platform.mount_bounds
        for k, v in zip("xy", self.mount_offset):
            lo, hi = getattr(b, k)
            if not lo <= v <= hi:
                raise ValueError(f"mount_offset {k} = {v} m lies outside mount_bounds.{k} = [{lo}, {hi}]")
        return self

    @property
    def total_mass(self) -> float:
        """Platform + arm + torch (kg)."""
        return self.platform.mass + self.arm.mass + self.torch.mass


def merge_overrides(base: dict, overrides: dict | None) -> dict:
    """Deep-merge ``overrides`` into a copy of ``base`` (mappings merge, everything else replaces)."""
    out = copy.deepcopy(base)
    for key, val in (overrides or {}).items():
        if isinstance(val, dict) and isinstance(out.get(key), dict):
            out[key] = merge_overrides(out[key], val)
        else:
            out[key] = copy.deepcopy(val)
    return out


def _read_yaml(path: Path) -> dict:
    try:
        with open(path) as fh:
            data = yaml.safe_load(fh)
    except OSError as exc:
        raise ModelError(f"{path}: cannot read model file ({exc.strerror})") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        raise ModelError(f"{path}: malformed YAML{where}") from None
    if not isinstance(data, dict):
        raise ModelError(f"{path}: expected a mapping of model keys at the top level")
    return data


def robot_model_from_dict(data: dict, source: str | Path | None = None) -> RobotModel:
    """Validate a plain mapping into a :class:`RobotModel`; errors name ``source`` and the field."""
    try:
        return RobotModel(**data)
    except ValidationError as exc:
        raise ModelError(format_validation_error(exc, source)) from None
    except TypeError as exc:  # unknown top-level keyword
        raise ModelError(f"{source or 'model'}: {exc}") from None


def load_robot_model(path: str | Path | None = None, overrides: dict | None = None) -> RobotModel:
    """Load a robot model YAML (default: the shipped SCORBOT-on-Mecanum model) with optional overrides.

    ``overrides`` is a nested mapping with the same keys as the YAML, e.g.
    ``{"torch": {"mass": 0.5}, "mount_offset": [0.0, 0.0]}``.
    """
    path = Path(path) if path is not None else DEFAULT_MODEL_PATH
    data = merge_overrides(_read_yaml(path), overrides)
    return robot_model_from_dict(data, source=path)


def default_robot_model() -> RobotModel:
    """The shipped default model."""
    return load_robot_model()

"""Robot model description: the arm (the SCORBOT ER-IV by DH rows, or any serial arm from its URDF), its
welding torch and the Mecanum platform.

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

A URDF arm (:class:`UrdfArm`) keeps the URDF's own frames: ``base_link``'s frame is M, each joint's
``origin`` is in its parent link's frame, the :class:`Tool` is given in ``tip_link``'s frame.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Discriminator, Field, Tag, ValidationError, field_validator, model_validator
from pydantic.dataclasses import dataclass

from ..errors import ModelError, format_validation_error
from .urdf_arm import read_urdf_chain

DEFAULT_MODEL_PATH = Path(__file__).with_name("scorbot_er4_mecanum.yaml")

_STRICT = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class _StrictModel(BaseModel):
    model_config = _STRICT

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

    @property
    def n_joints(self) -> int:
        """Moving joints of the arm (5)."""
        return len(self.dh)

    @property
    def joint_kinds(self) -> tuple[str, ...]:
        """``revolute`` for each joint (the DH rows turn about z)."""
        return ("revolute",) * len(self.dh)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """``q1`` .. ``q5``."""
        return tuple(f"q{i}" for i in range(1, len(self.dh) + 1))


Matrix4 = tuple[tuple[float, float, float, float], tuple[float, float, float, float],
                tuple[float, float, float, float], tuple[float, float, float, float]]


def _unit(v: Vec3, what: str) -> Vec3:
    n = float(np.linalg.norm(v))
    if not n > 1e-12:
        raise ValueError(f"{what} must be a non-zero vector")
    return v


@dataclass(config=_STRICT)
class ArmJoint:
    """One moving joint of a serial arm read from a URDF, with the body it moves.

    ``origin`` (4x4 rows) places the joint's frame at q = 0 in the parent body's URDF frame (the base
    link's for the first joint; fixed joints before it folded in); ``axis`` is its unit axis in its own
    frame. ``position_limits`` in rad (m if prismatic), None for a continuous joint; ``speed_limit``
    rad/s (m/s), ``torque_limit`` N·m (N). ``link``: the child link with the links fixed to it, in the
    child's frame.
    """

    name: str
    kind: Literal["revolute", "continuous", "prismatic"]
    origin: Matrix4
    axis: Vec3
    position_limits: Interval | None
    speed_limit: Positive
    torque_limit: Positive
    link: RigidBody

    @field_validator("axis")
    @classmethod
    def _axis(cls, v):
        return _unit(v, "axis")


@dataclass(config=_STRICT)
class Tool:
    """The welding torch, rigidly fixed to the arm's tip link; vectors in the tip link's frame.

    ``tip``: torch tip (TCP), m; ``axis``: torch axis, out of the torch toward the work; ``mass`` kg at
    ``com`` (m); ``inertia`` about the CoM, tip link axes, ``[ixx, iyy, izz, ixy, ixz, iyz]`` kg·m²
    (default 0: a point mass).
    """

    tip: Vec3
    axis: Vec3
    mass: Positive
    com: Vec3
    inertia: tuple[float, float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)

    @field_validator("axis")
    @classmethod
    def _axis(cls, v):
        return _unit(v, "axis")

    @property
    def body(self) -> RigidBody:
        return RigidBody(self.mass, self.com, self.inertia, "tool")


@dataclass(config=_STRICT)
class UrdfArm:
    """A serial arm from its URDF: the moving joints from ``base_link`` (its frame = mount frame M) to
    ``tip_link`` in chain order, the base body, and the torch (:class:`Tool`) on the tip link.

    Built by :func:`urdf_arm` from the YAML keys ``urdf, base_link, tip_link, tool`` (and optionally
    ``limits``, ``inertias``, ``reach_margin``); ``tip_from_last`` (4x4 rows) is the tip link's frame
    in the last moving joint's child frame. ``reach_margin`` (m/rad) bounds the reach measure of
    :func:`omniwmr_opt.dynamics.reach_margin` from below (the DH arm's is a distance, m).
    """

    urdf: str
    base_link: str
    tip_link: str
    tool: Tool
    joints: tuple[ArmJoint, ...]
    base: RigidBody
    tip_from_last: Matrix4
    reach_margin: NonNegative = 0.0

    @property
    def n_joints(self) -> int:
        return len(self.joints)

    @property
    def joint_kinds(self) -> tuple[str, ...]:
        return tuple(j.kind for j in self.joints)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """The URDF's joint names, chain order (the plan's q1..qn)."""
        return tuple(j.name for j in self.joints)

    @property
    def position_limits(self) -> np.ndarray:
        """(n, 2) joint position limits, rad (m if prismatic); ±inf for continuous joints."""
        return np.array([j.position_limits if j.position_limits is not None else (-np.inf, np.inf)
                         for j in self.joints], dtype=float)

    @property
    def speed_limits(self) -> np.ndarray:
        """(n,) joint speed limits, rad/s (m/s if prismatic)."""
        return np.array([j.speed_limit for j in self.joints], dtype=float)

    @property
    def torque_limits(self) -> np.ndarray:
        """(n,) joint torque limits, N·m (N if prismatic), the URDF's ``<limit effort>``."""
        return np.array([j.torque_limit for j in self.joints], dtype=float)

    @property
    def mass(self) -> float:
        """Arm mass without the tool (kg): base and moving bodies."""
        return self.base.mass + sum(j.link.mass for j in self.joints)


def joints_of_kind(arm: Arm | UrdfArm, kind: str) -> np.ndarray:
    """(n,) bool: which of ``arm``'s joints are of ``kind`` (``revolute``, ``continuous`` or ``prismatic``)."""
    return np.array([k == kind for k in arm.joint_kinds], bool)


class _ToolSpec(_StrictModel):
    tip: Vec3
    axis: Vec3
    mass: Positive
    com: Vec3
    inertia: tuple[float, float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


class _LimitSpec(_StrictModel):
    lower: float | None = None
    upper: float | None = None
    velocity: float | None = None
    effort: float | None = None


class _InertiaSpec(_StrictModel):
    mass: Positive
    com: Vec3
    inertia: tuple[float, float, float, float, float, float]


class UrdfArmSpec(_StrictModel):
    """The YAML keys of an arm from its URDF (``arm:`` of a model file, ``robot.arm:`` of a problem)."""

    urdf: str = Field(description="URDF file, relative to the file that names it")
    base_link: str = Field(description="the link bolted to the deck: its frame is the mount frame M")
    tip_link: str = Field(description="the last link of the chain; the torch is fixed to it")
    tool: _ToolSpec = Field(description="the welding torch in the tip link's frame: tip, axis, mass, com (m, kg)")
    limits: dict[str, _LimitSpec] = Field(default_factory=dict, description="per joint name: lower, upper (rad or m), "
                                          "velocity (rad/s or m/s), effort (N·m or N), replacing the URDF's <limit>")
    inertias: dict[str, _InertiaSpec] = Field(default_factory=dict, description="per link name: mass, com, inertia "
                                              "replacing the URDF's <inertial> (link frame)")
    reach_margin: NonNegative = Field(0.0, description="m/rad, smallest allowed reach measure (the smallest "
                                      "singular value of the tip Jacobian, 0 at full stretch; dynamics.reach_margin)")


def urdf_arm(spec: dict, base_dir: str | Path, source: str | Path | None = None) -> UrdfArm:
    """The :class:`UrdfArm` of the YAML mapping ``spec`` (keys of :class:`UrdfArmSpec`), its ``urdf`` path
    relative to ``base_dir``. Errors are one-line :class:`ModelError` naming ``source`` and the key."""
    where = source if source is not None else "model"
    try:
        s = UrdfArmSpec(**spec)
    except ValidationError as exc:
        raise ModelError(format_validation_error(_Prefixed(exc, "arm"), where)) from None
    path = (Path(base_dir) / s.urdf).resolve()
    chain = read_urdf_chain(path, s.base_link, s.tip_link,
                            {k: v.model_dump(exclude_none=True) for k, v in s.limits.items()},
                            {k: v.model_dump() for k, v in s.inertias.items()})
    try:
        return UrdfArm(
            urdf=str(path), base_link=s.base_link, tip_link=s.tip_link, tool=Tool(**s.tool.model_dump()),
            joints=tuple(ArmJoint(**{**j, "link": RigidBody(**j["link"])}) for j in chain["joints"]),
            base=RigidBody(**chain["base"]), tip_from_last=chain["tip_from_last"], reach_margin=s.reach_margin)
    except ValidationError as exc:
        raise ModelError(format_validation_error(_Prefixed(exc, f"arm ({path.name})"), where)) from None


class _Prefixed:
    """A pydantic error whose locations start with ``prefix``."""

    def __init__(self, exc: ValidationError, prefix: str):
        self._exc, self._prefix = exc, prefix

    def errors(self):
        return [{**e, "loc": (self._prefix, *e.get("loc", ()))} for e in self._exc.errors()]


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


def _arm_kind(value: Any) -> str:
    """Which arm a model's ``arm`` is: a resolved :class:`UrdfArm` or DH rows (everything else)."""
    return "urdf" if isinstance(value, UrdfArm) else "dh"


@dataclass(config=_STRICT)
class RobotModel:
    """The whole robot. ``mount_offset`` (m, platform frame) is a default only: every dynamics function
    takes the mount offset as an argument so that the optimizer can choose it."""

    name: str
    gravity: Positive
    arm: Annotated[Annotated[Arm, Tag("dh")] | Annotated[UrdfArm, Tag("urdf")], Discriminator(_arm_kind)]
    platform: Platform
    mount_offset: Vec2
    torch: Torch | None = None  # the DH arm's torch; a URDF arm carries its own (``arm.tool``)

    @model_validator(mode="after")
    def _one_torch(self):
        if isinstance(self.arm, Arm) and self.torch is None:
            raise ValueError("torch: the DH arm needs a torch section")
        if isinstance(self.arm, UrdfArm) and self.torch is not None:
            raise ValueError("torch: a URDF arm's torch is its arm.tool; remove the torch section")
        return self

    @model_validator(mode="after")
    def _mount_on_deck(self):
        b = self.platform.mount_bounds
        for k, v in zip("xy", self.mount_offset):
            lo, hi = getattr(b, k)
            if not lo <= v <= hi:
                raise ValueError(f"mount_offset {k} = {v} m lies outside mount_bounds.{k} = [{lo}, {hi}]")
        return self

    @property
    def tool_mass(self) -> float:
        """The torch's mass (kg), whichever arm carries it."""
        return self.torch.mass if self.torch is not None else self.arm.tool.mass

    @property
    def total_mass(self) -> float:
        """Platform + arm + torch (kg)."""
        return self.platform.mass + self.arm.mass + self.tool_mass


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


def _untagged_arm(loc: tuple) -> tuple:
    """An error location without the arm union's tag (``arm.dh.links`` -> ``arm.links``)."""
    return loc[:1] + loc[2:] if len(loc) >= 2 and loc[0] == "arm" and loc[1] in ("dh", "urdf") else loc


def is_urdf_arm_spec(arm) -> bool:
    """True if a model mapping's ``arm`` names a URDF (``urdf:`` key) rather than DH rows."""
    return isinstance(arm, dict) and "urdf" in arm


def robot_model_from_dict(data: dict, source: str | Path | None = None, base_dir: str | Path | None = None) -> RobotModel:
    """Validate a plain mapping into a :class:`RobotModel`; errors name ``source`` and the field.

    An ``arm`` with a ``urdf`` key is read from that file, relative to ``base_dir`` (default: the folder
    of ``source``, else the working directory)."""
    if is_urdf_arm_spec(data.get("arm")):
        if base_dir is None:
            base_dir = Path(source).parent if source is not None else Path.cwd()
        data = {**data, "arm": urdf_arm(data["arm"], base_dir, source)}
    try:
        return RobotModel(**data)
    except ValidationError as exc:
        raise ModelError(format_validation_error(exc, source, _untagged_arm)) from None
    except TypeError as exc:  # unknown top-level keyword
        raise ModelError(f"{source or 'model'}: {exc}") from None


def load_robot_model(path: str | Path | None = None, overrides: dict | None = None, arm: dict | None = None,
                     arm_base_dir: str | Path | None = None) -> RobotModel:
    """Load a robot model YAML (default: the shipped SCORBOT-on-Mecanum model) with optional overrides.

    ``overrides`` is a nested mapping with the same keys as the YAML, e.g.
    ``{"torch": {"mass": 0.5}, "mount_offset": [0.0, 0.0]}``. ``arm`` (the keys of
    :class:`UrdfArmSpec`) replaces the file's arm by one from a URDF, its path relative to
    ``arm_base_dir`` (default: the working directory); the file's ``torch`` goes with its arm.
    """
    path = Path(path) if path is not None else DEFAULT_MODEL_PATH
    data = merge_overrides(_read_yaml(path), overrides)
    base_dir = path.parent
    if arm is not None:
        data = {k: v for k, v in data.items() if k != "torch"}
        data["arm"] = dict(arm)
        # the file's name describes its own arm; a replaced arm names the robot after its URDF
        data["name"] = f"{Path(str(arm.get('urdf', 'arm'))).stem}_on_mecanum"
        base_dir = Path(arm_base_dir) if arm_base_dir is not None else Path.cwd()
    return robot_model_from_dict(data, source=path, base_dir=base_dir)


def default_robot_model() -> RobotModel:
    """The shipped default model."""
    return load_robot_model()

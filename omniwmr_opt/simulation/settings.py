"""Settings of a closed-loop simulation: rates, gains (by bandwidth) and the checks, from YAML.

The defaults are the package's ``defaults.yaml`` (which documents the gains rule); a user file given with
``--settings`` overrides any of its keys. Bad values give one-line :class:`ProblemError`.
"""

from __future__ import annotations

from pathlib import Path

import yaml
from pydantic import BaseModel, ConfigDict, Field, NonNegativeFloat, PositiveFloat, ValidationError, model_validator

from ..errors import ProblemError, format_validation_error

DEFAULTS_PATH = Path(__file__).with_name("defaults.yaml")


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class DivergenceLimits(_Strict):
    """When a closed-loop run stops as diverged: tracking and rate errors of the angles (yaw, revolute and
    continuous joints; rad, rad/s) and of the lengths (the platform's x and y, prismatic joints; m, m/s)."""

    joint_error_rad: PositiveFloat = 0.5
    platform_error_m: PositiveFloat = 0.2
    joint_rate_error_rad_s: PositiveFloat = 1.0
    platform_rate_error_m_s: PositiveFloat = 0.2


class PlanCheck(_Strict):
    seam_distance_m: PositiveFloat = 0.005
    duration_rel: PositiveFloat = 0.001


class Disturbances(_Strict):
    """What a user would try against the nominal run (all off by default); see ``defaults.yaml``."""

    torch_mass_error: float = Field(0.0, gt=-1.0, le=10.0)
    control_delay_ticks: int = Field(0, ge=0, le=1000)
    encoder_noise_rad: NonNegativeFloat = 0.0
    seed: int = 0

    @property
    def any(self) -> bool:
        return bool(self.torch_mass_error or self.control_delay_ticks or self.encoder_noise_rad)


class SimulationSettings(_Strict):
    """See ``defaults.yaml`` for the meaning of each field and the gains rule."""

    control_rate: PositiveFloat = 1000.0
    timestep: PositiveFloat = 0.00025
    record_rate: PositiveFloat = 20.0
    zeta: PositiveFloat = 1.0
    # one per arm joint (the SCORBOT's 5); an arm of another joint count takes these when they are all equal
    arm_bandwidth_hz: tuple[PositiveFloat, PositiveFloat, PositiveFloat, PositiveFloat, PositiveFloat] = (5.0,) * 5
    platform_bandwidth_hz: tuple[PositiveFloat, PositiveFloat, PositiveFloat] = (2.0,) * 3
    divergence: DivergenceLimits = DivergenceLimits()
    plan_check: PlanCheck = PlanCheck()
    disturbances: Disturbances = Disturbances()

    @model_validator(mode="after")
    def _check(self):
        ratio = 1.0 / (self.control_rate * self.timestep)
        if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
            raise ValueError(f"timestep {self.timestep:g} s must divide the control period 1/{self.control_rate:g} s")
        return self

    @property
    def substeps(self) -> int:
        """MuJoCo steps per control tick."""
        return int(round(1.0 / (self.control_rate * self.timestep)))

    @property
    def bandwidths_rad_s(self) -> tuple[float, ...]:
        """ω_n (rad/s) of the 8 coordinates x, y, yaw, q1..q5 (the SCORBOT's; any arm: :meth:`bandwidths_for`)."""
        import math

        return tuple(2 * math.pi * f for f in self.platform_bandwidth_hz + self.arm_bandwidth_hz)

    def bandwidths_for(self, n_joints: int) -> tuple[float, ...]:
        """ω_n (rad/s) of the 3 + n coordinates x, y, yaw, q1..qn of an arm of ``n_joints``: the settings'
        five arm bandwidths for a five-joint arm; for another joint count their common value (they must be
        all equal: which of five values a sixth or seventh joint should take is not for the tool to guess)."""
        import math

        arm = tuple(self.arm_bandwidth_hz)
        if n_joints != len(arm):
            if len(set(arm)) != 1:
                raise ProblemError(f"arm_bandwidth_hz: {len(arm)} different values for an arm of {n_joints} joints; "
                                   "give them all equal (one bandwidth for every joint)")
            arm = arm[:1] * n_joints
        return tuple(2 * math.pi * f for f in self.platform_bandwidth_hz + arm)

    def replace(self, **changes) -> SimulationSettings:
        """A copy with ``changes`` applied and validated again."""
        return SimulationSettings.model_validate({**self.model_dump(), **changes})


def _read(path: Path) -> dict:
    try:
        data = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise ProblemError(f"{path}: cannot read ({exc.strerror})") from None
    except yaml.YAMLError as exc:
        raise ProblemError(f"{path}: not valid YAML ({str(exc).splitlines()[0]})") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ProblemError(f"{path}: expected a mapping of simulation settings")
    return data


def load_settings(path: str | Path | None = None) -> SimulationSettings:
    """The package defaults, with the keys of ``path`` (a YAML mapping) overriding them."""
    data = _read(DEFAULTS_PATH)
    source = DEFAULTS_PATH
    if path is not None:
        source = Path(path)
        user = _read(source)
        for key in ("divergence", "plan_check", "disturbances"):
            if isinstance(user.get(key), dict):
                user[key] = {**data.get(key, {}), **user[key]}
        data = {**data, **user}
    try:
        return SimulationSettings.model_validate(data)
    except ValidationError as exc:
        raise ProblemError(format_validation_error(exc, source)) from None

"""The problem file format (YAML), as pydantic models: what a user may write, with types and bounds.

Validation only; :mod:`omniwmr_opt.problem.loader` turns a validated file into model objects.
``python -m omniwmr_opt.problem.schema`` prints the JSON Schema (also shipped as
``problems/problem.schema.json``) so editors can check problem files as they are typed.
"""

from __future__ import annotations

import json
from typing import Optional

from pydantic import BaseModel, ConfigDict, Field, model_validator

from ..model.robot import Interval, Vec2


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class RobotSection(_Section):
    """Which robot: a model YAML (``default`` = the shipped SCORBOT-on-Mecanum) plus overrides."""

    model: str = Field("default", description="'default' or a model YAML path, relative to the problem file")
    overrides: dict = Field(default_factory=dict, description="nested keys of the model YAML to replace")


class MountBoundsSection(_Section):
    x: Interval = Field(description="m, platform frame")
    y: Interval = Field(description="m, platform frame")

    @model_validator(mode="after")
    def _ordered(self):
        for k in ("x", "y"):
            lo, hi = getattr(self, k)
            if not lo < hi:
                raise ValueError(f"bounds.{k} must be [low, high] with low < high")
        return self


class MountSection(_Section):
    """The arm's mount offset on the deck (m, platform frame): fixed, or free within bounds."""

    offset: Optional[Vec2] = Field(None, description="m; default: the robot model's mount_offset")
    free: bool = Field(False, description="let the optimizer choose the offset within bounds")
    bounds: Optional[MountBoundsSection] = Field(None, description="default: the model's mount_bounds")


class RobotProblem(_Section):
    """The robot-only part of a problem file (other sections are ignored here)."""

    model_config = ConfigDict(extra="ignore", frozen=True, allow_inf_nan=False)
    name: str = "problem"
    robot: RobotSection = RobotSection()
    mount: MountSection = MountSection()


if __name__ == "__main__":  # pragma: no cover
    print(json.dumps(RobotProblem.model_json_schema(), indent=2))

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

from .loader import Problem


@dataclass(frozen=True, eq=False)
class TransitLimits:
    """Kinematic limits of the moves between seams (SI). The baseline's ruckig moves run at them; the
    optimizer holds the speeds and accelerations (not the jerks, which the collocation leaves free)."""

    joint_speed: np.ndarray  # (5,) rad/s
    joint_acceleration: np.ndarray  # (5,) rad/s²
    joint_jerk: np.ndarray  # (5,) rad/s³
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

"""Trajectory input: read a time series of the 8 coordinates and complete its derivatives by spline.

A trajectory CSV has columns ``t, x, y, yaw, q1..q5`` (s, m, rad); it may also give velocities
``dx .. dq5`` and accelerations ``ddx .. ddq5``. Missing derivatives come from a C² cubic spline
through the given samples (not-a-knot ends), so a trajectory sampled from a cubic spline is
reproduced exactly.

A plan table (``plan.csv``, a job plan's included) is a trajectory too. The time and motion columns must
be finite numbers; the other columns are ignored, and may be NaN (a job plan's seam error outside its
welds) or, for the plan table's text columns (a job plan's ``phase``), text.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.interpolate import CubicSpline

from .errors import ProblemError
from .plan import ACCELERATIONS, COORDINATES, TEXT_COLUMNS, VELOCITIES, read_table

MOTION_COLUMNS = ("t",) + COORDINATES + VELOCITIES + ACCELERATIONS


@dataclass(frozen=True, eq=False)
class Motion:
    """Samples of the 8 coordinates: t (N,) s; q, qd, qdd (N, 8) in m, rad and their rates."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray


def spline_derivatives(t: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """First and second derivatives of the cubic spline through ``values`` (N, k) at times t (N,)."""
    if len(t) < 2:
        raise ProblemError("at least two samples are needed to differentiate a trajectory")
    if len(t) < 4:  # not-a-knot needs 4 points; fall back to the natural spline's cousin
        spline = CubicSpline(t, values, axis=0, bc_type="natural")
    else:
        spline = CubicSpline(t, values, axis=0)
    return spline(t, 1), spline(t, 2)


def motion_from_columns(cols: dict[str, np.ndarray], source: str | Path = "trajectory") -> Motion:
    """Build a :class:`Motion` from named columns, differentiating what is not given."""
    missing = [c for c in ("t",) + COORDINATES if c not in cols]
    if missing:
        raise ProblemError(f"{source}: missing column(s) {missing}; expected t, {', '.join(COORDINATES)}")
    t = np.asarray(cols["t"], float)
    step = np.diff(t)
    if len(t) < 2 or np.any(step <= 0):
        bad = int(np.argmax(step <= 0)) + 2 if len(t) >= 2 else 1
        raise ProblemError(f"{source}: column 't' must increase strictly (row {bad} does not)")
    q = np.column_stack([cols[c] for c in COORDINATES])

    def given(names):
        present = [n in cols for n in names]
        if any(present) and not all(present):
            absent = [n for n, p in zip(names, present) if not p]
            raise ProblemError(f"{source}: give all of {names[0]}..{names[-1]} or none (missing {absent})")
        return np.column_stack([cols[n] for n in names]) if all(present) else None

    qd, qdd = given(VELOCITIES), given(ACCELERATIONS)
    if qd is None:
        qd, spline_qdd = spline_derivatives(t, q)
        qdd = spline_qdd if qdd is None else qdd
    elif qdd is None:
        qdd, _ = spline_derivatives(t, qd)
    return Motion(t, q, qd, qdd)


def read_trajectory(path: str | Path) -> Motion:
    """Read a trajectory CSV (see module doc)."""
    return motion_from_columns(read_table(path, text_columns=TEXT_COLUMNS, finite_columns=MOTION_COLUMNS),
                               source=path)

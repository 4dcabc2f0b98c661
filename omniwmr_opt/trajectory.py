"""Trajectory input: read a time series of the 3 + n coordinates and complete its derivatives by spline.

A trajectory CSV has columns ``t, x, y, yaw, q1..qn`` (s, m, rad; n the arm's joint count, which the
columns say: the largest ``qK``, the SCORBOT's 5); it may also give velocities ``dx .. dqn`` and
accelerations ``ddx .. ddqn``. Missing derivatives come from a C² cubic spline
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

from .errors import ProblemError
from .paths.splines import cubic_spline
from .plan import ACCELERATIONS, COORDINATES, TEXT_COLUMNS, VELOCITIES, coordinates, read_table, table_joints

MOTION_COLUMNS = ("t",) + COORDINATES + VELOCITIES + ACCELERATIONS  # the SCORBOT's (n = 5)


def motion_columns(n: int) -> tuple[str, ...]:
    """``t`` and the coordinates of an arm of n joints with their rates and accelerations."""
    coords = coordinates(n)
    return ("t",) + coords + tuple("d" + c for c in coords) + tuple("dd" + c for c in coords)


def table_motion_columns(header) -> tuple[str, ...]:
    """The motion columns of a table with this header (its joint count from its ``qK`` columns)."""
    return motion_columns(table_joints(header))


@dataclass(frozen=True, eq=False)
class Motion:
    """Samples of the 3 + n coordinates: t (N,) s; q, qd, qdd (N, 3 + n) in m, rad and their rates."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray


def spline_derivatives(t: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """First and second derivatives of the cubic spline through ``values`` (N, k) at times t (N,)."""
    if len(t) < 2:
        raise ProblemError("at least two samples are needed to differentiate a trajectory")
    if len(t) < 4:  # not-a-knot needs 4 points; fall back to the natural spline's cousin
        spline = cubic_spline(t, values, axis=0, bc_type="natural")
    else:
        spline = cubic_spline(t, values, axis=0)
    return spline(t, 1), spline(t, 2)


def motion_from_columns(cols: dict[str, np.ndarray], source: str | Path = "trajectory") -> Motion:
    """Build a :class:`Motion` from named columns, differentiating what is not given; the arm's joint
    count from the columns (:func:`omniwmr_opt.plan.table_joints`)."""
    coords = coordinates(table_joints(cols))
    missing = [c for c in ("t",) + coords if c not in cols]
    if missing:
        raise ProblemError(f"{source}: missing column(s) {missing}; expected t, {', '.join(coords)}")
    t = np.asarray(cols["t"], float)
    step = np.diff(t)
    if len(t) < 2 or np.any(step <= 0):
        bad = int(np.argmax(step <= 0)) + 2 if len(t) >= 2 else 1
        raise ProblemError(f"{source}: column 't' must increase strictly (row {bad} does not)")
    q = np.column_stack([cols[c] for c in coords])

    def given(names):
        present = [n in cols for n in names]
        if any(present) and not all(present):
            absent = [n for n, p in zip(names, present) if not p]
            raise ProblemError(f"{source}: give all of {names[0]}..{names[-1]} or none (missing {absent})")
        return np.column_stack([cols[n] for n in names]) if all(present) else None

    qd, qdd = given(tuple("d" + c for c in coords)), given(tuple("dd" + c for c in coords))
    if qd is None:
        qd, spline_qdd = spline_derivatives(t, q)
        qdd = spline_qdd if qdd is None else qdd
    elif qdd is None:
        qdd, _ = spline_derivatives(t, qd)
    return Motion(t, q, qd, qdd)


def read_trajectory(path: str | Path) -> Motion:
    """Read a trajectory CSV (see module doc)."""
    return motion_from_columns(read_table(path, text_columns=TEXT_COLUMNS, finite_columns=table_motion_columns),
                               source=path)

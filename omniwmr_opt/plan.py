"""The plan: a time series of the robot's motion with every torque, load and speed the dynamics give.

Every planner returns a :class:`Plan`, and ``plan.csv`` (the *plan table*) is its CSV form. Columns
(SI units; forces in the platform frame; wheel order FL, FR, RL, RR):

====================================  =======================================================
``t``                                 time, s
``x, y, yaw, q1..q5``                 platform pose in the world (m, m, rad), arm joints (rad)
``dx ... dq5``, ``ddx ... ddq5``      their first and second time derivatives
``tau1..tau5``                        arm joint torques, N·m, link side, rigid body
``tau_w1..tau_w4``                    wheel motor torques, N·m (traction + spin inertia +
                                      rolling resistance + viscous drag)
``omega_w1..omega_w4``                wheel speeds, rad/s
``N_w1..N_w4``                        wheel normal loads, N (negative: lift-off)
``Fx, Fy, Mz``                        rigid-body planar force (N) and moment (N·m) on the
                                      chassis that traction must supply, platform frame
``ee_x, ee_y, ee_z``                  torch tip (TCP), world, m
``mount_x, mount_y``                  arm mount offset on the deck, platform frame, m
====================================  =======================================================

Planners may add extra columns (e.g. ``seam_error``); they follow the ones above.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .dynamics import evaluate_coupled
from .errors import ProblemError
from .model import RobotModel

COORDINATES = ("x", "y", "yaw", "q1", "q2", "q3", "q4", "q5")
VELOCITIES = tuple("d" + c for c in COORDINATES)
ACCELERATIONS = tuple("dd" + c for c in COORDINATES)
ARM_TORQUES = tuple(f"tau{i}" for i in range(1, 6))
WHEEL_TORQUES = tuple(f"tau_w{i}" for i in range(1, 5))
WHEEL_SPEEDS = tuple(f"omega_w{i}" for i in range(1, 5))
NORMAL_LOADS = tuple(f"N_w{i}" for i in range(1, 5))
PLANAR_WRENCH = ("Fx", "Fy", "Mz")
TORCH_TIP = ("ee_x", "ee_y", "ee_z")
MOUNT = ("mount_x", "mount_y")
WHEELS = ("FL", "FR", "RL", "RR")

PLAN_COLUMNS = (("t",) + COORDINATES + VELOCITIES + ACCELERATIONS + ARM_TORQUES + WHEEL_TORQUES
                + WHEEL_SPEEDS + NORMAL_LOADS + PLANAR_WRENCH + TORCH_TIP + MOUNT)

_GROUPS = (
    ("q", COORDINATES), ("qd", VELOCITIES), ("qdd", ACCELERATIONS), ("tau_arm", ARM_TORQUES),
    ("tau_wheel", WHEEL_TORQUES), ("omega_wheel", WHEEL_SPEEDS), ("normal_loads", NORMAL_LOADS),
    ("planar_wrench", PLANAR_WRENCH), ("ee", TORCH_TIP),
)


@dataclass(frozen=True, eq=False)
class Plan:
    """A planned (or analysed) motion, sampled at times ``t`` (N,). Arrays are (N, k); see module doc."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tau_arm: np.ndarray
    tau_wheel: np.ndarray
    omega_wheel: np.ndarray
    normal_loads: np.ndarray
    planar_wrench: np.ndarray
    ee: np.ndarray
    mount_offset: np.ndarray
    extras: dict = field(default_factory=dict)

    @property
    def duration(self) -> float:
        """s."""
        return float(self.t[-1] - self.t[0])

    def columns(self) -> dict[str, np.ndarray]:
        """The plan table as ordered columns (the plan-table names, then the extras)."""
        cols = {"t": self.t}
        for attr, names in _GROUPS:
            arr = getattr(self, attr)
            cols.update({name: arr[:, i] for i, name in enumerate(names)})
        cols.update({name: np.full(len(self.t), v) for name, v in zip(MOUNT, self.mount_offset)})
        cols.update(self.extras)
        return cols

    def to_csv(self, path: str | Path) -> Path:
        """Write the plan table; returns the path."""
        path = Path(path)
        cols = self.columns()
        data = np.column_stack([np.asarray(v, float) for v in cols.values()])
        with open(path, "w", newline="") as fh:
            fh.write(",".join(cols) + "\n")
            np.savetxt(fh, data, delimiter=",", fmt="%.17g")  # lossless round trip
        return path


def plan_from_motion(model: RobotModel, t, q, qd, qdd, mount_offset, extras: dict | None = None) -> Plan:
    """Evaluate the coupled dynamics along a motion (t (N,), q/qd/qdd (N, 8)) into a :class:`Plan`."""
    t = np.asarray(t, float)
    q, qd, qdd = (np.atleast_2d(np.asarray(a, float)) for a in (q, qd, qdd))
    mount = np.asarray(mount_offset, float).reshape(2)
    out = evaluate_coupled(model, q, qd, qdd, mount)
    return Plan(t=t, q=q, qd=qd, qdd=qdd, tau_arm=out["tau_arm"], tau_wheel=out["tau_wheel"],
                omega_wheel=out["omega_wheel"], normal_loads=out["normal_loads"],
                planar_wrench=out["planar_wrench"], ee=out["ee"], mount_offset=mount, extras=dict(extras or {}))


def read_table(path: str | Path) -> dict[str, np.ndarray]:
    """Read a numeric CSV with a header row into columns; errors name the file, row and column."""
    path = Path(path)
    try:
        with open(path, newline="") as fh:
            rows = list(csv.reader(fh))
    except OSError as exc:
        raise ProblemError(f"{path}: cannot read ({exc.strerror})") from None
    if len(rows) < 2:
        raise ProblemError(f"{path}: expected a header row and at least one data row")
    header = [h.strip() for h in rows[0]]
    dup = {h for h in header if header.count(h) > 1}
    if dup:
        raise ProblemError(f"{path}: duplicate column(s) {sorted(dup)}")
    values = np.empty((len(rows) - 1, len(header)))
    for r, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise ProblemError(f"{path}: row {r} has {len(row)} fields, the header has {len(header)}")
        for c, cell in enumerate(row):
            try:
                values[r - 2, c] = float(cell)
            except ValueError:
                raise ProblemError(f"{path}: row {r}, column {header[c]!r}: expected a number, got {cell!r}") from None
    bad = ~np.isfinite(values)
    if bad.any():
        r, c = np.argwhere(bad)[0]
        raise ProblemError(f"{path}: row {r + 2}, column {header[c]!r}: NaN or infinite value")
    return {h: values[:, i] for i, h in enumerate(header)}


def plan_from_csv(path: str | Path) -> Plan:
    """Read a plan table written by :meth:`Plan.to_csv` (extra columns go to ``extras``)."""
    cols = read_table(path)
    missing = [c for c in PLAN_COLUMNS if c not in cols]
    if missing:
        raise ProblemError(f"{path}: not a plan table, missing column(s) {missing}")
    groups = {attr: np.column_stack([cols[n] for n in names]) for attr, names in _GROUPS}
    mount = np.array([cols[m][0] for m in MOUNT])
    extras = {k: v for k, v in cols.items() if k not in PLAN_COLUMNS}
    return Plan(t=cols["t"], mount_offset=mount, extras=extras, **groups)


# A job plan's stages, in the plan table's ``stage`` column
STAGES = ("weld", "retract", "move", "approach")


@dataclass(frozen=True)
class PhaseSpan:
    """One phase of a job plan: ``stage`` (one of STAGES), the seam it welds or the transit index it
    belongs to (transit i runs from seam i to seam i + 1), and its time span t0..t1 (s)."""

    stage: str
    index: int
    t0: float
    t1: float

    @property
    def duration(self) -> float:
        return self.t1 - self.t0

    @property
    def label(self) -> str:
        """The plan table's ``phase`` value: the seam index while welding, else ``transit``."""
        return str(self.index) if self.stage == "weld" else "transit"


@dataclass(frozen=True, eq=False)
class JobPlan:
    """A whole job's plan: ``plan`` samples every phase in time order (a sample on a phase boundary appears
    once, in the later phase) with extras ``phase`` (str: seam index or ``transit``), ``stage`` (index into
    STAGES), ``torch_height`` (m, tip above the workpiece top); ``phases`` lists the spans."""

    plan: Plan
    phases: tuple[PhaseSpan, ...]

    @property
    def cycle_time(self) -> float:
        """s, first weld start to last weld end."""
        return self.phases[-1].t1 - self.phases[0].t0

    @property
    def welding_time(self) -> float:
        return sum(p.duration for p in self.phases if p.stage == "weld")

    @property
    def transit_time(self) -> float:
        """s, the cycle time less the welding time."""
        return self.cycle_time - self.welding_time

    def transit_durations(self) -> list[float]:
        """s, each transit's retract + move + approach."""
        n = 1 + max((p.index for p in self.phases if p.stage != "weld"), default=-1)
        out = [0.0] * n
        for p in self.phases:
            if p.stage != "weld":
                out[p.index] += p.duration
        return out

    def stage_mask(self, stage: str, index: int | None = None) -> np.ndarray:
        """Samples of ``plan`` inside phases of ``stage`` (and ``index``), boundaries included."""
        mask = np.zeros(len(self.plan.t), bool)
        for p in self.phases:
            if p.stage == stage and (index is None or p.index == index):
                mask |= (self.plan.t >= p.t0 - 1e-9) & (self.plan.t <= p.t1 + 1e-9)
        return mask

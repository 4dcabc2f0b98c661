"""The plan: a time series of the robot's motion with every torque, load and speed the dynamics give.

Every planner returns a :class:`Plan`, and ``plan.csv`` (the *plan table*) is its CSV form. Columns
(SI units; forces in the platform frame; wheel order FL, FR, RL, RR):

====================================  =======================================================
``t``                                 time, s
``x, y, yaw, q1..qn``                 platform pose in the world (m, m, rad), arm joints (rad; m
                                      for a prismatic joint), chain order from the arm's base
``dx ... dqn``, ``ddx ... ddqn``      their first and second time derivatives
``tau1..taun``                        arm joint torques, N·m (N: prismatic), link side, rigid body
``tau_w1..tau_w4``                    wheel motor torques, N·m (traction + spin inertia +
                                      rolling resistance + viscous drag)
``omega_w1..omega_w4``                wheel speeds, rad/s
``N_w1..N_w4``                        wheel normal loads, N (negative: lift-off)
``Fx, Fy, Mz``                        rigid-body planar force (N) and moment (N·m) on the
                                      chassis that traction must supply, platform frame
``ee_x, ee_y, ee_z``                  torch tip (TCP), world, m
``mount_x, mount_y``                  arm mount offset on the deck, platform frame, m
====================================  =======================================================

n is the arm's number of moving joints (the SCORBOT's 5; ``model.arm.n_joints``); a plan table says its
own n by its ``q1..qn`` columns, which :func:`plan_from_csv` reads back (:func:`plan_columns` gives the
columns of n joints; the module's ``COORDINATES``, ``ARM_TORQUES``, ``PLAN_COLUMNS`` ... are the
SCORBOT's, n = 5).

Planners may add extra columns (e.g. ``seam_error``); they follow the ones above. Extras are numbers,
except the text columns of :data:`TEXT_COLUMNS` (a job plan's ``phase``: the seam index or ``transit``);
extras may be NaN where they are undefined (a job plan's seam error outside its welds).
"""

from __future__ import annotations

import csv
import re
from collections.abc import Callable, Collection, Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .dynamics import evaluate_coupled
from .errors import ProblemError
from .model import RobotModel

PLATFORM_COORDINATES = ("x", "y", "yaw")
WHEEL_TORQUES = tuple(f"tau_w{i}" for i in range(1, 5))
WHEEL_SPEEDS = tuple(f"omega_w{i}" for i in range(1, 5))
NORMAL_LOADS = tuple(f"N_w{i}" for i in range(1, 5))
PLANAR_WRENCH = ("Fx", "Fy", "Mz")
TORCH_TIP = ("ee_x", "ee_y", "ee_z")
MOUNT = ("mount_x", "mount_y")
WHEELS = ("FL", "FR", "RL", "RR")
DEFAULT_JOINTS = 5  # the SCORBOT's: the module-level column tuples below are its


def joint_names(n: int) -> tuple[str, ...]:
    """``q1`` .. ``qn``: the plan's names of an arm's n joints, chain order."""
    return tuple(f"q{i}" for i in range(1, n + 1))


def coordinates(n: int) -> tuple[str, ...]:
    """``x, y, yaw, q1..qn``: the generalized coordinates of the robot with an arm of n joints."""
    return PLATFORM_COORDINATES + joint_names(n)


def arm_torques(n: int) -> tuple[str, ...]:
    """``tau1`` .. ``taun``."""
    return tuple(f"tau{i}" for i in range(1, n + 1))


def _groups(n: int) -> tuple[tuple[str, tuple[str, ...]], ...]:
    coords = coordinates(n)
    return (
        ("q", coords), ("qd", tuple("d" + c for c in coords)), ("qdd", tuple("dd" + c for c in coords)),
        ("tau_arm", arm_torques(n)), ("tau_wheel", WHEEL_TORQUES), ("omega_wheel", WHEEL_SPEEDS),
        ("normal_loads", NORMAL_LOADS), ("planar_wrench", PLANAR_WRENCH), ("ee", TORCH_TIP),
    )


def plan_columns(n: int) -> tuple[str, ...]:
    """The plan table's columns (without extras) for an arm of n joints, in order."""
    return ("t",) + tuple(c for _, names in _groups(n) for c in names) + MOUNT


def table_joints(columns: Iterable[str]) -> int:
    """The arm's joint count n a table's columns name: its largest ``qK`` (the SCORBOT's 5 without any,
    so that a table without joints is told it lacks ``q1..q5``). The caller checks ``q1..qn`` are all there."""
    found = [int(m.group(1)) for c in columns if (m := re.fullmatch(r"q([1-9][0-9]*)", c))]
    return max(found) if found else DEFAULT_JOINTS


COORDINATES = coordinates(DEFAULT_JOINTS)
VELOCITIES = tuple("d" + c for c in COORDINATES)
ACCELERATIONS = tuple("dd" + c for c in COORDINATES)
ARM_TORQUES = arm_torques(DEFAULT_JOINTS)
PLAN_COLUMNS = plan_columns(DEFAULT_JOINTS)
# extra columns read back as text (str arrays), not numbers
TEXT_COLUMNS = ("phase",)

_GROUPS = _groups(DEFAULT_JOINTS)
#: the Plan's arrays with one row per sample (``t`` and every group): what selecting samples takes
SAMPLED = ("t",) + tuple(attr for attr, _ in _GROUPS)


@dataclass(frozen=True, eq=False)
class Plan:
    """A planned (or analysed) motion, sampled at times ``t`` (N,). Arrays are (N, k); see module doc.
    ``q``, ``qd``, ``qdd`` are (N, 3 + n) and ``tau_arm`` (N, n) for an arm of n joints."""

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

    @property
    def n_joints(self) -> int:
        """The arm's joint count n (``q`` has 3 + n columns)."""
        return int(np.shape(self.q)[1]) - len(PLATFORM_COORDINATES)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """``q1`` .. ``qn``."""
        return joint_names(self.n_joints)

    def columns(self) -> dict[str, np.ndarray]:
        """The plan table as ordered columns (the plan-table names, then the extras)."""
        cols = {"t": self.t}
        for attr, names in _groups(self.n_joints):
            arr = getattr(self, attr)
            cols.update({name: arr[:, i] for i, name in enumerate(names)})
        cols.update({name: np.full(len(self.t), v) for name, v in zip(MOUNT, self.mount_offset)})
        cols.update(self.extras)
        return cols

    def to_csv(self, path: str | Path) -> Path:
        """Write the plan table; returns the path. Numbers as %.17g (a lossless round trip), str-valued
        extras (e.g. a job plan's ``phase``) as text."""
        path = Path(path)
        cols = self.columns()
        text = [_is_text(v) for v in cols.values()]
        with open(path, "w", newline="") as fh:
            fh.write(",".join(cols) + "\n")
            if not any(text):
                data = np.column_stack([np.asarray(v, float) for v in cols.values()])
                np.savetxt(fh, data, delimiter=",", fmt="%.17g")  # lossless round trip
            else:
                cells = [np.asarray(v, str) if is_text else np.char.mod("%.17g", np.asarray(v, float))
                         for v, is_text in zip(cols.values(), text)]
                csv.writer(fh, lineterminator="\n").writerows(zip(*cells))
        return path


def json_default(obj):
    """``json.dumps``'s ``default`` for the numpy values of plan summaries: arrays as lists, scalars as numbers."""
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"not JSON serializable: {type(obj)}")


def _is_text(values) -> bool:
    """Whether a column holds text (a str array, or objects of which some are str)."""
    arr = np.asarray(values)
    return arr.dtype.kind in "US" or (arr.dtype.kind == "O" and any(isinstance(v, str) for v in arr.ravel()))


def plan_from_motion(model: RobotModel, t, q, qd, qdd, mount_offset, extras: dict | None = None) -> Plan:
    """Evaluate the coupled dynamics along a motion (t (N,), q/qd/qdd (N, 3 + n)) into a :class:`Plan`."""
    t = np.asarray(t, float)
    q, qd, qdd = (np.atleast_2d(np.asarray(a, float)) for a in (q, qd, qdd))
    mount = np.asarray(mount_offset, float).reshape(2)
    out = evaluate_coupled(model, q, qd, qdd, mount)
    return Plan(t=t, q=q, qd=qd, qdd=qdd, tau_arm=out["tau_arm"], tau_wheel=out["tau_wheel"],
                omega_wheel=out["omega_wheel"], normal_loads=out["normal_loads"],
                planar_wrench=out["planar_wrench"], ee=out["ee"], mount_offset=mount, extras=dict(extras or {}))


def read_table(path: str | Path, text_columns: Collection[str] = (),
               finite_columns: Collection[str] | Callable[[list[str]], Collection[str]] | None = None
               ) -> dict[str, np.ndarray]:
    """Read a CSV with a header row into columns; errors name the file, row and column.

    Columns named in ``text_columns`` (when present) are kept as str arrays; every other column must hold
    numbers. Those in ``finite_columns`` (default: every numeric column) must also be finite; the others
    may hold NaN or infinities (e.g. a job plan's seam error outside its welds); a callable gives them from
    the header (e.g. a plan table's, whose columns depend on the arm's joint count)."""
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
    is_text = [h in text_columns for h in header]
    if callable(finite_columns):
        finite_columns = finite_columns(header)
    values = np.empty((len(rows) - 1, len(header)))
    texts = {h: [] for h, tx in zip(header, is_text) if tx}
    for r, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise ProblemError(f"{path}: row {r} has {len(row)} fields, the header has {len(header)}")
        for c, cell in enumerate(row):
            if is_text[c]:
                texts[header[c]].append(cell)
                values[r - 2, c] = 0.0
                continue
            try:
                values[r - 2, c] = float(cell)
            except ValueError:
                raise ProblemError(f"{path}: row {r}, column {header[c]!r}: expected a number, got {cell!r}") from None
    checked = np.array([not tx and (finite_columns is None or h in finite_columns) for h, tx in zip(header, is_text)])
    bad = ~np.isfinite(values) & checked
    if bad.any():
        r, c = np.argwhere(bad)[0]
        raise ProblemError(f"{path}: row {r + 2}, column {header[c]!r}: NaN or infinite value")
    return {h: np.array(texts[h], dtype=str) if tx else values[:, i] for i, (h, tx) in enumerate(zip(header, is_text))}


def plan_from_csv(path: str | Path) -> Plan:
    """Read a plan table written by :meth:`Plan.to_csv`, of an arm of any joint count n (its ``q1..qn``
    columns say n); extra columns go to ``extras`` (the :data:`TEXT_COLUMNS` as text, the other extras as
    numbers that may be NaN)."""
    cols = read_table(path, text_columns=TEXT_COLUMNS, finite_columns=lambda header: plan_columns(table_joints(header)))
    n = table_joints(cols)
    columns = plan_columns(n)
    missing = [c for c in columns if c not in cols]
    if missing:
        raise ProblemError(f"{path}: not a plan table, missing column(s) {missing}")
    groups = {attr: np.column_stack([cols[c] for c in names]) for attr, names in _groups(n)}
    mount = np.array([cols[m][0] for m in MOUNT])
    extras = {k: v for k, v in cols.items() if k not in columns}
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
class PhasedPlan:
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

    # --- samples by phase: each sample in exactly one phase (a boundary sample in the later one) ---

    @property
    def seam_count(self) -> int:
        return sum(p.stage == "weld" for p in self.phases)

    @property
    def transit_count(self) -> int:
        return 1 + max((p.index for p in self.phases if p.stage != "weld"), default=-1)

    def spans(self, stage: str | None = None, index: int | None = None) -> list[PhaseSpan]:
        """The phases of ``stage`` (None: any; ``"transit"``: retract, move and approach) and ``index``."""
        return [p for p in self.phases if _stage_matches(p.stage, stage) and (index is None or p.index == index)]

    def sample_phase(self) -> np.ndarray:
        """(N,) int: the index into ``phases`` of each sample of ``plan``. A sample on a boundary (within
        1e-9 s) belongs to the later phase, as the plan table's ``phase`` and ``stage`` columns have it."""
        starts = np.array([p.t0 for p in self.phases]) - 1e-9
        return np.clip(np.searchsorted(starts, self.plan.t, side="right") - 1, 0, len(self.phases) - 1)

    def samples(self, stage: str | None = None, index: int | None = None) -> np.ndarray:
        """(N,) bool: the samples in phases of ``stage`` (None: any; ``"transit"``: retract, move and
        approach) and ``index``, each boundary sample in the later phase only (:meth:`stage_mask` takes
        both boundaries)."""
        wanted = np.array([_stage_matches(p.stage, stage) and (index is None or p.index == index)
                           for p in self.phases])
        return wanted[self.sample_phase()]

    def sample_labels(self) -> tuple[np.ndarray, np.ndarray]:
        """The ``phase`` (str) and ``stage`` (float code) columns the spans imply, per sample."""
        k = self.sample_phase()
        phase = np.array([p.label for p in self.phases], dtype=str)[k]
        stage = np.array([float(STAGES.index(p.stage)) for p in self.phases])[k]
        return phase, stage

    @classmethod
    def from_plan(cls, plan: Plan) -> PhasedPlan:
        """The job plan of a plan table with ``stage`` (and ``phase``) columns, e.g. one read back by
        :func:`plan_from_csv`: each run of samples in one phase is a span from its first sample to the next
        run's first sample (the last span to the last sample)."""
        if "stage" not in plan.extras:
            raise ProblemError("not a job plan: no 'stage' column")
        code = np.asarray(plan.extras["stage"], float)
        if np.any(~np.isin(code, np.arange(len(STAGES)))):
            raise ProblemError(f"not a job plan: 'stage' holds values other than 0..{len(STAGES) - 1}")
        label = np.asarray(plan.extras.get("phase", np.full(len(code), "")), str)
        run_starts = [0] + [k for k in range(1, len(code)) if code[k] != code[k - 1] or label[k] != label[k - 1]]
        phases, seam = [], -1
        for n, k in enumerate(run_starts):
            stage = STAGES[int(code[k])]
            if stage == "weld":
                seam = int(label[k]) if label[k].strip() else seam + 1
            t1 = plan.t[run_starts[n + 1]] if n + 1 < len(run_starts) else plan.t[-1]
            phases.append(PhaseSpan(stage, max(seam, 0), float(plan.t[k]), float(t1)))
        return cls(plan, tuple(phases))


def _stage_matches(stage: str, wanted: str | None) -> bool:
    return wanted is None or stage == wanted or (wanted == "transit" and stage != "weld")

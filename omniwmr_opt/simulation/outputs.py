"""What a simulation shows: the torch tip against the seam, and the files ``tracking.csv`` and
``simulation.json`` (its figure, ``tracking.png``, is drawn in ``report.tracking``).

Path accuracy (ISO 9283-style, while welding: the whole of a single-seam plan) is the distance of the
tip from the seam *curve*, not from the scheduled point; the place along the seam against the schedule
is reported apart (``tip_along``; against the plan's own tip ``tip_along_vs_plan``), and so is the
deviation from the plan's own tip path at the same time (``tip_tracking_error``: what the controller adds
to what the plan already had).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from ..dynamics import tool_poses
from ..paths.seam import Seam, seam_distance, torch_angles
from ..plan import coordinates, json_default
from ..problem import Problem
from .run import SimulationResult

COORDINATES = coordinates(5)  # the SCORBOT's; a result's own: coordinates(result.n_joints)
_DENSE_STEP = 1e-4  # m, chord length of the seam polyline the closest point is searched on


def closest_arclength(seam: Seam, points) -> np.ndarray:
    """Arclength s (m) of the seam point nearest to each point (N, 3): the nearest vertex of the seam
    sampled every 0.1 mm, refined by projection on its two chords (exact on lines; on arcs within the
    chord's sagitta)."""
    pts = np.atleast_2d(np.asarray(points, float))
    s = np.concatenate([np.linspace(a, a + ln, max(2, int(np.ceil(ln / _DENSE_STEP)) + 1))
                        for a, ln in zip(seam.segment_starts, seam.segment_lengths)])
    s = np.unique(s)
    vert = seam.point(s)
    _, i = cKDTree(vert).query(pts)
    best_s, best_d = s[i].copy(), np.linalg.norm(pts - vert[i], axis=1)
    for lo in (i - 1, i):
        lo = np.clip(lo, 0, len(s) - 2)
        a, b = vert[lo], vert[lo + 1]
        e = b - a
        u = np.clip(np.einsum("ij,ij->i", pts - a, e) / np.einsum("ij,ij->i", e, e), 0.0, 1.0)
        d = np.linalg.norm(pts - (a + u[:, None] * e), axis=1)
        better = d < best_d
        best_s[better] = (s[lo] + u * (s[lo + 1] - s[lo]))[better]
        best_d[better] = d[better]
    return best_s


@dataclass(frozen=True, eq=False)
class SeamDeviation:
    """The tip against the seam at N times: ``distance`` to the seam curve (m), split into ``across``
    (in the workpiece plane, + to the left of the travel direction) and ``height`` (along the surface
    normal, + out of the material); ``along`` (m, + ahead) the tip's place on the seam minus the
    scheduled one; ``work_angle``, ``travel_angle`` (rad) of the torch there."""

    distance: np.ndarray
    across: np.ndarray
    height: np.ndarray
    along: np.ndarray
    work_angle: np.ndarray
    travel_angle: np.ndarray


def seam_deviation(problem: Problem, t, tip, axis) -> SeamDeviation:
    seam, normal = problem.seam, np.asarray(problem.surface_normal, float)
    s = closest_arclength(seam, tip)
    foot, tangent = seam.point(s), seam.tangent(s)
    d = tip - foot
    left = np.cross(normal, tangent)
    left /= np.linalg.norm(left, axis=1, keepdims=True)
    scheduled = problem.seam_law.sample(np.asarray(t, float))[0]
    work, travel = torch_angles(axis, tangent, normal)
    return SeamDeviation(seam_distance(tip, seam), np.einsum("ij,ij->i", d, left), d @ normal, s - scheduled, work,
                         travel)


def _stats(x) -> dict:
    x = np.abs(np.asarray(x, float))
    return {"max": float(x.max()), "rms": float(np.sqrt(np.mean(x**2)))} if x.size else {"max": None, "rms": None}


@dataclass(frozen=True, eq=False)
class Tracking:
    """A simulation's tip and torch against the seam and against the plan's own tip path."""

    tip: np.ndarray  # (K, 3) m, world: the simulated tip
    tip_ref: np.ndarray  # (K, 3) the plan's tip at the same times (reference motion)
    actual: SeamDeviation
    plan: SeamDeviation

    @property
    def tracking_error(self) -> np.ndarray:
        """m, |simulated tip − plan's tip| at the same time."""
        return np.linalg.norm(self.tip - self.tip_ref, axis=1)


def tracking(problem: Problem, result: SimulationResult) -> Tracking:
    model = problem.model
    tip, axis = tool_poses(model, result.q, result.mount_offset)
    tip_ref, axis_ref = tool_poses(model, result.q_ref, result.mount_offset)
    return Tracking(tip, tip_ref, seam_deviation(problem, result.t, tip, axis),
                    seam_deviation(problem, result.t, tip_ref, axis_ref))


def simulation_summary(problem: Problem, result: SimulationResult, tr: Tracking, plan_path: str | None = None) -> dict:
    """The content of ``simulation.json``."""
    a, p = tr.actual, tr.plan
    s = result.settings
    err = result.q_ref - result.q
    n = result.n_joints
    work_err = np.rad2deg(a.work_angle - p.work_angle)
    travel_err = np.rad2deg(a.travel_angle - p.travel_angle)
    return {
        "problem": problem.name, "plan": plan_path, "controller": result.controller,
        "completed": not result.diverged, "divergence": result.divergence,
        "simulated_s": float(result.t[-1] - result.t[0]) if len(result.t) else 0.0, "plan_duration_s": result.plan_duration,
        "path_accuracy_max_m": _stats(a.distance)["max"], "path_accuracy_rms_m": _stats(a.distance)["rms"],
        "plan_path_accuracy_max_m": _stats(p.distance)["max"], "plan_path_accuracy_rms_m": _stats(p.distance)["rms"],
        "tip_tracking_error_m": _stats(tr.tracking_error), "across_seam_m": _stats(a.across),
        "height_m": _stats(a.height), "along_seam_m": _stats(a.along), "along_seam_lag_m": _stats(a.along - p.along),
        "work_angle_error_deg": _stats(work_err), "travel_angle_error_deg": _stats(travel_err),
        "joint_error": {name: _stats(err[:, j]) for j, name in enumerate(coordinates(n))},
        "saturated_ticks": {**{f"q{i + 1}": int(result.saturated_arm[:, i].sum()) for i in range(n)},
                            **{f"wheel{i + 1}": int(result.saturated_wheel[:, i].sum()) for i in range(4)}},
        "peak_joint_torque_Nm": np.abs(result.force[:, 3:]).max(axis=0).tolist() if len(result.t) else None,
        "peak_wheel_torque_Nm": float(np.abs(result.wheel_torque).max()) if len(result.t) else None,
        "ticks": len(result.t), "wall_time_s": result.wall_time_s,
        "settings": {"control_rate_hz": s.control_rate, "timestep_s": s.timestep, "integrator": "RK4",
                     "zeta": s.zeta, "arm_bandwidth_hz": list(s.arm_bandwidth_hz) if n == len(s.arm_bandwidth_hz)
                     else [s.arm_bandwidth_hz[0]] * n,
                     "platform_bandwidth_hz": list(s.platform_bandwidth_hz), "gains": result.gains,
                     "disturbances": s.disturbances.model_dump()},
        "mount_offset_m": np.asarray(result.mount_offset).tolist(),
    }


def tracking_columns(result: SimulationResult, tr: Tracking) -> dict[str, np.ndarray]:
    """``tracking.csv``'s columns at every control tick (SI; angles in rad, torch angle errors in deg).

    ``tip_deviation`` is the tip's distance from the seam, ``tip_across`` (in the workpiece plane, + left of
    the travel direction) and ``tip_height`` (along the surface normal) its parts; ``tip_along`` (+ ahead)
    the tip's place on the seam minus the schedule's, ``tip_along_vs_plan`` minus the plan's tip's;
    ``tip_tracking_error`` the distance to the plan's tip at the same time; torch angle errors are against
    the plan's torch."""
    cols = {"t": result.t}
    n = result.n_joints
    for j, name in enumerate(coordinates(n)):
        cols[f"{name}_cmd"] = result.q_ref[:, j]
        cols[name] = result.q[:, j]
    for j, c in enumerate("xyz"):
        cols[f"tip_{c}"] = tr.tip[:, j]
    for j, c in enumerate("xyz"):
        cols[f"tip_plan_{c}"] = tr.tip_ref[:, j]
    a, p = tr.actual, tr.plan
    cols.update(tip_deviation=a.distance, tip_across=a.across, tip_height=a.height, tip_along=a.along,
                tip_along_vs_plan=a.along - p.along, plan_tip_deviation=p.distance, tip_tracking_error=tr.tracking_error,
                work_angle_error_deg=np.rad2deg(a.work_angle - p.work_angle),
                travel_angle_error_deg=np.rad2deg(a.travel_angle - p.travel_angle))
    for i in range(n):
        cols[f"tau{i + 1}"] = result.force[:, 3 + i]
    for i in range(4):
        cols[f"tau_w{i + 1}"] = result.wheel_torque[:, i]
    for i in range(n):
        cols[f"sat_q{i + 1}"] = result.saturated_arm[:, i].astype(float)
    for i in range(4):
        cols[f"sat_w{i + 1}"] = result.saturated_wheel[:, i].astype(float)
    cols["saturated"] = (result.saturated_arm.sum(axis=1) + result.saturated_wheel.sum(axis=1)).astype(float)
    return cols


def write_tracking_csv(result: SimulationResult, tr: Tracking, path: Path) -> Path:
    """Every ``1/record_rate`` s of the control ticks (the first and last kept)."""
    cols = tracking_columns(result, tr)
    every = max(1, int(round(result.settings.control_rate / result.settings.record_rate)))
    rows = np.unique(np.append(np.arange(0, len(result.t), every), len(result.t) - 1)) if len(result.t) else []
    data = np.column_stack([v[rows] for v in cols.values()])
    with open(path, "w") as fh:
        fh.write(",".join(cols) + "\n")
        np.savetxt(fh, data, delimiter=",", fmt="%.10g")
    return path


def write_simulation(problem: Problem, result: SimulationResult, directory: str | Path, plan_path: str | None = None, *,
                     tr: Tracking | None = None) -> dict:
    """Write ``tracking.csv`` and ``simulation.json`` into ``directory`` (``tr``: the run's tracking, if already
    computed); returns the summary. The figure is :func:`..report.tracking.write_closed_loop`'s."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    tr = tracking(problem, result) if tr is None else tr
    summary = simulation_summary(problem, result, tr, plan_path)
    write_tracking_csv(result, tr, directory / "tracking.csv")
    (directory / "simulation.json").write_text(json.dumps(summary, indent=2, default=json_default) + "\n")
    return summary

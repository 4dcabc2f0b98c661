"""Speed study: at what welding speed does the platform's motion start to matter for the joint torques?

A point is a speed factor s: the problem with every time law compressed by s in time
(:meth:`.Problem.scaled_in_time`: duration/s, max speed ·s, max acceleration ·s², max jerk ·s³ for the
seam and for the baseline's platform path), so every path is the same, every velocity scales with s and
every acceleration with s². s = 1 is the problem as given. At each speed the baseline (the paper's
method) and the optimizer plan the weld; from each plan's own grid the study records the largest
normalized joint and wheel peaks, the smallest wheel normal load and, per joint, the *coupling share*:
max over time of |coupling part of τ_j| over max over time of |τ_j| (parts from
:func:`~omniwmr_opt.dynamics.torque_decomposition`; coupling = C_r1 + R_r q̈_p, what the platform's motion
adds to the arm's torques).

Physics the study rests on: on a fixed path every inertial, Coriolis and coupling term is a product of
two velocities or one acceleration, so it scales with s² exactly, and gravity does not scale at all. The
share of a joint that holds a static load therefore grows ∝ s² from zero until the dynamic terms rival
gravity; a joint without gravity load (q1 about the vertical, q5 rolling an axisymmetric torch, q4
with the torch hanging plumb) has a share that does not depend on speed at all (for the baseline, whose
plan is the same path at every s): the share says nothing about *whether* the platform matters there,
only how its torque splits. The answer is therefore sought on the joints with a static load (gravity
peak at least ``GRAVITY_LOAD`` of the torque limit), and the others are reported beside it.

Every speed has its own NLP (its time grid), so the optimizer solves each point cold from its
best-screened start (no warm chain between speeds; a primal chain measured on case 1b did not rescue the
high-speed points): points are chunks of one. An optimizer that fails at a speed is a result (its status
and the constraint that binds are recorded), not an error.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from ..errors import OmniWMRError, ProblemError
from ..plan import WHEELS, joint_names
from ..planners.solving import diagnose
from ..report.output import atomic_directory, atomic_file
from ..report.summary import plan_summary
from .engine import (Study, StudyKind, StudyPoint, Task, point_files, register_kind, store_row, stored_row, study_problem,
                     worker_context)
from .points import solve_baseline, solve_optimized

SHARE_THRESHOLD = 0.15  # the seed paper: "15–30 % more torque at manipulator joints when platform motion is involved"
GRAVITY_LOAD = 0.01  # a joint whose gravity torque peaks below this share of its limit carries no static load
# a plan is "within the limits" if it exceeds none by more than this share of the limit (the optimizer's
# interpolant rides a speed limit slightly between points); why: docs/decisions/0018-speed-study-limit-tolerance.md
LIMIT_TOLERANCE = 0.01
DEFAULT_SPEEDS = "1:100:13"  # log-spaced: 1, 1.47, 2.15, ..., 10, ..., 100 (every 10^(1/6))


def speed_factors(a: float, b: float, n: int, spacing: str = "log") -> np.ndarray:
    """``n`` speed factors from ``a`` to ``b`` (both > 0): geometric (``log``, equal ratios: the coupling
    grows ∝ s², so a linear grid would spend most points where it is already large) or ``linear``."""
    if not (a > 0 and b > 0):
        raise ValueError(f"--speeds: speed factors must be > 0, got {a:g}:{b:g}")
    if spacing not in ("log", "linear"):
        raise ValueError(f"--spacing must be log or linear, got {spacing!r}")
    if n == 1:
        return np.array([a])
    return np.geomspace(a, b, n) if spacing == "log" else np.linspace(a, b, n)


def speed_study(problem_path: str | Path, speeds=(1.0, 100.0, 13), spacing: str = "log", planner: str = "both",
                nodes: int | None = None, out: str | Path | None = None, simulate: bool = False):
    """The speed study of a problem: speed factors ``speeds`` = (from, to, count) spaced ``spacing``,
    ``planner`` baseline, optimized or both, the optimizer on ``nodes`` collocation intervals (None: the
    problem's ``solver.nodes``); results in ``out`` (default ``results/<name>/study_speed``). ``simulate``: each
    plan also runs in closed loop under every controller (:func:`closed_loop_metrics`)."""
    problem = study_problem(str(problem_path), None, nodes)
    factors = speed_factors(float(speeds[0]), float(speeds[1]), int(speeds[2]), spacing)
    mount = None if problem.mount_free else tuple(float(v) for v in problem.mount_offset)
    points = tuple(StudyPoint(i, mount, None, "speed", float(s)) for i, s in enumerate(factors))
    if planner not in ("baseline", "optimized", "both"):
        raise ValueError(f"--planner must be baseline, optimized or both, got {planner!r}")
    planners = ("baseline", "optimized") if planner == "both" else (planner,)
    out = Path(out) if out is not None else Path("results") / problem.name / "study_speed"
    return Study(str(problem_path), "speed", points, planners, out, chunk_size=1, nodes=nodes, spacing=spacing,
                 simulate=simulate)


def coupling_metrics(problem, plan) -> dict:
    """Per joint j (q1..qn): ``coupling_share_<j>`` = max_t |coupling part of τ_j| / max_t |τ_j| (None where
    τ_j is identically zero), the coupling and gravity parts' peaks (N·m), and over all joints the largest
    coupling peak as a share of its torque limit; the plan's own time grid. With the speed facts: welding
    (cruise) speed (mm/s), the seam law's peak acceleration (m/s²) and the platform's peak speed (mm/s) and
    acceleration (m/s²) in the plan, world x–y."""
    from ..dynamics import torque_decomposition

    parts = torque_decomposition(problem.model, plan.q, plan.qd, plan.qdd, plan.mount_offset)
    total = sum(parts[k] for k in parts)[:, 3:]  # the arm rows; the parts add up to the plan's tau_arm
    peak = np.abs(total).max(axis=0)
    coupling = np.abs(parts["coupling"][:, 3:]).max(axis=0)
    gravity = np.abs(parts["gravity"][:, 3:]).max(axis=0)
    row = {}
    for j, name in enumerate(plan.joint_names):
        # a joint whose torque vanishes (q5 rolling an axisymmetric torch) has no share to speak of
        row[f"coupling_share_{name}"] = float(coupling[j] / peak[j]) if peak[j] > 1e-12 else None
        row[f"coupling_peak_{name}_Nm"] = float(coupling[j])
        row[f"gravity_peak_{name}_Nm"] = float(gravity[j])
    row["coupling_peak_norm"] = float(np.max(coupling / problem.limits.joint_torque))
    _, _, sdd = problem.seam_law.sample(plan.t)
    row["welding_speed_mm_s"] = 1e3 * problem.seam_law.cruise_speed
    row["seam_peak_acceleration_m_s2"] = float(np.abs(sdd).max())
    row["platform_peak_speed_mm_s"] = 1e3 * float(np.linalg.norm(plan.qd[:, :2], axis=1).max())
    row["platform_peak_acceleration_m_s2"] = float(np.linalg.norm(plan.qdd[:, :2], axis=1).max())
    return row


LOWER_BOUNDS = ("normal load", "reach margin", "keep-out clearance")
# limits whose use grows with speed, as (column, what) : 1 at the limit. The others (joint position, reach,
# keep-out) depend on the path, which speed does not change for the baseline: judged point by point
USES = (("use_joint_speed", "joint speed"), ("use_joint_torque", "joint torque"), ("use_wheel_speed", "wheel speed"),
        ("use_wheel_torque", "wheel torque"), ("use_normal_load", "normal load"))


def limit_use(problem, plan) -> dict:
    """How much of each speed-dependent limit the plan uses, 1 at the limit: the largest |q̇_j| / its limit,
    |τ_j| / its limit, |ω_w| / its limit, |τ_w| / its limit, and for the normal loads the drop of the
    smallest load below the mean wheel load N̄ (a quarter of the weight) over the drop the limit allows,
    (N̄ − N_min) / (N̄ − N_limit). Speed and torque uses grow as s and (for torques above gravity) s²,
    smoothly enough to interpolate where a limit binds between the grid's speeds."""
    lim = problem.limits
    mean_load = float(plan.normal_loads.sum(axis=1).mean() / 4)
    uses = {"use_joint_speed": (np.abs(plan.qd[:, 3:]) / lim.joint_speed, plan.joint_names),
            "use_joint_torque": (np.abs(plan.tau_arm) / lim.joint_torque, plan.joint_names),
            "use_wheel_speed": (np.abs(plan.omega_wheel) / lim.wheel_speed, WHEELS),
            "use_wheel_torque": (np.abs(plan.tau_wheel) / lim.wheel_torque, WHEELS),
            "use_normal_load": ((mean_load - plan.normal_loads) / (mean_load - lim.min_normal_load), WHEELS)}
    row = {}
    for column, (use, names) in uses.items():
        row[column] = float(use.max())
        row[f"{column}_where"] = names[int(np.argmax(use.max(axis=0)))]  # the actuator nearest its limit
    return row


def limit_facts(violations: list[dict], use: dict) -> dict:
    """From a summary's ``limit_violations`` and the plan's :func:`limit_use`: which limits are broken
    (``violated``, "limit where" joined by "; "), the worst excess as a share of its limit
    (``worst_excess``; 0 when none) and whether the plan is within the limits (``within_limits``): every
    use at most 1 + ``LIMIT_TOLERANCE``, and no path limit (joint position, reach, keep-out) broken by more
    than that share."""
    worst, names, path_ok = 0.0, [], True
    for v in violations:
        bound, value = abs(v["bound"]), v["value"]
        if v["limit"] in LOWER_BOUNDS:
            excess = v["bound"] - value
        elif v["limit"] == "joint position":
            excess = abs(value - v["bound"])
        else:
            excess = abs(value) - bound
        # a zero bound (a keep-out clearance of 0) is judged in its own unit (m: 1 mm)
        worst = max(worst, excess / max(bound, 1e-3))
        names.append(f"{v['limit']} {v['where']}")
        if v["limit"] not in dict(USES).values() and excess / max(bound, 1e-3) > LIMIT_TOLERANCE:
            path_ok = False
    within = path_ok and all(use[c] <= 1 + LIMIT_TOLERANCE for c, _ in USES)
    return {"violated": "; ".join(names), "worst_excess": float(worst), "within_limits": within}


def run_speed_task(task: Task) -> list[dict]:
    """Solve a speed study's points (in this process), each stored when done; stored points are read."""
    store = Path(task.store)
    store.mkdir(parents=True, exist_ok=True)
    rows = []
    for point in task.points:
        json_path = point_files(store, point.index)[0]
        done = stored_row(store, point.index)
        if done is not None and not np.isclose(done["speed"], point.speed, rtol=1e-12, atol=0.0):
            # a resumed study must be the same study: another --speeds or --spacing would read old rows
            raise ProblemError(f"{store.parent.parent}: point {point.index} was solved at speed factor "
                               f"{done['speed']:.6g}, this study has {point.speed:.6g} there; delete the folder "
                               f"or pass another --out")
        if done is None:
            done = store_row(json_path, _speed_row(task, point))
        rows.append(done)
    return rows


def _speed_row(task: Task, point) -> dict:
    problem = study_problem(task.problem_path, point.speed, task.nodes)
    row = {"index": point.index, "label": point.label, "speed": point.speed, "duration_s": problem.duration,
           "mount_x": None if point.mount is None else point.mount[0],
           "mount_y": None if point.mount is None else point.mount[1]}
    start = time.perf_counter()
    plan = None
    if task.planner == "baseline":  # a path that cannot reach the seam is a point all the same
        result, plan = solve_baseline(problem, point)
        row.update(result)
        if plan is not None:
            summary = plan_summary(plan, problem, "baseline")
    else:
        problem, base, nlp = worker_context(task.problem_path, point.speed, task.nodes)
        try:
            result, sol, _ = solve_optimized(problem, base, nlp, point, None, None, task.starts)
        except OmniWMRError as exc:  # no start reaches the seam
            row.update(status="infeasible", success=False, message=str(exc)[:300])
        else:
            row.update(result)
            row.update(mount_x=float(sol.mount_offset[0]), mount_y=float(sol.mount_offset[1]))
            plan = sol.plan
            summary = plan_summary(plan, problem, "optimized")
            if not sol.success:  # the constraint the last iterate violates most, with where it binds
                row["binding"] = "; ".join(diagnose(nlp, sol.x, sol.keepout, top=1))
    row["solve_time_s"] = time.perf_counter() - start
    if plan is not None:
        row.update(coupling_metrics(problem, plan))
        use = limit_use(problem, plan)
        row.update(use)
        row.update(limit_facts(summary["limit_violations"], use))
    else:  # the welding speed is the law's, plan or not
        row["welding_speed_mm_s"] = 1e3 * problem.seam_law.cruise_speed
    if plan is not None and task.simulate:
        row.update(closed_loop_metrics(problem, plan))
    return row


# ---------------------------------------------------------------------------------------------- closed loop

ACCURACY = 0.5e-3  # m: the ±0.5 mm track accuracy arc-welding robots are sold on (issue 26)


def _key(controller: str) -> str:
    return controller.replace("-", "_")


def closed_loop_metrics(problem, plan) -> dict:
    """``path_accuracy_<controller>_m`` (max) and ``path_accuracy_rms_<controller>_m`` of the plan run in
    closed loop (:func:`omniwmr_opt.simulation.simulate_plan`, default settings) under every controller, and
    ``plan_path_accuracy_m``, the plan's own; None where a run diverged or the plan is not one of the problem
    (a failed solve's last iterate off the seam)."""
    from ..dynamics import tool_poses
    from ..paths.seam import seam_distance
    from ..simulation import CONTROLLERS, simulate_plan, simulation_summary, tracking

    # the plan's own on its samples, unless a completed run gives it on the control grid (a diverged run
    # covers only its beginning)
    own = float(seam_distance(tool_poses(problem.model, plan.q, plan.mount_offset)[0], problem.seam).max())
    row = {"plan_path_accuracy_m": own}
    for name in CONTROLLERS:
        row[f"path_accuracy_{_key(name)}_m"] = row[f"path_accuracy_rms_{_key(name)}_m"] = None
        try:
            result = simulate_plan(problem, plan, name)
        except OmniWMRError:
            continue
        s = simulation_summary(problem, result, tracking(problem, result))
        if s["completed"]:
            row["plan_path_accuracy_m"] = s["plan_path_accuracy_max_m"]
            row[f"path_accuracy_{_key(name)}_m"] = s["path_accuracy_max_m"]
            row[f"path_accuracy_rms_{_key(name)}_m"] = s["path_accuracy_rms_m"]
        else:
            row[f"divergence_{_key(name)}"] = s["divergence"]
    return row


def closed_loop_answer(table, planners, v1: float) -> list[str]:
    """The welding question: up to which speed each controller holds the seam within ±ACCURACY, per planner
    (the first speed at which the path accuracy reaches it, interpolated like the shares; a diverged run or
    a failed plan counts as beyond), and the table. [] when the study did not simulate."""
    from ..simulation import CONTROLLERS

    if not any("path_accuracy_fixed_base_m" in r for r in table.rows):
        return []
    parts, tables = [], []
    for planner in planners:
        rows = planner_rows(table, planner)
        if not rows:
            continue
        s = [r["speed"] for r in rows]
        said = []
        for name in CONTROLLERS:
            vals = [np.inf if r.get(f"path_accuracy_{_key(name)}_m") is None else r[f"path_accuracy_{_key(name)}_m"]
                    for r in rows]
            speed = crossing(s, vals, ACCURACY)
            if speed is None:
                said.append(f"{name} over the whole range (to s = {s[-1]:.3g})")
            elif speed <= s[0] and vals[0] >= ACCURACY:
                said.append(f"{name} not even at s = {s[0]:.3g} ({1e3 * vals[0]:.2f} mm)")
            else:
                said.append(f"{name} up to s = {speed:.3g} ({_mm(v1 * speed)} mm/s)")
        own = rows[0].get("plan_path_accuracy_m")
        parts.append(f"with the {planner} plan (its own tip {1e3 * own:.2f} mm off the seam at s = {s[0]:.3g}): "
                     + ", ".join(said) if own is not None else f"with the {planner} plan: " + ", ".join(said))
        tables += ["| s | welding speed [mm/s] | plan | the plan's own | "
                   + " | ".join(CONTROLLERS) + " |", "|" + "---|" * (4 + len(CONTROLLERS))] if not tables else []
        for r in rows:
            cells = ["" if r.get(k) is None else f"{1e3 * r[k]:.3f}"
                     for k in ["plan_path_accuracy_m"] + [f"path_accuracy_{_key(n)}_m" for n in CONTROLLERS]]
            tables.append(f"| {r['speed']:.3g} | {r['welding_speed_mm_s']:.1f} | {planner} | " + " | ".join(cells) + " |")
    sentence = (f"**Closed loop (`--simulate`):** the torch tip stays within ±{1e3 * ACCURACY:g} mm of the seam (the "
                "path accuracy: its largest distance from the seam while welding, in MuJoCo) " + "; ".join(parts) + ".")
    return ["## Closed loop", "", sentence, "",
            "Path accuracy in mm under each controller of `omniwmr_opt/simulation/defaults.yaml` (fixed-base: joint PD "
            "+ fixed-base gravity, blind to the coupling; feedforward: the same + the plan's coupled torques; "
            "computed-torque: on the full coupled model); empty where the run diverged (stopped: a tracking or rate error beyond "
            "the limits of `divergence` in `defaults.yaml`, or torques chattering between their limits; the reason is in "
            "`points.csv`).", ""] + tables + [""]


# ---------------------------------------------------------------------------------------------- answer


def loaded_joints(rows: list[dict], limits_torque) -> list[str]:
    """The joints that hold a static load in these (successful, speed-sorted) rows: gravity peak at least
    ``GRAVITY_LOAD`` of the torque limit at the slowest point (gravity does not depend on speed; with the
    optimizer it changes only as its postures do)."""
    if not rows:
        return []
    slow = rows[0]
    joints = joint_names(len(limits_torque))
    return [j for k, j in enumerate(joints) if slow[f"gravity_peak_{j}_Nm"] >= GRAVITY_LOAD * limits_torque[k]]


def crossing(speeds, shares, threshold: float = SHARE_THRESHOLD) -> float | None:
    """The first speed factor at which ``shares`` (at increasing ``speeds``) reaches ``threshold``,
    interpolated linearly in log(share) against log(s) (the share grows ∝ s² at low speed, a straight line
    there; linearly where a share is 0); the first speed if it starts there; None if never."""
    s, y = np.asarray(speeds, float), np.asarray(shares, float)
    for k in range(len(s)):
        if not y[k] >= threshold:
            continue
        if k == 0:
            return float(s[0])
        (s0, s1), (y0, y1) = s[k - 1:k + 1], y[k - 1:k + 1]
        if y0 > 0:
            f = (np.log(threshold) - np.log(y0)) / (np.log(y1) - np.log(y0))
        else:
            f = (threshold - y0) / (y1 - y0)
        return float(np.exp(np.log(s0) + f * (np.log(s1) - np.log(s0))))
    return None


def interpolate(rows: list[dict], column: str, speed: float) -> float:
    """``column`` at ``speed`` between the (speed-sorted) rows around it, linear in log-log like the
    crossings (linear where a value is not positive)."""
    s = np.array([r["speed"] for r in rows])
    k = int(np.clip(np.searchsorted(s, speed), 1, len(s) - 1)) if len(s) > 1 else 0
    if len(s) == 1 or speed <= s[0]:
        return float(rows[0][column])
    (s0, s1), (y0, y1) = s[k - 1:k + 1], (rows[k - 1][column], rows[k][column])
    f = (np.log(speed) - np.log(s0)) / (np.log(s1) - np.log(s0))
    if y0 > 0 and y1 > 0:
        return float(np.exp(np.log(y0) + f * (np.log(y1) - np.log(y0))))
    return float(y0 + f * (y1 - y0))


def planner_rows(table, planner: str) -> list[dict]:
    """The planner's successful points, by speed."""
    return sorted(table.select(planner, success_only=True), key=lambda r: r["speed"])


def limit_speed(table, planner: str) -> dict:
    """Where the planner's plans leave the limits: ``last_within`` (the fastest grid speed up to which every
    plan is within them), ``first_beyond`` (the next successful one, not within them) and ``speed``, the
    speed factor at which the first limit binds, interpolated between the two like the shares (log use
    against log s, at 1 + ``LIMIT_TOLERANCE``) for the speed-dependent limits, else ``first_beyond``; a
    speed at which the planner fails bounds it too. ``binds``: the limit that binds first (with the
    actuators it breaks at ``first_beyond``). None throughout where the plans are within the limits."""
    rows = planner_rows(table, planner)
    failed = sorted(r["speed"] for r in table.select(planner) if not r.get("success"))
    out = next((k for k, r in enumerate(rows) if not r.get("within_limits")), len(rows))
    facts = {"last_within": rows[out - 1]["speed"] if out > 0 else None,
             "first_beyond": rows[out]["speed"] if out < len(rows) else None, "speed": None, "binds": None,
             "failed": failed, "top": rows[-1]["speed"] if rows else None}
    if out < len(rows):
        beyond = rows[out]
        where = _limit_kinds(beyond["violated"])
        facts.update(speed=beyond["speed"], binds=where)
        if out > 0:
            before = rows[out - 1]
            for col, kind in USES:
                if beyond[col] > 1 + LIMIT_TOLERANCE:
                    s = crossing([before["speed"], beyond["speed"]], [before[col], beyond[col]], 1 + LIMIT_TOLERANCE)
                    if s is not None and s < facts["speed"]:
                        facts.update(speed=s, binds=f"{kind} {beyond[col + '_where']}")
    first_failure = next((f for f in failed if facts["last_within"] is None or f > facts["last_within"]), None)
    if first_failure is not None and (facts["speed"] is None or first_failure < facts["speed"]):
        facts.update(speed=first_failure, binds="no converged plan")
    return facts


def answer(table, planners, limits_torque) -> tuple[str, dict]:
    """The study's answer, one sentence, and its facts: per planner and loaded joint, the speed at which
    the coupling share first reaches ``SHARE_THRESHOLD`` and whether that is below the speed at which the
    planner's plans leave the limits (:func:`limit_speed`); the earliest such crossing within the limits,
    else how high the share gets within them."""
    facts = {"crossings": [], "within": None, "highest": None, "limits": {}}
    for planner in planners:
        rows = planner_rows(table, planner)
        if not rows:
            continue
        lim = limit_speed(table, planner)
        facts["limits"][planner] = lim
        v1 = rows[0]["welding_speed_mm_s"] / rows[0]["speed"]  # mm/s at s = 1: the speed scales with s
        for j in loaded_joints(rows, limits_torque):
            shares = [r[f"coupling_share_{j}"] or 0.0 for r in rows]
            s = crossing([r["speed"] for r in rows], shares)
            if s is not None:
                facts["crossings"].append({"planner": planner, "joint": j, "speed": s, "welding_speed_mm_s": s * v1,
                                           "peak_norm": interpolate(rows, f"peak_{j}_norm", s),
                                           "within_limits": lim["speed"] is None or s < lim["speed"]})
            inside = [(sh, r) for sh, r in zip(shares, rows) if lim["speed"] is None or r["speed"] < lim["speed"]]
            if inside:
                sh, r = max(inside, key=lambda t: t[0])
                if facts["highest"] is None or sh > facts["highest"]["share"]:
                    facts["highest"] = {"planner": planner, "joint": j, "share": sh, "speed": r["speed"],
                                        "welding_speed_mm_s": r["welding_speed_mm_s"]}
    inside = [c for c in facts["crossings"] if c["within_limits"]]
    pct = f"{100 * SHARE_THRESHOLD:g} %"
    if inside:
        c = min(inside, key=lambda c: c["speed"])
        facts["within"] = c
        tail = ""
        for p in planners:  # the other planner's first crossing, within its limits or not
            mine = sorted((d for d in facts["crossings"] if d["planner"] == p), key=lambda d: d["speed"])
            if p == c["planner"] or p not in facts["limits"]:
                continue
            d = next((d for d in mine if d["within_limits"]), mine[0] if mine else None)
            if d is None:
                tail += f"; with the {p} plan it does not within the range"
            elif d["within_limits"]:
                tail += (f"; with the {p} plan it is {d['joint']}'s, at s = {d['speed']:.3g} "
                         f"({_mm(d['welding_speed_mm_s'])} mm/s)")
            else:
                tail += (f"; with the {p} plan only beyond its limits ({d['joint']}'s at s = {d['speed']:.3g}, "
                         f"{_mm(d['welding_speed_mm_s'])} mm/s; {facts['limits'][p]['binds']} binds at "
                         f"s = {facts['limits'][p]['speed']:.3g})")
        sentence = (f"**Answer:** the platform coupling first reaches {pct} of a joint's peak at speed factor "
                    f"s = {c['speed']:.3g}, a welding speed of {_mm(c['welding_speed_mm_s'])} mm/s: {c['joint']}'s "
                    f"peak ({100 * c['peak_norm']:.2g} % of its torque limit there), with the {c['planner']} plan, "
                    f"within every limit there{_binds(facts, c['planner'])}{tail}.")
    else:
        h = facts["highest"]
        beyond = [c for c in facts["crossings"] if not c["within_limits"]]
        later = ""
        if beyond:
            c = min(beyond, key=lambda c: c["speed"])
            later = (f"; it does only beyond the limits, at s = {c['speed']:.3g} ({_mm(c['welding_speed_mm_s'])} mm/s) "
                     f"on {c['joint']} with the {c['planner']} plan")
        high = ("" if h is None else f", the most being {100 * h['share']:.3g} % of {h['joint']}'s peak with the "
                f"{h['planner']} plan at s = {h['speed']:.3g} ({_mm(h['welding_speed_mm_s'])} mm/s)")
        sentence = (f"**Answer:** within the limits the platform coupling does not reach {pct} of any "
                    f"statically loaded joint's peak{high}{later}.")
    return sentence, facts


def _binds(facts: dict, planner: str) -> str:
    lim = facts["limits"][planner]
    if lim["speed"] is None:
        return ""
    return f" (its first limit, {lim['binds']}, binds at s = {lim['speed']:.3g})"


# ---------------------------------------------------------------------------------------------- report


def _v1(table) -> float:
    """Welding speed (mm/s) at s = 1."""
    r = next(r for r in table.rows if r.get("welding_speed_mm_s") is not None)
    return r["welding_speed_mm_s"] / r["speed"]


def speed_plots(study, table, directory: Path) -> list[str]:
    """``speed.png``: against the speed factor s (log axis; welding speed on top), the largest normalized
    joint and wheel peaks, each joint's coupling share with the 15 % line, and the smallest normal load."""
    from ..report.figures import plt, save_figure

    from ..problem import load_problem

    limits = study_problem(study.problem_path, None, study.nodes).limits
    v1 = _v1(table)
    fig, axes = plt.subplots(3, 1, figsize=(8, 11), sharex=True)
    styles = {"baseline": ("C0", "o", "-"), "optimized": ("C3", "s", "--")}
    for planner in study.planners:
        color, marker, ls = styles[planner]
        rows = planner_rows(table, planner)
        if not rows:
            continue
        s = np.array([r["speed"] for r in rows])
        inside = np.array([bool(r.get("within_limits")) for r in rows])
        _curve(axes[0], s, inside, [100 * r["peak_joint_norm"] for r in rows], f"{planner}: joints", color, marker, ls)
        _curve(axes[0], s, inside, [100 * r["peak_wheel_norm"] for r in rows], f"{planner}: wheels", color, "^", ":")
        loaded = loaded_joints(rows, limits.joint_torque)
        for k, j in enumerate(joint_names(len(limits.joint_torque))):
            y = [r[f"coupling_share_{j}"] for r in rows]
            if all(v is None or v <= 0 for v in y):
                continue
            y = [np.nan if v is None or v <= 0 else 100 * v for v in y]
            _curve(axes[1], s, inside, y, f"{planner}: {j}" + ("" if j in loaded else " (no gravity load)"),
                   f"C{k}", marker, ls, lw=2.0 if j in loaded else 0.8)
        _curve(axes[2], s, inside, [r["min_normal_load_N"] for r in rows], planner, color, marker, ls)
        failed = [r["speed"] for r in table.select(planner) if not r.get("success")]
        for ax in axes[:1]:
            if failed:
                ax.plot(failed, np.full(len(failed), 100.0), "x", color=color, ms=9, mew=2,
                        label=f"{planner}: failed / infeasible")
    axes[0].axhline(100, color="k", lw=0.8)
    axes[0].set_yscale("log")
    axes[0].set_ylabel("largest torque peak [% of limit]")
    axes[0].set_title(f"{load_problem(study.problem_path).name}: welding speed {v1:.1f} mm/s × s, every time law "
                      "compressed by s\nfilled markers: within every limit; open: a limit broken", fontsize=9)
    axes[0].text(axes[0].get_xlim()[0], 100, " torque limit", va="bottom", fontsize=7)
    axes[1].axhline(100 * SHARE_THRESHOLD, color="k", lw=1.2, ls="-.", label="15 % (the seed paper's claim)")
    _, facts = answer(table, study.planners, limits.joint_torque)
    inside = sorted((c for c in facts["crossings"] if c["within_limits"]), key=lambda c: c["speed"])
    for i, c in enumerate(inside):  # the crossings within the limits, labelled one under the other
        axes[1].plot(c["speed"], 100 * SHARE_THRESHOLD, "*", color="k", ms=12, zorder=5)
        axes[1].annotate(f"{c['joint']}, {c['planner']}: s = {c['speed']:.3g}", (c["speed"], 100 * SHARE_THRESHOLD),
                         textcoords="offset points", xytext=(8, -14 - 11 * i), fontsize=7)
    axes[1].set_yscale("log")
    axes[1].set_ylabel("coupling share of the joint's peak [%]\nmax|τ_coupling| / max|τ|")
    axes[2].axhline(limits.min_normal_load, color="k", lw=0.8, ls="-.",
                    label=f"min normal load limit {limits.min_normal_load:g} N")
    axes[2].axhline(0, color="0.5", lw=0.8)
    # loads fall to −10⁴ N beyond lift-off: linear within ±100 N, where the limit is, logarithmic beyond
    axes[2].set_yscale("symlog", linthresh=100)
    axes[2].set_ylabel("smallest wheel normal load [N]")
    axes[2].set_xlabel("speed factor s (velocities × s, accelerations × s²)")
    axes[2].set_xscale("log")
    top = axes[0].secondary_xaxis("top", functions=(lambda x: x * v1, lambda x: x / v1))
    top.set_xlabel("welding speed [mm/s]")
    for ax in axes:
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7, ncol=2)
    save_figure(fig, directory / "speed.png", dpi=110)
    return ["speed.png"]


def _curve(ax, s, inside, y, label, color, marker, line, lw=1.5):
    """A line through the points, markers filled where the plan is within every limit, open where it
    breaks one by more than ``LIMIT_TOLERANCE``."""
    y = np.asarray(y, float)
    ax.plot(s, y, line, color=color, lw=lw, label=label)
    ax.plot(s[inside], y[inside], marker, color=color, ms=5, ls="none")
    ax.plot(s[~inside], y[~inside], marker, color=color, ms=5, ls="none", mfc="white")


def _pct(v) -> str:
    return "" if v is None else f"{100 * v:.3g}"


def speed_readme(study, table, figures: list[str]) -> str:
    """The study's README: how the speed is scaled, the answer sentence, the per-planner tables."""
    problem = study_problem(study.problem_path, None, study.nodes)
    limits = problem.limits
    v1 = _v1(table)
    sentence, facts = answer(table, study.planners, limits.joint_torque)
    nodes = f"{problem.solver.nodes} collocation intervals" + (" (set by the study's --nodes)" if study.nodes else "")
    lines = [f"# {problem.name}: speed study", "",
             "Produced by `omniwmr-opt study speed` (see `results/README.md`); do not edit by hand. "
             f"{len(study.points)} speed factors s ({study.spacing} spacing); every point in `points.csv`.", "",
             f"At speed factor s every time law of the problem is compressed by s: duration {problem.duration:.4g} s / s, "
             f"welding speed {v1:.2f} mm/s × s, the seam's and the platform path's maximum accelerations × s², jerks "
             "× s³. The torch, the platform and (for the baseline) the arm follow the same paths, every velocity × s, "
             "every acceleration × s². Limits are the robot's; s = 1 is the problem as given. The optimizer runs on "
             f"{nodes}, cold from its best-screened start at every speed.", "",
             "*Coupling share* of a joint: max over time of |coupling part of τ_j| (C_r1 + R_r q̈_p, what the "
             "platform's motion adds) divided by max over time of |τ_j|, from `torque_decomposition` on the plan's "
             "own grid. The inertial, Coriolis and coupling parts all scale with s², gravity not at all, so on a "
             "joint that holds a static load the share grows ∝ s² at first.", "",
             sentence, ""]
    lines += _context(table, study.planners, facts, limits)
    for planner in study.planners:
        rows = sorted(table.select(planner), key=lambda r: r["speed"])
        loaded = loaded_joints(planner_rows(table, planner), limits.joint_torque)
        joints = joint_names(len(limits.joint_torque))
        heads = " | ".join(f"{j}{'*' if j in loaded else ''}" for j in joints)
        lines += [f"## {planner}", "",
                  f"Coupling share in % of each joint's peak (* = joint with a static load: gravity at least "
                  f"{100 * GRAVITY_LOAD:g} % of its torque limit; the answer is read on these). Limits: those broken "
                  f"by more than {100 * LIMIT_TOLERANCE:g} % of the limit (worst excess in %).", "",
                  f"| s | welding speed [mm/s] | platform peak accel. [m/s²] | status | joint peak [% of limit] | "
                  f"wheel peak [% of limit] | {heads} | coupling peak [% of limit] | min normal load [N] | limits |",
                  "|" + "---|" * (9 + len(joints))]
        for r in rows:
            status = r["status"] if not r.get("success") or planner == "optimized" else "ok"
            if "peak_joint_norm" not in r or r.get("coupling_peak_norm") is None:
                lines.append(f"| {r['speed']:.3g} | {r['welding_speed_mm_s']:.1f} | | {status} |"
                             + " |" * (5 + len(joints)))
                continue
            shares = " | ".join(_pct(r[f"coupling_share_{j}"]) for j in joints)
            broken = "within" if r.get("within_limits") else \
                f"{_limit_kinds(r['violated'])} ({100 * r['worst_excess']:.3g} %)"
            if not r.get("success"):
                broken = "(last iterate) " + broken
            lines.append(f"| {r['speed']:.3g} | {r['welding_speed_mm_s']:.1f} | "
                         f"{r['platform_peak_acceleration_m_s2']:.3g} | {status} | {100 * r['peak_joint_norm']:.3g} | "
                         f"{100 * r['peak_wheel_norm']:.3g} | {shares} | {100 * r['coupling_peak_norm']:.3g} | "
                         f"{r['min_normal_load_N']:.1f} | {broken} |")
        failed = [r for r in rows if not r.get("success") and r.get("binding")]
        if failed:
            lines += ["", "Where the optimizer failed, the constraint its last iterate violates most:", ""]
            lines += [f"- s = {r['speed']:.3g}: {r['status']} after {r['iterations']} iterations; {r['binding']}"
                      for r in failed]
        lines.append("")
    lines += closed_loop_answer(table, study.planners, v1)
    lines += ["## Figures", ""] + [f"![{f}](plots/{f})" for f in figures] + [""]
    return "\n".join(lines)


def _limit_kinds(violated: str) -> str:
    """"joint speed q1; joint speed q3; normal load RL" -> "joint speed q1, q3; normal load RL"."""
    kinds: dict[str, list[str]] = {}
    for item in filter(None, violated.split("; ")):
        kind, _, where = item.rpartition(" ")
        kinds.setdefault(kind, []).append(where)
    return "; ".join(f"{k} {', '.join(w)}" for k, w in kinds.items())


def _context(table, planners, facts, limits) -> list[str]:
    """What frames the answer: where each planner's limits bind and the joints without a static load."""
    lines = []
    for planner in planners:
        lim = facts["limits"].get(planner)
        if lim is None:
            continue
        if lim["speed"] is None:
            text = f"within every limit up to the top of the range (s = {lim['top']:.3g})"
        elif lim["binds"] == "no converged plan":  # said below
            text = "within every limit" + ("" if lim["last_within"] is None else f" up to s = {lim['last_within']:.3g}")
        elif lim["last_within"] is None:
            text = f"beyond a limit already at s = {lim['first_beyond']:.3g} ({lim['binds']})"
        else:
            text = (f"within every limit up to s = {lim['last_within']:.3g}; its first limit, {lim['binds']}, binds at "
                    f"s = {lim['speed']:.3g}" + ("" if lim["speed"] == lim["first_beyond"] else
                                                 f" (interpolated; at s = {lim['first_beyond']:.3g} it is broken)"))
        if lim["failed"]:
            text += f"; it fails (no converged plan) at s = {', '.join(f'{s:.3g}' for s in lim['failed'])}"
        lines.append(f"- The {planner} plan is {text}.")
        rows = planner_rows(table, planner)
        loaded = loaded_joints(rows, limits.joint_torque)
        joints = joint_names(len(limits.joint_torque))
        free = [j for j in joints if j not in loaded and rows[0][f"coupling_share_{j}"] is not None]
        if free:
            r = rows[0]
            desc = ", ".join(f"{j} {_share_range(rows, j)} % (its peak {100 * r[f'peak_{j}_norm']:.2g} % of its limit "
                             f"at s = {r['speed']:.3g})" for j in free)
            lines.append(f"  Joints without a static load ({planner}), coupling share over the range: {desc}. Every "
                         "part of their torque scales with s², so the share changes with speed only as the plan's "
                         "shape does (for the baseline, which keeps its shape, not at all); in N·m their coupling "
                         "grows as s² (the coupling-peak column).")
    crossings = facts["crossings"]
    if crossings:
        lines.append("- Speed at which the coupling reaches 15 % of the peak, by planner and loaded joint: "
                     + "; ".join(f"{c['planner']} {c['joint']} s = {c['speed']:.3g} ({_mm(c['welding_speed_mm_s'])} mm/s"
                                 f"{'' if c['within_limits'] else ', beyond the limits'})" for c in crossings) + ".")
    return lines + [""]


def _share_range(rows, j) -> str:
    v = [100 * r[f"coupling_share_{j}"] for r in rows if r[f"coupling_share_{j}"] is not None]
    lo, hi = f"{min(v):.3g}", f"{max(v):.3g}"
    return lo if lo == hi else f"{lo}–{hi}"


def _mm(v: float) -> str:
    """A welding speed in mm/s: whole millimetres from 100 mm/s on, else 3 significant digits."""
    return f"{v:.0f}" if v >= 100 else f"{v:.3g}"


def write_speed_outputs(study, table, facts: dict) -> None:
    """The speed study's plot and ``README.md`` (``facts``: none for this kind)."""
    with atomic_directory(study.out / "plots") as tmp:
        figures = speed_plots(study, table, tmp)
    text = speed_readme(study, table, figures)
    atomic_file(study.out / "README.md", lambda tmp: tmp.write_text(text))


register_kind(StudyKind("speed", speed_study, run_speed_task, write_speed_outputs))

__all__ = ["DEFAULT_SPEEDS", "GRAVITY_LOAD", "LIMIT_TOLERANCE", "SHARE_THRESHOLD", "answer", "coupling_metrics",
           "crossing", "limit_facts", "loaded_joints", "run_speed_task", "speed_factors", "speed_study",
           "study_problem", "write_speed_outputs"]

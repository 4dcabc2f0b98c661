"""`omniwmr-opt check`: what a problem file describes, without solving it."""

from __future__ import annotations

import numpy as np

from ..dynamics import reach_margin, torch_pitch, world_to_mount, wrist_reach
from ..errors import ReachError
from ..model import UrdfArm
from ..paths.keepout import keepout_clearance
from ..planners.baseline import baseline_plan, seam_targets, torch_postures
from ..planners.starts import automatic_platform, candidate_starts, require_usable
from ..problem import Job, Problem
from ..problem.job import joint_unit, transit_endpoints


URDF_SAMPLES = 41  # a URDF arm's reach needs its numerical IK at each sample (~0.1 s a target)


def reach_along_seam(problem: Problem, samples: int | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Times (s), arclengths (m) and the reach margin along the seam, with the platform on the given path:
    the DH arm's wrist inside its annulus (m, 401 samples); a URDF arm's reach measure (m/rad,
    :func:`~omniwmr_opt.dynamics.reach_margin`) at the postures of :func:`seam_postures` (``URDF_SAMPLES``
    samples; -inf where no posture reaches the tip)."""
    urdf = isinstance(problem.model.arm, UrdfArm)
    t = np.linspace(0.0, problem.duration, samples or (URDF_SAMPLES if urdf else 401))
    if urdf:
        q = seam_postures(problem, t)
        reached = ~np.isnan(q).any(axis=1)
        reach = np.full(len(t), -np.inf)
        if reached.any():
            reach[reached] = reach_margin(problem.model, q[reached])
        return t, seam_targets(problem, t)[2], reach
    tip, axis, s = seam_targets(problem, t)
    pose, _, _ = problem.platform.pose(t)
    tip_m = world_to_mount(problem.model, pose, problem.mount_offset, tip)
    return t, s, wrist_reach(problem.model, tip_m, torch_pitch(axis))


def seam_postures(problem: Problem, t) -> np.ndarray:
    """A URDF arm's postures (n,) at the seam points of times ``t`` (s, increasing) with the platform on the
    given path, by the baseline's continuous IK (:func:`~omniwmr_opt.planners.baseline.torch_postures` with
    ``continuous``: each posture the one nearest the posture before, so a branch jump shows as a jump,
    not as two unrelated solutions). A target no posture reaches gets a NaN row, and the next continues
    from the last posture reached. The reach margin is not applied: the check reports the measure."""
    tip, axis, _ = seam_targets(problem, np.asarray(t, float))
    pose, _, _ = problem.platform.pose(np.asarray(t, float))
    try:
        return torch_postures(problem, pose, tip, axis, continuous=True)
    except ReachError:
        pass  # some target is out of reach: walk the seam target by target to tell which
    out, previous = np.full((len(tip), problem.model.arm.n_joints), np.nan), None
    for k in range(len(tip)):
        try:
            out[k] = previous = torch_postures(problem, pose[k:k + 1], tip[k:k + 1], axis[k:k + 1], q_ref=previous,
                                               continuous=True)[0]
        except ReachError:
            continue
    return out


def describe_problem(problem: Problem) -> str:
    """A few lines a user reads before solving: geometry, timing, reach and clearance."""
    seam, law, plat = problem.seam, problem.seam_law, problem.platform
    kinds = sorted({type(seg).__name__.replace("Segment", "").lower() for seg in seam.segments})
    lines = [
        f"problem {problem.name}: {problem.description}".rstrip(": "),
        f"  source: {problem.source}",
        f"  seam: {seam.n_segments} segment(s) ({', '.join(kinds)}), length {seam.length * 1e3:.1f} mm, "
        f"{len(seam.corners())} corner(s), at height {problem.workpiece.height:.3f} m",
        f"  timing: {law.duration:.2f} s, travel speed {law.cruise_speed * 1e3:.2f} mm/s while welding, "
        f"rest at every corner",
        f"  torch: work {np.rad2deg(problem.torch.work_angle):.1f} deg, travel {np.rad2deg(problem.torch.travel_angle):.1f} deg, "
        f"elbow {problem.torch.elbow}",
    ]
    mount = f"  mount offset: {problem.mount_offset.tolist()} m"
    if problem.mount_free:
        b = problem.mount_bounds
        mount += f" (free for the optimizer within x {b[0].tolist()}, y {b[1].tolist()} m)"
    lines.append(mount)
    given = None
    if plat is None:
        lines.append("  platform: no path given; the baseline and the optimizer use automatic placement")
    else:
        lines.append(f"  platform (baseline): {plat.describe()}")
        t, s, margin = reach_along_seam(problem)
        k = int(np.argmin(margin))
        if isinstance(problem.model.arm, UrdfArm):  # the reach measure, m/rad
            lines.append(f"  reach measure along the seam (given platform path): min {margin[k]:.4f} m/rad at "
                         f"s = {s[k] * 1e3:.1f} mm (t = {t[k]:.1f} s); required {problem.limits.reach_margin:.4f} m/rad")
        else:
            lines.append(f"  reach margin along the seam (given platform path): min {margin[k] * 1e3:.1f} mm at "
                         f"s = {s[k] * 1e3:.1f} mm (t = {t[k]:.1f} s); required {problem.limits.reach_margin * 1e3:.1f} mm")
        pose, _, _ = plat.pose(t)
        wp = problem.workpiece
        clear = keepout_clearance(pose, problem.model.platform.footprint, wp.x, wp.y)
        lines.append(f"  keep-out: platform to workpiece min {clear.min() * 1e3:.1f} mm "
                     f"(required {problem.limits.keepout_clearance * 1e3:.1f} mm)")
        try:
            given = baseline_plan(problem)
        except ReachError:
            lines.append("  the baseline cannot reach this seam from the given path: solve will mark it infeasible, "
                         "and the optimizer starts from automatic placements")
    starts = require_usable(problem, candidate_starts(problem, given, selection=problem.solver.starts))
    usable = [st for st in starts if st.feasible]
    if plat is None:
        lines.append(f"  automatic placement for the baseline: {automatic_platform(problem).motion.describe()}")
    lines.append(f"  optimizer starts ({problem.solver.starts}): {len(usable)} of {len(starts)} solved; "
                 + ", ".join(f"{st.name} (static joint peak {100 * st.static_peak:.1f} %)" for st in usable))
    lines.append(f"  baseline knots: {problem.baseline_knots}; optimizer: {problem.solver.transcription}, "
                 f"{problem.solver.nodes} nodes")
    return "\n".join(lines)


def per_joint(values, kinds, power: int) -> str:
    """Per-joint SI values (rad or, prismatic, m, ``power``-th time derivative) as shown: in degrees for
    revolute and continuous joints, in m for prismatic ones; ``[a, b] deg/s`` when all joints are rotary,
    else each with its unit."""
    shown = [float(v) if k == "prismatic" else float(np.rad2deg(v)) for v, k in zip(values, kinds)]
    if not any(k == "prismatic" for k in kinds):
        return f"[{', '.join(f'{x:.4g}' for x in shown)}] {joint_unit('revolute', power)}"
    return "[" + ", ".join(f"{x:.4g} {joint_unit(k, power)}" for x, k in zip(shown, kinds)) + "]"


def describe_job(job: Job) -> str:
    """What a job describes: for a job of one seam exactly :func:`describe_problem` of it; else one block
    per seam (``seam i (name):``) and the transit settings with each transit's straight-line distance."""
    if job.single:
        return describe_problem(job.seams[0])
    entries = job.spec.seams
    lines = [f"job {job.name}: {job.description}".rstrip(": "), f"  source: {job.source}",
             f"  {len(job.seams)} seams, welding time {job.welding_time:.2f} s"]
    for i, problem in enumerate(job.seams):
        label = entries[i].name if entries is not None and entries[i].name else problem.name
        lines.append(f"seam {i} ({label}):")
        lines.extend("  " + line for line in describe_problem(problem).splitlines())
    tr = job.transit
    lim = tr.limits
    kinds = job.model.arm.joint_kinds
    lines += [
        "transits:",
        f"  lift height {tr.lift_height * 1e3:.1f} mm above the workpiece top, retract/approach "
        f"{tr.retract_distance * 1e3:.1f} mm along the torch axis",
        f"  duration free in [{tr.min_duration:g}, {tr.max_duration:g}] s, {tr.nodes} collocation intervals each; "
        f"cycle-time weight {job.solver.weights.time:g} 1/s",
        f"  joint speed {per_joint(lim.joint_speed, kinds, 1)}, acceleration {per_joint(lim.joint_acceleration, kinds, 2)}, "
        f"jerk {per_joint(lim.joint_jerk, kinds, 3)}",
        f"  platform speed {lim.platform_speed:g} m/s, acceleration {lim.platform_acceleration:g} m/s^2, "
        f"jerk {lim.platform_jerk:g} m/s^3 per world axis; yaw rate {np.rad2deg(lim.yaw_rate):.4g} deg/s, "
        f"acceleration {np.rad2deg(lim.yaw_acceleration):.4g} deg/s^2, jerk {np.rad2deg(lim.yaw_jerk):.4g} deg/s^3; "
        f"wheel speed {lim.wheel_speed:.4g} rad/s",
    ]
    for i, (a, b) in enumerate(transit_endpoints(job)):
        lines.append(f"  transit {i} (seam {i} -> seam {i + 1}): {float(np.linalg.norm(b - a)):.3f} m straight "
                     f"from the retract point {np.round(a, 4).tolist()} m to the approach point "
                     f"{np.round(b, 4).tolist()} m")
    return "\n".join(lines)

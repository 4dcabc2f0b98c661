"""`omniwmr-opt check`: what a problem file describes, without solving it."""

from __future__ import annotations

import numpy as np

from ..dynamics import reach_margin, torch_pitch, world_to_mount, world_torch_ik, wrist_reach
from ..errors import ReachError
from ..model import UrdfArm
from ..paths.keepout import keepout_clearance
from ..planners.baseline import baseline_plan, seam_targets
from ..planners.starts import automatic_platform, candidate_starts, require_usable
from ..problem import Job, Problem
from ..problem.job import transit_endpoints


URDF_SAMPLES = 41  # a URDF arm's reach needs its numerical IK at each sample (~0.1 s a target)
IK_TOLERANCE = 1e-6  # m, a tip the IK leaves farther from its target is out of reach


def reach_along_seam(problem: Problem, samples: int | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Times (s), arclengths (m) and the reach margin along the seam, with the platform on the given path:
    the DH arm's wrist inside its annulus (m, 401 samples); a URDF arm's reach measure (m/rad,
    :func:`~omniwmr_opt.dynamics.reach_margin`) at its IK solution (``URDF_SAMPLES`` samples; -inf where the
    IK does not reach the tip)."""
    urdf = isinstance(problem.model.arm, UrdfArm)
    t = np.linspace(0.0, problem.duration, samples or (URDF_SAMPLES if urdf else 401))
    tip, axis, s = seam_targets(problem, t)
    pose, _, _ = problem.platform.pose(t)
    if urdf:
        return t, s, _urdf_reach(problem, pose, tip, axis)
    tip_m = world_to_mount(problem.model, pose, problem.mount_offset, tip)
    return t, s, wrist_reach(problem.model, tip_m, torch_pitch(axis))


def _urdf_reach(problem: Problem, pose, tip, axis) -> np.ndarray:
    """A URDF arm's reach measure at its IK solution of each target; -inf where none reaches it (the
    targets then solved one by one, to tell which)."""
    model, mount = problem.model, problem.mount_offset
    try:
        sol = world_torch_ik(model, pose, mount, tip, axis)
        return np.where(sol.tip_error <= IK_TOLERANCE, reach_margin(model, sol.q), -np.inf)
    except ReachError:
        out = np.full(len(tip), -np.inf)
        for k in range(len(tip)):
            try:
                sol = world_torch_ik(model, pose[k:k + 1], mount, tip[k:k + 1], axis[k:k + 1])
            except ReachError:
                continue
            if sol.tip_error[0] <= IK_TOLERANCE:
                out[k] = reach_margin(model, sol.q)[0]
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
    deg = lambda v: ", ".join(f"{x:.4g}" for x in np.rad2deg(v))  # noqa: E731
    lines += [
        "transits:",
        f"  lift height {tr.lift_height * 1e3:.1f} mm above the workpiece top, retract/approach "
        f"{tr.retract_distance * 1e3:.1f} mm along the torch axis",
        f"  duration free in [{tr.min_duration:g}, {tr.max_duration:g}] s, {tr.nodes} collocation intervals each; "
        f"cycle-time weight {job.solver.weights.time:g} 1/s",
        f"  joint speed [{deg(lim.joint_speed)}] deg/s, acceleration [{deg(lim.joint_acceleration)}] deg/s^2, "
        f"jerk [{deg(lim.joint_jerk)}] deg/s^3",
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

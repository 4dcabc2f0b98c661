"""`omniwmr-opt check`: what a problem file describes, without solving it."""

from __future__ import annotations

import numpy as np

from ..dynamics import torch_pitch, world_to_mount, wrist_reach
from ..planners.baseline import seam_targets
from ..paths.keepout import keepout_clearance
from ..problem import Problem


def reach_along_seam(problem: Problem, samples: int = 401) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Times (s), arclengths (m) and the wrist's reach margin (m) along the seam, with the platform on
    the baseline's path."""
    t = np.linspace(0.0, problem.duration, samples)
    tip, axis, s = seam_targets(problem, t)
    pose, _, _ = problem.platform.pose(t)
    tip_m = world_to_mount(problem.model, pose, problem.mount_offset, tip)
    return t, s, wrist_reach(problem.model, tip_m, torch_pitch(axis))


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
    if plat.path is None:
        lines.append(f"  platform (baseline): stationary at {plat.start.tolist()} m, yaw {np.rad2deg(plat.yaw):.1f} deg")
    else:
        lines.append(f"  platform (baseline): {plat.path.n_segments}-segment path of {plat.path.length * 1e3:.1f} mm, "
                     f"yaw {np.rad2deg(plat.yaw):.1f} deg")
    mount = f"  mount offset: {problem.mount_offset.tolist()} m"
    if problem.mount_free:
        b = problem.mount_bounds
        mount += f" (free for the optimizer within x {b[0].tolist()}, y {b[1].tolist()} m)"
    lines.append(mount)
    t, s, margin = reach_along_seam(problem)
    k = int(np.argmin(margin))
    lines.append(f"  reach margin along the seam (baseline platform path): min {margin[k] * 1e3:.1f} mm at "
                 f"s = {s[k] * 1e3:.1f} mm (t = {t[k]:.1f} s); required {problem.limits.reach_margin * 1e3:.1f} mm")
    if margin[k] < problem.limits.reach_margin:
        lines.append("  WARNING: the baseline planner cannot reach this seam with its platform path")
    pose, _, _ = plat.pose(t)
    wp = problem.workpiece
    clear = keepout_clearance(pose, problem.model.platform.footprint, wp.x, wp.y)
    lines.append(f"  keep-out: platform to workpiece min {clear.min() * 1e3:.1f} mm "
                 f"(required {problem.limits.keepout_clearance * 1e3:.1f} mm)")
    lines.append(f"  baseline knots: {problem.baseline_knots}; optimizer: {problem.solver.transcription}, "
                 f"{problem.solver.nodes} nodes")
    return "\n".join(lines)

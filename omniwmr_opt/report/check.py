"""`omniwmr-opt check`: what a problem file describes, without solving it."""

from __future__ import annotations

import numpy as np

from ..dynamics import torch_pitch, world_to_mount, wrist_reach
from ..errors import ReachError
from ..paths.keepout import keepout_clearance
from ..planners.baseline import baseline_plan, seam_targets
from ..planners.basins import automatic_platform, candidate_starts, require_usable
from ..problem import Problem


def reach_along_seam(problem: Problem, samples: int = 401) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Times (s), arclengths (m) and the wrist's reach margin (m) along the seam, with the platform on
    the given path."""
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

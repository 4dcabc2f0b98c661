"""Basins of the optimizer and the multi-start over them.

The façade of :mod:`.starts` (the basins' starts and their screening) and :mod:`.multistart` (every
start solved, the best kept), at the top of ``planners``; modules inside ``planners`` import those,
never this one.
"""

from __future__ import annotations

from .multistart import CONTINUATION, CONTINUATION_TOLERANCE, lighter_regularizer, multistart, solution_key, solve_starts
from .starts import (SCREEN_RATIO, SELECTIONS, Start, arm_base_path, automatic_platform, baseline_platform,
                     candidate_starts, closest_miss, given_start, heading_mount, placed_start, require_usable, rotation,
                     start_plan)

__all__ = ["CONTINUATION", "CONTINUATION_TOLERANCE", "SCREEN_RATIO", "SELECTIONS", "Start", "arm_base_path",
           "automatic_platform", "baseline_platform", "candidate_starts", "closest_miss", "given_start", "heading_mount",
           "lighter_regularizer", "multistart", "placed_start", "require_usable", "rotation", "solution_key",
           "solve_starts", "start_plan"]

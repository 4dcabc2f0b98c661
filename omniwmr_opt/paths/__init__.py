"""Seam geometry (world frame, m) and jerk-limited time laws along it."""

from .seam import (
    ArcSegment,
    LineSegment,
    Seam,
    arc_seam,
    line_seam,
    mean_square_tip_acceleration,
    polyline_seam,
    sample_seam,
    seam_distance,
    torch_angles,
    torch_axis,
)
from .timelaw import TimeLaw, make_segment_trajectory, rest_to_rest, stationary

__all__ = [
    "ArcSegment", "LineSegment", "Seam", "TimeLaw", "arc_seam", "line_seam", "make_segment_trajectory",
    "mean_square_tip_acceleration",
    "polyline_seam", "rest_to_rest", "sample_seam", "seam_distance", "stationary", "torch_angles", "torch_axis",
]

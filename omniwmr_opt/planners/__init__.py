"""Planners: the paper's cubic-spline baseline and the direct-collocation optimizer."""

from .baseline import baseline_plan
from .evaluation import evaluate_motion

__all__ = ["baseline_plan", "evaluate_motion"]

"""Problem files: schema (pydantic) and loader into a resolved :class:`Problem`."""

from .loader import Limits, PlatformMotion, Problem, TorchSpec, Workpiece, load_problem, problem_from_dict, read_yaml_mapping
from .schema import ProblemFile, json_schema

__all__ = ["Limits", "PlatformMotion", "Problem", "ProblemFile", "TorchSpec", "Workpiece", "json_schema",
           "load_problem", "problem_from_dict", "read_yaml_mapping"]

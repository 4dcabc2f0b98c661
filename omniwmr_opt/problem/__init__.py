"""Problem files: schema (pydantic) and loader into a resolved :class:`Problem` (one seam) or
:class:`Job` (several seams welded in order, with transits between them)."""

from .job import Job, TransitLimits, TransitSpec, job_from_dict, load_job
from .loader import Limits, PlatformMotion, Problem, TorchSpec, Workpiece, load_problem, problem_from_dict, read_yaml_mapping
from .schema import ProblemFile, json_schema

__all__ = ["Job", "Limits", "PlatformMotion", "Problem", "ProblemFile", "TorchSpec", "TransitLimits", "TransitSpec",
           "Workpiece", "job_from_dict", "json_schema", "load_job", "load_problem", "problem_from_dict",
           "read_yaml_mapping"]

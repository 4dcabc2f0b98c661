"""Problem files: schema (pydantic) and loader."""

from .loader import load_robot_problem, read_yaml_mapping

__all__ = ["load_robot_problem", "read_yaml_mapping"]

"""Read problem files: YAML -> validated sections -> robot model, mount offset (and, later, the job)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml
from pydantic import ValidationError

from ..errors import ModelError, ProblemError, format_validation_error
from ..model import DEFAULT_MODEL_PATH, RobotModel, load_robot_model
from .schema import RobotProblem


def read_yaml_mapping(path: str | Path) -> dict:
    """Parse a YAML file that must hold a mapping; one-line :class:`ProblemError` otherwise."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ProblemError(f"{path}: cannot read ({exc.strerror})") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or "syntax error"
        raise ProblemError(f"{path}: malformed YAML{where}: {problem}") from None
    if not isinstance(data, dict):
        raise ProblemError(f"{path}: expected a mapping of problem keys at the top level")
    return data


def resolve_robot(spec, source: str | Path) -> RobotModel:
    """The robot model a problem names: the default or a YAML path (relative to the problem file)."""
    model_path = DEFAULT_MODEL_PATH if spec.model == "default" else Path(source).parent / spec.model
    try:
        return load_robot_model(model_path, spec.overrides)
    except ModelError as exc:
        raise ProblemError(f"{source}: robot: {exc}") from None


def mount_offset_of(spec, model: RobotModel) -> np.ndarray:
    """The mount offset (m) a problem asks for, defaulting to the model's."""
    return np.array(spec.offset if spec.offset is not None else model.mount_offset, float)


def load_robot_problem(path: str | Path) -> tuple[str, RobotModel, np.ndarray]:
    """Name, robot model and mount offset of a problem file."""
    data = read_yaml_mapping(path)
    try:
        spec = RobotProblem(**data)
    except ValidationError as exc:
        raise ProblemError(format_validation_error(exc, path)) from None
    model = resolve_robot(spec.robot, path)
    return spec.name, model, mount_offset_of(spec.mount, model)

"""Robot model description (numbers only, no CasADi)."""

from .robot import (
    DEFAULT_MODEL_PATH,
    Arm,
    ArmDrives,
    DHRow,
    MountBounds,
    Platform,
    PointMass,
    RigidBody,
    RobotModel,
    Torch,
    default_robot_model,
    load_robot_model,
    merge_overrides,
    robot_model_from_dict,
)

__all__ = [
    "DEFAULT_MODEL_PATH", "Arm", "ArmDrives", "DHRow", "MountBounds", "Platform", "PointMass", "RigidBody",
    "RobotModel", "Torch", "default_robot_model", "load_robot_model", "merge_overrides",
    "robot_model_from_dict",
]

"""Robot model description (numbers only, no CasADi)."""

from .robot import (
    DEFAULT_MODEL_PATH,
    Arm,
    ArmDrives,
    ArmJoint,
    DHRow,
    MountBounds,
    Platform,
    PointMass,
    RigidBody,
    RobotModel,
    Tool,
    Torch,
    UrdfArm,
    UrdfArmSpec,
    default_robot_model,
    is_urdf_arm_spec,
    joints_of_kind,
    load_robot_model,
    merge_overrides,
    robot_model_from_dict,
    urdf_arm,
)

__all__ = [
    "DEFAULT_MODEL_PATH", "Arm", "ArmDrives", "ArmJoint", "DHRow", "Tool", "UrdfArm", "UrdfArmSpec",
    "is_urdf_arm_spec", "joints_of_kind", "urdf_arm", "MountBounds", "Platform", "PointMass", "RigidBody",
    "RobotModel", "Torch", "default_robot_model", "load_robot_model", "merge_overrides",
    "robot_model_from_dict",
]

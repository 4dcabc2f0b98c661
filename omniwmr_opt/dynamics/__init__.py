"""Kinematics and coupled dynamics of the arm + Mecanum platform (CasADi)."""

from .coupled import (
    COUPLED_OUTPUTS,
    DECOMPOSITION_PARTS,
    PAPER_TERMS,
    DynamicsFunctions,
    arm_skeletons,
    bare_platform,
    dynamics_functions,
    evaluate_coupled,
    prepare_evaluation,
    tool_poses,
    torque_decomposition,
    wheel_torque_parts,
)
from .chain import ArmChain, arm_chain, n_dof
from .kinematics import ArmGeometry, arm_ik, check_joint_limits, torch_pitch, world_ik, world_to_mount, wrist_reach
from .numerical_ik import IKSolution, arm_kinematics, default_reference, reach_margin, torch_ik, world_torch_ik
from .rigid_body import N_ARM, N_DOF, N_PLATFORM, SKELETON_POINTS, skeleton_points

__all__ = [
    "COUPLED_OUTPUTS", "DECOMPOSITION_PARTS", "PAPER_TERMS", "ArmGeometry", "DynamicsFunctions",
    "N_ARM", "N_DOF", "N_PLATFORM", "SKELETON_POINTS", "ArmChain", "IKSolution", "arm_chain", "arm_kinematics",
    "default_reference", "n_dof", "reach_margin", "skeleton_points", "torch_ik", "world_torch_ik",
    "arm_ik", "arm_skeletons", "bare_platform", "wheel_torque_parts", "check_joint_limits", "dynamics_functions",
    "evaluate_coupled", "prepare_evaluation", "tool_poses", "torch_pitch", "torque_decomposition", "world_ik",
    "world_to_mount", "wrist_reach",
]

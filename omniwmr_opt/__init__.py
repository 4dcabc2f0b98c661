"""omniwmr-opt: trajectory optimization for a SCORBOT ER-IV welding arm on a Mecanum platform.

The layers, from the bottom: ``errors`` and ``paths`` (seams, time laws, keep-out) -> ``model`` (numbers)
-> ``dynamics`` (CasADi kinematics and coupled dynamics) -> ``plan`` (the plan table) and ``urdf`` ->
``problem`` (problem files) and ``trajectory`` -> ``planners`` -> ``report`` -> ``solve`` and ``studies``
-> ``jobs`` -> ``cli``. A layer imports only the layers below it, inside functions too; the contract is
``[tool.importlinter]`` in ``pyproject.toml``, checked by ``lint-imports``.
"""

from .dynamics import dynamics_functions, evaluate_coupled, torque_decomposition
from .errors import InfeasibleError, ModelError, OmniWMRError, ProblemError, ReachError
from .model import RobotModel, default_robot_model, load_robot_model
from .plan import Plan, plan_from_csv, plan_from_motion
from .urdf import robot_urdf, write_urdf

__version__ = "0.2.0"

__all__ = [
    "InfeasibleError", "ModelError", "OmniWMRError", "Plan", "ProblemError", "ReachError", "RobotModel",
    "default_robot_model", "dynamics_functions", "evaluate_coupled", "load_robot_model", "plan_from_csv",
    "plan_from_motion", "robot_urdf", "torque_decomposition", "write_urdf",
]

"""omniwmr-opt: trajectory optimization for a SCORBOT ER-IV welding arm on a Mecanum platform.

The layers, from the bottom: ``errors`` and ``paths`` (seams, time laws, keep-out) -> ``model`` (numbers)
-> ``dynamics`` (CasADi kinematics and coupled dynamics) -> ``plan`` (the plan table) and ``urdf`` ->
``problem`` (problem files) and ``trajectory`` -> ``planners`` -> ``report`` -> ``solve`` and ``studies``
-> ``jobs`` -> ``cli``. A layer imports only the layers below it, inside functions too; the contract is
``[tool.importlinter]`` in ``pyproject.toml``, checked by ``lint-imports``.
"""

import importlib as _importlib

# the public names, each from its module, imported when first used: a command's first import (the CLI's)
# then costs no CasADi, pydantic or model loading before the command starts its worker processes
_EXPORTS = {
    "dynamics_functions": "dynamics", "evaluate_coupled": "dynamics", "torque_decomposition": "dynamics",
    "InfeasibleError": "errors", "ModelError": "errors", "OmniWMRError": "errors", "ProblemError": "errors",
    "ReachError": "errors", "RobotModel": "model", "default_robot_model": "model", "load_robot_model": "model",
    "Plan": "plan", "plan_from_csv": "plan", "plan_from_motion": "plan", "robot_urdf": "urdf", "write_urdf": "urdf",
}

__version__ = "0.2.0"

__all__ = [
    "InfeasibleError", "ModelError", "OmniWMRError", "Plan", "ProblemError", "ReachError", "RobotModel",
    "default_robot_model", "dynamics_functions", "evaluate_coupled", "load_robot_model", "plan_from_csv",
    "plan_from_motion", "robot_urdf", "torque_decomposition", "write_urdf",
]


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(_importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted((set(globals()) - {"_importlib"}) | set(_EXPORTS))

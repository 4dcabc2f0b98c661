"""Closed-loop simulation of a plan in MuJoCo: does the arm–platform coupling cost weld accuracy?

Layering: above the dynamics, the plan and the problem; below the reports and the CLI. The plant is the
tool's exported URDF (:mod:`.plant`), the controllers are in :mod:`.controllers`, the loop and the
actuators in :mod:`.run`, what comes out in :mod:`.outputs`; settings and the gains rule in
``defaults.yaml`` (:mod:`.settings`).
"""

from .controllers import CONTROLLERS
from .outputs import simulation_summary, tracking, write_simulation
from .reference import PlanInput, check_plan, read_plan_input
from .run import SimulationResult, simulate_plan
from .settings import SimulationSettings, load_settings

__all__ = ["CONTROLLERS", "PlanInput", "SimulationResult", "SimulationSettings", "check_plan", "load_settings",
           "read_plan_input", "simulate_plan", "simulation_summary", "tracking", "write_simulation"]

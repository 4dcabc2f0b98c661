"""The coupled arm + platform dynamics as CasADi functions, built once per robot model.

All functions take the 3 + n generalized coordinates ``q = (x, y, yaw, q1..qn)`` (m, rad; n =
``model.arm.n_joints``, 5 for the SCORBOT), their rates and accelerations, and the arm's mount
offset (m, platform frame) as an *input*, so the optimizer can make
it a decision variable. They are SX functions: exact derivatives, and ``Function.map`` for batches.

The paper's Eqs. (6)–(7) split the generalized forces as

    arm rows:       τ_r = M_r q̈_r + C_r + G_r + C_r1 + R_r q̈_p
    platform rows:  Q_p = M_p q̈_p + C_p + M_p1 q̈_p + C_p1 + R_p q̈_r

with M_r the arm's own mass matrix, C_r its velocity-product terms with the platform still, C_r1 what
the platform's rotation adds, R_r the platform→arm inertia coupling; M_p, C_p the bare platform's,
M_p1, C_p1 what the arm adds to them, R_p the arm→platform coupling (R_p = R_rᵀ). Platform rows are
the generalized forces of the *world* coordinates x, y, yaw; the plan table and
:func:`torque_decomposition` rotate the force rows into the platform frame.
"""

from __future__ import annotations

from functools import cached_property, lru_cache

import casadi as ca
import numpy as np

from ..model import RobotModel
from . import mecanum
from .batch import batch_call
from .rigid_body import (
    ARM,
    N_PLATFORM,
    PLATFORM,
    arm_skeleton,
    n_dof,
    skeleton_points,
    centre_of_mass,
    generalized_forces,
    kinetic_energy,
    potential_energy,
    rnea,
    rz,
    tool_pose,
)

COUPLED_OUTPUTS = (
    "tau_arm", "tau_wheel", "omega_wheel", "normal_loads", "planar_wrench", "ground_wrench", "ee",
)
PAPER_TERMS = ("M_r", "C_r", "G_r", "C_r1", "R_r", "M_p", "C_p", "M_p1", "C_p1", "R_p")
DECOMPOSITION_PARTS = ("gravity", "inertia", "coriolis", "coupling")
STATE = ("q", "qd", "qdd", "mount")  # the inputs of the functions of a full state


class DynamicsFunctions:
    """CasADi functions of one robot model, each built when first used (a command that plans and plots
    uses two of them; building all 20 took 0.17 s in every process). Inputs are named ``q, qd, qdd,
    mount`` (subsets thereof).

    Attributes
    ----------
    coupled : Function
        (q, qd, qdd, mount) -> tau_arm (n, N·m), tau_wheel (4, N·m), omega_wheel (4, rad/s),
        normal_loads (4, N), planar_wrench (Fx, Fy, Mz; platform frame; N, N·m), ground_wrench
        (force 3 + moment 3 on the robot from the ground, P frame, about the platform origin), ee (3, m).
    generalized_forces : Function
        (q, qd, qdd, mount) -> the 3 + n rigid-body generalized forces (world force rows).
    tool_pose : Function
        (q, mount) -> tcp (3, m, world), axis (3, unit, world).
    tool_jacobian : Function
        (q, mount) -> d tcp / d q (3 x (3+n)), d axis / d q (3 x (3+n)).
    mass_matrix : Function
        (q, mount) -> M ((3+n) x (3+n)).
    energy : Function
        (q, qd, mount) -> kinetic (J), potential (J) of the rigid robot.
    centre_of_mass : Function
        (q, mount) -> whole-robot CoM (3, m, world).
    wheel_parts : Function
        (q, qd, qdd, mount) -> traction, spin_inertia, rolling_resistance, viscous (each 4, N·m).
    bare_platform : Function
        (q, qd, qdd) -> tau_wheel, normal_loads, planar_wrench of the platform without the arm.
    terms : dict[str, Function]
        The paper's terms (see module doc), each (q, qd, mount) -> matrix or vector.
    decomposition : Function
        (q, qd, qdd, mount) -> gravity, inertia, coriolis, coupling (each 3 + n; force rows in P frame).
    """

    def __init__(self, model: RobotModel):
        self.model = model
        n = n_dof(model)
        self._sym = {"q": ca.SX.sym("q", n), "qd": ca.SX.sym("qd", n), "qdd": ca.SX.sym("qdd", n),
                     "mount": ca.SX.sym("mount", 2)}

    def _function(self, name: str, inputs: tuple[str, ...], outputs, output_names) -> ca.Function:
        """A function of the named state symbols (which name its inputs too)."""
        return ca.Function(name, [self._sym[i] for i in inputs], list(outputs), list(inputs), list(output_names))

    @cached_property
    def _coupled_expressions(self) -> dict:
        return coupled_expressions(self.model, *(self._sym[i] for i in STATE))

    @cached_property
    def coupled(self) -> ca.Function:
        # cse() merges the repeated forward-kinematics subexpressions (the TCP reuses the RNEA's poses)
        return self._function("coupled", STATE, ca.cse([self._coupled_expressions[k] for k in COUPLED_OUTPUTS]),
                              COUPLED_OUTPUTS)

    @cached_property
    def wheel_parts(self) -> ca.Function:
        parts = self._coupled_expressions["wheel_parts"]
        return self._function("wheel_parts", STATE, [parts[k] for k in mecanum.WHEEL_TORQUE_PARTS],
                              mecanum.WHEEL_TORQUE_PARTS)

    @cached_property
    def bare_platform(self) -> ca.Function:
        s = self._sym
        bare = coupled_expressions(self.model, s["q"], s["qd"], s["qdd"], ca.DM.zeros(2), include_arm=False)
        names = ("tau_wheel", "normal_loads", "planar_wrench")
        return self._function("bare_platform", ("q", "qd", "qdd"), [bare[k] for k in names], names)

    @cached_property
    def generalized_forces(self) -> ca.Function:
        return self._function("generalized_forces", STATE,
                              [generalized_forces(self.model, *(self._sym[i] for i in STATE))], ["Q"])

    @cached_property
    def _tool_pose(self) -> tuple:
        return tool_pose(self.model, self._sym["q"], self._sym["mount"])

    @cached_property
    def tool_pose(self) -> ca.Function:
        return self._function("tool_pose", ("q", "mount"), self._tool_pose, ["tcp", "axis"])

    @cached_property
    def tool_jacobian(self) -> ca.Function:
        tcp, axis = self._tool_pose
        q = self._sym["q"]
        return self._function("tool_jacobian", ("q", "mount"), [ca.jacobian(tcp, q), ca.jacobian(axis, q)],
                              ["J_tcp", "J_axis"])

    @cached_property
    def _terms(self) -> dict:
        return _paper_terms(self.model, self._sym["q"], self._sym["qd"], self._sym["mount"])

    @cached_property
    def terms(self) -> dict:
        return {name: self._function(name, ("q", "qd", "mount"), [self._terms[name]], [name]) for name in PAPER_TERMS}

    @cached_property
    def mass_matrix(self) -> ca.Function:
        t = self._terms
        full_mass = ca.vertcat(ca.horzcat(t["M_p"] + t["M_p1"], t["R_p"]), ca.horzcat(t["R_r"], t["M_r"]))
        return self._function("mass_matrix", ("q", "mount"), [full_mass], ["M"])

    @cached_property
    def energy(self) -> ca.Function:
        q, qd, mount = self._sym["q"], self._sym["qd"], self._sym["mount"]
        return self._function("energy", ("q", "qd", "mount"),
                              [kinetic_energy(self.model, q, qd, mount), potential_energy(self.model, q, mount)],
                              ["kinetic", "potential"])

    @cached_property
    def centre_of_mass(self) -> ca.Function:
        return self._function("centre_of_mass", ("q", "mount"),
                              [centre_of_mass(self.model, self._sym["q"], self._sym["mount"])], ["com"])

    @cached_property
    def decomposition(self) -> ca.Function:
        q, qdd = self._sym["q"], self._sym["qdd"]
        t = self._terms
        qdd_p, qdd_r = qdd[PLATFORM], qdd[ARM]
        parts = {
            "gravity": ca.vertcat(ca.SX.zeros(N_PLATFORM), t["G_r"]),
            "inertia": ca.vertcat(ca.mtimes(t["M_p"], qdd_p), ca.mtimes(t["M_r"], qdd_r)),
            "coriolis": ca.vertcat(t["C_p"], t["C_r"]),
            "coupling": ca.vertcat(
                ca.mtimes(t["M_p1"], qdd_p) + t["C_p1"] + ca.mtimes(t["R_p"], qdd_r),
                t["C_r1"] + ca.mtimes(t["R_r"], qdd_p)),
        }
        return self._function("decomposition", STATE, [_to_platform_frame(q[2], parts[k]) for k in DECOMPOSITION_PARTS],
                              DECOMPOSITION_PARTS)


def coupled_expressions(model: RobotModel, q, qd, qdd, mount, include_arm: bool = True, sign_speed=None):
    """SX expressions of the full coupled evaluation (the outputs of ``DynamicsFunctions.coupled``),
    plus ``wheel_parts`` (dict of the wheel-torque parts). ``include_arm=False``: the bare platform.
    ``sign_speed`` (rad/s) overrides the rolling-resistance sign smoothing (see mecanum)."""
    plat = model.platform
    tau_arm, f_ground, n_ground = rnea(model, q, qd, qdd, mount, include_arm=include_arm)
    planar = ca.vertcat(f_ground[0], f_ground[1], n_ground[2])
    loads = mecanum.normal_loads(plat, f_ground, n_ground)
    twist = mecanum.platform_twist(q[2], qd[PLATFORM])
    twist_rate = mecanum.platform_twist_rate(q[2], qd[PLATFORM], qdd[PLATFORM])
    omega = mecanum.wheel_speeds(plat, twist)
    omega_dot = mecanum.wheel_speeds(plat, twist_rate)
    parts = mecanum.wheel_torque_parts(plat, planar, omega, omega_dot, loads, sign_speed)
    tcp, _ = tool_pose(model, q, mount)
    return {
        "tau_arm": tau_arm, "tau_wheel": sum(parts.values()), "omega_wheel": omega, "normal_loads": loads,
        "planar_wrench": planar, "ground_wrench": ca.vertcat(f_ground, n_ground), "ee": tcp, "wheel_parts": parts,
    }


def _paper_terms(model: RobotModel, q, qd, mount) -> dict:
    zero = ca.SX.zeros(n_dof(model))
    qdd = ca.SX.sym("qdd_aux", n_dof(model))
    full = generalized_forces(model, q, zero, qdd, mount, gravity=0.0)
    mass = ca.jacobian(full, qdd)
    bare = generalized_forces(model, q, zero, qdd, mount, gravity=0.0, include_arm=False)
    mass_p = ca.jacobian(bare, qdd)[PLATFORM, PLATFORM]
    qd_arm_only = ca.vertcat(ca.SX.zeros(N_PLATFORM), qd[ARM])
    qd_platform_only = ca.vertcat(qd[PLATFORM], ca.SX.zeros(model.arm.n_joints))
    velocity_terms = generalized_forces(model, q, qd, zero, mount, gravity=0.0)
    arm_still_platform = generalized_forces(model, q, qd_arm_only, zero, mount, gravity=0.0)
    bare_velocity = generalized_forces(model, q, qd_platform_only, zero, mount, gravity=0.0, include_arm=False)
    gravity = generalized_forces(model, q, zero, zero, mount)
    return {
        "M_r": mass[ARM, ARM],
        "C_r": arm_still_platform[ARM],
        "G_r": gravity[ARM],
        "C_r1": velocity_terms[ARM] - arm_still_platform[ARM],
        "R_r": mass[ARM, PLATFORM],
        "M_p": mass_p,
        "C_p": bare_velocity[PLATFORM],
        "M_p1": mass[PLATFORM, PLATFORM] - mass_p,
        "C_p1": velocity_terms[PLATFORM] - bare_velocity[PLATFORM],
        "R_p": mass[PLATFORM, ARM],
    }


def _to_platform_frame(yaw, generalized):
    """Rotate the world force rows (0, 1) of a generalized vector into the platform frame."""
    f = ca.mtimes(rz(yaw)[:2, :2].T, generalized[0:2])
    return ca.vertcat(f, generalized[2:])


@lru_cache(maxsize=16)
def dynamics_functions(model: RobotModel) -> DynamicsFunctions:
    """The CasADi functions of the coupled dynamics of ``model`` (one object per model, each function built
    when first used)."""
    return DynamicsFunctions(model)


def evaluate_coupled(model: RobotModel, q, qd, qdd, mount, compiled: bool | None = None,
                     threads: int = 1) -> dict[str, np.ndarray]:
    """Numeric coupled evaluation of N states (rows); returns arrays (N, k) named as COUPLED_OUTPUTS.

    ``q, qd, qdd`` are (N, 3 + n), ``mount`` (2,) or (N, 2). ``compiled``: compiled code (True), CasADi's
    VM (False) or compiled once it pays (None: :func:`.batch.kernel_when_it_pays`); the same numbers.
    """
    out = batch_call(dynamics_functions(model).coupled, q, qd, qdd, mount, compiled=compiled, threads=threads)
    return dict(zip(COUPLED_OUTPUTS, out))


def prepare_evaluation(model: RobotModel) -> None:
    """Build now, once per process, the function :func:`evaluate_coupled` evaluates for ``model``: a
    process that will evaluate plans later (a worker waiting for its first start) then pays none of it
    there."""
    _ = dynamics_functions(model).coupled


def torque_decomposition(model: RobotModel, q, qd, qdd, mount) -> dict[str, np.ndarray]:
    """Split the 3 + n generalized forces of N states into gravity / inertia / coriolis / coupling.

    Columns are (Fx, Fy, Mz, tau1..taun) with the forces in the platform frame; the parts add up to
    the rigid-body total (the plan table's ``Fx, Fy, Mz, tau1..tau5``).
    """
    out = batch_call(dynamics_functions(model).decomposition, q, qd, qdd, mount, compiled=False)
    return dict(zip(DECOMPOSITION_PARTS, out))


def wheel_torque_parts(model: RobotModel, q, qd, qdd, mount) -> dict[str, np.ndarray]:
    """Split the wheel torques of N states into traction / spin_inertia / rolling_resistance / viscous (N, 4)."""
    out = batch_call(dynamics_functions(model).wheel_parts, q, qd, qdd, mount, compiled=False)
    return dict(zip(mecanum.WHEEL_TORQUE_PARTS, out))


def bare_platform(model: RobotModel, q, qd, qdd) -> dict[str, np.ndarray]:
    """Wheel torques, normal loads and planar wrench (N, k) of the same platform motion without the arm."""
    out = batch_call(dynamics_functions(model).bare_platform, q, qd, qdd, compiled=False)
    return dict(zip(("tau_wheel", "normal_loads", "planar_wrench"), out))


def tool_poses(model: RobotModel, q, mount) -> tuple[np.ndarray, np.ndarray]:
    """Torch tips and axes (N, 3) in the world for N states."""
    tcp, axis = batch_call(dynamics_functions(model).tool_pose, q, mount, compiled=False)
    return tcp, axis


@lru_cache(maxsize=8)
def _skeleton_function(model: RobotModel) -> ca.Function:
    q, mount = ca.SX.sym("q", n_dof(model)), ca.SX.sym("mount", 2)
    return ca.Function("arm_skeleton", [q, mount], [ca.vec(arm_skeleton(model, q, mount))], ["q", "mount"],
                       ["points"])


def arm_skeletons(model: RobotModel, q, mount) -> np.ndarray:
    """The arm's stick figure for N states, world frame, m: (N, n + 2, 3), the points of
    :func:`.rigid_body.skeleton_points` (mount, joint frames J1..Jn, torch tip) from the dynamics' own
    forward kinematics."""
    (points,) = batch_call(_skeleton_function(model), q, mount, compiled=False)
    return points.reshape(len(points), len(skeleton_points(model)), 3)

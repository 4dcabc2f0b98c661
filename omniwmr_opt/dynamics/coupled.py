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

from dataclasses import dataclass
from functools import lru_cache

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


@dataclass(frozen=True, eq=False)
class DynamicsFunctions:
    """CasADi functions of one robot model. Inputs are named ``q, qd, qdd, mount`` (subsets thereof).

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

    model: RobotModel
    coupled: ca.Function
    generalized_forces: ca.Function
    tool_pose: ca.Function
    tool_jacobian: ca.Function
    mass_matrix: ca.Function
    energy: ca.Function
    centre_of_mass: ca.Function
    wheel_parts: ca.Function
    bare_platform: ca.Function
    terms: dict
    decomposition: ca.Function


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
    """Build (once per model) the CasADi functions of the coupled dynamics."""
    q = ca.SX.sym("q", n_dof(model))
    qd = ca.SX.sym("qd", n_dof(model))
    qdd = ca.SX.sym("qdd", n_dof(model))
    mount = ca.SX.sym("mount", 2)

    coupled = coupled_expressions(model, q, qd, qdd, mount)
    # cse() merges the repeated forward-kinematics subexpressions (the TCP reuses the RNEA's poses)
    f_coupled = ca.Function("coupled", [q, qd, qdd, mount], ca.cse([coupled[k] for k in COUPLED_OUTPUTS]),
                            ["q", "qd", "qdd", "mount"], list(COUPLED_OUTPUTS))
    f_wheel_parts = ca.Function("wheel_parts", [q, qd, qdd, mount],
                                [coupled["wheel_parts"][k] for k in mecanum.WHEEL_TORQUE_PARTS],
                                ["q", "qd", "qdd", "mount"], list(mecanum.WHEEL_TORQUE_PARTS))
    bare = coupled_expressions(model, q, qd, qdd, ca.DM.zeros(2), include_arm=False)
    f_bare = ca.Function("bare_platform", [q, qd, qdd], [bare["tau_wheel"], bare["normal_loads"], bare["planar_wrench"]],
                         ["q", "qd", "qdd"], ["tau_wheel", "normal_loads", "planar_wrench"])
    gen = generalized_forces(model, q, qd, qdd, mount)
    f_gen = ca.Function("generalized_forces", [q, qd, qdd, mount], [gen], ["q", "qd", "qdd", "mount"], ["Q"])
    tcp, axis = tool_pose(model, q, mount)
    f_tool = ca.Function("tool_pose", [q, mount], [tcp, axis], ["q", "mount"], ["tcp", "axis"])
    f_jac = ca.Function("tool_jacobian", [q, mount], [ca.jacobian(tcp, q), ca.jacobian(axis, q)],
                        ["q", "mount"], ["J_tcp", "J_axis"])
    terms = _paper_terms(model, q, qd, mount)
    f_terms = {name: ca.Function(name, [q, qd, mount], [terms[name]], ["q", "qd", "mount"], [name])
               for name in PAPER_TERMS}
    full_mass = ca.vertcat(
        ca.horzcat(terms["M_p"] + terms["M_p1"], terms["R_p"]), ca.horzcat(terms["R_r"], terms["M_r"]))
    f_mass = ca.Function("mass_matrix", [q, mount], [full_mass], ["q", "mount"], ["M"])
    f_energy = ca.Function("energy", [q, qd, mount],
                           [kinetic_energy(model, q, qd, mount), potential_energy(model, q, mount)],
                           ["q", "qd", "mount"], ["kinetic", "potential"])
    f_com = ca.Function("centre_of_mass", [q, mount], [centre_of_mass(model, q, mount)], ["q", "mount"], ["com"])

    qdd_p, qdd_r = qdd[PLATFORM], qdd[ARM]
    zeros3 = ca.SX.zeros(N_PLATFORM)
    parts = {
        "gravity": ca.vertcat(zeros3, terms["G_r"]),
        "inertia": ca.vertcat(ca.mtimes(terms["M_p"], qdd_p), ca.mtimes(terms["M_r"], qdd_r)),
        "coriolis": ca.vertcat(terms["C_p"], terms["C_r"]),
        "coupling": ca.vertcat(
            ca.mtimes(terms["M_p1"], qdd_p) + terms["C_p1"] + ca.mtimes(terms["R_p"], qdd_r),
            terms["C_r1"] + ca.mtimes(terms["R_r"], qdd_p)),
    }
    f_dec = ca.Function("decomposition", [q, qd, qdd, mount],
                        [_to_platform_frame(q[2], parts[k]) for k in DECOMPOSITION_PARTS],
                        ["q", "qd", "qdd", "mount"], list(DECOMPOSITION_PARTS))
    return DynamicsFunctions(model, f_coupled, f_gen, f_tool, f_jac, f_mass, f_energy, f_com, f_wheel_parts, f_bare,
                             f_terms, f_dec)


def evaluate_coupled(model: RobotModel, q, qd, qdd, mount, compiled: bool = True,
                     threads: int = 1) -> dict[str, np.ndarray]:
    """Numeric coupled evaluation of N states (rows); returns arrays (N, k) named as COUPLED_OUTPUTS.

    ``q, qd, qdd`` are (N, 3 + n), ``mount`` (2,) or (N, 2). ``compiled`` uses JIT-compiled code.
    """
    out = batch_call(dynamics_functions(model).coupled, q, qd, qdd, mount, compiled=compiled, threads=threads)
    return dict(zip(COUPLED_OUTPUTS, out))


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

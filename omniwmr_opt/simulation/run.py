"""Run a plan in closed loop: MuJoCo plant, a controller at a fixed rate (zero-order hold), saturating
actuators, and divergence detection.

Actuators:
* arm joints: torque-driven, each clipped at its torque limit (the problem's ``limits.joint_torque``);
* platform: driven as actuated planar joints x, y, yaw whose wrench is what the four Mecanum wheels can
  deliver. The controller's planar wrench (platform frame) is split into wheel traction torques by the
  minimum-norm map of :mod:`omniwmr_opt.dynamics.mecanum`; each wheel's motor torque = traction + its own
  losses (spin inertia, rolling resistance, viscous drag, from the tool's wheel model along the
  reference) is clipped at the wheel torque limit, and the traction left after the clip is mapped back
  to the wrench (F = Jᵀ τ / r) the chassis receives. The rollers are not simulated: the plant's platform
  is the rigid chassis on ideal planar joints, so the wheel losses cost torque budget but are not
  forces in the plant.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import numpy as np

from ..dynamics import mecanum
from ..dynamics.coupled import wheel_torque_parts
from ..errors import ProblemError
from ..model import RobotModel, joints_of_kind
from ..plan import WHEELS, Plan, coordinates, joint_names
from ..problem import Problem
from .controllers import CONTROLLERS, Controller, gains
from .plant import mujoco_model
from .reference import PlanInput, check_plan, quintic_hermite
from .settings import SimulationSettings, load_settings


CHATTER_TICKS = 20  # consecutive control ticks of saturation with alternating sign: a limit cycle
ACTUATORS = ("q1", "q2", "q3", "q4", "q5", "wheel FL", "wheel FR", "wheel RL", "wheel RR")  # the SCORBOT's
NAMES = coordinates(5)  # the SCORBOT's coordinates; an arm of n joints: plan.coordinates(n)


def actuators(n: int) -> tuple[str, ...]:
    """The actuators of an arm of n joints on the platform: q1..qn, then the wheels."""
    return joint_names(n) + tuple(f"wheel {w}" for w in WHEELS)


def linear_coordinates(model) -> np.ndarray:
    """(3 + n,) which generalized coordinates are lengths (m): the platform's x and y and the arm's
    prismatic joints; the others (yaw, revolute and continuous joints) are angles (rad)."""
    return np.concatenate([[True, True, False], joints_of_kind(model.arm, "prismatic")])


def divergence_limits(div, linear) -> tuple[np.ndarray, np.ndarray]:
    """The tracking and rate error limits per coordinate (m, m/s for a length; rad, rad/s for an angle)
    from the settings' ``divergence`` section."""
    return (np.where(linear, div.platform_error_m, div.joint_error_rad),
            np.where(linear, div.platform_rate_error_m_s, div.joint_rate_error_rad_s))


def divergence_reason(t: float, err, rate_err, err_limit, rate_limit, linear) -> str:
    """Why the run stops at time t: the state's NaN, or the tracking (rate) error most over its limit;
    ``linear`` marks the coordinates that are lengths (:func:`linear_coordinates`)."""
    if not (np.all(np.isfinite(err)) and np.all(np.isfinite(rate_err))):
        return f"the state became NaN or infinite at t = {t:.4f} s"
    names = coordinates(len(err) - 3)
    over, rate_over = np.abs(err) / err_limit, np.abs(rate_err) / rate_limit
    if over.max() >= rate_over.max():
        j = int(np.argmax(over))
        unit, scale = ("mm", 1e3) if linear[j] else ("deg", np.rad2deg(1.0))
        return (f"tracking error of {names[j]} {abs(err[j]) * scale:.1f} {unit} at t = {t:.4f} s exceeds the "
                f"divergence limit ({err_limit[j] * scale:g} {unit})")
    j = int(np.argmax(rate_over))
    unit = "m/s" if linear[j] else "rad/s"
    return (f"rate error of {names[j]} {abs(rate_err[j]):.3g} {unit} at t = {t:.4f} s exceeds the divergence limit "
            f"({rate_limit[j]:g} {unit})")


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """One closed-loop run, sampled at the control ticks (K of them; fewer if it diverged).

    ``q_ref, qd_ref`` and ``q, qd`` (K, 3 + n) are the commanded and the measured coordinates at each tick
    (before that tick's torques act); ``force`` (K, 3 + n) the generalized forces the actuators applied
    (world x, y rows); ``wheel_torque`` (K, 4) the wheel motor torques (N·m); ``saturated_arm`` (K, n)
    and ``saturated_wheel`` (K, 4) which actuators were at their limit. ``divergence`` says why the run
    stopped early (None: it ran to the end)."""

    controller: str
    settings: SimulationSettings
    mount_offset: np.ndarray
    t: np.ndarray
    q_ref: np.ndarray
    qd_ref: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    force: np.ndarray
    wheel_torque: np.ndarray
    saturated_arm: np.ndarray
    saturated_wheel: np.ndarray
    divergence: str | None
    wall_time_s: float
    plan_duration: float
    gains: dict = field(default_factory=dict)

    @property
    def diverged(self) -> bool:
        return self.divergence is not None

    @property
    def n_joints(self) -> int:
        """The arm's joint count n."""
        return int(np.shape(self.q)[1]) - 3


class WheelActuators:
    """The platform's actuation through its wheels' torque limits (see module doc)."""

    def __init__(self, model: RobotModel, limit: float):
        p = model.platform
        self.j = mecanum.wheel_matrix(p)
        self.split = p.wheel_radius * self.j @ np.diag([0.25, 0.25, 0.25 / p.k**2])
        self.r = p.wheel_radius
        self.limit = limit

    def __call__(self, wrench_world: np.ndarray, yaw: float, losses: np.ndarray):
        """(applied generalized forces of x, y, yaw; wheel motor torques (4,); saturated flags (4,))."""
        c, s = np.cos(yaw), np.sin(yaw)
        planar = np.array([c * wrench_world[0] + s * wrench_world[1], -s * wrench_world[0] + c * wrench_world[1],
                           wrench_world[2]])
        motor = self.split @ planar + losses
        clipped = np.clip(motor, -self.limit, self.limit)
        delivered = self.j.T @ (clipped - losses) / self.r
        applied = np.array([c * delivered[0] - s * delivered[1], s * delivered[0] + c * delivered[1], delivered[2]])
        return applied, clipped, np.abs(motor) > self.limit


def _with_torch_mass(model: RobotModel, factor: float) -> RobotModel:
    """The model with its torch's mass and inertia times ``factor`` (the torch's geometry unchanged): the DH
    arm's ``torch``, a URDF arm's ``arm.tool``."""
    if model.torch is None:
        tool = model.arm.tool
        tool = dataclasses.replace(tool, mass=tool.mass * factor, inertia=tuple(factor * v for v in tool.inertia))
        return dataclasses.replace(model, arm=dataclasses.replace(model.arm, tool=tool))
    torch = dataclasses.replace(model.torch, mass=model.torch.mass * factor,
                                inertia=tuple(factor * v for v in model.torch.inertia))
    return dataclasses.replace(model, torch=torch)


def simulate_plan(problem: Problem, plan: Plan | PlanInput, controller: str = "computed-torque",
                  settings: SimulationSettings | None = None, duration: float | None = None,
                  controller_model: RobotModel | None = None, controller_mount=None,
                  check: bool = True) -> SimulationResult:
    """Execute ``plan`` in MuJoCo under ``controller`` (one of CONTROLLERS).

    The plant is ``problem.model`` with the arm at the plan's mount offset (and the torch of
    ``settings.disturbances``), started exactly in the plan's first state. The controller's model is
    ``problem.model`` unless ``controller_model`` / ``controller_mount`` say otherwise (a model error,
    e.g. a planted bug in a test); the controller also sees the delay and the encoder noise of
    ``settings.disturbances``. ``duration`` (s) simulates
    only the plan's beginning. ``check`` first verifies that the plan belongs to the problem
    (:func:`.reference.check_plan`).

    Raises ProblemError on bad input; a loop that blows up is not an error but a result whose
    ``divergence`` says when and how.
    """
    import mujoco

    if controller not in CONTROLLERS:
        raise ProblemError(f"unknown controller {controller!r}; choose from {', '.join(CONTROLLERS)}")
    settings = settings or load_settings()
    plan = plan if isinstance(plan, PlanInput) else PlanInput.of(plan)
    if check:
        check_plan(plan, problem, settings.plan_check.seam_distance_m, settings.plan_check.duration_rel)
    model = problem.model
    ctrl_model = controller_model or model
    dist = settings.disturbances
    plant_model = _with_torch_mass(model, 1.0 + dist.torch_mass_error) if dist.torch_mass_error else model
    mount = plan.mount_offset
    ctrl_mount = mount if controller_mount is None else np.asarray(controller_mount, float)

    period = 1.0 / settings.control_rate
    end = plan.t[-1] if duration is None else min(plan.t[-1], plan.t[0] + duration)
    t = plan.t[0] + period * np.arange(int(np.floor((end - plan.t[0]) / period + 1e-9)) + 1)  # from the first sample
    q_ref, qd_ref, qdd_ref = quintic_hermite(plan.t, plan.q, plan.qd, plan.qdd, t)
    losses = sum(v for k, v in wheel_torque_parts(model, q_ref, qd_ref, qdd_ref, mount).items() if k != "traction")
    n_arm = model.arm.n_joints
    g = gains(controller, ctrl_model, plan.q[0], ctrl_mount, settings.bandwidths_for(n_arm), settings.zeta)
    ctrl = Controller(controller, ctrl_model, ctrl_mount, t, q_ref, qd_ref, qdd_ref, g, plan.t, plan.tau_arm,
                      plan.planar_wrench)
    wheels = WheelActuators(model, problem.limits.wheel_torque)
    arm_limit = np.asarray(problem.limits.joint_torque, float)

    mj = mujoco_model(plant_model, mount, settings.timestep)
    data = mujoco.MjData(mj)
    data.qpos[:], data.qvel[:] = plan.q[0], plan.qd[0]
    mujoco.mj_forward(mj, data)

    n = len(t)
    dof = 3 + n_arm
    q, qd, force = np.zeros((n, dof)), np.zeros((n, dof)), np.zeros((n, dof))
    wheel_torque = np.zeros((n, 4))
    sat_arm, sat_wheel = np.zeros((n, n_arm), bool), np.zeros((n, 4), bool)
    div = settings.divergence
    linear = linear_coordinates(model)
    err_limit, rate_limit = divergence_limits(div, linear)
    chatter, last_sign = np.zeros(n_arm + 4, int), np.zeros(n_arm + 4)
    divergence = None
    substeps = settings.substeps
    noise, delay = dist.encoder_noise_rad, dist.control_delay_ticks
    rng = np.random.default_rng(dist.seed)
    history = np.zeros((n, dof)) if delay else None
    start = time.perf_counter()
    k = 0
    for k in range(n):
        qk, qdk = q[k], qd[k]
        qk[:], qdk[:] = data.qpos, data.qvel
        # one comparison per vector; NaN fails "<=" too
        if not ((np.abs(q_ref[k] - qk) <= err_limit).all() and (np.abs(qd_ref[k] - qdk) <= rate_limit).all()):
            divergence = divergence_reason(t[k], q_ref[k] - qk, qd_ref[k] - qdk, err_limit, rate_limit, linear)
            break
        if noise:
            measured = qk.copy()
            measured[3:] += rng.normal(0.0, noise, n_arm)
            desired = ctrl(k, measured, qdk)
        else:
            desired = ctrl(k, qk, qdk)
        if delay:  # what was computed `delay` ticks ago acts now (the first command until then)
            history[k] = desired
            desired = history[max(k - delay, 0)]
        applied = force[k]
        np.clip(desired[3:], -arm_limit, arm_limit, out=applied[3:])
        sat_arm[k] = np.abs(desired[3:]) > arm_limit
        applied[:3], wheel_torque[k], sat_wheel[k] = wheels(desired[:3], qk[2], losses[k])
        if sat_arm[k].any() or sat_wheel[k].any():
            # an unstable loop whose torques saturate does not run away: it chatters between the limits, the
            # position error staying small; a run of ticks saturated with alternating sign is that limit cycle
            sign = np.sign(np.concatenate([applied[3:], wheel_torque[k]]))
            flipping = np.concatenate([sat_arm[k], sat_wheel[k]]) & (sign == -last_sign)
            chatter = np.where(flipping, chatter + 1, 0)
            last_sign = sign
            if chatter.max() >= CHATTER_TICKS:
                j = int(np.argmax(chatter))
                divergence = (f"the torque of {actuators(n_arm)[j]} chatters between its limits ({CHATTER_TICKS} ticks of "
                              f"alternating saturation up to t = {t[k]:.4f} s): the loop is unstable at "
                              f"{settings.control_rate:g} Hz")
                k += 1
                break
        elif last_sign.any():
            chatter[:], last_sign[:] = 0, 0
        data.qfrc_applied[:] = applied
        mujoco.mj_step(mj, data, nstep=substeps)
    else:
        k = n
    wall = time.perf_counter() - start
    keep = slice(0, k)
    return SimulationResult(
        controller=controller, settings=settings, mount_offset=mount, t=t[keep], q_ref=q_ref[keep], qd_ref=qd_ref[keep],
        q=q[keep], qd=qd[keep], force=force[keep], wheel_torque=wheel_torque[keep], saturated_arm=sat_arm[keep],
        saturated_wheel=sat_wheel[keep], divergence=divergence, wall_time_s=wall, plan_duration=plan.duration,
        gains={"kp": g.kp.tolist(), "kd": g.kd.tolist()})

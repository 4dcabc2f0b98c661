"""Automatic platform placement for an arm from its URDF: the placed posture really puts the torch on the
seam with its axis, its static cost is the gravity torque of that posture, an unreachable seam gives a
placement that says why (never an exception), and the starts and their plans come without a platform path."""

from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from omniwmr_opt.dynamics import reach_margin
from omniwmr_opt.dynamics.numerical_ik import reach_bound, task_pose
from omniwmr_opt.dynamics.rigid_body import potential_energy, tool_pose
from omniwmr_opt.errors import ReachError
from omniwmr_opt.paths.keepout import workpiece_edges
from omniwmr_opt.planners.baseline import knot_times, seam_targets
from omniwmr_opt.planners.placement import placement_clearance, placements, static_postures, urdf_grid_postures
from omniwmr_opt.planners.starts import automatic_platform, candidate_starts, start_plan
from omniwmr_opt.problem import problem_from_dict, read_yaml_mapping

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"


def placed_problem(name="ur5_placed", knots=7, **limits):
    """The shipped problem with few knots (CI), no platform path, ``limits`` overridden."""
    path = PROBLEMS / f"{name}.yaml"
    data = read_yaml_mapping(path)
    data.pop("platform", None)
    data["baseline"] = {"knots": knots}
    data.setdefault("limits", {}).update(limits)
    return problem_from_dict(data, path)


@pytest.fixture(scope="module")
def ur5():
    return placed_problem()


@pytest.fixture(scope="module")
def front(ur5):
    """The UR5's placements with heading front, best first."""
    return placements(ur5, ur5.mount_offset, ("front",))


def world_tool(model, pose, q_arm, mount):
    """Torch tip (3, m) and axis (3,) in the world from the full coordinates, by the dynamics' own FK."""
    q = ca.SX.sym("q", 3 + model.arm.n_joints)
    f = ca.Function("tool", [q], list(tool_pose(model, q, ca.DM(mount))))
    tip, axis = f(np.concatenate([pose, q_arm]))
    return np.asarray(tip).ravel(), np.asarray(axis).ravel()


def gravity_torque(model, pose, q_arm, mount):
    """The arm's static joint torques (n,) as the gradient of the potential energy: independent of the RNEA
    the placement's cost comes from (τ = M q̈ + C q̇ + ∂V/∂q, at rest ∂V/∂q)."""
    q = ca.SX.sym("q", 3 + model.arm.n_joints)
    grad = ca.Function("dV", [q], [ca.gradient(potential_energy(model, q, ca.DM(mount)), q)])
    return np.asarray(grad(np.concatenate([pose, q_arm]))).ravel()[3:]


def test_placed_posture_puts_the_torch_on_the_seam_and_costs_its_gravity_torque(ur5, front):
    """The best front placement: at every knot the platform pose of its motion and its IK posture put the
    torch tip on the seam point (forward kinematics within 1e-6 m) with the requested axis (within the
    angle tolerance), within the joint limits and the reach margin; its static peak is the largest
    |∂V/∂q| / limit over the knots."""
    best = front[0]
    assert best.feasible and best.postures is not None
    t = knot_times(ur5)
    tip, axis, _ = seam_targets(ur5, t)
    pose, _, _ = best.motion.pose(t)
    lim = ur5.model.arm.position_limits
    shares = []
    for k in range(len(t)):
        tip_fk, axis_fk = world_tool(ur5.model, pose[k], best.postures[k], best.mount_offset)
        assert np.linalg.norm(tip_fk - tip[k]) < 1e-6, k
        angle = np.degrees(np.arccos(np.clip(axis_fk @ axis[k] / np.linalg.norm(axis[k]), -1, 1)))
        assert angle <= ur5.solver.angle_tolerance_deg, k
        tau = gravity_torque(ur5.model, pose[k], best.postures[k], best.mount_offset)
        shares.append(np.max(np.abs(tau) / ur5.limits.joint_torque))
    assert np.all(best.postures >= lim[:, 0]) and np.all(best.postures <= lim[:, 1])
    assert np.all(reach_margin(ur5.model, best.postures) >= ur5.limits.reach_margin)
    assert best.static_peak == pytest.approx(max(shares), rel=1e-9)


def test_path_postures_reach_what_they_can_and_cost_inf_where_they_cannot(ur5, front):
    """The given-path screen (targets along a path): each reachable target's posture reproduces it (FK
    within 1e-6 m) and costs its independent gravity torque share; a target 3 m away is unreached (cost
    inf, reach minus its miss, m), and the targets after it are still solved (no ReachError poisons them)."""
    t = knot_times(ur5)
    tip, axis, _ = seam_targets(ur5, t)
    pose, _, _ = front[0].motion.pose(t)
    mount = front[0].mount_offset
    tip[2] += [3.0, 0.0, 0.0]
    reach, cost = static_postures(ur5, pose, mount, tip, np.zeros(len(t)), axis)
    assert not np.isfinite(cost[2]) and reach[2] < -1.0
    grid = urdf_grid_postures(ur5, pose[None, :, None], mount, tip[None, :, None], axis[None, :, None])
    assert grid.reached[0, :, 0].tolist() == [k != 2 for k in range(len(t))]
    for k in np.flatnonzero(grid.reached[0, :, 0]):
        q_arm = grid.q[0, k, 0]
        assert np.linalg.norm(world_tool(ur5.model, pose[k], q_arm, mount)[0] - tip[k]) < 1e-6, k
        share = np.max(np.abs(gravity_torque(ur5.model, pose[k], q_arm, mount)) / ur5.limits.joint_torque)
        assert cost[k] == pytest.approx(share, rel=1e-9), k


def test_an_unreachable_seam_gives_placements_with_reasons_not_an_exception():
    """A keep-out of 1.5 m holds the platform beyond the UR5's reach (about 0.95 m with the torch): every side
    is infeasible and says so (the miss in mm), the closest miss is positive; automatic placement then
    raises a ReachError naming it."""
    problem = placed_problem(keepout_clearance=1.5)
    found = placements(problem, problem.mount_offset, ("front",))
    assert len(found) == len(workpiece_edges(problem.workpiece))
    assert not any(p.feasible for p in found)
    assert all("out of reach" in p.reason for p in found)
    nearest = min(found, key=lambda p: p.miss)
    assert nearest.miss > 0.1 and np.isinf(nearest.static_peak)
    with pytest.raises(ReachError, match="no platform placement reaches the seam; closest:"):
        automatic_platform(problem)


def test_candidate_starts_offer_every_side_for_a_urdf_arm_and_the_baseline_runs_placed(ur5):
    """No platform path: the starts are the placements of every side for the heading asked, screened as the
    SCORBOT's (feasible first by static peak); the start plan (the baseline, IK at the knots and cubic
    splines, on the placed path) keeps the torch on the seam at its knots and clear of the keep-out."""
    starts = candidate_starts(ur5, None, selection=["front"])
    assert sorted(s.name for s in starts) == sorted(f"{e.name} front" for e in workpiece_edges(ur5.workpiece))
    peaks = [s.static_peak for s in starts if s.feasible]
    assert peaks and peaks == sorted(peaks)
    plan = start_plan(ur5, starts[0])
    knots = plan.extras["is_knot"] > 0.5
    assert np.max(plan.extras["seam_error"][knots]) < 1e-6
    assert placement_clearance(ur5, starts[0].placement.motion) >= ur5.limits.keepout_clearance


@pytest.mark.parametrize("name", ["ur5_placed", "panda_zigzag"])
def test_no_posture_puts_the_tip_outside_the_reach_ball(name, rng):
    """The ball the placement skips targets outside of: 5000 random postures within the limits, by the
    dynamics' own forward kinematics, all put the tip inside it; and it is not loose by more than the arm's
    joint offsets (the farthest tip is within 35 % of its radius)."""
    model = placed_problem(name).model
    centre, radius = reach_bound(model)
    lim = np.clip(model.arm.position_limits, -np.pi, np.pi)
    tip, _, _ = task_pose(model, rng.uniform(lim[:, 0], lim[:, 1], (5000, model.arm.n_joints)))
    distance = np.linalg.norm(tip - centre, axis=1)
    assert distance.max() <= radius and distance.max() > 0.65 * radius

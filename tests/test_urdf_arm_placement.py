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


def unreachable_below(problem, placement, tip, pose, k):
    """``tip`` with target ``k`` moved inside the reach ball but out of the arm's reach: 0.9 of its radius
    straight below the ball's centre (the UR5 misses it by about 0.2 m)."""
    from omniwmr_opt.dynamics import world_to_mount

    centre, radius = reach_bound(problem.model)
    yaw = pose[k, 2]
    rot = np.array([[np.cos(yaw), -np.sin(yaw), 0.0], [np.sin(yaw), np.cos(yaw), 0.0], [0.0, 0.0, 1.0]])
    tip_m = world_to_mount(problem.model, pose[k:k + 1], placement.mount_offset, tip[k:k + 1])[0]
    moved = tip.copy()
    moved[k] = tip[k] + rot @ (centre + 0.9 * radius * np.array([0.0, 0.0, -1.0]) - tip_m)
    return moved


def test_an_unreachable_first_target_leaves_the_later_ones_solved(ur5, front):
    """Review fix: the first target inside the reach ball but out of reach; the later ones are still solved
    (cold from the reference when no earlier one was reached): reach and cost finite there, as without it."""
    t = knot_times(ur5)
    tip, axis, _ = seam_targets(ur5, t)
    pose, _, _ = front[0].motion.pose(t)
    mount = front[0].mount_offset
    reach0, cost0 = static_postures(ur5, pose, mount, tip, np.zeros(len(t)), axis)
    reach, cost = static_postures(ur5, pose, mount, unreachable_below(ur5, front[0], tip, pose, 0), np.zeros(len(t)),
                                  axis)
    assert not np.isfinite(cost[0]) and -1.0 < reach[0] < -0.05
    assert np.all(np.isfinite(cost[1:])) and np.all(reach[1:] >= ur5.limits.reach_margin)
    assert cost[1:] == pytest.approx(cost0[1:], rel=1e-6)


def test_the_given_start_names_its_first_unreachable_knot_with_its_miss(ur5, front):
    """Review fix: a given platform path whose first knot puts the seam out of reach is named at t = 0 with a
    finite miss in mm (the first unserved knot, not the argmin of a reach that was -inf where unsolved)."""
    from dataclasses import replace

    from omniwmr_opt.planners.baseline import baseline_plan
    from omniwmr_opt.planners.starts import given_start

    best = front[0]
    given = baseline_plan(replace(ur5, platform=best.motion, mount_offset=best.mount_offset))
    assert given_start(ur5, given).feasible
    tip = seam_targets(ur5, given.t[:1])[0][0]
    away = given.q[0, :2] - tip[:2]
    q = given.q.copy()
    q[0, :2] += 0.85 * away / np.linalg.norm(away)  # the first sample (knot 0) only, away from the work
    start = given_start(ur5, replace(given, q=q))
    assert not start.feasible
    assert "seam point at t = 0.00 s is out of reach by " in start.reason and "inf" not in start.reason, start.reason


def test_the_start_plan_is_made_from_the_ranked_postures(ur5):
    """Review fix: a URDF arm's placement start begins from the postures its static peak was ranked on (the
    placement's own, splined as the baseline's), not from a second IK that may land on another branch."""
    starts = candidate_starts(ur5, None, selection=["front"])
    best = starts[0]
    plan = start_plan(ur5, best)
    knots = plan.extras["is_knot"] > 0.5
    assert np.allclose(plan.q[knots, 3:], best.placement.postures, rtol=0.0, atol=1e-12)
    shares = [np.max(np.abs(gravity_torque(ur5.model, q[:3], q[3:], best.mount_offset)) / ur5.limits.joint_torque)
              for q in plan.q[knots]]
    assert best.static_peak == pytest.approx(max(shares), rel=1e-9)


def test_a_start_whose_plan_cannot_be_made_is_skipped_with_its_reason(ur5, monkeypatch):
    """Review fix: a placement start whose plan cannot be made (a ReachError) is a skipped start with the
    error's reason when the starts are screened, never an exception in the multi-start."""
    import omniwmr_opt.planners.starts as starts_module

    def refuse(problem, knots, q_knots):
        raise ReachError("seam point at s = 0.000 m: refused by the test", 0, 0.1)

    for maker in ("knot_plan", "baseline_plan"):  # however the plan is made
        monkeypatch.setattr(starts_module, maker, lambda problem, *args: refuse(problem, None, None), raising=False)
    starts = candidate_starts(ur5, None, selection=["front"])
    assert starts and not any(s.feasible for s in starts)
    assert all(s.report()["status"] == "skipped" for s in starts)
    assert any("no start plan: seam point at s = 0.000 m: refused by the test" in s.reason for s in starts)


def test_a_tilt_reached_only_below_the_reach_margin_does_not_spare_its_group_a_rescue(ur5, front, monkeypatch):
    """Review fix: two tilts of one placement; the first reaches every knot but only below the reach margin
    (not feasible), the second has a knot no continuation reaches: that knot is rescued from cold seeds (the
    first tilt does not serve the placement)."""
    import omniwmr_opt.planners.placement as placement_module

    problem = placed_problem(knots=7, reach_margin=0.5)  # above every posture's measure (about 0.25-0.3 m/rad)
    t = knot_times(problem)
    tip, axis, _ = seam_targets(problem, t)
    pose, _, _ = front[0].motion.pose(t)
    tips = np.stack([tip, unreachable_below(problem, front[0], tip, pose, 3)])[:, :, None]
    rescues = []
    original = placement_module.refine_torch_ik

    def spy(model, tip_m, axis_m, q0, q_ref, *args, **kwargs):
        rescues.append(q_ref is not None)
        return original(model, tip_m, axis_m, q0, q_ref, *args, **kwargs)

    monkeypatch.setattr(placement_module, "refine_torch_ik", spy)
    grid = urdf_grid_postures(problem, np.broadcast_to(pose[None, :, None], (2, len(t), 1, 3)), front[0].mount_offset,
                              tips, np.broadcast_to(axis[None, :, None], (2, len(t), 1, 3)), groups=np.zeros(2, int))
    assert grid.reached[0].all() and not grid.reached[1, 3].any()
    assert any(rescues)


def test_the_given_start_says_when_the_tip_is_reached_but_not_the_torch_axis(ur5, front, monkeypatch):
    """Review fix: where the IK puts the tip on the seam point but cannot hold the torch axis (here the
    grid's result at knot 2 made so: tip residual 1e-12 m, axis 5 deg off), the given start says so, not
    "out of reach by 0.0 mm"."""
    from dataclasses import replace

    import omniwmr_opt.planners.placement as placement_module
    from omniwmr_opt.planners.baseline import baseline_plan
    from omniwmr_opt.planners.placement import GridPostures
    from omniwmr_opt.planners.starts import given_start

    original = placement_module.urdf_grid_postures

    def axis_not_held(*args, **kwargs):
        grid = original(*args, **kwargs)
        fields = {f: getattr(grid, f).copy() for f in ("q", "tip_miss", "axis_angle", "reach", "reached")}
        fields["reached"][:, 2], fields["reach"][:, 2] = False, np.nan
        fields["tip_miss"][:, 2], fields["axis_angle"][:, 2] = 1e-12, np.deg2rad(5.0)
        return GridPostures(**fields)

    given = baseline_plan(replace(ur5, platform=front[0].motion, mount_offset=front[0].mount_offset))
    monkeypatch.setattr(placement_module, "urdf_grid_postures", axis_not_held)
    start = given_start(ur5, given)
    t = knot_times(ur5)
    assert not start.feasible
    assert f"seam point at t = {t[2]:.2f} s is reached, but the arm cannot hold the torch axis there (5.0 deg off" \
        in start.reason, start.reason


def test_branches_are_starts_of_their_own_with_the_torch_on_the_seam():
    """With ``solver.branches: 16`` every screened placement of the UR5 brings up to 15 more starts, each on
    another IK branch at the first knot (farther than ``DISTINCT`` rad, wrapped, from the placement's own
    posture there and from each other), on the placement's platform path and mount, with the torch tip on
    the seam at every knot by the dynamics' own forward kinematics (a branch continued from the wrong
    posture, or splined on another path, leaves it)."""
    from dataclasses import replace

    from omniwmr_opt.planners.branches import DISTINCT

    problem = placed_problem(knots=5)
    problem = replace(problem, solver=problem.solver.model_copy(update={"branches": 16}))
    starts = candidate_starts(problem, None, selection=["front"])
    placed = [s for s in starts if s.feasible and " branch " not in s.name]
    extra = [s for s in starts if " branch " in s.name]
    assert placed and extra
    for st in extra:
        parent = next(s for s in placed if st.name.startswith(s.name + " branch "))
        assert st.placement is parent.placement and np.array_equal(st.mount_offset, parent.mount_offset)
        knots = knot_times(problem)
        tips, axes, _ = seam_targets(problem, knots)
        rows = [int(np.argmin(np.abs(st.plan.t - k))) for k in knots]
        siblings = [start_plan(problem, parent)] + [s.plan for s in extra if s.name.startswith(parent.name + " ")]
        first = [p.q[rows[0], 3:] for p in siblings]
        for i, a in enumerate(first):
            for b in first[i + 1:]:
                assert np.linalg.norm(np.angle(np.exp(1j * (a[:-1] - b[:-1])))) > DISTINCT
        for row, tip in zip(rows, tips):
            got, _ = world_tool(problem.model, st.plan.q[row, :3], st.plan.q[row, 3:], st.mount_offset)
            assert np.linalg.norm(got - tip) < 1e-6
        np.testing.assert_allclose(st.plan.q[:, :3], start_plan(problem, parent).q[:, :3], atol=1e-12)


def test_why_no_standoff_serves_a_seam_point_names_the_closest_posture(ur5):
    """One reason for a seam point that no posture serves, from the postures tried (one on a given path, one
    per standoff of a placement): reached too near full stretch, with the best reach measure among the
    postures that reached (not an unreached one's); the tip reached but not the torch axis, with the best
    angle among those; else out of reach by the least miss."""
    from omniwmr_opt.planners.placement import GRID_TIP_TOL, unserved_reason

    margin = ur5.limits.reach_margin
    stretched = unserved_reason(ur5, [False, True, True], [9.0, 0.2 * margin, 0.5 * margin], [0.1, 0.0, 0.0],
                                [0.0, 0.0, 0.0], standoffs=True)
    assert stretched == (f"is reached only too near full stretch (reach measure at most {0.5 * margin:.3g} m/rad, "
                         f"margin {margin:g} m/rad)", 0.0)
    axis = unserved_reason(ur5, [False] * 3, [np.nan] * 3, [0.05, GRID_TIP_TOL / 2, 0.0], np.deg2rad([1.0, 7.0, 4.0]),
                           standoffs=True)
    assert axis[0].startswith("is reached, but the arm cannot hold the torch axis there (at best 4.0 deg off")
    assert axis[1] == 0.0
    far = unserved_reason(ur5, [False] * 3, [np.nan] * 3, [0.05, 0.02, 0.03], [0.0] * 3, standoffs=True)
    assert far == ("is out of reach at every standoff the keep-out allows (the closest the torch came: 20.0 mm)", 0.02)
    # one posture (a given path's)
    assert unserved_reason(ur5, False, np.nan, 0.0123, 0.0) == ("is out of reach by 12.3 mm", 0.0123)

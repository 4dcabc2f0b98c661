"""The direct-collocation optimizer: transcriptions, a known optimum, gains, mount co-design, failures."""

import re
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.interpolate import CubicHermiteSpline

from omniwmr_opt.cli import main
from omniwmr_opt.dynamics import arm_ik, dynamics_functions, evaluate_coupled
from omniwmr_opt.model import default_robot_model
from omniwmr_opt.errors import InfeasibleError, ReachError
from omniwmr_opt.planners import baseline_plan
from omniwmr_opt.planners.optimizer import (
    PEAK_SPREAD,
    build_nlp,
    initial_guess,
    node_times,
    optimize,
    resample,
    solve_nlp,
)
from omniwmr_opt.planners.transcription import HermiteSimpson, Trapezoidal
from omniwmr_opt.problem import load_problem, problem_from_dict
from omniwmr_opt.report.summary import plan_summary

from .conftest import problem_data

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "problems"


@pytest.mark.parametrize("method", [HermiteSimpson(), Trapezoidal()], ids=lambda m: m.name)
def test_transcriptions_are_exact_on_cubics(method, rng):
    """A cubic motion satisfies both transcriptions' defects, and their interpolants reproduce it."""
    nodes = np.sort(np.concatenate([[0.0, 3.0], rng.uniform(0, 3, 9)]))
    c = rng.normal(size=(4, 8))
    pos = lambda t: c[0] + np.outer(t, c[1]) + np.outer(t**2, c[2]) + np.outer(t**3, c[3])  # noqa: E731
    vel = lambda t: c[1] + np.outer(2 * t, c[2]) + np.outer(3 * t**2, c[3])  # noqa: E731
    acc = lambda t: 2 * c[2] + np.outer(6 * t, c[3])  # noqa: E731
    t = method.point_times(nodes)
    q, v, a = pos(t).T, vel(t).T, acc(t).T
    h = np.diff(nodes)[None, :]
    for d in method.defects(h, q, v, a):
        np.testing.assert_allclose(np.asarray(d, float), 0.0, atol=1e-10)
    fine = np.linspace(0, 3, 301)
    p2, v2, a2 = method.interpolate(nodes, q.T, v.T, a.T, fine)
    np.testing.assert_allclose(p2, pos(fine), atol=1e-10)
    np.testing.assert_allclose(v2, vel(fine), atol=1e-10)
    np.testing.assert_allclose(a2, acc(fine), atol=1e-10)


def test_nodes_include_every_corner():
    problem = load_problem(PROBLEMS / "case2_zigzag_cg.yaml")
    nodes = node_times(problem, 60)
    assert len(nodes) == 61
    for corner in problem.seam_law.segment_times:
        assert np.min(np.abs(nodes - corner)) < 1e-12


def test_finds_the_gravity_optimal_posture():
    """Slow 2 mm seam: the best posture minimizes max_j g_j + ρ·mean_j g_j, g_j = |G_j|/τ_j,max, over the
    arm's reach r to the (vertical) torch; a dense 1-D scan of the IK family gives the optimum."""
    problem = load_problem(ROOT / "tests" / "data" / "gravity_posture.yaml")
    model = problem.model
    gravity = dynamics_functions(model).terms["G_r"]
    best_obj, best_r = np.inf, None
    for r in np.linspace(0.05, 0.6, 5501):
        tcp = np.array([[r, 0.0, problem.workpiece.height - model.platform.deck_height]])
        try:
            q = arm_ik(model, tcp, -np.pi / 2, 0.0, "up", margin=problem.limits.reach_margin)[0]
        except ReachError:
            continue
        g = np.abs(np.asarray(gravity(np.r_[0, 0, 0, q], np.zeros(8), problem.mount_offset)).ravel())
        g /= problem.limits.joint_torque
        obj = g.max() + PEAK_SPREAD * g.mean()
        if obj < best_obj:
            best_obj, best_r = obj, r
    sol = optimize(problem, baseline_plan(problem), progress=False)
    v = sol.nlp.unpack(sol.x)
    assert v["P"][0] + PEAK_SPREAD * v["p_joint"].mean() == pytest.approx(best_obj, rel=0.01)
    k = len(sol.plan.t) // 2
    from omniwmr_opt.dynamics import world_to_mount

    tip_m = world_to_mount(model, sol.plan.q[k, :3], sol.mount_offset, sol.plan.ee[k])[0]
    assert np.hypot(tip_m[0], tip_m[1]) == pytest.approx(best_r, abs=0.003)


@pytest.fixture(scope="module")
def zigzag_nlp():
    problem = load_problem(PROBLEMS / "case2_zigzag_offset.yaml")
    base = baseline_plan(problem)
    return problem, base, build_nlp(problem)


@pytest.fixture(scope="module")
def zigzag_cold(zigzag_nlp):
    """The cold solve from the baseline that several tests inspect."""
    problem, base, nlp = zigzag_nlp
    return solve_nlp(nlp, initial_guess(nlp, base), progress=False)


def test_optimized_beats_baseline_within_all_limits(zigzag_nlp, zigzag_cold):
    problem, base, nlp = zigzag_nlp
    sol = zigzag_cold
    assert sol.success
    b, o = plan_summary(base, problem, "baseline"), plan_summary(sol.plan, problem, "optimized")
    assert o["peak_joint_torque_normalized"] <= b["peak_joint_torque_normalized"]
    assert o["seam_error_m"]["max"] <= 1e-4  # on the grid 10x finer than the nodes
    assert o["torch_angle_error_deg"]["work"] <= problem.solver.angle_tolerance_deg + 0.05
    assert o["limit_violations"] == []


def test_free_mount_no_worse_than_the_papers_two_positions(zigzag_nlp):
    """One NLP, three mount bounds: fixed at the centre, fixed 0.125 m forward, free on the deck."""
    problem, base, nlp = zigzag_nlp
    x0 = initial_guess(nlp, base)
    fixed = [solve_nlp(nlp, x0, mount_offset=m, progress=False) for m in ((0.0, 0.0), (0.125, 0.0))]
    assert all(s.success for s in fixed)
    free_problem = problem.with_mount(problem.mount_offset, free=True)
    free_nlp = build_nlp(free_problem)
    best = min(fixed, key=lambda s: s.objective)
    free = solve_nlp(free_nlp, best.x, warm=best, progress=False)
    assert free.success
    # The seam lies ahead of the platform: freeing the mount moves the arm forward, past both fixed
    # points (measured: x = 0.22 m, the deck's front bound), and the objective drops by more than 10 %
    # (measured 21 %: 0.173 against 0.219). A free mount that is silently held fixed stays at 0.125 m.
    for fixed_mount in ((0.0, 0.0), (0.125, 0.0)):
        assert np.hypot(*(free.mount_offset - fixed_mount)) > 0.05
    assert free.objective <= 0.9 * best.objective
    bounds = free_problem.mount_bounds
    assert np.all(free.mount_offset >= bounds[:, 0] - 1e-9) and np.all(free.mount_offset <= bounds[:, 1] + 1e-9)


def test_warm_start_needs_fewer_iterations(zigzag_nlp, zigzag_cold):
    problem, base, nlp = zigzag_nlp
    cold = zigzag_cold
    warm = solve_nlp(nlp, cold.x, warm=cold, progress=False)
    assert warm.success and warm.iterations < cold.iterations / 2
    assert warm.objective == pytest.approx(cold.objective, rel=1e-4)


def test_a_cold_start_ends_in_the_basin_it_names(zigzag_nlp, zigzag_cold):
    """The start that faces the work with the platform's left side (yaw -90°, base joint +90°) converges in
    that basin: heading and base joint within 5° of the start's all along, at a higher optimum than facing
    it with the front. The summary reports each start's result under its basin's name, so a start that
    wandered into the front basin would report the front's optimum as the left's. With IPOPT's default
    first barrier parameter (0.1) this start turned the platform by 90° into the front basin (measured)."""
    from omniwmr_opt.planners.basins import candidate_starts, start_plan

    problem, base, nlp = zigzag_nlp
    start = next(st for st in candidate_starts(problem, base, selection=["left"]) if st.name == "x- left")
    begin = start_plan(problem, start)
    sol = solve_nlp(nlp, initial_guess(nlp, begin, start.mount_offset), start.mount_offset, progress=False)
    assert sol.success
    for joint in (2, 3):  # platform yaw, base joint q1 (rad)
        assert np.ptp(begin.q[:, joint]) < 1e-9
        assert np.max(np.abs(sol.plan.q[:, joint] - begin.q[0, joint])) < np.radians(5.0)
    assert begin.q[0, 2] == pytest.approx(-np.pi / 2) and begin.q[0, 3] == pytest.approx(np.pi / 2)
    assert sol.objective > 1.05 * zigzag_cold.objective


def test_export_resamples_on_the_transcription_interpolant(zigzag_nlp, zigzag_cold):
    """Between the nodes the export follows Hermite–Simpson's own interpolant, rebuilt here with SciPy
    from the solution's values: q and v cubic Hermite from (q, v) and (v, a) at the nodes, a the
    quadratic through each interval's ends and midpoint; its torques are the dynamics at those states."""
    problem, base, nlp = zigzag_nlp
    sol = zigzag_cold
    out = resample(sol, 20.0).plan
    np.testing.assert_allclose(np.diff(out.t), 0.05, atol=1e-9)
    assert out.t[0] == nlp.nodes[0] and out.t[-1] == pytest.approx(nlp.nodes[-1], abs=0.05)
    values = nlp.unpack(sol.x)
    q, v, a = values["q"].T, values["v"].T, values["a"].T  # (points, 8)
    nodes, k = nlp.nodes, nlp.method.node_index(len(nlp.nodes))
    off_node = np.min(np.abs(out.t[:, None] - nodes[None, :]), axis=1) > 1e-3
    assert off_node.sum() > len(out.t) // 2
    t = out.t[off_node]
    np.testing.assert_allclose(out.q[off_node], CubicHermiteSpline(nodes, q[k], v[k])(t), atol=1e-9)
    np.testing.assert_allclose(out.qd[off_node], CubicHermiteSpline(nodes, v[k], a[k])(t), atol=1e-9)
    i = np.clip(np.searchsorted(nodes, t, side="right") - 1, 0, len(nodes) - 2)
    acc = np.array([lagrange_quadratic(nodes[j], nodes[j + 1], a[2 * j], a[2 * j + 1], a[2 * j + 2], tt)
                    for j, tt in zip(i, t)])
    np.testing.assert_allclose(out.qdd[off_node], acc, atol=1e-9)
    dyn = evaluate_coupled(problem.model, out.q, out.qd, out.qdd, sol.mount_offset)
    np.testing.assert_allclose(out.tau_arm, dyn["tau_arm"], atol=1e-9)
    np.testing.assert_allclose(out.tau_wheel, dyn["tau_wheel"], atol=1e-9)


def lagrange_quadratic(t0, t1, y0, ym, y1, t):
    """The quadratic through (t0, y0), ((t0+t1)/2, ym), (t1, y1) at t, by solving its Vandermonde system."""
    tm = 0.5 * (t0 + t1)
    coef = np.linalg.solve(np.vander([t0 - tm, 0.0, t1 - tm], 3), np.vstack([y0, ym, y1]))
    return (np.vander([t - tm], 3) @ coef)[0]


def _case_with(changes: dict, name="infeasible"):
    return {**problem_data("case1_straight_440", changes), "name": name}


def _shoulder_too_weak() -> dict:
    """Case 1a with the shoulder (q2) limited to 1.5 N·m, below the gravity torque of any posture that
    reaches the seam (about 3.4 N·m): the only infeasible limit. One start and 200 iterations: the
    diagnosis is under test, not the basins (every start would run to max_iter)."""
    limits = [float(t) for t in default_robot_model().arm.torque_limits]
    limits[1] = 1.5
    return _case_with({"limits.joint_torque": limits, "solver.starts": "single", "solver.max_iter": 200})


def test_infeasible_problem_diagnosed_exit_3_results_untouched(tmp_path, capsys):
    path = tmp_path / "p.yaml"
    path.write_text(yaml.safe_dump(_shoulder_too_weak()))
    out = tmp_path / "results"
    (out / "optimized").mkdir(parents=True)
    marker = out / "optimized" / "plan.csv"
    marker.write_text("previous results\n")
    code = main(["solve", str(path), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert code == 3, err
    reasons = err.split("from every start: ", 1)[1].strip().split("; ")
    # the most violated constraint is the shoulder's torque, and no other joint's torque is blamed
    assert reasons[0].startswith("joint torque q2"), reasons
    assert all(r.startswith("joint torque q2") for r in reasons if r.startswith("joint torque")), reasons
    needs = [r for r in reasons if "binds at its limit" in r]
    assert needs, reasons
    needed, limit = re.search(r"needs ([\d.]+) N·m, limit ([\d.]+) N·m", needs[0]).groups()
    assert float(limit) == 1.5 and float(needed) > 2.0
    assert marker.read_text() == "previous results\n"
    assert not (out / "baseline").exists() and not (out / "comparison.md").exists()


def test_workpiece_too_large_to_get_close_exits_2_naming_closest_miss(tmp_path, capsys):
    """A keep-out of 0.5 m leaves no platform placement from which the arm reaches the seam: one line, the
    placement that missed by the least, exit 2, nothing written."""
    path = tmp_path / "p.yaml"
    path.write_text(yaml.safe_dump(_case_with({"limits.keepout_clearance": 0.5})))
    out = tmp_path / "results"
    code = main(["solve", str(path), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert len(err.splitlines()) == 1 and "no platform placement reaches the seam; closest:" in err
    # the line names the placement that missed by the least, of all sides and headings
    from omniwmr_opt.planners.placement import placements

    problem = load_problem(path)
    nearest = min(placements(problem, problem.mount_offset), key=lambda p: p.miss)
    assert not nearest.feasible and nearest.miss > 0.1
    assert f"beyond the {nearest.edge.name} side with heading {nearest.heading}" in err
    assert f"out of reach by {nearest.miss * 1e3:.1f} mm" in err
    assert not out.exists()
    assert main(["check", str(path)]) == 2


def test_infeasible_raises_typed_error():
    problem = problem_from_dict({**_shoulder_too_weak(), "solver": {"starts": "single", "max_iter": 20}})
    with pytest.raises(InfeasibleError) as err:
        optimize(problem, baseline_plan(problem), progress=False)
    assert err.value.exit_code == 3

"""The optimizer is never worse than the paper's baseline, at any speed and size: a property over generated
seams (lines, zig-zags, arcs; several lengths; 0.5x to 10x case 2's welding speed; two mounts), each with a
baseline that breaks no limit. The optimizer's own answer is checked (``optimize``, not ``solve``, whose
fallback to the baseline would hide a worse one), on the quantity it exists to minimize: the torque
objective on the fine verification grid. Also the guarantee ``solve`` adds on top, and the objective's
parts in the reports."""

from dataclasses import replace

import numpy as np
import pytest

from omniwmr_opt.dynamics.numerical_ik import reach_bound
from omniwmr_opt.paths import mean_square_tip_acceleration
from omniwmr_opt.planners.nlp import TORQUE_TERMS, build_nlp, smoothness_weight, torque_objective
from omniwmr_opt.planners.optimizer import optimize
from omniwmr_opt.problem import problem_from_dict
from omniwmr_opt.report.comparison import comparison_markdown
from omniwmr_opt.solve import against_baseline, plan_problem, run_baseline

CASE2_SPEED = 0.012  # m/s, the paper's case 2 (0.6 m of zig-zag in 50 s)
CASE2_LIMITS = (0.02, 0.2)  # m/s², m/s³: case 2's acceleration and jerk [E], scaled as s², s³ with the speed
ZIGZAG = [[0.34, -0.253772], [0.42, -0.126886], [0.34, 0.0], [0.42, 0.126886], [0.34, 0.253772]]


def seam_problem(kind: str, size: float, speed: float, mount_x: float = 0.125) -> dict:
    """A problem file (as a dict) of a case-2-like cell: ``kind`` of seam (line, zigzag, arc) scaled by
    ``size`` about the workpiece's front edge, welded ``speed`` times case 2's speed, with the platform
    driving a straight line alongside that keeps the arm base's path as in case 2."""
    if kind == "line":
        seam = {"type": "line", "start": [0.38, -0.2 * size], "end": [0.38, 0.2 * size]}
    elif kind == "zigzag":
        seam = {"type": "polyline", "points": [[0.34 + (x - 0.34) * size, y * size] for x, y in ZIGZAG]}
    else:
        seam = {"type": "arc", "center": [0.34 + 0.06 * size, 0.0], "radius": 0.06 * size, "start_angle_deg": -90,
                "sweep_deg": -180}
    half = 0.1 * size
    a, j = CASE2_LIMITS
    law = {"max_acceleration": a * speed**2, "max_jerk": j * speed**3}
    return {
        "name": f"{kind}_{size:g}x_{speed:g}v",
        "mount": {"offset": [mount_x, 0.0]},
        "workpiece": {"height": 0.32, "thickness": 0.008, "x": [0.325, 0.50], "y": [-0.30, 0.30]},
        "seam": seam,
        "torch": {"work_angle_deg": 90, "travel_angle_deg": 0},
        "timing": {"travel_speed": CASE2_SPEED * speed, **law},
        "platform": {"motion": "line", "path": [[-mount_x, -half], [-mount_x, half]], "yaw_deg": 0, **law},
        "limits": {"keepout_clearance": 0.02},
        "baseline": {"knots": 13},
        "solver": {"nodes": 24, "starts": "single"},
        "output": {"plots": False},
    }


FAMILY = [("line", 1.0, 0.5, 0.125), ("line", 1.5, 3.0, 0.125), ("line", 1.0, 10.0, 0.125),
          ("zigzag", 1.0, 1.0, 0.125), ("zigzag", 1.0, 5.0, 0.125), ("zigzag", 1.0, 5.0, 0.2),
          ("zigzag", 0.6, 6.0, 0.2), ("arc", 1.0, 1.0, 0.125), ("arc", 1.0, 3.0, 0.2), ("arc", 1.5, 2.5, 0.125),
          ("line", 1.5, 10.0, 0.2)]


@pytest.fixture(scope="module")
def family():
    """Each generated problem with its baseline's and the optimizer's torque objectives."""
    out = []
    for kind, size, speed, mount_x in FAMILY:
        problem = problem_from_dict(seam_problem(kind, size, speed, mount_x))
        base = run_baseline(problem)
        assert not base.summary["limit_violations"], f"{problem.name}: the generated baseline must be feasible"
        w = (problem.solver.weights.joints, problem.solver.weights.wheels)
        sol = optimize(problem, base.plan, progress=False)
        out.append((problem.name, torque_objective(base.plan, problem.limits, w),
                    torque_objective(sol.plan, problem.limits, w), sol))
    return out


def test_optimized_is_never_worse_than_the_baseline_at_any_speed_or_size(family):
    """On every generated seam the optimizer's torque objective is at most the baseline's, and at least 10 %
    below it on most of them (the baseline's splines are no optimum: there is something to gain). With a
    fixed smoothness weight (σ = 1000 in SI) the 10x seams' regularizer outweighs their torques and the
    optimized plans come out worse than the baseline."""
    worse = [(name, opt / base) for name, base, opt, _ in family if opt > base]
    assert not worse, f"optimized above the baseline's torque objective: {worse}"
    gains = np.array([1 - opt / base for _, base, opt, _ in family])
    assert np.mean(gains >= 0.10) >= 0.75, dict(zip([f[0] for f in family], np.round(gains, 3)))
    assert all(sol.success for *_, sol in family)


def test_the_regularizer_keeps_its_share_of_the_objective(family):
    """Normalized by the torch tip's own acceleration, the smoothness term stays a small share of the NLP
    objective from 0.5x to 10x case 2's speed, within a factor of a few across the family (a fixed σ makes it
    grow as the speed⁴: 10⁴ across this range)."""
    shares = []
    for _, _, _, sol in family:
        terms = sol.nlp.objective_terms(sol.x, sol.parameters())
        assert sum(terms.values()) == pytest.approx(sol.objective, rel=1e-9)  # the parts are the objective
        shares.append(terms["smoothness"] / sum(terms.values()))
    assert max(shares) < 0.5, np.round(shares, 3)
    assert max(shares) / min(shares) < 5, np.round(shares, 3)


def test_smoothness_weight_scales_as_speed_to_the_minus_four_and_size_to_the_minus_two():
    """σ = share / (1/T)∫|p̈|²dt: at s times the speed every acceleration is s² larger (σ × s⁻⁴); a seam scaled
    by k in size at the same duration accelerates k times more (σ × k⁻²)."""
    slow = problem_from_dict(seam_problem("zigzag", 1.0, 1.0))
    fast = slow.scaled_in_time(7.0)
    assert smoothness_weight(fast) == pytest.approx(smoothness_weight(slow) / 7.0**4, rel=1e-9)
    # the mean square acceleration integrates exactly: against a fine finite-difference quadrature
    law = slow.seam_law
    t = np.linspace(0.0, law.duration, 400_001)
    p = slow.seam.point(law.sample(t)[0])
    acc = np.gradient(np.gradient(p, t, axis=0), t, axis=0)
    fd = np.sum(0.5 * ((acc[1:] ** 2).sum(1) + (acc[:-1] ** 2).sum(1)) * np.diff(t)) / law.duration
    assert mean_square_tip_acceleration(slow.seam, law) == pytest.approx(fd, rel=1e-4)
    arc = problem_from_dict(seam_problem("arc", 1.0, 1.0))
    big = problem_from_dict({**seam_problem("arc", 2.0, 1.0), "timing": {"duration": arc.duration,
                                                                       "max_acceleration": 1.0, "max_jerk": 100.0}})
    small = problem_from_dict({**seam_problem("arc", 1.0, 1.0), "timing": {"duration": arc.duration,
                                                                         "max_acceleration": 0.5, "max_jerk": 50.0}})
    # the same time law in units of the seam's length: at twice the size every acceleration is doubled
    assert mean_square_tip_acceleration(big.seam, big.seam_law) == pytest.approx(
        4 * mean_square_tip_acceleration(small.seam, small.seam_law), rel=1e-9)


def straight_seam(length: float) -> dict:
    """A problem file (as a dict): a straight seam of ``length`` (m) at case 2's speed, the platform alongside."""
    spec = seam_problem("line", 1.0, 1.0)
    half = length / 2
    spec["seam"] = {"type": "line", "start": [0.38, -half], "end": [0.38, half]}
    spec["workpiece"] = {**spec["workpiece"], "y": [-half - 0.1, half + 0.1]}
    spec["platform"] = {**spec["platform"], "path": [[-0.125, -half + 0.2], [-0.125, half - 0.2]]}
    return spec


def test_a_straight_seams_smoothness_weight_does_not_grow_with_its_length():
    """Beyond twice the window w = R/v (R the arm's reach radius) a straight seam's tip mean square
    acceleration is that of its densest stretch of w, which holds one of its two equal ramps: straight seams
    of 3, 6 and 12 m at one speed get one σ = share / ((½∫|p̈|²dt) / w), where the mean over the whole seam
    falls as 1/T (σ four times larger at 12 m than at 3 m). Below, σ is the whole seam's, continuous across
    T = w (no step where the window starts to apply), and it never falls as the seam grows."""
    seams = [problem_from_dict(straight_seam(length)) for length in (3.0, 6.0, 12.0)]
    window = reach_bound(seams[0].model)[1] / seams[0].seam_law.cruise_speed
    sigma = np.array([smoothness_weight(p) for p in seams])
    whole = np.array([mean_square_tip_acceleration(p.seam, p.seam_law) for p in seams])
    one_ramp = whole[0] * seams[0].seam_law.duration / 2
    assert sigma == pytest.approx(seams[0].solver.smoothness * window / one_ramp, rel=1e-9)
    assert whole[0] / whole[2] == pytest.approx(seams[2].seam_law.duration / seams[0].seam_law.duration, rel=0.01)
    growing = [problem_from_dict(straight_seam(length)) for length in (0.6, 1.0, 1.04, 1.09, 1.5, 2.0, 2.5, 3.0)]
    durations = np.array([p.seam_law.duration for p in growing])
    assert durations[2] < window < durations[3]
    sigma = np.array([smoothness_weight(p) for p in growing])
    assert np.all(np.diff(sigma) > 0)
    assert sigma[3] / sigma[2] == pytest.approx(durations[3] / durations[2], rel=1e-3)  # across T = w
    short = problem_from_dict(seam_problem("line", 1.0, 1.0))
    assert smoothness_weight(short) == short.solver.smoothness / mean_square_tip_acceleration(short.seam,
                                                                                              short.seam_law)


def test_the_densest_stretchs_mean_against_a_sliding_sum():
    """The windowed mean square tip acceleration is the larger of the whole seam's mean and the largest mean
    of |p̈|² over any stretch of the window's length: against a sliding sum over a fine finite-difference
    sampling, on a zig-zag with uneven legs and on an arc (whose ṡ⁴κ² term the zig-zag lacks), for windows
    that hold one corner, two, nearly the whole seam and the whole seam."""
    spec = seam_problem("zigzag", 1.0, 1.0)
    spec["seam"] = {"type": "polyline", "points": [[0.34, -0.25], [0.42, -0.20], [0.34, 0.05], [0.42, 0.10],
                                                   [0.34, 0.25]]}
    for problem in (problem_from_dict(spec), problem_from_dict(seam_problem("arc", 1.0, 1.0))):
        law = problem.seam_law
        t = np.linspace(0.0, law.duration, 400_001)
        p = problem.seam.point(law.sample(t)[0])
        acc = np.gradient(np.gradient(p, t, axis=0), t, axis=0)
        square = (acc**2).sum(1)
        cumulative = np.concatenate([[0.0], np.cumsum(0.5 * (square[1:] + square[:-1]) * np.diff(t))])
        dt = t[1] - t[0]
        whole = mean_square_tip_acceleration(problem.seam, law)
        for window in (2.0, 0.3 * law.duration, 0.6 * law.duration, 0.998 * law.duration, law.duration):
            k = int(round(window / dt))
            sliding = max(np.max(cumulative[k:] - cumulative[:-k]) / window, whole)
            got = mean_square_tip_acceleration(problem.seam, law, window)
            assert got == pytest.approx(sliding, rel=2e-3), (problem.name, window)
        assert mean_square_tip_acceleration(problem.seam, law, law.duration) == whole


def test_a_regularizer_that_costs_torque_is_lightened():
    """An arm at the platform's centre on a 10x line: with the default share the regularizer moves the seam's
    ramps onto the platform and the optimum's torque objective ends above the baseline's; the optimizer then
    re-solves warm with σ ten times lighter and ends below the baseline, and the chosen start reports it."""
    data = seam_problem("line", 1.5, 10.0, 0.0)
    problem = problem_from_dict({**data, "solver": {**data["solver"], "nodes": 60}})
    base = run_baseline(problem)
    assert not base.summary["limit_violations"]
    w = (problem.solver.weights.joints, problem.solver.weights.wheels)
    sol = optimize(problem, base.plan, progress=False)
    steps = sol.starts[0]["continuation"]
    assert steps[0]["smoothness_factor"] == 0.1 and steps[0]["torque_objective"] > 0  # it had to lighten it
    assert sol.smoothness == pytest.approx(smoothness_weight(problem) * steps[-1]["smoothness_factor"], rel=1e-12)
    assert torque_objective(sol.plan, problem.limits, w) < torque_objective(base.plan, problem.limits, w)
    assert sol.iterations == sol.starts[0]["iterations"]  # the extra solves are counted
    # the terms the summary lists are those of the weight solved with, and add up to the NLP objective
    assert sum(sol.info()["objective_terms"].values()) == pytest.approx(sol.objective, rel=1e-9)


def test_solve_reports_the_objective_parts_and_checks_them_against_the_baseline():
    """``solve``'s optimized summary lists the NLP objective's terms (they sum to the solver's objective) and
    the torque objective beside the baseline's, and comparison.md shows both."""
    problem = problem_from_dict(seam_problem("zigzag", 1.0, 5.0))
    results = plan_problem(problem, "both", progress=False)
    b, o = results["baseline"].summary, results["optimized"].summary
    terms = o["objective_terms"]
    assert set(TORQUE_TERMS) <= set(terms) and {"smoothness", "roll regularization"} <= set(terms)
    assert sum(terms.values()) == pytest.approx(o["solver"]["objective"], rel=1e-9)
    check = o["baseline_check"]
    assert check["holds"] and not check["fallback"]
    assert check["optimized_torque_objective"] == pytest.approx(o["torque_objective"], rel=1e-12)
    assert check["optimized_torque_objective"] < check["baseline_torque_objective"]
    text = comparison_markdown(problem.name, b, o)
    assert "## Objective" in text and "| smoothness |" in text and "Warning" not in text


def test_a_plan_worse_than_the_baseline_falls_back_to_it_and_says_why():
    """With the regularizer outweighing the torques (a share 10⁴ times the default on a 5x seam) the optimizer
    ends above the baseline; ``solve`` then names the smoothness term, and as the baseline was a start
    reports the baseline's plan instead, with the warning in the summary and comparison.md."""
    data = seam_problem("zigzag", 1.0, 5.0)
    problem = problem_from_dict({**data, "solver": {**data["solver"], "smoothness": 400.0}})
    base = run_baseline(problem)
    raw = plan_problem(replace(problem), "optimized", progress=False)["optimized"]
    assert raw.summary["baseline_check"]["fallback"] is True
    check = raw.summary["baseline_check"]
    assert not check["holds"] and check["outweighing_term"] == "smoothness"
    assert check["optimized_torque_objective"] > check["baseline_torque_objective"]
    np.testing.assert_array_equal(raw.plan.q, base.plan.q)  # the baseline's plan, not the worse one
    assert raw.solution is None  # no optimizer solution stands behind the reported plan
    assert "smoothness term" in check["message"]
    text = comparison_markdown(problem.name, base.summary, raw.summary)
    assert "**Warning**" in text and "smoothness" in text
    # a plan that is not worse passes through unchanged
    again = against_baseline(problem, base, raw)
    assert again.summary["baseline_check"]["holds"]


def test_fixed_grid_nlp_takes_the_weight_it_reports():
    """The NLP's smoothness term is σ = smoothness_weight(problem) times (1/T)∫|q̈|²dt: at the baseline's own
    accelerations the reported term is that product (the weight is what the objective uses)."""
    problem = problem_from_dict(seam_problem("line", 1.0, 3.0))
    nlp = build_nlp(problem, cache=False)
    x = np.zeros(nlp.n_x)
    a = np.zeros((8, len(nlp.times)))
    a[0] = 0.3  # m/s², the platform's x at every point
    x = nlp.pack({"a": a})
    terms = nlp.objective_terms(x, nlp.parameters((1.0, 1.0)))
    assert terms["smoothness"] == pytest.approx(smoothness_weight(problem) * 0.3**2, rel=1e-9)
    assert terms["joint torque peaks"] == 0.0

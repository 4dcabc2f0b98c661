"""Speed study (``omniwmr-opt study speed``): the time scaling, the s² physics of the coupling share, the
engine's serial = pool numbers, and the README's answer sentence against its own table."""

import csv
import re
from pathlib import Path

import numpy as np
import pytest

from omniwmr_opt.cli import main
from omniwmr_opt.dynamics import torque_decomposition
from omniwmr_opt.planners import baseline_plan
from omniwmr_opt.problem import load_problem
from omniwmr_opt.planners.nlp import smoothness_weight
from omniwmr_opt.studies.design import run_study
from omniwmr_opt.studies.speed import SHARE_THRESHOLD, coupling_metrics, speed_factors, speed_study

ROOT = Path(__file__).resolve().parents[1]
CASE1B = ROOT / "problems" / "case1_straight_860.yaml"  # the platform drives sideways: coupling on every joint
GRAVITY = ROOT / "tests" / "data" / "gravity_posture.yaml"  # tiny: 12 nodes, a 2 mm seam
JOINTS = ("q1", "q2", "q3", "q4", "q5")


@pytest.fixture(scope="module")
def case1b():
    return load_problem(CASE1B)


def test_scaled_problem_visits_the_same_path_at_t_over_s(case1b):
    """Compressed by s, the seam law, the platform's law and the baseline's whole motion are the original ones
    at t/s: the same torch points, platform poses and joint angles, velocities × s, accelerations × s²."""
    s = 3.7
    fast = case1b.scaled_in_time(s)
    assert fast.duration == pytest.approx(case1b.duration / s, rel=1e-12)
    # the file's share is kept; the optimizer's weight σ = share / (1/T)∫|p̈|²dt falls as s⁻⁴, because the
    # torch tip's own mean square acceleration grows as s⁴ (the term it divides grows alike)
    assert fast.solver.smoothness == case1b.solver.smoothness
    assert smoothness_weight(fast) == pytest.approx(smoothness_weight(case1b) / s**4, rel=1e-9)
    np.testing.assert_array_equal(fast.limits.joint_speed, case1b.limits.joint_speed)  # the robot's, unchanged

    t = np.linspace(0.0, case1b.duration, 2001)
    scale = np.array([1.0, s, s * s])[:, None]
    for slow_law, fast_law, what in ((case1b.seam_law, fast.seam_law, "seam"),
                                     (case1b.platform.law, fast.platform.law, "platform")):
        want = np.array(slow_law.sample(t)) * scale
        got = np.array(fast_law.sample(t / s))
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * np.abs(want).max(), err_msg=what)

    slow_plan, fast_plan = baseline_plan(case1b), baseline_plan(fast)
    np.testing.assert_allclose(fast_plan.t, slow_plan.t / s, rtol=0, atol=1e-12)
    np.testing.assert_allclose(fast_plan.ee, slow_plan.ee, rtol=0, atol=1e-12)  # the same torch points, m
    np.testing.assert_allclose(fast_plan.q, slow_plan.q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(fast_plan.qd, s * slow_plan.qd, rtol=0, atol=1e-12 * s * np.abs(slow_plan.qd).max())
    np.testing.assert_allclose(fast_plan.qdd, s**2 * slow_plan.qdd, rtol=0,
                               atol=1e-10 * s**2 * np.abs(slow_plan.qdd).max())


def test_scaling_by_one_is_the_problem_as_given(case1b):
    same = case1b.scaled_in_time(1.0)
    t = np.linspace(0.0, case1b.duration, 501)
    np.testing.assert_array_equal(same.seam_law.sample(t), case1b.seam_law.sample(t))
    np.testing.assert_array_equal(same.platform.pose(t), case1b.platform.pose(t))
    with pytest.raises(ValueError):
        case1b.scaled_in_time(0.0)


def test_coupling_peak_scales_with_s_squared_and_the_share_with_it(case1b):
    """On one path every inertial, Coriolis and coupling term is a velocity product or an acceleration: × s²
    at every instant; gravity does not change. So the coupling part's peak is × s² exactly (up to the time
    law's rounding, 1e-13), and the share is s²·C / max|G + s²·D| with C, G, D from the slow plan."""
    s = 4.0
    slow, fast = case1b, case1b.scaled_in_time(s)
    slow_plan, fast_plan = baseline_plan(slow), baseline_plan(fast)
    parts = torque_decomposition(slow.model, slow_plan.q, slow_plan.qd, slow_plan.qdd, slow_plan.mount_offset)
    fast_parts = torque_decomposition(fast.model, fast_plan.q, fast_plan.qd, fast_plan.qdd, fast_plan.mount_offset)
    for name in ("inertia", "coriolis", "coupling"):
        want = s**2 * parts[name][:, 3:]
        np.testing.assert_allclose(fast_parts[name][:, 3:], want, rtol=0, atol=1e-9 * np.abs(want).max(), err_msg=name)
    np.testing.assert_allclose(fast_parts["gravity"][:, 3:], parts["gravity"][:, 3:], rtol=0, atol=1e-12)

    m1, ms = coupling_metrics(slow, slow_plan), coupling_metrics(fast, fast_plan)
    dynamic = sum(parts[k] for k in ("inertia", "coriolis", "coupling"))[:, 3:]
    predicted_peak = np.abs(parts["gravity"][:, 3:] + s**2 * dynamic).max(axis=0)
    for k, j in enumerate(JOINTS):
        c1 = np.abs(parts["coupling"][:, 3 + k]).max()  # the coupling part, from the decomposition itself
        assert m1[f"coupling_peak_{j}_Nm"] == pytest.approx(c1, rel=1e-12, abs=1e-15)
        assert ms[f"coupling_peak_{j}_Nm"] == pytest.approx(s**2 * c1, rel=1e-9, abs=1e-15)
        if m1[f"coupling_share_{j}"] is None:  # q5: no torque at all
            continue
        assert m1[f"coupling_share_{j}"] == pytest.approx(c1 / np.abs(slow_plan.tau_arm[:, k]).max(), rel=1e-9)
        assert ms[f"coupling_share_{j}"] == pytest.approx(s**2 * c1 / predicted_peak[k], rel=1e-9)
    # the loaded joints' shares grow (∝ s² while gravity dominates); q1, which gravity does not load, keeps its own
    for j in ("q2", "q3"):
        assert ms[f"coupling_share_{j}"] == pytest.approx(s**2 * m1[f"coupling_share_{j}"], rel=1e-2)
    assert ms["coupling_share_q1"] == pytest.approx(m1["coupling_share_q1"], rel=1e-9)


def test_speed_factors_are_log_spaced_by_default():
    np.testing.assert_allclose(speed_factors(1, 100, 5), [1, 10**0.5, 10, 10**1.5, 100], rtol=1e-12)
    np.testing.assert_allclose(speed_factors(1, 3, 3, "linear"), [1, 2, 3])
    with pytest.raises(ValueError):
        speed_factors(0, 10, 3)


def numbers(table):
    return [{k: v for k, v in r.items() if k != "solve_time_s"} for r in table.rows]


def test_serial_and_pool_give_identical_points(tmp_path):
    """Both planners at three speeds (each its own problem and NLP) serially and on two processes."""
    serial = run_study(speed_study(GRAVITY, (1.0, 4.0, 3), out=tmp_path / "serial"), workers=1, progress=False)
    pooled = run_study(speed_study(GRAVITY, (1.0, 4.0, 3), out=tmp_path / "pool"), workers=2, progress=False)
    assert numbers(pooled) == numbers(serial)
    assert len(serial.rows) == 6 and all(r["success"] for r in serial.rows)
    np.testing.assert_allclose(sorted({r["speed"] for r in serial.rows}), [1.0, 2.0, 4.0], rtol=1e-12)
    assert (tmp_path / "serial" / "plots" / "speed.png").stat().st_size > 0
    # nothing reaches 15 % on a 2 mm seam with the platform at rest: the sentence says how high it gets
    _check_answer(tmp_path / "serial")


def test_readme_sentence_matches_the_table(tmp_path):
    """Case 1b with the baseline at 1, 3.1, 9.7, 30 (through the command): q3's share crosses 15 % between 9.7
    and 30; the sentence must state the crossing the table's own numbers give."""
    out = tmp_path / "study"
    assert main(["study", "speed", str(CASE1B), "--speeds", "1:30:4", "--planner", "baseline", "--workers", "1",
                 "--out", str(out), "--quiet"]) == 0
    facts = _check_answer(out)
    assert facts["joint"] == "q3" and facts["planner"] == "baseline"


def _rows(study_dir: Path) -> list[dict]:
    def value(v):
        if v in ("True", "False"):
            return v == "True"
        try:
            return float(v)
        except ValueError:
            return v or None

    with open(study_dir / "points.csv") as fh:
        return [{k: value(v) for k, v in r.items()} for r in csv.DictReader(fh)]


def _loglog_crossing(s, y):
    for k in range(1, len(s)):
        if y[k] >= SHARE_THRESHOLD > y[k - 1]:
            f = np.log(SHARE_THRESHOLD / y[k - 1]) / np.log(y[k] / y[k - 1])
            return s[k - 1] * (s[k] / s[k - 1]) ** f
    return None


def _check_answer(study_dir: Path) -> dict:
    """The README's answer sentence against ``points.csv``, recomputed here: for every planner and joint
    with a static load (gravity ≥ 1 % of its limit), the log-log crossing of 15 %; the sentence names the
    earliest (its speed, welding speed, joint, planner) or, with none, the largest share in the table."""
    text = (study_dir / "README.md").read_text()
    sentence = re.search(r"\*\*Answer:\*\* (.*)", text).group(1)
    rows = [r for r in _rows(study_dir) if r["success"]]
    limits = load_problem(GRAVITY).limits.joint_torque  # the default robot's, as every problem here
    crossings, shares = [], []
    for planner in sorted({r["planner"] for r in rows}):
        mine = sorted((r for r in rows if r["planner"] == planner), key=lambda r: r["speed"])
        for k, j in enumerate(JOINTS):
            if mine[0][f"gravity_peak_{j}_Nm"] < 0.01 * limits[k]:
                continue
            y = [r[f"coupling_share_{j}"] or 0.0 for r in mine]
            shares += [(v, j, planner, r) for v, r in zip(y, mine) if r["within_limits"]]
            s = _loglog_crossing([r["speed"] for r in mine], y)
            if s is not None:
                crossings.append((s, j, planner, mine[0]["welding_speed_mm_s"] / mine[0]["speed"]))
    if crossings:
        s, j, planner, v1 = min(crossings)
        m = re.search(r"first reaches 15 % of a joint's peak at speed factor s = ([\d.]+), a welding speed of "
                      r"([\d.]+) mm/s: (q\d)'s peak \([^)]*\), with the (\w+) plan, within every limit", sentence)
        assert m, sentence
        assert float(m.group(1)) == pytest.approx(s, rel=5e-3)  # printed to 3 significant digits
        assert float(m.group(2)) == pytest.approx(s * v1, rel=5e-3, abs=0.5)  # whole mm/s from 100 on
        assert (m.group(3), m.group(4)) == (j, planner)
        return {"speed": s, "joint": j, "planner": planner}
    top, j, planner, r = max(shares, key=lambda t: t[0])
    assert top < SHARE_THRESHOLD
    m = re.search(r"does not reach 15 % of any statically loaded joint's peak, the most being ([\d.e+-]+) % of "
                  r"(q\d)'s peak with the (\w+) plan at s = ([\d.]+)", sentence)
    assert m, sentence
    assert float(m.group(1)) == pytest.approx(100 * top, rel=5e-3)
    assert (m.group(2), m.group(3)) == (j, planner)
    assert float(m.group(4)) == pytest.approx(r["speed"], rel=5e-3)
    return {"share": top, "joint": j, "planner": planner}

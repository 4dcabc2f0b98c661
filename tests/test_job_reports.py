"""Reports of weld jobs: the job summary, the comparison markdown, the plan table's text column, the plots.

The job plan is synthetic: three seams (the case 1 seam and two shifted copies, one with another work
angle, one with a travel angle), two transits, an analytic motion through the coupled dynamics, and
hand-made extras whose maxima, minima and spans are known here without the code under test. Welds and
the second transit are sampled every 0.05 s, the first transit every 0.1 s, so times counted from
samples come out wrong.
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from omniwmr_opt.cli import main
from omniwmr_opt.errors import ProblemError
from omniwmr_opt.paths.seam import line_seam
from omniwmr_opt.plan import PLAN_COLUMNS, STAGES, PhasedPlan, PhaseSpan, plan_from_csv, plan_from_motion, read_table
from omniwmr_opt.problem import load_problem
from omniwmr_opt.problem.job import Job, TransitSpec
from omniwmr_opt.report.comparison import _pct
from omniwmr_opt.report.comparison import comparison_markdown, optimized_only_markdown
from omniwmr_opt.report.job_report import job_summary
from omniwmr_opt.report.plots import plan_plots, plot_top_view
from omniwmr_opt.report.summary import limit_violations, plan_summary
from omniwmr_opt.report.timeline import plot_timeline
from omniwmr_opt.trajectory import read_trajectory

ROOT = Path(__file__).resolve().parents[1]
LIFT = 0.04  # m
TOP = 0.32  # m, the case 1 workpiece top
# (stage, index, t0, t1): three welds of 4, 3 and 2.5 s, transits of 3.5 and 3.0 s
SPANS = (("weld", 0, 0.5, 4.5), ("retract", 0, 4.5, 5.0), ("move", 0, 5.0, 7.5), ("approach", 0, 7.5, 8.0),
         ("weld", 1, 8.0, 11.0), ("retract", 1, 11.0, 11.7), ("move", 1, 11.7, 13.3), ("approach", 1, 13.3, 14.0),
         ("weld", 2, 14.0, 16.5))
CYCLE, WELDING, TRANSITS = 16.0, 9.5, (3.5, 3.0)
WORK_DEG = (90.0, 80.0, 90.0)  # each seam's own torch
TRAVEL_DEG = (0.0, 0.0, 10.0)


@pytest.fixture(scope="module")
def job():
    a = load_problem(ROOT / "problems" / "case1_straight_440.yaml")
    b = replace(a, name="seam_b", seam=line_seam((0.44, 0.22, TOP), (0.44, -0.22, TOP)),
                torch=replace(a.torch, work_angle=np.deg2rad(WORK_DEG[1])))
    c = replace(a, name="seam_c", seam=line_seam((0.53, -0.2, TOP), (0.53, 0.2, TOP)),
                torch=replace(a.torch, travel_angle=np.deg2rad(TRAVEL_DEG[2])))
    transit = TransitSpec(lift_height=LIFT, retract_distance=0.02, min_duration=1.0, max_duration=10.0, nodes=10,
                          limits=None)
    return Job("three_seams", "", None, (a, b, c), transit, None)


def motion(t):
    """Smooth analytic platform and arm motion with exact derivatives."""
    w = 0.3
    base = np.array([0.0, 0.0, 0.0, 0.0, 0.89, -1.82, -0.555, 0.0])
    amp = np.array([0.02, 0.03, 0.01, 0.05, 0.04, 0.04, 0.05, 0.05])
    ph = np.arange(8.0)
    q = base + amp * np.sin(w * t[:, None] + ph)
    qd = amp * w * np.cos(w * t[:, None] + ph)
    qdd = -amp * w**2 * np.sin(w * t[:, None] + ph)
    return q, qd, qdd


def build(job, model, spans=SPANS):
    """A job plan over ``spans`` plus, per sample, the phase it was made in (the hand-made truth)."""
    t, owner = [], []
    for k, (stage, _, t0, t1) in enumerate(spans):
        dt = 0.05 if stage == "weld" or spans[k][1] == 1 else 0.1  # transit 0 sampled more coarsely
        m = int(round((t1 - t0) / dt))
        ts = np.linspace(t0, t1, m + 1)[:-1]
        if k == len(spans) - 1:
            ts = np.append(ts, t1)  # the last phase keeps its end
        t.append(ts)
        owner += [k] * len(ts)
    t, owner = np.concatenate(t), np.array(owner)
    n = len(t)
    phase = np.array([str(spans[k][1]) if spans[k][0] == "weld" else "transit" for k in owner])
    stage = np.array([float(STAGES.index(spans[k][0])) for k in owner])
    height = np.zeros(n)
    seam_error, tracking = np.full(n, np.nan), np.full(n, np.nan)
    work, travel = np.full(n, np.nan), np.full(n, np.nan)
    xy = np.zeros((n, 2))
    for k, (st, i, t0, t1) in enumerate(spans):
        sel = owner == k
        u = (t[sel] - t0) / (t1 - t0)
        if st == "weld":
            s = job.seams[i].seam
            xy[sel] = s.point(u * s.length)[:, :2]
            seam_error[sel] = 1e-4 * (i + 1) * (1.0 + 0.5 * np.sin(3 * t[sel]))
            tracking[sel] = 1.5 * seam_error[sel]
            work[sel] = WORK_DEG[i] + 0.1 * (i + 1) * np.sin(t[sel])
            travel[sel] = TRAVEL_DEG[i] + 0.2 * (i + 1) * np.cos(t[sel])
        else:
            a = job.seams[i].seam.point(job.seams[i].seam.length)[:2]
            b = job.seams[i + 1].seam.point(0.0)[:2]
            # the whole transit's fraction, for a continuous tip path
            tr0 = next(p[2] for p in spans if p[0] == "retract" and p[1] == i)
            tr1 = next(p[3] for p in spans if p[0] == "approach" and p[1] == i)
            v = ((t[sel] - tr0) / (tr1 - tr0))[:, None]
            xy[sel] = (1 - v) * a + v * b
            if st == "retract":
                height[sel] = 0.06 * u
            elif st == "move":
                height[sel] = 0.06 + 0.01 * np.sin(np.pi * u)
            else:
                height[sel] = 0.06 * (1 - u)
    q, qd, qdd = motion(t)
    extras = {
        "phase": phase, "stage": stage, "torch_height": height, "seam_error": seam_error, "tracking_error": tracking,
        "work_angle_deg": work, "travel_angle_deg": travel, "reach_margin": 0.05 + 0.01 * np.sin(t),
        "keepout_clearance": np.full(n, 0.2),
    }
    plan = plan_from_motion(model, t, q, qd, qdd, model.mount_offset, extras)
    ee = plan.ee.copy()
    ee[:, :2], ee[:, 2] = xy, TOP + height
    plan = replace(plan, ee=ee)
    return PhasedPlan(plan, tuple(PhaseSpan(*s) for s in spans)), owner


def with_extras(job_plan, **changes):
    """The job plan with some extras' samples changed: name=(index array, values)."""
    extras = {k: np.array(v, copy=True) for k, v in job_plan.plan.extras.items()}
    for name, (k, v) in changes.items():
        extras[name][k] = v
    return PhasedPlan(replace(job_plan.plan, extras=extras), job_plan.phases)


def first(owner, k):
    """The first sample made in phase k (SPANS order)."""
    return int(np.flatnonzero(owner == k)[0])


@pytest.fixture(scope="module")
def built(job, model):
    return build(job, model)


# --- the summary ---


def test_times_from_the_spans(built, job):
    jp, _ = built
    s = job_summary(jp, job, "optimized")
    assert s["cycle_time_s"] == pytest.approx(CYCLE, abs=1e-12)
    assert s["welding_time_s"] == pytest.approx(WELDING, abs=1e-12)
    assert s["transit_time_s"] == pytest.approx(CYCLE - WELDING, abs=1e-12)
    assert s["transit_durations_s"] == pytest.approx(list(TRANSITS), abs=1e-12)
    assert [c["duration_s"] for c in s["transit_clearance"]] == pytest.approx(list(TRANSITS), abs=1e-12)
    assert s["transit_clearance"][1]["stage_durations_s"] == pytest.approx({"retract": 0.7, "move": 1.6, "approach": 0.7})
    assert [seam["duration_s"] for seam in s["seams"]] == pytest.approx([4.0, 3.0, 2.5], abs=1e-12)
    assert s["phases"] == [{"stage": st, "index": i, "t0": t0, "t1": t1} for st, i, t0, t1 in SPANS]
    json.dumps(s, allow_nan=False)  # JSON-ready: no NaN from the transits leaks out


def test_whole_plan_metrics_are_plan_summarys(built, job):
    jp, _ = built
    s = job_summary(jp, job, "optimized", info={"solver": {"status": "ok"}})
    bare = replace(jp.plan, extras={k: v for k, v in jp.plan.extras.items()
                                    if k in ("reach_margin", "keepout_clearance")})
    ref = plan_summary(bare, job.seams[0], "optimized")
    for key in ("joints", "wheels", "peak_joint_torque_normalized", "peak_wheel_torque_normalized", "energy_J",
                "min_normal_load", "duration_s", "samples", "limit_violations"):
        assert s[key] == ref[key], key
    lim = job.limits
    assert s["peak_joint_torque_normalized"] == pytest.approx(np.max(np.abs(jp.plan.tau_arm) / lim.joint_torque))
    assert s["peak_wheel_torque_normalized"] == pytest.approx(np.abs(jp.plan.tau_wheel).max() / lim.wheel_torque)
    assert s["problem"] == "three_seams" and s["planner"] == "optimized" and s["solver"] == {"status": "ok"}
    assert s["min_reach_margin_m"] == pytest.approx(np.min(0.05 + 0.01 * np.sin(jp.plan.t)))


def test_limit_violations_over_the_whole_job(built, job):
    """A keep-out violation in a transit counts (the transit is part of the job)."""
    jp, owner = built
    k = first(owner, 6) + 3  # inside transit 1's move
    s = job_summary(with_extras(jp, keepout_clearance=([k], [-0.1])), job, "optimized")
    keepout = [v for v in s["limit_violations"] if v["limit"] == "keep-out clearance"]
    assert len(keepout) == 1 and keepout[0]["time"] == pytest.approx(jp.plan.t[k])
    assert s["min_keepout_clearance_m"] == -0.1
    assert len(s["limit_violations"]) == len(limit_violations(with_extras(jp, keepout_clearance=([k], [-0.1])).plan,
                                                              job.limits))


def test_seam_errors_over_exactly_that_seams_samples(built, job):
    """A large error planted in a transit, and one on the boundary sample that opens a retract (it belongs
    to the transit), must not count; each seam's angles are measured against its own torch."""
    jp, owner = built
    planted = with_extras(jp, seam_error=([first(owner, 1), first(owner, 2) + 5], [5e-3, 1e-2]),
                          tracking_error=([first(owner, 5)], [1.0]), work_angle_deg=([first(owner, 5)], [0.0]))
    s = job_summary(planted, job, "optimized")
    ex = jp.plan.extras
    for i, k in enumerate((0, 4, 8)):
        mine = owner == k
        seam = s["seams"][i]
        assert seam["name"] == job.seams[i].name
        assert seam["seam_error_m"]["max"] == ex["seam_error"][mine].max()
        assert seam["tracking_error_m"]["max"] == ex["tracking_error"][mine].max()
        e, t = ex["seam_error"][mine], jp.plan.t[mine]
        assert seam["seam_error_m"]["rms"] == pytest.approx(np.sqrt(np.trapezoid(e**2, t) / (t[-1] - t[0])), rel=1e-12)
        assert seam["torch_angle_error_deg"]["work"] == pytest.approx(np.abs(ex["work_angle_deg"][mine] - WORK_DEG[i]).max())
        assert seam["torch_angle_error_deg"]["travel"] == pytest.approx(
            np.abs(ex["travel_angle_deg"][mine] - TRAVEL_DEG[i]).max())
        assert seam["samples"] == mine.sum()
    welding = owner % 4 == 0
    assert s["seam_error_m"]["max"] == ex["seam_error"][welding].max() < 1e-3
    num = sum(np.trapezoid(ex["seam_error"][owner == k] ** 2, jp.plan.t[owner == k]) for k in (0, 4, 8))
    den = sum(np.ptp(jp.plan.t[owner == k]) for k in (0, 4, 8))
    assert s["seam_error_m"]["rms"] == pytest.approx(np.sqrt(num / den), rel=1e-12)
    assert s["tracking_error_m"]["max"] == ex["tracking_error"][welding].max()
    assert s["torch_angle_error_deg"]["work"] < 1.0 and s["torch_angle_error_deg"]["travel"] < 1.0


def test_move_clearance_over_move_samples_only(built, job):
    """The move's minimum ignores the retract and approach (which start and end at the seam) and the
    boundary sample where the approach begins; a hand-placed dip sets it and flips the check."""
    jp, owner = built
    s = job_summary(jp, job, "optimized")
    for i, k in enumerate((2, 6)):
        c = s["transit_clearance"][i]
        assert c["min_move_height_m"] == pytest.approx(0.06, abs=1e-12)  # the move's first sample
        assert c["min_move_height_time_s"] == pytest.approx(SPANS[k][2])
        assert c["lift_height_m"] == LIFT and c["ok"] and c["move_clear"] and c["footprint_clear"]
        assert c["min_height_over_footprint_m"] == pytest.approx(0.0, abs=1e-12)  # the retract's start
    assert s["torch_clearance_ok"] is True

    dip = first(owner, 6) + 7  # transit 1's move
    approach0 = first(owner, 7)  # transit 1's approach begins at the move's end: not a move sample
    above = with_extras(jp, torch_height=([dip, approach0], [0.045, 0.001]))
    s = job_summary(above, job, "optimized")
    c = s["transit_clearance"][1]
    assert c["min_move_height_m"] == 0.045 and c["min_move_height_time_s"] == pytest.approx(jp.plan.t[dip])
    assert s["transit_clearance"][0]["min_move_height_m"] == pytest.approx(0.06)
    assert c["ok"] and s["torch_clearance_ok"] is True

    s = job_summary(with_extras(jp, torch_height=([dip], [LIFT - 2e-6])), job, "optimized")
    assert s["transit_clearance"][1]["min_move_height_m"] == LIFT - 2e-6
    assert not s["transit_clearance"][1]["move_clear"] and s["transit_clearance"][0]["ok"]
    assert s["torch_clearance_ok"] is False
    s = job_summary(with_extras(jp, torch_height=([dip], [LIFT - 5e-7])), job, "optimized")  # within 1e-6 m
    assert s["torch_clearance_ok"] is True


def test_never_below_the_top_over_the_footprint(built, job):
    """A tip below the workpiece top during a transit fails the check over the footprint, not beside it."""
    jp, owner = built
    k = first(owner, 3) + 2  # transit 0's approach (below lift is allowed there)
    below = with_extras(jp, torch_height=([k], [-0.002]))
    s = job_summary(below, job, "optimized")
    c = s["transit_clearance"][0]
    assert c["move_clear"] and not c["footprint_clear"] and not c["ok"] and s["torch_clearance_ok"] is False
    assert c["min_height_over_footprint_m"] == -0.002
    assert c["min_height_over_footprint_time_s"] == pytest.approx(jp.plan.t[k])
    ee = jp.plan.ee.copy()
    ee[k, 0] = job.workpiece.x[0] - 0.05  # beside the workpiece
    beside = PhasedPlan(replace(below.plan, ee=ee), jp.phases)
    s = job_summary(beside, job, "optimized")
    assert s["transit_clearance"][0]["footprint_clear"] and s["torch_clearance_ok"] is True
    # the retract leaves from the seam's end, which the planners reach within the seam tolerance (5e-5 m)
    assert job.seams[0].solver.seam_tolerance == 5e-5
    start = first(owner, 1)
    s = job_summary(with_extras(jp, torch_height=([start], [-4e-5])), job, "optimized")
    assert s["transit_clearance"][0]["footprint_tolerance_m"] == 5e-5 and s["torch_clearance_ok"] is True
    s = job_summary(with_extras(jp, torch_height=([start], [-6e-5])), job, "optimized")
    assert s["transit_clearance"][0]["min_height_over_footprint_m"] == -6e-5 and s["torch_clearance_ok"] is False
    # a weld sample below the top is the seam's business, not the transit's
    s = job_summary(with_extras(jp, torch_height=([first(owner, 4) + 3], [-0.002])), job, "optimized")
    assert s["torch_clearance_ok"] is True


def test_torch_height_from_ee_without_its_column(built, job):
    jp, owner = built
    extras = {k: v for k, v in jp.plan.extras.items() if k != "torch_height"}
    ee = jp.plan.ee.copy()
    dip = first(owner, 2) + 4
    ee[dip, 2] = TOP + 0.03
    s = job_summary(PhasedPlan(replace(jp.plan, extras=extras, ee=ee), jp.phases), job, "optimized")
    assert s["transit_clearance"][0]["min_move_height_m"] == pytest.approx(0.03, abs=1e-12)
    assert s["torch_clearance_ok"] is False


# --- comparison markdown ---


def table(markdown: str) -> dict[str, list[str]]:
    """The first table's rows by their first cell."""
    rows = {}
    for line in markdown.splitlines():
        if line.startswith("| ") and not line.startswith("| quantity") and not line.startswith("| start"):
            cells = [c.strip() for c in line.strip("|").split("|")]
            rows.setdefault(cells[0], cells[1:])
    return rows


@pytest.fixture(scope="module")
def two_summaries(job, model, built):
    faster = (("weld", 0, 0.5, 4.5), ("retract", 0, 4.5, 4.9), ("move", 0, 4.9, 6.5), ("approach", 0, 6.5, 7.0),
              ("weld", 1, 7.0, 10.0), ("retract", 1, 10.0, 10.5), ("move", 1, 10.5, 11.5), ("approach", 1, 11.5, 12.0),
              ("weld", 2, 12.0, 14.5))
    jp_b, owner_b = built
    baseline = job_summary(with_extras(jp_b, torch_height=([first(owner_b, 2) + 3], [0.03])), job, "baseline")
    jp_o, _ = build(job, model, faster)
    return baseline, job_summary(jp_o, job, "optimized", info={"solver": {"status": "Solve_Succeeded",
                                                                          "iterations": 42, "time_s": 3.0}})


def test_comparison_markdown_numbers_match_the_summaries(two_summaries):
    b, o = two_summaries
    md = comparison_markdown("three_seams", b, o)
    rows = table(md)
    assert rows["cycle time [s]"] == [f"{b['cycle_time_s']:.2f}", f"{o['cycle_time_s']:.2f}",
                                      _pct(o["cycle_time_s"], b["cycle_time_s"])]
    assert rows["cycle time [s]"][:2] == ["16.00", "14.00"] and rows["cycle time [s]"][2] == "-12.5 %"
    assert rows["welding time [s]"][:2] == ["9.50", "9.50"]
    assert rows["transit time [s]"] == [f"{b['transit_time_s']:.2f}", f"{o['transit_time_s']:.2f}",
                                        _pct(o["transit_time_s"], b["transit_time_s"])]
    for i in range(2):
        r = rows[f"transit {i} (seam {i} → {i + 1}) [s]"]
        assert r == [f"{b['transit_durations_s'][i]:.2f}", f"{o['transit_durations_s'][i]:.2f}",
                     _pct(o["transit_durations_s"][i], b["transit_durations_s"][i])]
    assert rows["transit 1 (seam 1 → 2) [s]"][:2] == ["3.00", "2.00"]
    for key in ("joint", "wheel"):
        r = rows[f"largest {key} peak, of limit"]
        bv, ov = b[f"peak_{key}_torque_normalized"], o[f"peak_{key}_torque_normalized"]
        assert r == [f"{100 * bv:.2f} %", f"{100 * ov:.2f} % ({_pct(ov, bv)})"]
    for i, seam in enumerate(o["seams"]):
        r = rows[f"seam {i} ({seam['name']}) error, max [mm]"]
        assert r[:2] == [f"{1e3 * b['seams'][i]['seam_error_m']['max']:.4f}", f"{1e3 * seam['seam_error_m']['max']:.4f}"]
    r = rows["transit 0 lowest torch in move vs lift [mm]"]
    assert r[0] == "30.00 vs 40.00 (below)" and r[1] == "60.00 vs 40.00"
    assert rows["torch clearance"][:2] == ["**violated**", "ok"]
    assert rows["limit violations"][:2] == [str(len(b["limit_violations"])), str(len(o["limit_violations"]))]
    assert "transit 0's move dips to 30.00 mm" in md and "Solve_Succeeded, 42 iterations" in md


def test_optimized_only_markdown_and_starts(two_summaries):
    _, o = two_summaries
    starts = [{"start": "elbow up", "static_joint_peak": 0.2, "status": "Solve_Succeeded", "objective": 0.1234,
               "peak_joint": o["peak_joint_torque_normalized"], "peak_wheel": 0.05, "iterations": 42, "chosen": True},
              {"start": "elbow down", "static_joint_peak": None, "status": "failed", "objective": None,
               "reason": "out of reach"}]
    o = {**o, "starts": starts}
    md = comparison_markdown("three_seams", {"feasible": False, "reason": "seam 2 out of reach"}, o)
    assert md == optimized_only_markdown("three_seams", {"feasible": False, "reason": "seam 2 out of reach"}, o)
    assert "**Baseline infeasible**: seam 2 out of reach" in md
    rows = table(md)
    assert rows["cycle time [s]"] == ["14.00"]
    worst = max(o["joints"].values(), key=lambda j: j["peak_torque_normalized"])
    assert f"{100 * worst['peak_torque_normalized']:.2f} % |" in md
    assert "## Starts (basins)" in md and "| elbow up | 20.00 % | Solve_Succeeded | 0.12340 |" in md
    assert "| elbow down | — | out of reach |" in md


# --- the plan table with its text column ---


def test_job_plan_csv_round_trip(built, tmp_path):
    jp, _ = built
    path = jp.plan.to_csv(tmp_path / "plan.csv")
    header = path.read_text().splitlines()[0].split(",")
    assert tuple(header[:len(PLAN_COLUMNS)]) == PLAN_COLUMNS and "phase" in header
    assert path.read_text().splitlines()[1].split(",")[header.index("phase")] == "0"
    back = plan_from_csv(path)
    cols, again = jp.plan.columns(), back.columns()
    assert list(cols) == list(again)
    for name, v in cols.items():
        if name == "phase":
            assert again[name].dtype.kind == "U" and np.array_equal(again[name], v)
        else:
            assert np.array_equal(np.asarray(v, float), again[name], equal_nan=True), name
    assert np.isnan(back.extras["seam_error"]).sum() == np.isnan(jp.plan.extras["seam_error"]).sum() > 0
    # the spans come back from the phase and stage columns
    assert PhasedPlan.from_plan(back).phases == jp.phases
    phase, stage = jp.sample_labels()
    assert np.array_equal(phase, jp.plan.extras["phase"]) and np.array_equal(stage, jp.plan.extras["stage"])


def test_plan_without_text_columns_writes_as_before(model, tmp_path):
    t = np.linspace(0, 2, 9)
    q, qd, qdd = motion(t)
    plan = plan_from_motion(model, t, q, qd, qdd, model.mount_offset, {"seam_error": t * 1e-4})
    path = plan.to_csv(tmp_path / "plan.csv")
    cols = plan.columns()
    expected = ",".join(cols) + "\n" + "\n".join(",".join(f"{float(v[k]):.17g}" for v in cols.values())
                                                  for k in range(len(t))) + "\n"
    assert path.read_text() == expected


def test_table_errors_stay_one_line(built, tmp_path):
    jp, owner = built
    path = jp.plan.to_csv(tmp_path / "plan.csv")
    with pytest.raises(ProblemError, match=rf"row {first(owner, 1) + 2}, column 'phase': expected a number, got 'transit'"):
        read_table(path)  # text only where asked for
    lines = path.read_text().splitlines()
    header = lines[0].split(",")
    row = lines[3].split(",")
    row[header.index("x")] = "nan"
    bad = tmp_path / "bad.csv"
    bad.write_text("\n".join([lines[0], lines[1], lines[2], ",".join(row)] + lines[4:]) + "\n")
    with pytest.raises(ProblemError, match=r"row 4, column 'x': NaN or infinite value"):
        plan_from_csv(bad)
    with pytest.raises(ProblemError, match=r"row 4, column 'x': NaN or infinite value"):
        read_trajectory(bad)
    row = lines[3].split(",")
    row[header.index("tau2")] = "abc"
    bad.write_text("\n".join([lines[0], lines[1], lines[2], ",".join(row)] + lines[4:]) + "\n")
    with pytest.raises(ProblemError, match=r"row 4, column 'tau2': expected a number, got 'abc'"):
        plan_from_csv(bad)


def test_read_trajectory_and_torques_of_a_job_plan(built, model, tmp_path):
    jp, _ = built
    path = jp.plan.to_csv(tmp_path / "job_plan.csv")
    m = read_trajectory(path)
    assert np.array_equal(m.t, jp.plan.t) and np.array_equal(m.q, jp.plan.q)
    assert np.array_equal(m.qd, jp.plan.qd) and np.array_equal(m.qdd, jp.plan.qdd)
    out = tmp_path / "torques.csv"
    assert main(["torques", str(path), "-o", str(out)]) == 0
    again = plan_from_csv(out)
    np.testing.assert_allclose(again.tau_arm, jp.plan.tau_arm, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(again.tau_wheel, jp.plan.tau_wheel, rtol=1e-12, atol=1e-12)


# --- plots ---


def is_png(path: Path) -> bool:
    return path.exists() and path.stat().st_size > 1000 and path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_job_plots_are_written_with_nans_present(built, job, tmp_path):
    jp, owner = built
    assert np.isnan(jp.plan.extras["seam_error"]).any()
    # a finite value in a transit must not matter either
    jp = with_extras(jp, seam_error=([first(owner, 2)], [0.5]))
    paths = plan_plots(jp, job, tmp_path, "optimized")
    assert [p.name for p in paths] == ["timeline.png", "top_view.png", "joint_angles.png", "joint_torques.png",
                                       "wheels.png", "normal_loads.png", "seam_error.png"]
    assert all(is_png(p) for p in paths)


def test_timeline_of_two_planners_and_top_view(built, job, model, tmp_path):
    jp, _ = built
    shorter = (("weld", 0, 0.5, 4.5), ("retract", 0, 4.5, 4.9), ("move", 0, 4.9, 6.5), ("approach", 0, 6.5, 7.0),
               ("weld", 1, 7.0, 10.0), ("retract", 1, 10.0, 10.5), ("move", 1, 10.5, 11.5),
               ("approach", 1, 11.5, 12.0), ("weld", 2, 12.0, 14.5))
    other, _ = build(job, model, shorter)
    assert is_png(plot_timeline({"baseline": jp, "optimized": other}, tmp_path / "timeline.png", "two planners",
                                limits=job.limits))
    assert is_png(plot_timeline({"baseline": jp}, tmp_path / "default_limits.png"))
    assert is_png(plot_top_view(other, job, tmp_path / "top.png"))


def test_samples_put_a_boundary_sample_in_the_later_phase(built):
    jp, owner = built
    for k, (stage, index, _, _) in enumerate(SPANS):
        assert np.array_equal(jp.samples(stage, index), owner == k)
    assert np.array_equal(jp.samples("transit"), owner % 4 != 0)
    assert np.array_equal(jp.samples("transit", 1), (owner >= 5) & (owner <= 7))
    assert jp.seam_count == 3 and jp.transit_count == 2

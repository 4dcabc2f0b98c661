"""The multi-phase job optimizer: free phase durations against a closed-form minimum time, and jobs
planned end to end (fine-grid clearance, seam error, limits)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from omniwmr_opt.dynamics import evaluate_coupled
from omniwmr_opt.planners.nlp import LIMIT_MARGIN, build_nlp
from omniwmr_opt.planners.phases import Phase
from omniwmr_opt.planners.solving import solve_nlp
from omniwmr_opt.problem import problem_from_dict
from omniwmr_opt.problem.job import Job, TransitLimits, TransitSpec

ROOT = Path(__file__).resolve().parents[1]
POSTURE = np.array([0.0, 0.5, -1.2, -0.8, 0.0])  # rad: a comfortable elbow-up posture
FAR = np.array([-2.0, 0.0, 0.0])  # platform pose (m, m, rad) well clear of the workpiece


def _base_inertia(model) -> float:
    """M11 (kg·m²): the base joint's torque per rad/s² of its own acceleration, the platform held."""
    q = np.concatenate([FAR, POSTURE])[None]
    zero = np.zeros_like(q)
    unit = zero.copy()
    unit[0, 3] = 1.0
    tau0 = evaluate_coupled(model, q, zero, zero, np.array([0.125, 0.0]))["tau_arm"][0, 0]
    assert abs(tau0) < 1e-9  # the base axis is vertical: gravity puts no torque on it
    return float(evaluate_coupled(model, q, zero, unit, np.array([0.125, 0.0]))["tau_arm"][0, 0])


def _single_joint_job(torque_q1: float) -> Job:
    data = yaml.safe_load((ROOT / "problems" / "case1_straight_440.yaml").read_text())
    data["limits"] = {**data.get("limits", {}), "joint_torque": [torque_q1, 50.0, 50.0, 50.0, 50.0],
                      "wheel_torque": 100.0}
    data.pop("platform", None)
    problem = problem_from_dict(data)
    fast = np.full(5, 100.0)  # rad/s, rad/s², rad/s³: no kinematic limit binds, only the torque
    limits = TransitLimits(fast, fast, fast, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 1000.0)
    transit = TransitSpec(lift_height=0.05, retract_distance=0.1, min_duration=0.1, max_duration=20.0, nodes=20,
                          limits=limits)
    return Job("single_joint", "", None, (problem,), transit, None)


@pytest.mark.parametrize("swing", [0.6, 1.2])
def test_free_duration_matches_bang_bang_minimum_time(swing):
    """One free-duration phase in which only the base joint turns by ``swing`` rad from rest to rest
    under |τ1| <= τ_max, everything else held: with only the time weighted, the optimum is bang-bang,
    T* = 2 sqrt(swing · M11 / τ_max) (M11 constant: it does not depend on q1). The collocation's
    continuous q̈ needs one interval to switch and the limit holds 0.5 % inside, so T* <= T <= 1.02 T*."""
    scratch = _single_joint_job(1.0)
    m11 = _base_inertia(scratch.model)
    t_star_target = 2.5  # s: choose τ_max so that the answer is of this order
    tau_max = 4 * swing * m11 / t_star_target**2
    job = _single_joint_job(tau_max)
    t_ref = 5.0
    # 21 intervals: the switch falls on an interval's midpoint, where the quadratic q̈ through (+, 0, -)
    # is a straight line (on a node, the quadratics beside it would overshoot the limit by 12 %)
    n_pts = 43
    nodes = np.linspace(0.0, 1.0, 22)
    phase = Phase("move", 0, job.seams[0], nodes, np.arange(n_pts), duration_var=0, free=True)
    tau = np.linspace(0.0, 1.0, n_pts)
    q = np.tile(np.concatenate([FAR, POSTURE])[:, None], (1, n_pts))
    q[3] = swing * (3 * tau**2 - 2 * tau**3)  # a smooth start, far from the optimum's shape
    nlp = build_nlp(job, phases=[phase], cache=False)
    lbx, ubx = nlp.mount_bounds(transit_scales=[t_ref])

    def pin(name, rows, cols, value):
        s, shape = nlp.layout[name]
        lo, hi = lbx[s].reshape(shape, order="F"), ubx[s].reshape(shape, order="F")
        lo[np.ix_(rows, cols)] = hi[np.ix_(rows, cols)] = value
        lbx[s], ubx[s] = lo.ravel(order="F"), hi.ravel(order="F")

    held = [0, 1, 2, 4, 5, 6, 7]
    every = np.arange(n_pts)
    pin("q", held, every, q[held][:, :1])
    pin("v", held, every, 0.0)
    pin("a", held, every, 0.0)
    pin("q", [3], [0], 0.0)
    pin("q", [3], [n_pts - 1], swing)
    pin("v", [3], [0, n_pts - 1], 0.0)  # from rest to rest; the acceleration may jump at both ends (bang-bang)
    v = swing * (6 * tau - 6 * tau**2)  # normalized time: d/dτ
    a = swing * (6 - 12 * tau)
    # physical rates of the phase at r = 1 (duration T_ref)
    x0 = nlp.pack({"q": q, "v": np.vstack([np.zeros((3, n_pts)), v, np.zeros((4, n_pts))]) / t_ref,
                   "a": np.vstack([np.zeros((3, n_pts)), a, np.zeros((4, n_pts))]) / t_ref**2, "r": [1.0],
                   "mount": [0.125, 0.0], "p_joint": np.ones(5) * 0.5, "p_wheel": np.ones(4) * 0.5, "P": [0.5, 0.5]},
                  [t_ref])
    sol = solve_nlp(nlp, x0, bounds=(lbx, ubx), progress=False, weights=(0.0, 0.0), time_weight=1.0,
                    transit_scales=[t_ref])
    assert sol.success, sol.status
    duration = sol.job_plan.cycle_time
    t_star = 2 * np.sqrt(swing * m11 / tau_max)
    t_star_held = 2 * np.sqrt(swing * m11 / (tau_max * (1 - LIMIT_MARGIN)))
    assert t_star * (1 - 1e-3) <= duration <= 1.02 * t_star_held, (duration, t_star)
    plan = sol.job_plan.plan
    # on the fine grid: the turn is complete, the torque within its limit, the others at rest
    assert plan.q[-1, 3] == pytest.approx(swing, abs=1e-6)
    assert np.abs(plan.tau_arm[:, 0]).max() <= tau_max * (1 + 1e-6)
    assert np.abs(plan.qd[:, [0, 1, 2, 4, 5, 6, 7]]).max() < 1e-9


SHORT_STIFFENER = """
name: short_stiffener
workpiece: {height: 0.32, x: [0.40, 0.55], y: [-0.15, 0.15]}
seams:
  - seam: {type: line, start: [0.47, -0.05], end: [0.47, 0.05]}
    torch: {work_angle_deg: 45}
    timing: {travel_speed: 0.01, max_acceleration: 0.02, max_jerk: 0.2}
  - seam: {type: line, start: [0.48, 0.05], end: [0.48, -0.05]}
    torch: {work_angle_deg: 45}
    timing: {travel_speed: 0.01, max_acceleration: 0.02, max_jerk: 0.2}
transit: {lift_height: 0.07, retract_distance: 0.1, max_duration: 30.0, nodes: 20}
limits: {keepout_clearance: 0.02}
solver: {nodes: 12, weights: {time: 0.01}}
output: {plots: false}
"""


@pytest.fixture(scope="module")
def short_job_results(tmp_path_factory):
    from omniwmr_opt.problem import load_job
    from omniwmr_opt.solve import plan_problem

    path = tmp_path_factory.mktemp("job") / "short_stiffener.yaml"
    path.write_text(SHORT_STIFFENER)
    job = load_job(path)
    return job, plan_problem(job, "both", progress=False)


def test_job_plan_holds_every_requirement_on_the_fine_grid(short_job_results):
    """Both fillets of a short stiffener, the platform driving round the plate's end between them: on
    the verification grid every seam within 0.1 mm, the torch at least the lift height above the plate
    all through the move, never below the plate's top over it, no limit violated, the motion continuous
    across the phase boundaries, and the transit shorter than the baseline's ruckig moves."""
    job, results = short_job_results
    base, opt = results["baseline"].summary, results["optimized"].summary
    assert opt["solver"]["success"]
    for seam in opt["seams"]:
        assert seam["seam_error_m"]["max"] <= 1e-4
    jp = results["optimized"].job_plan
    plan = jp.plan
    move = jp.samples("move")
    assert plan.extras["torch_height"][move].min() >= job.transit.lift_height - 1e-6
    transit = jp.samples("transit")
    assert plan.ee[transit, 2].min() >= job.workpiece.height - 1e-4  # at most the seam tolerance below, at the ends
    assert opt["torch_clearance_ok"] and not opt["limit_violations"]
    # the platform went round: it ends the transit on the other side of the plate
    x = plan.q[:, 0]
    assert x[jp.samples("weld", 0)].max() < job.workpiece.x[0] and x[jp.samples("weld", 1)].min() > job.workpiece.x[1]
    # continuity: no jump between consecutive fine-grid samples beyond what the speed limits allow
    dt = np.diff(plan.t)
    assert np.all(dt > 0)
    speed_cap = np.concatenate([[0.25, 0.25, 0.6], job.limits.joint_speed * 1.01])
    assert np.all(np.abs(np.diff(plan.q, axis=0)) <= speed_cap * dt[:, None] + 1e-9)
    assert opt["transit_time_s"] < base["transit_time_s"]
    assert opt["peak_joint_torque_normalized"] <= base["peak_joint_torque_normalized"] + 1e-3


def test_job_summary_lists_the_objective_parts_and_checks_the_baseline(short_job_results):
    """The job's optimized summary: the NLP objective's terms (torque peaks, cycle time, the welds' and the
    transits' smoothness, roll) add up to the solver's objective; the cycle-time term is w_T times the
    transits' durations; the torque objective on the fine grid sits beside the baseline's."""
    job, results = short_job_results
    opt = results["optimized"].summary
    terms = opt["objective_terms"]
    assert {"joint torque peaks", "wheel torque peaks", "cycle time", "smoothness", "transit smoothness"} <= set(terms)
    assert sum(terms.values()) == pytest.approx(opt["solver"]["objective"], rel=1e-9)
    assert terms["cycle time"] == pytest.approx(job.solver.weights.time * opt["transit_time_s"], rel=1e-6)
    check = opt["baseline_check"]
    assert check["optimized_torque_objective"] == pytest.approx(opt["torque_objective"], rel=1e-12)
    assert check["holds"] == (opt["torque_objective"] <= check["baseline_torque_objective"])



def test_the_move_keeps_the_lift_height_where_it_binds(tmp_path):
    """A transit whose lift bound binds: the short stiffener with the time weighed ten times heavier, so a
    quicker move would take the torch lower over the plate (to about 40 mm with the move's lift bound
    dropped; here 70 mm). On the verification grid, ten samples per interval and so between the
    collocation points too, the torch tip stays at least the lift height above the plate's top all
    through the move, and comes within the bound's margin of it (the bound is active, not slack)."""
    from omniwmr_opt.planners.multistart import optimize_from, seams_first_start
    from omniwmr_opt.planners.phases import LIFT_MARGIN
    from omniwmr_opt.planners.solving import FINE_FACTOR
    from omniwmr_opt.problem import load_job

    data = yaml.safe_load(SHORT_STIFFENER)
    data["solver"]["weights"]["time"] = 0.1
    path = tmp_path / "short_stiffener_hurried.yaml"
    path.write_text(yaml.safe_dump(data))
    job = load_job(path)
    start, _ = seams_first_start(job, progress=False)
    sol = optimize_from(job, start, progress=False, on_seam=True)
    assert sol.success
    jp = sol.job_plan
    move = jp.samples("move")
    intervals = sum(len(ph.nodes) - 1 for ph in sol.nlp.phases if ph.stage == "move")
    assert move.sum() >= FINE_FACTOR * intervals  # the fine grid, not the collocation points
    height = jp.plan.ee[move, 2] - job.workpiece.height
    np.testing.assert_allclose(jp.plan.extras["torch_height"][move], height, atol=1e-12)
    lift = job.transit.lift_height
    assert height.min() >= lift - 1e-6
    assert height.min() <= lift + LIFT_MARGIN

def test_job_plan_table_round_trip(short_job_results, tmp_path):
    """The job plan's table (with its text ``phase`` column) reads back to the same phases and numbers."""
    from omniwmr_opt.plan import PhasedPlan, plan_from_csv

    jp = short_job_results[1]["optimized"].job_plan
    back = plan_from_csv(jp.plan.to_csv(tmp_path / "plan.csv"))
    assert np.array_equal(back.q, jp.plan.q) and list(back.extras["phase"]) == list(jp.plan.extras["phase"])
    spans = PhasedPlan.from_plan(back).phases
    assert [(s.stage, s.index) for s in spans] == [(s.stage, s.index) for s in jp.phases]


def test_job_export_resamples_every_phase(short_job_results):
    """``--export-rate`` on a job: a uniform grid over the whole cycle, every phase present in order, and
    each sample the verified plan's motion at that time (both interpolate the same phase polynomials)."""
    from omniwmr_opt.planners.solving import resample

    sol = short_job_results[1]["optimized"].solution
    export = resample(sol, 5.0)
    t = export.plan.t
    assert np.allclose(np.diff(t), 0.2) and t[0] == 0.0 and t[-1] == pytest.approx(sol.job_plan.cycle_time, abs=0.2)
    stages = [s.stage for s in export.phases]
    assert stages == [s.stage for s in sol.job_plan.phases]
    fine = sol.job_plan.plan
    # against the fine plan interpolated linearly: off by at most |q̈| h²/8 (h <= 0.15 s, |q̈| < 0.6)
    for j in range(8):
        assert np.allclose(np.interp(t, fine.t, fine.q[:, j]), export.plan.q[:, j], atol=2e-3)
    assert np.allclose(export.plan.q[0], fine.q[0], atol=1e-12)


def test_torques_command_reads_a_job_plan(short_job_results, tmp_path):
    """``torques`` on a job's plan table (text ``phase`` column) with the job file: the same torques."""
    from omniwmr_opt.cli import main
    from omniwmr_opt.plan import plan_from_csv

    job, results = short_job_results
    plan = results["optimized"].job_plan.plan
    table = plan.to_csv(tmp_path / "plan.csv")
    out = tmp_path / "torques.csv"
    assert main(["torques", "--problem", str(job.source), str(table), "-o", str(out)]) == 0
    again = plan_from_csv(out)
    assert np.allclose(again.tau_arm, plan.tau_arm, atol=1e-9) and np.allclose(again.tau_wheel, plan.tau_wheel, atol=1e-9)


def test_job_scene_draws_every_seam_and_what_is_welded(short_job_results):
    """The 3-D scene of a job: every seam drawn with a gap between seams, the welded arclength rising
    with each weld's own time law and holding at the seam's end through the transit."""
    from omniwmr_opt.report.scene import SEAM_GAP, plan_scene, welded_cut, welded_part

    job, results = short_job_results
    jp = results["optimized"].job_plan
    scene = plan_scene(jp.plan, job.model, job)
    assert (~np.isfinite(scene.seam).all(axis=1)).sum() == len(job.seams) - 1
    assert np.all(np.isfinite(scene.bounds()))
    assert np.all(np.diff(scene.welded_s) >= -1e-12)
    lengths = [p.seam.length for p in job.seams]
    assert scene.welded_s[-1] == pytest.approx(sum(lengths) + SEAM_GAP, abs=1e-9)
    cut = welded_cut(scene)
    k = int(np.flatnonzero(jp.samples("move"))[len(np.flatnonzero(jp.samples("move"))) // 2])
    assert scene.welded_s[k] == pytest.approx(lengths[0], abs=1e-9)
    assert np.allclose(welded_part(cut, k)[-1], job.seams[0].seam.point(lengths[0]), atol=1e-9)


@pytest.mark.parametrize("change, message", [
    (lambda d: d["seams"][1]["torch"].update(elbow="down"), "same torch.elbow"),
    (lambda d: d["solver"].update(transcription="trapezoidal"), "Hermite–Simpson only"),
])
def test_job_settings_the_transits_cannot_serve_are_refused(tmp_path, change, message):
    """A transit cannot swing the elbow through its straight posture, and the free durations are
    Hermite–Simpson's: both refused when the file is read, in one line."""
    from omniwmr_opt.errors import ProblemError
    from omniwmr_opt.problem import load_job

    data = yaml.safe_load(SHORT_STIFFENER)
    change(data)
    path = tmp_path / "job.yaml"
    path.write_text(yaml.safe_dump(data, allow_unicode=True))
    with pytest.raises(ProblemError, match=message):
        load_job(path)


def test_job_built_in_code_with_another_transcription_is_refused():
    """A job of two seams assembled in code, not read from a file, with trapezoidal seams: the NLP refuses
    it with the loader's message instead of transcribing its transits' free durations wrongly."""
    import dataclasses

    from omniwmr_opt.errors import ProblemError

    job = _single_joint_job(10.0)
    seam = job.seams[0]
    seam = dataclasses.replace(seam, solver=seam.solver.model_copy(update={"transcription": "trapezoidal"}))
    job = dataclasses.replace(job, seams=(seam, seam))
    with pytest.raises(ProblemError, match="Hermite–Simpson only"):
        build_nlp(job, cache=False)


def test_job_viewer_page_holds_every_seam(short_job_results):
    """The interactive viewer of a job: its page data is strict JSON (the NaN gaps between seams become
    nulls) and draws both seams."""
    import json
    import re

    from omniwmr_opt.report.viewer import viewer_html, viewer_scene

    job, results = short_job_results
    scene = viewer_scene(results["optimized"].job_plan.plan, job.model, job)
    page = viewer_html({"optimized": scene}, job.name)
    data = json.loads(re.search(r'<script type="application/json" id="viewer-data">(.*?)</script>', page, re.S)
                      .group(1).replace("<\\/", "</"))
    assert data["title"] == job.name
    assert (~np.isfinite(scene.seam).all(axis=1)).sum() == 1


def test_job_results_folder(short_job_results, tmp_path):
    """What ``solve`` writes for a job: each planner's plan table and summary, the comparison with the
    cycle times, and the optimized plan exported at a controller rate."""
    import json

    from omniwmr_opt.solve import write_results

    job, results = short_job_results
    root = write_results(results, job, tmp_path / "out", export_rate=5.0)
    for name in ("baseline", "optimized"):
        summary = json.loads((root / name / "summary.json").read_text())
        assert summary["cycle_time_s"] == pytest.approx(results[name].summary["cycle_time_s"])
        assert {"phase", "stage", "torch_height"} <= set((root / name / "plan.csv").read_text().splitlines()[0].split(","))
    assert "transit time" in (root / "comparison.md").read_text()
    export = (root / "optimized" / "trajectory_5hz.csv").read_text().splitlines()
    assert len(export) - 1 == int(results["optimized"].job_plan.cycle_time * 5.0) + 1


def test_mount_study_of_a_job_continues_each_point_from_the_last(tmp_path):
    """A mount study runs on a job file: its first point begins from the seams optimized alone at that mount,
    the next warm from it (the job's NLP, built once, takes the start's sides and transit durations as
    parameters), every point solved with the mount where the grid puts it, and each point's row the job's
    own summary numbers (its peaks over the whole cycle): the warm point's peak equals a cold solve's
    there within 1 %."""
    from omniwmr_opt.planners.multistart import optimize_from, seams_first_start
    from omniwmr_opt.problem import load_job
    from omniwmr_opt.studies.design import mount_study, run_study

    path = tmp_path / "short_stiffener.yaml"
    path.write_text(SHORT_STIFFENER)
    study = mount_study(path, x=(0.10, 0.14, 2), out=tmp_path / "study")
    assert study.starts == "single"  # no basin propagation on a job
    rows = [r for r in run_study(study, workers=1, progress=False).rows if r["label"] == "grid"]
    assert [r["success"] for r in rows] == [True, True]
    assert [r["start"] for r in rows] == ["cold from seams first", "warm from the previous point"]
    assert [r["mount_x"] for r in rows] == pytest.approx([0.10, 0.14], abs=1e-12)
    assert (tmp_path / "study" / "points.csv").exists() and (tmp_path / "study" / "README.md").exists()
    job = load_job(path).with_mount((0.14, 0.0), free=False)
    start, _ = seams_first_start(job, progress=False)
    cold = optimize_from(job, start, progress=False, on_seam=True)
    peak = np.max(np.abs(cold.plan.tau_arm) / job.limits.joint_torque)
    assert rows[1]["peak_joint_norm"] == pytest.approx(peak, rel=1e-2)

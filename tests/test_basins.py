"""Basins: automatic placement, the multi-start, basin propagation and the physical invariances a
design study must satisfy."""

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from omniwmr_opt.cli import attach_range_values, build_parser, main
from omniwmr_opt.paths.keepout import workpiece_edges
from omniwmr_opt.planners.basins import candidate_starts, solve_starts
from omniwmr_opt.planners.optimizer import build_nlp, optimize
from omniwmr_opt.planners.placement import STANDOFF_STEP, place_platform, placement_clearance, static_postures
from omniwmr_opt.problem import load_problem, problem_from_dict
from omniwmr_opt.studies.design import mirrored_pairs, mount_study, run_study

from .conftest import problem_data

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "problems"


def test_placement_along_a_straight_edge_is_the_best_constant_standoff():
    """A straight seam parallel to the workpiece's x- edge looks the same from every knot, so the DP's
    standoff must be constant and equal to the brute-force minimum of the static cost over standoffs
    (a wrong backtrack or cost lookup gives another); the footprint keeps its clearance."""
    problem = load_problem(PROBLEMS / "long_seam_auto_platform.yaml")
    edge = next(e for e in workpiece_edges(problem.workpiece) if e.name == "x-")
    placed = place_platform(problem, edge, "front", problem.mount_offset)
    assert placed.feasible and placed.motion.yaw == pytest.approx(0.0)  # some tilt would be worse here
    pose, _, _ = placed.motion.pose(np.linspace(0, problem.duration, 50))
    assert np.ptp(pose[:, 0]) < 1e-9  # constant standoff
    assert np.ptp(pose[:, 1]) == pytest.approx(1.0, abs=1e-6)  # drives the seam's whole length
    # brute force over the same standoff levels: the platform at x in front of the seam's middle point,
    # vertical torch, the front corners clear of the x- edge by the keep-out (plus the placement's margin)
    tip = np.array([[0.45, 0.0, problem.workpiece.height]])
    xs = pose[0, 0] + STANDOFF_STEP * np.arange(-10, 11)
    front = problem.model.platform.footprint[0] / 2
    xs = xs[xs + front <= -edge.offset - problem.limits.keepout_clearance - 0.01 + 1e-9]
    poses = np.column_stack([xs, np.zeros_like(xs), np.zeros_like(xs)])
    _, cost = static_postures(problem, poses, problem.mount_offset, np.repeat(tip, len(xs), 0),
                              np.full(len(xs), -np.pi / 2))
    assert np.isfinite(cost).sum() >= 3  # the optimum is not at the edge of what the arm reaches
    assert placed.static_peak == pytest.approx(cost.min(), rel=1e-9)
    assert placement_clearance(problem, placed.motion) >= problem.limits.keepout_clearance + 0.01 - 1e-6


def test_problem_without_platform_path_solves_on_the_seam(tmp_path):
    """No platform path, a 1 m seam no single pose reaches: the baseline runs on the automatic placement
    and says so, the optimizer welds within 0.1 mm of the seam with no limit violated, and every start
    is reported, the chosen one the lowest objective."""
    out = tmp_path / "out"
    assert main(["solve", str(PROBLEMS / "long_seam_auto_platform.yaml"), "--out", str(out), "--quiet"]) == 0
    base = json.loads((out / "baseline" / "summary.json").read_text())
    opt = json.loads((out / "optimized" / "summary.json").read_text())
    assert base["platform_path"].startswith("automatic: beyond the workpiece's x- side")
    assert opt["seam_error_m"]["max"] <= 1e-4
    assert opt["limit_violations"] == [] and base["limit_violations"] == []
    plan = np.loadtxt(out / "optimized" / "plan.csv", delimiter=",", skiprows=1, usecols=(1, 2))
    assert np.ptp(plan[:, 1]) > 0.6  # the platform drives along the plate
    solved = [s for s in opt["starts"] if s.get("objective") is not None]
    assert len(solved) >= 2
    chosen = [s for s in opt["starts"] if s.get("chosen")]
    assert len(chosen) == 1 and chosen[0]["objective"] == min(s["objective"] for s in solved)
    assert all(s.get("reason") for s in opt["starts"] if s.get("objective") is None)
    assert "## Starts (basins)" in (out / "comparison.md").read_text()


def test_unreachable_given_path_marks_the_baseline_and_the_optimizer_plans(tmp_path, capsys):
    """The given platform stands 0.3 m too far back: the paper's method cannot weld from there, the
    optimizer (which moves the platform) can; solve exits 0 and comparison.md says why the baseline fails."""
    data = problem_data("case2_zigzag_offset", {"platform": {"motion": "stationary", "path": [[-0.45, 0.0]]},
                                              "solver.starts": ["given", "front"], "solver.nodes": 30})
    path = tmp_path / "p.yaml"
    path.write_text(yaml.safe_dump(data))
    out = tmp_path / "out"
    assert main(["solve", str(path), "--out", str(out), "--quiet"]) == 0
    text = (out / "comparison.md").read_text()
    assert "**Baseline infeasible**" in text and "out of reach" in text
    assert not (out / "baseline" / "plan.csv").exists()
    opt = json.loads((out / "optimized" / "summary.json").read_text())
    assert opt["seam_error_m"]["max"] <= 1e-4 and opt["limit_violations"] == []
    given = next(s for s in opt["starts"] if s["start"] == "given")
    assert given["status"] == "skipped" and "out of reach" in given["reason"]
    assert "cannot reach this seam from the given path" in _check(path, capsys)


def _check(path, capsys) -> str:
    capsys.readouterr()
    assert main(["check", str(path)]) == 0
    return capsys.readouterr().out


def test_seam_above_the_arm_exits_2_naming_the_closest_miss(tmp_path, capsys):
    data = problem_data("long_seam_auto_platform", {"workpiece.height": 1.2})
    path = tmp_path / "p.yaml"
    path.write_text(yaml.safe_dump(data))
    out = tmp_path / "out"
    for cmd in (["solve", str(path), "--out", str(out), "--quiet"], ["check", str(path)]):
        capsys.readouterr()
        assert main(cmd) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "no platform placement reaches the seam; closest:" in err[0]
    assert not out.exists()


def test_range_options_take_values_with_a_minus_sign():
    argv = attach_range_values(["study", "mount", "p.yaml", "--x", "-0.2:0.2:5", "--y", "-0.1:0.1:3"])
    args = build_parser().parse_args(argv)
    assert (args.x, args.y) == ("-0.2:0.2:5", "-0.1:0.1:3")


@pytest.fixture(scope="module")
def symmetric_study(tmp_path_factory):
    """Case 2 on a coarse grid with the base joint's stops widened to ±200°, so that turning the platform
    by 180° is an exact symmetry of the whole problem (the real ±155° stops are not symmetric about a
    turned platform)."""
    limits = [[-200, 200], [-35, 130], [-130, 130], [-130, 130], [-570, 570]]
    data = problem_data("case2_zigzag_offset", {"limits.joint_position_deg": limits, "solver.nodes": 24})
    tmp = tmp_path_factory.mktemp("symmetric")
    path = tmp / "case2_symmetric.yaml"
    path.write_text(yaml.safe_dump(data))
    study = mount_study(path, x=(-0.22, 0.22, 2), y=(-0.12, 0.12, 3), out=tmp / "study")
    return run_study(study, workers=2, progress=False)


def test_mirrored_mounts_give_the_same_joint_peak(symmetric_study):
    """(x, y) and (−x, −y) are one robot turned round: within 1 % for every mirrored pair, including
    (±0.22, 0), which the single-basin chains got 60 % apart."""
    pairs = mirrored_pairs(symmetric_study, np.deg2rad([-200.0, 200.0]))
    assert len(pairs) >= 3
    assert any(p["mount"] == pytest.approx((0.22, 0.0)) for p in pairs)
    for p in pairs:
        assert p["difference"] <= 0.01, p


def test_mirrored_mounts_with_the_real_stops_are_explained(tmp_path):
    """With the real ±155° base-joint stops the rear-facing mirror of a front-mounted plan is not feasible:
    each pair agrees within 1 % or the worse point is no worse than a solve from the better plan turned
    round. The front/rear pair (±0.22, 0) differs by the stop alone, not by a basin the study missed
    (single-basin chains reported 0.19 there, 60 % above the front's 0.114)."""
    path = tmp_path / "case2.yaml"
    path.write_text(yaml.safe_dump(problem_data("case2_zigzag_offset", {"solver.nodes": 24})))
    table = run_study(mount_study(path, x=(-0.22, 0.22, 5), out=tmp_path / "study"), workers=2, progress=False)
    pairs = mirrored_pairs(table, np.deg2rad([-155.0, 155.0]))
    assert len(pairs) == 2 and all(p["verdict"] != "DISAGREE" for p in pairs), pairs
    outer = next(p for p in pairs if p["mount"] == pytest.approx((0.22, 0.0)))
    assert outer["difference"] <= 0.08, outer  # 0.119 against 0.114 at 60 nodes
    assert "DISAGREE" not in (tmp_path / "study" / "README.md").read_text()


def test_free_mount_codesign_is_as_good_as_the_grid_and_every_heading(tmp_path):
    """The co-design answer beats (within 0.5 %) the best point of a whole-deck grid and every start
    (side and heading) at the two competing mounts: the arm at the front, and at the side."""
    path = tmp_path / "free.yaml"
    path.write_text(yaml.safe_dump(problem_data("case2_zigzag_free_mount", {"solver.nodes": 24})))
    problem = load_problem(path)
    nlp = build_nlp(problem)
    free = optimize(problem, None, nlp=nlp, progress=False)
    grid = run_study(mount_study(path, x=(-0.22, 0.22, 3), y=(-0.15, 0.15, 3), out=tmp_path / "grid"),
                     workers=2, progress=False)
    best_grid = min(r["objective"] for r in grid.select("optimized", success_only=True) if r["label"] == "grid")
    assert free.objective <= best_grid * 1.005
    for mount in ((0.22, 0.0), (0.0, 0.15)):
        fixed = problem.with_mount(mount, free=False)
        starts = candidate_starts(fixed, None, selection=["front", "left", "right", "rear"])
        _, reports = solve_starts(nlp, starts, mount_offset=np.array(mount), progress=False)
        for r in reports:
            if r.get("success"):
                assert free.objective <= r["objective"] * 1.005, (mount, r)


def test_starts_setting_is_validated():
    data = problem_data("case2_zigzag_offset", {"solver.starts": ["given", "sideways"]})
    with pytest.raises(Exception) as err:
        problem_from_dict(data, "p.yaml")
    assert "solver.starts" in str(err.value)


def test_every_placement_is_in_the_basin_it_is_named_after():
    """The side and heading a plan begins in (``basin_of``, read off its first footprint and yaw) is the one
    each automatic placement was made for, on both sides of case 1a and every heading (a sign slip in the
    heading, a wrong edge normal or the last footprint in place of the first names another basin)."""
    from omniwmr_opt.planners.starts import basin_of, start_plan

    problem = load_problem(PROBLEMS / "case1_straight_440.yaml")
    fixed = problem_from_dict(problem_data("case1_straight_440", {}))
    starts = [s for s in candidate_starts(fixed, None, selection=["front", "left", "right", "rear"])
              if s.placement is not None and s.placement.feasible]
    assert {s.name for s in starts} >= {"x- front", "x- left", "x- right", "x+ front"}
    for st in starts:
        assert basin_of(problem, start_plan(fixed, st)) == st.name


def test_the_given_paths_basin_is_solved_once_and_from_both_starts_ipopt_ends_alike():
    """With the mount fixed, the multi-start sets aside the placement in the basin the given path starts
    in: from it and from the given path IPOPT reaches the same optimum (case 2 as shipped, 60 intervals:
    objectives within 1e-5, IPOPT's tolerance on this flat optimum), which is why one solve serves both.
    With the mount free both are solved."""
    from omniwmr_opt.planners.baseline import baseline_plan
    from omniwmr_opt.planners.multistart import solve_start
    from omniwmr_opt.planners.starts import one_start_per_basin

    problem = load_problem(PROBLEMS / "case2_zigzag_offset.yaml")
    assert problem.solver.nodes == 60
    given = baseline_plan(problem)
    screened = candidate_starts(problem, given)
    starts = one_start_per_basin(problem, screened)
    twin = next(s for s in screened if s.name == "x- front")
    assert twin.feasible and "given platform path starts in this basin" in next(
        s for s in starts if s.name == "x- front").reason
    assert [s.name for s in screened if s.feasible and s.name != "x- front"] == [s.name for s in starts if s.feasible]
    nlp = build_nlp(problem)
    solved = {st.name: solve_start(nlp, st, None, False)[0] for st in (next(s for s in starts if s.name == "given"), twin)}
    assert all(s.success for s in solved.values())
    assert solved["x- front"].objective == pytest.approx(solved["given"].objective, rel=1e-5)
    free = load_problem(PROBLEMS / "case2_zigzag_free_mount.yaml")
    assert all(s.feasible for s in one_start_per_basin(free, candidate_starts(free, baseline_plan(free)))
               if s.name in ("given", "x- front"))


def test_when_the_given_paths_solve_fails_its_basins_placement_is_solved_after_all(monkeypatch):
    """The placement set aside for the given path's basin is solved when the given path's solve does not
    converge, and chosen if it is the best (here: the given path's solve made to fail)."""
    from dataclasses import replace as replaced

    from omniwmr_opt.planners import multistart
    from omniwmr_opt.planners.baseline import baseline_plan

    problem = problem_from_dict(problem_data("case2_zigzag_offset", {"solver.nodes": 16}))
    real = multistart.solve_start

    def failing_given(nlp, st, *args, **kw):
        sol, row = real(nlp, st, *args, **kw)
        if st.name == "given":
            sol, row = replaced(sol, success=False, status="Maximum_Iterations_Exceeded"), {**row, "success": False}
        return sol, row

    monkeypatch.setattr(multistart, "solve_start", failing_given)
    sol = multistart.multistart(problem, build_nlp(problem), baseline_plan(problem), progress=False)
    rows = {r["start"]: r for r in sol.starts}
    assert rows["x- front"]["objective"] is not None and "solved after all" in rows["x- front"]["reason"]
    chosen = [name for name, r in rows.items() if r.get("chosen")]
    assert chosen == ["x- front"] and sol.success

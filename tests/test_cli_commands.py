"""The commands end to end, through ``omniwmr_opt.cli.main``: what each writes agrees with what it prints
and with the other files it writes (issue 13, item 2).

Kept cheap (the whole file is meant to take well under a minute on 2 cores): the optimizer runs on
``tests/data/gravity_posture.yaml`` (12 intervals; one solve is about 0.3 s) and on case 1a cut to 20
intervals, one ``solve --planner both`` is shared by the comparison and export checks, solves write no
per-planner plots (``output.plots: false`` in a copy of the problem), and every NLP is built into a cache
folder of this module.
"""

import contextlib
import csv
import inspect
import io
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

from omniwmr_opt.cli import main
from omniwmr_opt.plan import WHEELS
from omniwmr_opt.problem import load_problem
from omniwmr_opt.report.summary import JOINTS
from omniwmr_opt.studies import paper
from omniwmr_opt.studies.design import basin_family

from .conftest import PROBLEMS, problem_data

ROOT = Path(__file__).resolve().parents[1]
PROBLEM = ROOT / "tests" / "data" / "gravity_posture.yaml"
TIMING = {"solve_time_s"}  # the only wall-clock column of points.csv
EXPORT_RATE = 5.0  # Hz; the problem's 20 s are a whole number of samples
ARM_COLUMNS = [f"tau{j}" for j in range(1, 6)]
WHEEL_COLUMNS = [f"tau_w{w}" for w in range(1, 5)]


@pytest.fixture(scope="module", autouse=True)
def nlp_cache(tmp_path_factory):
    """Built NLPs go to a folder of this module (shared by its tests and the study's worker processes,
    which inherit the environment), never to the user's cache."""
    with pytest.MonkeyPatch.context() as mp:
        folder = tmp_path_factory.mktemp("nlp_cache")
        mp.setenv("OMNIWMR_OPT_CACHE", str(folder))
        yield folder


def without_plots(data: dict, path: Path) -> Path:
    """``data`` (a problem mapping) written to ``path`` with the per-planner plots off (``output.plots``): they
    took over a third of the gravity_posture solve, and test_baseline.py checks that they are written."""
    data.setdefault("output", {})["plots"] = False
    path.write_text(yaml.safe_dump(data))
    return path


def cli(*args) -> tuple[int, str]:
    """``omniwmr-opt ARGS`` in this process: exit code and standard output."""
    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer):
        code = main([str(a) for a in args])
    return code, buffer.getvalue()


def table(path: Path) -> dict[str, np.ndarray]:
    """A plan table (CSV with a header row) as columns."""
    with open(path) as fh:
        header = fh.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return {name: data[:, i] for i, name in enumerate(header)}


def csv_rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def markdown_rows(text: str, header_start: str) -> list[list[str]]:
    """The cells of the markdown table whose header line starts with ``header_start``."""
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(header_start))
    rows = []
    for line in lines[start + 2:]:  # past the header and the |---| line
        if not line.startswith("|"):
            break
        rows.append([cell.strip() for cell in line.strip()[1:-1].split(" | ")])
    return rows


# --- solve --planner both (one run shared by the comparison and export checks) ---------------------------

@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    folder = tmp_path_factory.mktemp("solve")
    problem = without_plots(yaml.safe_load(PROBLEM.read_text()), folder / "gravity_posture.yaml")
    out = folder / "gravity_posture"
    code, stdout = cli("solve", problem, "--planner", "both", "--out", out, "--export-rate", f"{EXPORT_RATE:g}", "--quiet")
    assert code == 0
    summaries = {p: json.loads((out / p / "summary.json").read_text()) for p in ("baseline", "optimized")}
    return {"out": out, "stdout": stdout, "summary": summaries,
            "plan": {p: table(out / p / "plan.csv") for p in ("baseline", "optimized")}}


def test_solve_both_summaries_agree_with_plan_tables_and_console(solved):
    """Each planner's summary.json peaks are the peaks of its own plan.csv, and the console line says the same."""
    for planner, s in solved["summary"].items():
        plan = solved["plan"][planner]
        for names, group, columns in ((JOINTS, "joints", ARM_COLUMNS), (WHEELS, "wheels", WHEEL_COLUMNS)):
            for name, col in zip(names, columns):
                assert s[group][name]["peak_torque_Nm"] == pytest.approx(np.abs(plan[col]).max(), rel=1e-12, abs=1e-15)
        line = next(li for li in solved["stdout"].splitlines() if li.startswith(f"gravity_posture [{planner}]:"))
        assert line.startswith(f"gravity_posture [{planner}]: peak |tau|/limit joints "
                               f"{s['peak_joint_torque_normalized']:.4f}, wheels {s['peak_wheel_torque_normalized']:.4f};")
    sv = solved["summary"]["optimized"]["solver"]
    assert sv["status"] == "Solve_Succeeded"
    assert f"  solver: {sv['status']}, {sv['iterations']} iterations," in solved["stdout"]


def test_solve_both_comparison_shows_each_planners_numbers(solved):
    """comparison.md's tables are the two summaries at the printed precision: the baseline column from
    baseline/summary.json, the optimized one from optimized/summary.json, the change between them."""
    b, o = solved["summary"]["baseline"], solved["summary"]["optimized"]
    text = (solved["out"] / "comparison.md").read_text()
    assert (solved["out"] / "comparison.png").stat().st_size > 0
    rows = {r[0]: r for r in markdown_rows(text, "| actuator | baseline peak")}
    assert list(rows) == list(JOINTS) + list(WHEELS)
    for group, names in (("joints", JOINTS), ("wheels", WHEELS)):
        for n in names:
            bs, os_ = b[group][n], o[group][n]
            _, b_peak, o_peak, change, b_lim, o_lim = rows[n]
            assert (b_peak, o_peak) == (f"{bs['peak_torque_Nm']:.4f}", f"{os_['peak_torque_Nm']:.4f}"), n
            assert (b_lim, o_lim) == (f"{100 * bs['peak_torque_normalized']:.2f} %",
                                      f"{100 * os_['peak_torque_normalized']:.2f} %"), n
            if bs["peak_torque_Nm"] > 1e-3:  # a meaningful baseline (q2, q3 here): the change between the two
                assert change == f"{100 * (os_['peak_torque_Nm'] / bs['peak_torque_Nm'] - 1):+.1f} %", n
    # the peaks of the optimized plan are lower where it matters (the point of the optimizer)
    assert o["peak_joint_torque_normalized"] < b["peak_joint_torque_normalized"]
    quantities = {r[0]: r[1:] for r in markdown_rows(text, "| quantity | baseline | optimized |")}
    bj, oj = b["peak_joint_torque_normalized"], o["peak_joint_torque_normalized"]
    assert quantities["largest joint peak, of limit"] == [f"{100 * bj:.2f} %", f"{100 * oj:.2f} % ({100 * (oj / bj - 1):+.1f} %)"]
    assert quantities["largest wheel peak, of limit"][1].startswith(f"{100 * o['peak_wheel_torque_normalized']:.2f} % (")
    assert quantities["seam error, max [mm]"] == [f"{1e3 * b['seam_error_m']['max']:.4f}",
                                                  f"{1e3 * o['seam_error_m']['max']:.4f}"]
    assert quantities["limit violations"] == [str(len(b["limit_violations"])), str(len(o["limit_violations"]))]
    sv = o["solver"]
    assert f"Solver: {sv['status']}, {sv['iterations']} iterations, {sv['time_s']:.1f} s" in text


def export_table(solved) -> dict[str, np.ndarray]:
    return table(solved["out"] / "optimized" / f"trajectory_{EXPORT_RATE:g}hz.csv")


def test_export_rate_is_uniform_and_agrees_with_the_plan(solved):
    """--export-rate HZ: samples every 1/HZ s from the plan's start, never past its end nor a step short of it;
    where a sample falls on a time of plan.csv every column equals plan.csv's; elsewhere it lies on the plan."""
    plan, exp = solved["plan"]["optimized"], export_table(solved)
    assert list(exp) == list(plan)  # the plan table's format
    t, start, end = exp["t"], plan["t"][0], plan["t"][-1]
    assert t[0] == pytest.approx(start, abs=1e-12)
    np.testing.assert_allclose(np.diff(t), 1.0 / EXPORT_RATE, rtol=0, atol=1e-9)
    assert t[-1] <= end + 1e-9 and end - t[-1] < 1.0 / EXPORT_RATE  # the whole duration, no extrapolation
    # the same interpolation of the same solution: where times coincide the rows are the plan's rows
    pairs = [(i, j) for i, ti in enumerate(t) for j in np.flatnonzero(np.abs(plan["t"] - ti) < 1e-9)]
    assert len(pairs) >= 2  # t = 0 and the node at 10 s (= 50 / 5 Hz)
    for i, j in pairs:
        for name in plan:
            assert exp[name][i] == pytest.approx(plan[name][j], rel=1e-9, abs=1e-9), (name, t[i])
    # between them, on the plan's 10x finer grid: within 2 % of each column's range (measured: at most 0.8 %)
    motion = list(plan)[1:list(plan).index("ee_z") + 1]  # pose, rates, accelerations, torques, loads, tip
    for name in motion:
        gap = np.abs(np.interp(t, plan["t"], plan[name]) - exp[name]).max()
        assert gap <= 0.02 * np.ptp(plan[name]) + 1e-12 * (1 + np.abs(plan[name]).max()), name


def test_export_rate_ends_at_the_plans_end(solved):
    """The plan lasts a whole number of export steps (20 s at 5 Hz), so the last exported sample is its end
    (the time law ends at 19.999999999987907 s: a tolerance of 1e-12 s dropped the sample at 20 s)."""
    plan, exp = solved["plan"]["optimized"], export_table(solved)
    duration = plan["t"][-1] - plan["t"][0]
    assert len(exp["t"]) == round(duration * EXPORT_RATE) + 1
    assert exp["t"][-1] == pytest.approx(plan["t"][-1], abs=1e-9)


# --- case 1a, small: solve --warm-start and study pareto ----------------------------------------------------

@pytest.fixture(scope="module")
def case1_small(tmp_path_factory):
    """Case 1a at 20 intervals, the given start only (``solver.starts: single``), no plots: a problem with a
    real joint/wheel trade-off that solves in about a second (both tests below share its NLP)."""
    return without_plots(problem_data("case1_straight_440", {"solver.starts": "single", "solver.nodes": 20}),
                         tmp_path_factory.mktemp("case1") / "case1_small.yaml")


def test_warm_start_from_a_plan_gives_the_same_plan_in_fewer_iterations(case1_small, tmp_path):
    """A second solve started from the first one's optimized plan.csv ends at the same plan (torques within
    1e-4 of each limit; measured 1e-11 N·m) in fewer IPOPT iterations (measured 50 -> 17).

    The given start only: with the default ``solver.starts: auto`` every automatic placement is solved as
    well and the best kept, so ``solver.iterations`` need not be the warm start's. Not on gravity_posture:
    there a cold solve took 23 iterations (from IPOPT's default first barrier parameter, 0.1), about the
    fewest its monotone barrier allows, and a start from its own optimum 24-31 (a plan table is a primal
    start only)."""
    problem = case1_small
    cold, warm = tmp_path / "cold", tmp_path / "warm"
    assert cli("solve", problem, "--planner", "optimized", "--out", cold, "--quiet")[0] == 0
    code, stdout = cli("solve", problem, "--planner", "optimized", "--out", warm, "--quiet",
                       "--warm-start", cold / "optimized" / "plan.csv")
    assert code == 0
    s_cold, s_warm = (json.loads((d / "optimized" / "summary.json").read_text()) for d in (cold, warm))
    assert s_cold["solver"]["status"] == s_warm["solver"]["status"] == "Solve_Succeeded"
    assert [st["start"] for st in s_warm["starts"]] == ["given"] and s_warm["starts"][0]["chosen"]
    assert s_warm["solver"]["iterations"] < s_cold["solver"]["iterations"]
    assert f"{s_warm['solver']['iterations']} iterations" in stdout
    assert s_warm["solver"]["objective"] == pytest.approx(s_cold["solver"]["objective"], rel=1e-7)
    a, b = table(cold / "optimized" / "plan.csv"), table(warm / "optimized" / "plan.csv")
    np.testing.assert_array_equal(a["t"], b["t"])
    lim = load_problem(problem).limits
    arm = np.abs(np.column_stack([a[c] - b[c] for c in ARM_COLUMNS])) / lim.joint_torque
    wheel = np.abs(np.column_stack([a[c] - b[c] for c in WHEEL_COLUMNS])) / lim.wheel_torque
    assert arm.max() < 1e-4 and wheel.max() < 1e-4


def test_study_pareto_from_the_command_line(case1_small, tmp_path):
    """On case 1a, whose front is a real trade-off (joints 27 % -> 12 % of the limit, wheels 2.0 % -> 2.4 %);
    on gravity_posture the wheels carry ~1e-5 of their limit, and a study solving with the weights reversed
    still gave a monotone front there."""
    out = tmp_path / "pareto"
    code, stdout = cli("study", "pareto", case1_small, "--weights", "3", "--workers", "1", "--out", out, "--quiet")
    assert code == 0
    rows = csv_rows(out / "points.csv")
    assert len(rows) == 3
    solved = sum(r["success"] == "True" for r in rows)
    assert stdout.strip() == (f"{len(rows)} points ({solved} solved) -> {out / 'points.csv'}; "
                              f"summary in {out / 'README.md'}")
    assert solved == 3
    w_j = [float(r["w_joints"]) for r in rows]
    np.testing.assert_allclose(w_j, [0.02, 0.5, 0.98])
    np.testing.assert_allclose([float(r["w_wheels"]) for r in rows], 1 - np.array(w_j))
    joints = [float(r["peak_joint_norm"]) for r in rows]
    wheels = [float(r["peak_wheel_norm"]) for r in rows]
    # more weight on the joints never raises their peak, nor lowers the wheels' (to solver tolerance)
    assert all(b <= a + 1e-4 for a, b in zip(joints, joints[1:]))
    assert all(b >= a - 1e-4 for a, b in zip(wheels, wheels[1:]))
    # the study's README shows the same front
    shown = markdown_rows((out / "README.md").read_text(), "| w_J | w_W |")
    assert [r[:4] for r in shown] == [[f"{float(r['w_joints']):.2f}", f"{float(r['w_wheels']):.2f}",
                                       f"{100 * float(r['peak_joint_norm']):.2f}", f"{100 * float(r['peak_wheel_norm']):.2f}"]
                                      for r in rows]


# --- schema ------------------------------------------------------------------------------------------------

def test_schema_command_prints_and_writes_the_shipped_schema(tmp_path):
    shipped = json.loads((PROBLEMS / "problem.schema.json").read_text())
    code, stdout = cli("schema")
    assert code == 0 and json.loads(stdout) == shipped
    target = tmp_path / "schema.json"
    code, stdout = cli("schema", "-o", target)
    assert code == 0 and stdout.strip() == f"wrote {target}"
    assert json.loads(target.read_text()) == shipped


# --- reproduce ---------------------------------------------------------------------------------------------

def test_reproduce_writes_every_claim_with_a_verdict(tmp_path):
    """The paper's cases from a folder of their problem files (only those): claims.json holds every claim
    the module checks, each with a verdict; README.md's claims table and the console lines are the same
    claims, and its cases table shows claims.json's case summaries."""
    problems = tmp_path / "problems"
    problems.mkdir()
    for name in paper.PAPER_CASES:
        shutil.copy(PROBLEMS / f"{name}.yaml", problems)
    out = tmp_path / "paper"
    code, stdout = cli("reproduce", "--problems", problems, "--out", out, "--quiet")
    assert code == 0
    data = json.loads((out / "claims.json").read_text())
    claims = data["claims"]
    checks = [n for n, f in inspect.getmembers(paper, inspect.isfunction) if n.startswith("claim_")]
    assert len(claims) == len(checks) == 6
    assert len({c["claim"] for c in claims}) == len(claims)
    for c in claims:
        assert c["verdict"] in ("agrees", "partly", "differs")
        assert all(c[k].strip() for k in ("claim", "paper", "ours", "why"))
    readme = (out / "README.md").read_text()
    shown = markdown_rows(readme, "| # | claim | paper | ours | verdict |")
    assert shown == [[str(i), c["claim"], c["paper"], c["ours"], f"**{c['verdict']}**"] for i, c in enumerate(claims, 1)]
    for i, c in enumerate(claims, 1):
        assert f"{i}. **{c['claim']}** — {c['why']}" in readme
    lines = stdout.splitlines()
    assert lines[:-1] == [f"{i}. [{c['verdict']}] {c['claim']}: paper {c['paper']}; ours {c['ours']}"
                          for i, c in enumerate(claims, 1)]
    assert lines[-1] == f"wrote {out / 'README.md'}"
    # the cases table: claims.json's summaries at the printed precision
    assert list(data["cases"]) == list(paper.PAPER_CASES)
    cases = markdown_rows(readme, "| case | joint peak")
    assert [r[0] for r in cases] == list(paper.PAPER_CASES)
    for name, joints, wheels, seam, load in cases:
        s = data["cases"][name]
        assert joints == ", ".join(f"{s['joints'][j]['peak_torque_Nm']:.3f}" for j in ("q2", "q3"))
        assert wheels == ", ".join(f"{s['wheels'][w]['peak_torque_Nm']:.4f}" for w in WHEELS)
        assert (seam, load) == (f"{s['seam_error_m']['max'] * 1e3:.3f}", f"{s['min_normal_load']['N']:.1f}")
    figures = [line[line.index("](") + 2:-1] for line in readme.splitlines() if line.startswith("![")]
    assert figures and all((out / f).stat().st_size > 0 for f in figures)


# --- study mount, 2-D, serial against the process pool ----------------------------------------------------

def test_2d_mount_study_serial_equals_pool(tmp_path):
    """A 3 x 2 serpentine grid (two chunks of points, so the pool really runs two tasks at once), with the
    full basin search and propagation (``--starts auto``): the pool's points.csv holds the serial one's
    numbers, every column but the solve times, and the same README."""
    grid = ["--x=0.1:0.2:3", "--y=-0.05:0.05:2"]
    results = {}
    for workers in ("1", "2"):
        out = tmp_path / f"workers{workers}"
        code, stdout = cli("study", "mount", PROBLEM, *grid, "--workers", workers, "--out", out, "--quiet")
        assert code == 0
        rows = csv_rows(out / "points.csv")
        solved = sum(r["success"] == "True" for r in rows)
        assert stdout.strip() == (f"{len(rows)} points ({solved} solved) -> {out / 'points.csv'}; "
                                  f"summary in {out / 'README.md'}")
        results[workers] = (rows, (out / "README.md").read_text())
    serial, readme = results["1"]
    # serpentine: y = -0.05 with x rising, then y = 0.05 with x falling; then the free-mount optima
    grid_rows = [r for r in serial if r["label"] == "grid"]
    assert [int(r["index"]) for r in grid_rows] == list(range(6))
    np.testing.assert_allclose([[float(r["mount_x"]), float(r["mount_y"])] for r in grid_rows],
                               [[0.1, -0.05], [0.15, -0.05], [0.2, -0.05], [0.2, 0.05], [0.15, 0.05], [0.1, 0.05]],
                               atol=1e-12)
    # one free-mount polish per family of basins on the grid (side, heading axis), the best labelled free
    families = {basin_family(r) for r in grid_rows}
    assert sorted(r["label"] for r in serial[6:]) == ["free"] + ["free-start"] * (len(families) - 1)
    assert all(r["success"] == "True" for r in serial)
    pooled, pooled_readme = results["2"]
    assert list(pooled[0]) == list(serial[0])
    strip = lambda rows: [{k: v for k, v in r.items() if k not in TIMING} for r in rows]  # noqa: E731
    assert strip(pooled) == strip(serial)
    assert pooled_readme == readme

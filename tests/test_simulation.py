"""Closed-loop simulation (issue 26): a plan run in MuJoCo agrees with the tool's own dynamics, and bad
input or an unstable loop ends in one line, never a hang or a traceback.

The case 2 plans are the committed results (read only). Each test is well under a minute on 2 cores;
one full 50 s run at 1 kHz takes about 7 s.
"""

import contextlib
import io
import json
from pathlib import Path

import numpy as np
import pytest
import yaml

pytest.importorskip("mujoco")

from omniwmr_opt.cli import main  # noqa: E402
from omniwmr_opt.paths import polyline_seam  # noqa: E402
from omniwmr_opt.plan import COORDINATES, plan_from_csv, read_table  # noqa: E402
from omniwmr_opt.problem import load_problem  # noqa: E402
from omniwmr_opt.simulation import load_settings, simulate_plan, simulation_summary, tracking  # noqa: E402
from omniwmr_opt.simulation.outputs import closest_arclength  # noqa: E402
from omniwmr_opt.simulation.reference import quintic_hermite  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
CASE2 = ROOT / "problems" / "case2_zigzag_offset.yaml"
OPTIMIZED = ROOT / "results" / "case2_zigzag_offset" / "optimized" / "plan.csv"
BASELINE = ROOT / "results" / "case2_zigzag_offset" / "baseline" / "plan.csv"


@pytest.fixture(scope="module")
def case2():
    return load_problem(CASE2)


@pytest.fixture(scope="module")
def optimized():
    return plan_from_csv(OPTIMIZED)


def run_cli(*args) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in args])
    return code, out.getvalue(), err.getvalue()


def test_quintic_reference_passes_through_the_samples_and_keeps_a_cubic():
    t = np.array([0.0, 0.3, 1.0, 1.4])
    cubic = lambda x: 1 - 2 * x + 0.5 * x**2 + 0.7 * x**3  # noqa: E731
    d1 = lambda x: -2 + x + 2.1 * x**2  # noqa: E731
    d2 = lambda x: 1 + 4.2 * x  # noqa: E731
    q, qd, qdd = (f(t)[:, None] for f in (cubic, d1, d2))
    fine = np.linspace(0, 1.4, 57)
    pos, vel, acc = quintic_hermite(t, q, qd, qdd, fine)
    np.testing.assert_allclose(pos[:, 0], cubic(fine), atol=1e-12)
    np.testing.assert_allclose(vel[:, 0], d1(fine), atol=1e-11)
    np.testing.assert_allclose(acc[:, 0], d2(fine), atol=1e-10)


def test_closest_arclength_splits_the_deviation_into_along_and_across():
    seam = polyline_seam([[0.0, 0.0, 0.3], [0.2, 0.0, 0.3], [0.2, 0.1, 0.3]])
    s = np.array([0.05, 0.15, 0.25])
    foot, tangent = seam.point(s), seam.tangent(s)
    left = np.cross([0, 0, 1], tangent)
    points = foot + 0.002 * left + np.array([0, 0, 0.001])
    np.testing.assert_allclose(closest_arclength(seam, points), s, atol=1e-9)


def test_computed_torque_follows_the_plans_own_tip_path_and_a_wrong_mount_breaks_it(case2, optimized):
    """The consistency check of issue 26: computed torque on the optimized case 2 plan keeps the tip within
    0.05 mm of the plan's tip path, even with feedback too soft to do the work (1 Hz arm, 0.5 Hz platform:
    the tool's dynamics and MuJoCo's agree, so the feedforward nearly suffices); the same run with the
    controller's model built for a wrong mount offset (the platform centre, 0.125 m off) leaves it."""
    soft = load_settings().replace(arm_bandwidth_hz=(1.0,) * 5, platform_bandwidth_hz=(0.5,) * 3)
    right = simulate_plan(case2, optimized, "computed-torque", soft)
    assert not right.diverged and right.t[-1] == pytest.approx(optimized.t[-1], abs=1e-3)
    err = tracking(case2, right).tracking_error
    assert err.max() < 0.05e-3, f"tip {err.max() * 1e3:.4f} mm off the plan's tip path"
    wrong = simulate_plan(case2, optimized, "computed-torque", soft, controller_mount=(0.0, 0.0))
    assert tracking(case2, wrong).tracking_error.max() > 0.05e-3


def test_with_the_default_gains_feedforward_beats_fixed_base_and_computed_torque_beats_both(case2, optimized):
    """First 2 s of the optimized plan (its arm accelerates there): the fixed-base controller, blind to
    the arm's inertia and the platform's coupling, leaves the plan's tip path by about 0.3 mm; the
    coupled feedforward cuts that tenfold; computed torque to micrometres."""
    errors = {c: tracking(case2, simulate_plan(case2, optimized, c, duration=2.0)).tracking_error.max()
              for c in ("fixed-base", "feedforward", "computed-torque")}
    assert errors["computed-torque"] < 0.002e-3 < errors["feedforward"] < errors["fixed-base"] / 10
    assert errors["fixed-base"] > 0.1e-3


def test_halving_the_step_changes_the_path_accuracy_by_less_than_1_percent(case2, optimized):
    settings = load_settings()
    out = []
    for step in (settings.timestep, settings.timestep / 2):
        r = simulate_plan(case2, optimized, "fixed-base", settings.replace(timestep=step), duration=2.0)
        s = simulation_summary(case2, r, tracking(case2, r))
        out.append((s["path_accuracy_max_m"], s["path_accuracy_rms_m"], s["tip_tracking_error_m"]["max"]))
    np.testing.assert_allclose(out[1], out[0], rtol=0.01)


def test_unstable_gains_are_reported_as_a_divergence_and_stop_the_run(case2, optimized, tmp_path):
    settings = tmp_path / "stiff.yaml"
    settings.write_text(yaml.safe_dump({"arm_bandwidth_hz": [100.0] * 5}))
    code, out, err = run_cli("simulate", OPTIMIZED, "--problem", CASE2, "--controller", "fixed-base",
                             "--settings", settings, "-o", tmp_path / "sim")
    assert code == 4 and "DIVERGED" in out and "Traceback" not in err
    summary = json.loads((tmp_path / "sim" / "fixed-base" / "simulation.json").read_text())
    assert not summary["completed"] and summary["ticks"] < 1000 and summary["divergence"]
    # the same through the API: stopped within a few dozen ticks of 1 ms
    r = simulate_plan(case2, optimized, "fixed-base", load_settings(settings))
    assert r.diverged and r.t[-1] < 0.1


def test_the_cli_writes_the_tracking_table_the_summary_and_the_figure(tmp_path):
    code, out, err = run_cli("simulate", BASELINE, "--problem", CASE2, "--controller", "computed-torque",
                             "--duration", "1", "-o", tmp_path)
    assert code == 0, err
    folder = tmp_path / "computed-torque"
    assert {p.name for p in folder.iterdir()} == {"tracking.csv", "simulation.json", "tracking.png"}
    summary = json.loads((folder / "simulation.json").read_text())
    cols = read_table(folder / "tracking.csv")
    for name in ("t", "tip_deviation", "tip_across", "tip_along", "saturated") + COORDINATES:
        assert name in cols
    assert cols["t"][0] == 0 and cols["t"][-1] == pytest.approx(1.0)
    # tracking.csv and simulation.json tell the same story, and the split adds up
    assert summary["path_accuracy_max_m"] >= cols["tip_deviation"].max() - 1e-12
    np.testing.assert_allclose(np.hypot(cols["tip_across"], cols["tip_height"]), cols["tip_deviation"], atol=1e-9)
    assert f"{summary['path_accuracy_max_m'] * 1e3:.4f} mm" in out


def test_a_plan_of_another_problem_is_a_one_line_error(tmp_path):
    other = ROOT / "problems" / "case1_straight_440.yaml"
    code, out, err = run_cli("simulate", OPTIMIZED, "--problem", other, "-o", tmp_path)
    assert code == 2 and err.count("\n") == 1 and "not a plan of problem case1_straight_440" in err
    # the same seam and duration, but the tip moved 10 mm off it
    shifted = read_table(OPTIMIZED)
    shifted["x"] = shifted["x"] + 0.01
    path = tmp_path / "shifted.csv"
    path.write_text(",".join(shifted) + "\n" + "\n".join(",".join(repr(float(v)) for v in row)
                                                        for row in zip(*shifted.values())) + "\n")
    code, out, err = run_cli("simulate", path, "--problem", CASE2, "-o", tmp_path)
    assert code == 2 and err.count("\n") == 1 and "mm from the seam at t = 0.000 s" in err
    assert not (tmp_path / "computed-torque").exists()


def test_a_plan_without_torques_cannot_be_fed_forward(tmp_path):
    cols = read_table(OPTIMIZED)
    keep = ["t", *COORDINATES, *("d" + c for c in COORDINATES), *("dd" + c for c in COORDINATES)]
    path = tmp_path / "motion.csv"
    path.write_text(",".join(keep) + "\n" + "\n".join(",".join(repr(float(cols[k][i])) for k in keep)
                                                      for i in range(len(cols["t"]))) + "\n")
    code, out, err = run_cli("simulate", path, "--problem", CASE2, "--controller", "feedforward", "-o", tmp_path)
    assert code == 2 and err.count("\n") == 1 and "needs the plan's torques" in err
    code, out, err = run_cli("simulate", path, "--problem", CASE2, "--controller", "computed-torque",
                             "--duration", "0.5", "-o", tmp_path)
    assert code == 0, err


@pytest.mark.parametrize("settings, message", [
    ({"timestep": 0.0003}, "must divide the control period"),
    ({"arm_bandwidth_hz": [5.0, 5.0]}, "arm_bandwidth_hz"),
    ({"gains": 3}, "unknown key"),
])
def test_bad_settings_are_a_one_line_error(tmp_path, settings, message):
    path = tmp_path / "settings.yaml"
    path.write_text(yaml.safe_dump(settings))
    code, out, err = run_cli("simulate", OPTIMIZED, "--problem", CASE2, "--settings", path, "-o", tmp_path)
    assert code == 2 and err.count("\n") == 1 and message in err


def test_solve_with_output_simulate_puts_the_path_accuracy_beside_the_torque_peaks(tmp_path, monkeypatch):
    monkeypatch.setenv("OMNIWMR_OPT_CACHE", str(tmp_path / "nlp_cache"))
    data = yaml.safe_load((ROOT / "tests" / "data" / "gravity_posture.yaml").read_text())
    data["output"] = {"plots": False, "animation": False, "simulate": True}
    problem = tmp_path / "gravity_posture.yaml"
    problem.write_text(yaml.safe_dump(data))
    code, out, err = run_cli("solve", problem, "--out", tmp_path / "res", "--quiet")
    assert code == 0, err
    text = (tmp_path / "res" / "comparison.md").read_text()
    assert "## Closed loop" in text
    for planner in ("baseline", "optimized"):
        summary = json.loads((tmp_path / "res" / planner / "summary.json").read_text())
        for name in ("fixed-base", "feedforward", "computed-torque"):
            sim = json.loads((tmp_path / "res" / planner / "simulation" / name / "simulation.json").read_text())
            assert summary["closed_loop"][name]["path_accuracy_max_m"] == sim["path_accuracy_max_m"]
            assert sim["completed"]
        row = next(line for line in text.splitlines() if line.startswith("| computed-torque |"))
        assert f"{summary['closed_loop']['computed-torque']['path_accuracy_max_m'] * 1e3:.4f}" in row


def test_disturbances_are_yaml_switches_that_cost_accuracy(case2, optimized, tmp_path):
    """A torch 20 % heavier than the model's is an uncompensated gravity load: computed torque, exact on the
    nominal model, then leaves the plan's tip path by far more than 0.05 mm; a 3-tick delay or encoder noise
    cost less, but something."""
    nominal = tracking(case2, simulate_plan(case2, optimized, "computed-torque", duration=1.0)).tracking_error.max()
    cost = {}
    for switch in ({"torch_mass_error": 0.2}, {"control_delay_ticks": 3}, {"encoder_noise_rad": 1e-4}):
        path = tmp_path / "settings.yaml"
        path.write_text(yaml.safe_dump({"disturbances": switch}))
        settings = load_settings(path)
        r = simulate_plan(case2, optimized, "computed-torque", settings, duration=1.0)
        cost[next(iter(switch))] = tracking(case2, r).tracking_error.max()
    assert cost["torch_mass_error"] > 0.1e-3 > 0.05e-3 > nominal
    assert nominal < cost["control_delay_ticks"] < cost["torch_mass_error"]
    assert nominal < cost["encoder_noise_rad"] < cost["torch_mass_error"]


def test_the_speed_studys_closed_loop_answer_reads_the_crossing_of_half_a_millimetre():
    from omniwmr_opt.studies.design import StudyTable
    from omniwmr_opt.studies.speed import closed_loop_answer

    def row(speed, fixed, ff, ct, planner="optimized"):
        return {"planner": planner, "speed": speed, "success": True, "welding_speed_mm_s": 12.0 * speed,
                "plan_path_accuracy_m": 0.05e-3, "path_accuracy_fixed_base_m": fixed,
                "path_accuracy_feedforward_m": ff, "path_accuracy_computed_torque_m": ct}

    # fixed-base: 0.25 mm at s = 1 growing as s² crosses 0.5 mm at s = √2; feedforward diverges at s = 4
    table = StudyTable(tuple([row(1.0, 0.25e-3, 0.06e-3, 0.05e-3), row(2.0, 1.0e-3, 0.1e-3, 0.05e-3),
                              row(4.0, 4.0e-3, None, 0.05e-3)]))
    text = "\n".join(closed_loop_answer(table, ("optimized",), 12.0))
    assert "fixed-base up to s = 1.41 (17 mm/s)" in text
    assert "feedforward up to s = 2 (24 mm/s)" in text  # a diverged run counts as beyond
    assert "computed-torque over the whole range (to s = 4)" in text
    plain = {k: v for k, v in row(1.0, 0, 0, 0).items() if not k.startswith(("path", "plan_path"))}
    assert closed_loop_answer(StudyTable((plain,)), ("optimized",), 12.0) == []

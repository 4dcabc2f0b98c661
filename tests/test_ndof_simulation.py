"""Closed loop in MuJoCo for a URDF arm's plan (UR5, 6 joints; Panda, 7): ``simulate`` runs it under the
three controllers, writes one column per joint, and computed torque on the full coupled model follows the
plan's own tip path as it does for the SCORBOT (tests/test_simulation.py)."""

import json

import pytest

pytest.importorskip("mujoco")

from omniwmr_opt.plan import coordinates, read_table  # noqa: E402
from omniwmr_opt.simulation import load_settings, simulate_plan, tracking  # noqa: E402
from omniwmr_opt.simulation.plant import mujoco_model  # noqa: E402

from .test_ndof_plans import ARM_SPECS, JOINT_COUNT, arm_case_with_table  # noqa: E402
from .test_ndof_views import run_cli  # noqa: E402


@pytest.fixture(scope="module", params=sorted(ARM_SPECS))
def arm_case(request, tmp_path_factory):
    """(arm name, problem file, problem, plan, plan.csv)."""
    return arm_case_with_table(request.param, tmp_path_factory.mktemp(request.param))


def test_the_plant_has_the_arms_joints(arm_case):
    arm, _, problem, plan, _ = arm_case
    mj = mujoco_model(problem.model, plan.mount_offset)
    assert tuple(mj.joint(i).name for i in range(mj.njnt)) == coordinates(JOINT_COUNT[arm])


def test_simulate_runs_every_controller_and_writes_each_joint(arm_case, tmp_path):
    arm, path, _, _, csv = arm_case
    n = JOINT_COUNT[arm]
    code, out, err = run_cli("simulate", csv, "--problem", path, "-o", tmp_path)
    assert code == 0, out + err
    for controller in ("fixed-base", "feedforward", "computed-torque"):
        folder = tmp_path / controller
        assert {p.name for p in folder.iterdir()} == {"tracking.csv", "simulation.json", "tracking.png"}
        summary = json.loads((folder / "simulation.json").read_text())
        assert summary["completed"], summary["divergence"]
        assert list(summary["joint_error"]) == list(coordinates(n))
        assert [k for k in summary["saturated_ticks"] if k.startswith("q")] == [f"q{i}" for i in range(1, n + 1)]
        assert len(summary["peak_joint_torque_Nm"]) == n
        assert summary["settings"]["arm_bandwidth_hz"] == [5.0] * n
        cols = read_table(folder / "tracking.csv")
        for i in range(1, n + 1):
            assert {f"q{i}", f"q{i}_cmd", f"tau{i}", f"sat_q{i}"} <= set(cols)
        assert f"q{n + 1}" not in cols and f"tau{n + 1}" not in cols
        assert f"{controller}]: path accuracy" in out


def test_computed_torque_follows_the_plans_tip_and_a_wrong_mount_breaks_it(arm_case):
    """As for the SCORBOT: feedback too soft to do the work (1 Hz arm, 0.5 Hz platform), the coupled model's
    feedforward keeps the tip within 0.05 mm of the plan's tip path; the controller's model with the arm at
    the platform centre (0.125 m off) does not."""
    arm, _, problem, plan, _ = arm_case
    n = JOINT_COUNT[arm]
    soft = load_settings().replace(arm_bandwidth_hz=(1.0,) * 5, platform_bandwidth_hz=(0.5,) * 3)
    right = simulate_plan(problem, plan, "computed-torque", soft)
    assert not right.diverged and right.t[-1] == pytest.approx(plan.t[-1], abs=1e-3)
    assert right.q.shape[1] == 3 + n and right.saturated_arm.shape[1] == n
    err = tracking(problem, right).tracking_error
    assert err.max() < 0.05e-3, f"tip {err.max() * 1e3:.4f} mm off the plan's tip path"
    wrong = simulate_plan(problem, plan, "computed-torque", soft, controller_mount=(0.0, 0.0))
    assert tracking(problem, wrong).tracking_error.max() > 0.05e-3


def test_the_coupled_feedforward_beats_the_fixed_base_controller(arm_case):
    arm, _, problem, plan, _ = arm_case
    errors = {c: tracking(problem, simulate_plan(problem, plan, c, duration=2.0)).tracking_error.max()
              for c in ("fixed-base", "feedforward", "computed-torque")}
    assert errors["computed-torque"] < errors["feedforward"] < errors["fixed-base"] / 10


def test_a_heavier_torch_in_the_plant_costs_the_feedforward_accuracy(arm_case):
    """``disturbances.torch_mass_error`` scales a URDF arm's tool (arm.tool), not a DH torch."""
    arm, _, problem, plan, _ = arm_case
    nominal = simulate_plan(problem, plan, "feedforward", duration=1.0)
    heavy = simulate_plan(problem, plan, "feedforward", load_settings().replace(
        disturbances={"torch_mass_error": 0.5}), duration=1.0)
    e0, e1 = (tracking(problem, r).tracking_error.max() for r in (nominal, heavy))
    assert e1 > 2 * e0


def test_different_arm_bandwidths_for_another_joint_count_are_refused(arm_case):
    arm, _, problem, plan, _ = arm_case
    from omniwmr_opt.errors import ProblemError

    uneven = load_settings().replace(arm_bandwidth_hz=(5.0, 5.0, 5.0, 4.0, 4.0))
    with pytest.raises(ProblemError, match=rf"arm_bandwidth_hz: 5 different values for an arm of {JOINT_COUNT[arm]}"):
        simulate_plan(problem, plan, "computed-torque", uneven, duration=0.1)


def test_a_scorbot_plan_is_not_simulated_on_this_arm(arm_case, tmp_path):
    arm, path, _, _, _ = arm_case
    from pathlib import Path

    scorbot = Path(__file__).resolve().parents[1] / "results" / "case2_zigzag_offset" / "optimized" / "plan.csv"
    code, out, err = run_cli("simulate", scorbot, "--problem", path, "-o", tmp_path)
    assert code == 2 and err.count("\n") == 1
    assert "5 arm joints (q1..q5), the problem's arm" in err and f"has {JOINT_COUNT[arm]}" in err

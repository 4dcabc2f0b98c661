"""`omniwmr-opt torques` and `export-urdf` from the command line."""

import subprocess
import sys

import numpy as np
import pytest

from omniwmr_opt.cli import main
from omniwmr_opt.plan import COORDINATES, PLAN_COLUMNS, plan_from_csv, plan_from_motion


def cubic_motion(t):
    """Per-coordinate cubics: the not-a-knot spline reproduces them, derivatives included."""
    c = np.array([[0.1, 0.02, -0.001, 0.0001], [0.0, 0.01, 0.002, -0.0002], [0.0, 0.0, 0.01, -0.001],
                  [0.2, 0.05, 0.0, -0.001], [0.6, -0.02, 0.003, 0.0], [-1.0, 0.03, -0.004, 0.0003],
                  [-0.5, 0.01, 0.001, -0.0001], [0.0, 0.2, 0.0, 0.0]])
    q = c[:, 0] + np.outer(t, c[:, 1]) + np.outer(t**2, c[:, 2]) + np.outer(t**3, c[:, 3])
    qd = c[:, 1] + np.outer(2 * t, c[:, 2]) + np.outer(3 * t**2, c[:, 3])
    qdd = 2 * c[:, 2] + np.outer(6 * t, c[:, 3])
    return q, qd, qdd


def write_traj(path, t, q, extra=None):
    cols = {"t": t, **{n: q[:, i] for i, n in enumerate(COORDINATES)}, **(extra or {})}
    with open(path, "w") as fh:
        fh.write(",".join(cols) + "\n")
        np.savetxt(fh, np.column_stack(list(cols.values())), delimiter=",", fmt="%.17g")


def test_torques_differentiates_by_spline_and_matches_exact_derivatives(model, tmp_path):
    t = np.linspace(0, 5, 41)
    q, qd, qdd = cubic_motion(t)
    traj = tmp_path / "traj.csv"
    write_traj(traj, t, q)
    out = tmp_path / "plan.csv"
    assert main(["torques", str(traj), "-o", str(out)]) == 0
    header = out.read_text().splitlines()[0].split(",")
    assert tuple(header[:len(PLAN_COLUMNS)]) == PLAN_COLUMNS
    plan = plan_from_csv(out)
    exact = plan_from_motion(model, t, q, qd, qdd, model.mount_offset)
    np.testing.assert_allclose(plan.qd, qd, atol=1e-9)
    np.testing.assert_allclose(plan.qdd, qdd, atol=1e-8)
    np.testing.assert_allclose(plan.tau_arm, exact.tau_arm, rtol=1e-7, atol=1e-7)
    np.testing.assert_allclose(plan.tau_wheel, exact.tau_wheel, rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize("mutate, message", [
    (lambda c: c.pop("q3"), "missing column(s) ['q3']"),
    (lambda c: c.__setitem__("t", c["t"][::-1]), "column 't' must increase strictly"),
    (lambda c: c.__setitem__("dx", c["t"] * 0), "give all of dx..dq5 or none"),
])
def test_bad_trajectory_exit_code_2_and_nothing_written(tmp_path, mutate, message, capsys):
    t = np.linspace(0, 1, 5)
    q, _, _ = cubic_motion(t)
    cols = {"t": t, **{n: q[:, i] for i, n in enumerate(COORDINATES)}}
    mutate(cols)
    traj = tmp_path / "bad.csv"
    with open(traj, "w") as fh:
        fh.write(",".join(cols) + "\n")
        np.savetxt(fh, np.column_stack(list(cols.values())), delimiter=",")
    out = tmp_path / "out.csv"
    assert main(["torques", str(traj), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert message in err and str(traj) in err and "Traceback" not in err
    assert not out.exists()


def test_nan_in_trajectory_is_named(tmp_path, capsys):
    traj = tmp_path / "nan.csv"
    traj.write_text("t," + ",".join(COORDINATES) + "\n0," + ",".join(["0"] * 8) + "\n1,nan" + ",0" * 7 + "\n")
    assert main(["torques", str(traj), "-o", str(tmp_path / "o.csv")]) == 2
    assert "row 3, column 'x': NaN or infinite value" in capsys.readouterr().err


def test_export_urdf_console_script(tmp_path):
    out = tmp_path / "robot.urdf"
    res = subprocess.run([sys.executable, "-m", "omniwmr_opt.cli", "export-urdf", "-o", str(out)],
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    text = out.read_text()
    for name in ("x", "y", "yaw", "q1", "q2", "q3", "q4", "q5"):
        assert f'<joint name="{name}"' in text

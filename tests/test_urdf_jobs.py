"""Weld jobs of several seams with an arm from its URDF: the transit joint limits, one per joint, checked
against the arm when the file is read, in SI by joint kind (degrees for a revolute joint, m for a prismatic
one); the UR5 job's ruckig transits within those limits."""

from pathlib import Path

import numpy as np
import pytest
import yaml

from omniwmr_opt.errors import ProblemError
from omniwmr_opt.problem import load_job
from omniwmr_opt.problem.job import ACCELERATION_RISE_TIME, SPEED_RISE_TIME

from .test_cli_commands import cli

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"
UR5_JOB = PROBLEMS / "ur5_two_seams.yaml"


def ur5_job_file(tmp_path: Path, transit_limits: dict | None = None, **solver) -> Path:
    """The shipped UR5 job written to ``tmp_path`` (the URDF path made absolute), with ``transit.limits``
    set to ``transit_limits`` and ``solver`` keys overridden."""
    data = yaml.safe_load(UR5_JOB.read_text())
    data["robot"]["arm"]["urdf"] = str(PROBLEMS / "arms" / "ur5.urdf")
    if transit_limits is not None:
        data["transit"]["limits"] = transit_limits
    data["solver"].update(solver)
    data["output"] = {"plots": False}
    path = tmp_path / "ur5_job.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.parametrize("key", ["joint_speed_deg_s", "joint_acceleration_deg_s2", "joint_jerk_deg_s3"])
def test_transit_joint_limits_of_other_than_one_per_joint_are_refused_naming_key_and_counts(tmp_path, key, capsys):
    """Five values (the SCORBOT's count) for the UR5's six joints: one line naming the key and both counts,
    and the command line exits 2 with it."""
    path = ur5_job_file(tmp_path, {key: [30.0] * 5})
    with pytest.raises(ProblemError, match=rf"transit\.limits\.{key}: 5 values for an arm of 6 joints"):
        load_job(path)
    code, _ = cli("check", path)
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and f"transit.limits.{key}: 5 values" in err


def test_a_urdf_arms_default_transit_limits_follow_its_speed_limits():
    """No transit joint limits given: the speeds are the UR5's URDF velocity limits, each reached in
    SPEED_RISE_TIME, that acceleration in ACCELERATION_RISE_TIME."""
    job = load_job(UR5_JOB)
    lim = job.transit.limits
    speed = job.model.arm.speed_limits
    assert len(speed) == 6
    np.testing.assert_allclose(lim.joint_speed, speed)
    np.testing.assert_allclose(lim.joint_acceleration, speed / SPEED_RISE_TIME)
    np.testing.assert_allclose(lim.joint_jerk, speed / SPEED_RISE_TIME / ACCELERATION_RISE_TIME)


def test_the_scorbot_jobs_keep_their_transit_limits():
    """The SCORBOT's defaults, written before the keys took n values: 30, 30, 30, 60, 60 deg/s² and 150,
    150, 150, 300, 300 deg/s³, its joint speed limits."""
    job = load_job(PROBLEMS / "stiffener_both_sides.yaml")
    lim = job.transit.limits
    np.testing.assert_array_equal(lim.joint_acceleration, np.deg2rad([30.0, 30.0, 30.0, 60.0, 60.0]))
    np.testing.assert_array_equal(lim.joint_jerk, np.deg2rad([150.0, 150.0, 150.0, 300.0, 300.0]))
    np.testing.assert_array_equal(lim.joint_speed, job.limits.joint_speed)

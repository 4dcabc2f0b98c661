"""Weld jobs in problem files: ``seams`` with ``transit``, CSV seams, a single seam as a job of one, and
one-line errors that name the entry, the key and the number needed."""

import math
from pathlib import Path

import jsonschema
import numpy as np
import pytest
import yaml

from omniwmr_opt.errors import ProblemError
from omniwmr_opt.paths import polyline_seam
from omniwmr_opt.problem import Job, TransitSpec, job_from_dict, json_schema, load_job, load_problem, problem_from_dict
from omniwmr_opt.problem.loader import simplify_points
from omniwmr_opt.report.check import describe_job, describe_problem

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data"
JOB = DATA / "job_bracket.yaml"
CASE = ROOT / "problems" / "case1_straight_440.yaml"
SINGLE = [p for p in sorted((ROOT / "problems").glob("*.yaml")) if "seams" not in yaml.safe_load(p.read_text())]
# the corners of tests/data/job_corner.csv (its 2nd and 3rd points are collinear, its 5th repeats the 4th,
# its 6th is collinear again): two segments, 60 + 100 mm
CORNERS = [(0.44, -0.02), (0.50, -0.02), (0.50, 0.08)]
H = 0.32  # m, the workpiece height of the test job


def job_data() -> dict:
    return yaml.safe_load(JOB.read_text())


def job_error(change, source=JOB) -> str:
    """The one-line message job_from_dict gives for the test job with ``change`` applied."""
    data = job_data()
    change(data)
    with pytest.raises(ProblemError) as info:
        job_from_dict(data, source)
    msg = str(info.value)
    assert "\n" not in msg and msg.startswith(f"{source}: "), msg
    return msg


def case_error(change) -> str:
    data = yaml.safe_load(CASE.read_text())
    change(data)
    with pytest.raises(ProblemError) as info:
        problem_from_dict(data, CASE)
    msg = str(info.value)
    assert "\n" not in msg and msg.startswith(f"{CASE}: "), msg
    return msg


def segment_ends(seam) -> np.ndarray:
    return np.array([[seg.start, seg.end] for seg in seam.segments])


# --- CSV seams ------------------------------------------------------------------------------------------


def test_csv_seam_is_the_polyline_of_its_corners():
    seam = load_job(JOB).seams[1].seam
    inline = polyline_seam([(x, y, H) for x, y in CORNERS])
    assert seam.n_segments == 2 == inline.n_segments  # 7 rows: 2 collinear points merged, 1 repeat dropped
    np.testing.assert_allclose(segment_ends(seam), segment_ends(inline), atol=1e-15)
    assert seam.length == pytest.approx(0.16, abs=1e-12)
    assert len(seam.corners()) == 1


def test_csv_seam_equals_inline_polyline_in_a_problem(tmp_path):
    """The same seam as a CSV (path relative to the problem file, other columns named) and as an inline
    polyline of its corners: the same geometry and the same time law (it stops only at the one corner)."""
    rows = ["px,py", "0.485,-0.22", "0.485,-0.10", "0.485,-0.10", "0.485,0.0", "0.485,0.05",
            "0.44,0.05", "0.42,0.05"]
    (tmp_path / "cad").mkdir()
    (tmp_path / "cad" / "seam.csv").write_text("\n".join(rows) + "\n")
    data = yaml.safe_load(CASE.read_text())
    data["seam"] = {"type": "csv", "file": "cad/seam.csv", "columns": ["px", "py"]}
    path = tmp_path / "p.yaml"
    path.write_text(yaml.safe_dump(data))
    from_csv = load_problem(path)
    data["seam"] = {"type": "polyline", "points": [[0.485, -0.22], [0.485, 0.05], [0.42, 0.05]]}
    inline = problem_from_dict(data, CASE)
    assert from_csv.seam.n_segments == 2
    np.testing.assert_allclose(segment_ends(from_csv.seam), segment_ends(inline.seam), atol=1e-15)
    assert from_csv.seam.length == pytest.approx(0.27 + 0.065, abs=1e-12)
    np.testing.assert_allclose(from_csv.seam_law.segment_durations, inline.seam_law.segment_durations, rtol=1e-12)


def test_csv_seam_as_a_sequence_part_and_relative_to_the_working_directory(tmp_path, monkeypatch):
    (tmp_path / "a.csv").write_text("x,y\n0.485,-0.20\n0.485,-0.10\n0.485,0.0\n")
    data = yaml.safe_load(CASE.read_text())
    data["seam"] = {"type": "sequence", "parts": [{"type": "csv", "file": "a.csv"},
                                                  {"type": "line", "start": [0.485, 0.0], "end": [0.44, 0.0]}]}
    monkeypatch.chdir(tmp_path)
    problem = problem_from_dict(data)  # no file: relative to the working directory
    assert problem.seam.n_segments == 2
    assert problem.seam.length == pytest.approx(0.2 + 0.045, abs=1e-12)


def test_simplify_points_merges_only_straight_runs():
    eps = 1e-7  # rad, a turn below the 1e-6 rad threshold
    pts = np.array([[0, 0], [0.1, 0], [0.1 + 1e-7, 0], [0.2, 0.1 * np.tan(eps)], [0.3, 0.1 * np.tan(eps) + 0.01]])
    out = simplify_points(pts)
    # the near-repeat is dropped, the 1e-7 rad bend is merged, the 0.1 rad bend stays
    np.testing.assert_allclose(out, pts[[0, 3, 4]])
    kink = np.array([[0, 0], [0.1, 0], [0.2, 0.1 * np.tan(1e-5)]])
    assert len(simplify_points(kink)) == 3  # a 1e-5 rad turn is a corner
    back = np.array([[0, 0], [0.1, 0], [0.05, 0]])
    assert len(simplify_points(back)) == 3  # a reversal is no straight run (the seam reports it)


def test_csv_missing_column_names_file_and_column():
    msg = job_error(lambda d: d["seams"][1]["seam"].update(columns=["x", "Y"]))
    assert "seams[1].seam: " in msg and str(DATA / "job_corner.csv") in msg and "no column 'Y'" in msg


def test_csv_bad_number_names_file_row_and_column(tmp_path):
    (tmp_path / "bad.csv").write_text("x,y\n0.44,-0.02\n0.50,abc\n")
    data = yaml.safe_load(CASE.read_text())
    data["seam"] = {"type": "csv", "file": "bad.csv"}
    path = tmp_path / "p.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ProblemError) as info:
        load_problem(path)
    msg = str(info.value)
    assert msg.startswith(f"{path}: seam: {tmp_path / 'bad.csv'}: ") and "row 3, column 'y'" in msg and "'abc'" in msg


def test_csv_of_one_distinct_point_is_refused(tmp_path):
    (tmp_path / "one.csv").write_text("x,y\n0.44,-0.02\n0.44,-0.02\n")
    data = yaml.safe_load(CASE.read_text())
    data["seam"] = {"type": "csv", "file": str(tmp_path / "one.csv")}  # absolute paths work too
    with pytest.raises(ProblemError, match=r"at least 2 distinct points, got 1 \(of 2 rows"):
        problem_from_dict(data, CASE)


# --- a single seam is a job of one ----------------------------------------------------------------------


def assert_same_problem(a, b):
    assert (a.name, a.description, a.source) == (b.name, b.description, b.source)
    assert a.spec == b.spec
    np.testing.assert_array_equal(segment_ends(a.seam), segment_ends(b.seam))
    assert a.seam.length == b.seam.length
    np.testing.assert_array_equal(a.seam_law.segment_durations, b.seam_law.segment_durations)
    assert a.duration == b.duration and a.seam_law.cruise_speed == b.seam_law.cruise_speed
    for key in ("joint_position", "joint_speed", "joint_torque"):
        np.testing.assert_array_equal(getattr(a.limits, key), getattr(b.limits, key))
    for key in ("wheel_speed", "wheel_torque", "reach_margin", "min_normal_load", "keepout_clearance"):
        assert getattr(a.limits, key) == getattr(b.limits, key)
    assert vars(a.torch) == vars(b.torch)
    np.testing.assert_array_equal(a.mount_offset, b.mount_offset)
    assert (a.platform is None) == (b.platform is None)
    if a.platform is not None:
        assert a.platform.yaw == b.platform.yaw and a.platform.law.duration == b.platform.law.duration


@pytest.mark.parametrize("path", SINGLE, ids=lambda p: p.stem)
def test_single_seam_file_is_a_job_of_one(path):
    job = load_job(path)
    assert isinstance(job, Job) and job.single and job.transit is None
    assert job.name == path.stem and job.source == path
    assert_same_problem(job.seams[0], load_problem(path))


def test_job_of_one_entry_is_that_seam_written_at_the_top_level(tmp_path):
    top = yaml.safe_load(CASE.read_text())
    data = {k: v for k, v in top.items() if k not in ("seam", "torch", "timing", "platform")}
    data["seams"] = [{"name": "only", **{k: top[k] for k in ("seam", "torch", "timing", "platform")}}]
    data["transit"] = {"lift_height": 0.03}
    path = tmp_path / "one.yaml"
    path.write_text(yaml.safe_dump(data))
    reference = problem_from_dict(top, path)
    assert_same_problem(load_problem(path), reference)
    job = load_job(path)
    assert job.single and job.transit is None
    assert_same_problem(job.seams[0], reference)


# --- a job of three seams -------------------------------------------------------------------------------


def test_three_seam_job_resolves_every_seam_and_the_transit_in_si():
    job = load_job(JOB)
    assert not job.single and len(job.seams) == 3 and job.name == "job_bracket"
    assert [p.name for p in job.seams] == ["job_bracket.seam0", "job_bracket.seam1", "job_bracket.seam2"]
    assert "front" in job.seams[0].description and "corner" in job.seams[1].description
    np.testing.assert_allclose([p.seam.length for p in job.seams], [0.17, 0.16, 0.03 * math.pi], atol=1e-12)
    # torch: work/travel 90/0, 80/10, 90/-5 deg
    np.testing.assert_allclose([p.torch.work_angle for p in job.seams], [1.5707963267948966, 1.3962634015954636,
                                                                         1.5707963267948966], rtol=1e-15)
    np.testing.assert_allclose([p.torch.travel_angle for p in job.seams], [0.0, 0.17453292519943295,
                                                                           -0.08726646259971647], rtol=1e-15)
    # timing: 30 s, 10 mm/s, 20 s
    assert job.seams[0].duration == pytest.approx(30.0) and job.seams[2].duration == pytest.approx(20.0)
    assert job.seams[1].seam_law.cruise_speed == pytest.approx(0.01)
    assert job.welding_time == pytest.approx(sum(p.duration for p in job.seams))
    assert job.solver.weights.time == 0.5
    tr = job.transit
    assert isinstance(tr, TransitSpec)
    assert (tr.lift_height, tr.retract_distance, tr.min_duration, tr.max_duration, tr.nodes) == (0.04, 0.05, 2.0, 15.0, 12)
    lim = tr.limits
    # 10 deg/s = 0.174533 rad/s; 20 and 45 deg/s^2; the jerk defaults 150 and 300 deg/s^3
    np.testing.assert_allclose(lim.joint_speed, [0.17453293, 0.20943951, 0.20943951, 0.6981317, 0.87266463], rtol=1e-7)
    np.testing.assert_allclose(lim.joint_acceleration, [0.34906585, 0.34906585, 0.34906585, 0.78539816, 0.78539816],
                               rtol=1e-7)
    np.testing.assert_allclose(lim.joint_jerk, [2.61799388, 2.61799388, 2.61799388, 5.23598776, 5.23598776], rtol=1e-7)
    assert (lim.platform_speed, lim.platform_acceleration, lim.platform_jerk) == (0.15, 0.2, 1.0)
    assert lim.yaw_rate == pytest.approx(0.34906585)  # 20 deg/s
    assert lim.yaw_acceleration == pytest.approx(0.52359878)  # 30 deg/s^2, the default
    assert lim.yaw_jerk == pytest.approx(1.57079633)  # 90 deg/s^3
    assert lim.wheel_speed == job.limits.wheel_speed == job.model.platform.wheel_speed_limit


def test_transit_defaults_come_from_the_schema_and_the_robot():
    data = job_data()
    del data["transit"]
    job = job_from_dict(data, JOB)
    tr = job.transit
    assert (tr.lift_height, tr.retract_distance, tr.min_duration, tr.max_duration, tr.nodes) == (0.05, 0.06, 1.0, 20.0, 24)
    np.testing.assert_array_equal(tr.limits.joint_speed, job.model.arm.speed_limits)
    np.testing.assert_allclose(np.rad2deg(tr.limits.joint_acceleration), [30, 30, 30, 60, 60])
    np.testing.assert_allclose(np.rad2deg(tr.limits.joint_jerk), [150, 150, 150, 300, 300])
    assert (tr.limits.platform_speed, tr.limits.platform_acceleration, tr.limits.platform_jerk) == (0.2, 0.2, 1.0)
    np.testing.assert_allclose(np.rad2deg([tr.limits.yaw_rate, tr.limits.yaw_acceleration, tr.limits.yaw_jerk]),
                               [30, 30, 150])
    assert tr.limits.wheel_speed == job.model.platform.wheel_speed_limit
    assert job.solver.weights.time == 0.5


def test_a_seam_of_a_job_is_an_ordinary_problem():
    """Its CSV is found from the job's folder again when it is rebuilt (here: scaled in time)."""
    seam = load_job(JOB).seams[1]
    fast = seam.scaled_in_time(2.0)
    assert fast.duration == pytest.approx(seam.duration / 2, rel=1e-9)
    assert fast.seam.n_segments == 2


def test_job_files_validate_against_the_json_schema():
    schema = json_schema()
    jsonschema.validate(job_data(), schema)
    for change in (lambda d: d.update(seam={"type": "line", "start": [0, 0], "end": [1, 0]}),
                   lambda d: d.update(timing={"duration": 3.0}), lambda d: d.pop("seams")):
        data = job_data()
        change(data)
        with pytest.raises(jsonschema.ValidationError):
            jsonschema.validate(data, schema)


# --- errors ---------------------------------------------------------------------------------------------


def test_several_seams_are_not_one_problem():
    with pytest.raises(ProblemError) as info:
        load_problem(JOB)
    assert str(info.value) == f"{JOB}: a job of 3 seams; plan it as a job (omniwmr_opt.problem.load_job)"


def test_seam_and_seams_together():
    msg = job_error(lambda d: d.update(seam={"type": "line", "start": [0.485, -0.2], "end": [0.485, 0.2]}))
    assert "seam: give seam (one seam) or seams (a job), not both" in msg


@pytest.mark.parametrize("key, value", [("torch", {"work_angle_deg": 90}), ("timing", {"duration": 30.0}),
                                        ("platform", {"path": [[0.0, 0.0]]})])
def test_per_seam_keys_at_the_top_level_of_a_job(key, value):
    msg = job_error(lambda d: d.update({key: value}))
    assert f"{JOB}: {key}: with seams, put {key} in each entry of seams" in msg


def test_transit_without_seams():
    msg = case_error(lambda d: d.update(transit={"lift_height": 0.05}))
    assert f"{CASE}: transit: allowed only with seams" in msg


def test_single_seam_without_timing_or_seam():
    assert case_error(lambda d: d.pop("timing")) == f"{CASE}: timing: Field required"
    assert case_error(lambda d: d.pop("seam")).startswith(f"{CASE}: seam: Field required")


def test_bad_timing_of_an_entry_names_it():
    msg = job_error(lambda d: d["seams"][2]["timing"].update(duration=0.5))
    assert msg.startswith(f"{JOB}: seams[2].timing: duration 0.5 s is too short") and "minimum duration" in msg
    msg = job_error(lambda d: d["seams"][1]["timing"].update(durration=3.0))
    assert msg == f"{JOB}: seams[1].timing.durration: unknown key (check its spelling)"
    msg = job_error(lambda d: d["seams"][0]["timing"].update(travel_speed=0.01))
    assert msg.startswith(f"{JOB}: seams[0].timing: Value error, give exactly one of duration")


def test_errors_of_shared_sections_are_not_put_on_an_entry():
    msg = job_error(lambda d: d.update(mount={"offset": [0.5, 0.0]}))
    assert msg.startswith(f"{JOB}: mount.offset [0.5, 0.0] m lies outside") and "seams[" not in msg


def test_transit_durations_must_be_ordered():
    msg = job_error(lambda d: d["transit"].update(min_duration=30.0))
    assert "transit: Value error, max_duration 15.0 s must exceed min_duration 30.0 s" in msg


def test_retract_too_short_for_the_lift_at_a_seam_end():
    # seam 0 at a 45 deg work angle: 0.05 m along the axis rises 0.05 sin 45 = 0.0354 m < 0.04 m;
    # it needs 0.04 / sin 45 = 0.05657 m
    msg = job_error(lambda d: d["seams"][0]["torch"].update(work_angle_deg=45))
    assert "seams[0] (front): at its end the torch is tilted 45.0 deg from vertical" in msg
    assert "raises the tip 0.03536 m, less than transit.lift_height 0.04 m" in msg
    assert msg.endswith("transit.retract_distance must be at least 0.05657 m")


def test_retract_too_short_for_the_lift_at_a_seam_start():
    # seam 1 (corner) leans 80 deg across and 40 deg along: the axis points down by cos 40 sin 80 = 0.7544;
    # its start (it is not the first seam) needs 0.04 / 0.7544 m
    need = 0.04 / (math.cos(math.radians(40)) * math.sin(math.radians(80)))
    tilt = math.degrees(math.acos(math.cos(math.radians(40)) * math.sin(math.radians(80))))
    msg = job_error(lambda d: d["seams"][1]["torch"].update(travel_angle_deg=40))
    assert f"seams[1] (corner): at its start the torch is tilted {tilt:.1f} deg" in msg
    assert msg.endswith(f"at least {need:.4g} m") and f"{need:.4g}" == "0.05302"
    # the last seam's start; an unnamed entry is named by its index only
    msg = job_error(lambda d: d["seams"][2]["torch"].update(work_angle_deg=50, travel_angle_deg=0))
    assert f"{JOB}: seams[2]: at its start" in msg and msg.endswith(f"at least {0.04 / math.sin(math.radians(50)):.4g} m")


def test_a_job_of_one_seam_has_no_transit_to_lift():
    data = job_data()
    data["seams"] = data["seams"][:1]
    data["seams"][0]["torch"]["work_angle_deg"] = 45  # would need 0.05657 m between seams
    job = job_from_dict(data, JOB)
    assert job.single and job.transit is None and job.seams[0].name == "job_bracket"


def test_transit_joint_speed_above_the_robots_limit():
    msg = job_error(lambda d: d["transit"]["limits"].update(joint_speed_deg_s=[10, 12, 30, 40, 50]))
    assert msg == f"{JOB}: transit.limits.joint_speed_deg_s[2]: 30 deg/s exceeds q3's joint speed limit 26.3 deg/s"


def test_transit_wheel_speed_above_the_robots_limit():
    msg = job_error(lambda d: d["transit"]["limits"].update(wheel_speed=12.5))
    assert msg == f"{JOB}: transit.limits.wheel_speed: 12.5 rad/s exceeds the wheel speed limit 10 rad/s"


# --- check ----------------------------------------------------------------------------------------------


def test_describe_job_of_one_seam_is_describe_problem():
    assert describe_job(load_job(CASE)) == describe_problem(load_problem(CASE))


def test_describe_job_lists_seams_and_transits():
    job = load_job(JOB)
    text = describe_job(job)
    for i, label in enumerate(["front", "corner", "job_bracket.seam2"]):
        assert f"\nseam {i} ({label}):\n" in text
    assert "length 160.0 mm, 1 corner(s)" in text and "torch: work 80.0 deg, travel 10.0 deg" in text
    assert "lift height 40.0 mm" in text and "retract/approach 50.0 mm" in text and "[2, 15] s" in text
    assert "joint speed [10, 12, 12, 40, 50] deg/s" in text and "yaw rate 20 deg/s" in text
    # transit 0: from 50 mm above seam 0's end straight up (vertical torch) to 50 mm back along seam 1's
    # torch axis from its start (tangent +x, work 80, travel 10: up = cos10 (sin80 z + cos80 y) - sin10 x)
    c10, s10, c80, s80 = (f(math.radians(a)) for f, a in ((math.cos, 10), (math.sin, 10), (math.cos, 80), (math.sin, 80)))
    retract = np.array([0.485, -0.05, H + 0.05])
    approach = np.array([0.44 - 0.05 * s10, -0.02 + 0.05 * c10 * c80, H + 0.05 * c10 * s80])
    assert f"transit 0 (seam 0 -> seam 1): {np.linalg.norm(approach - retract):.3f} m straight" in text
    assert "transit 1 (seam 1 -> seam 2): " in text and "transit 2" not in text

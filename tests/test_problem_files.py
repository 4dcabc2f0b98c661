"""Problem files: the shipped ones validate (also against the published JSON Schema), bad ones fail
with one line naming the file and the field, exit code 2, and nothing written."""

import json
from pathlib import Path

import jsonschema
import pytest
import yaml

from omniwmr_opt.cli import main
from omniwmr_opt.problem import load_job, json_schema, load_problem

PROBLEMS = sorted(Path(__file__).resolve().parents[1].joinpath("problems").glob("*.yaml"))
CASE = PROBLEMS[0].parent / "case1_straight_440.yaml"


def test_published_schema_is_current():
    committed = json.loads((PROBLEMS[0].parent / "problem.schema.json").read_text())
    assert committed == json_schema()


@pytest.mark.parametrize("path", PROBLEMS, ids=lambda p: p.stem)
def test_shipped_problems_validate(path):
    data = yaml.safe_load(path.read_text())
    jsonschema.validate(data, json_schema())  # an independent validator agrees with ours
    job = load_job(path)
    assert job.name == path.stem
    assert all(p.duration > 0 and p.seam.length > 0 for p in job.seams)
    if job.single:
        assert load_problem(path).name == path.stem


def mutated(tmp_path, change, text=None):
    """Write a copy of case 1a with ``change`` applied to its mapping (or raw ``text``)."""
    path = tmp_path / "bad.yaml"
    if text is not None:
        path.write_text(text)
        return path
    data = yaml.safe_load(CASE.read_text())
    change(data)
    path.write_text(yaml.safe_dump(data))
    return path


def set_in(keys, value):
    def change(data):
        d = data
        for k in keys[:-1]:
            d = d[k]
        d[keys[-1]] = value
    return change


BAD = {
    "malformed_yaml": (None, "name: x\nseam: [1, 2\n", "malformed YAML at line"),
    "misspelled_key": (lambda d: d["timing"].update(durration=72.0), None, "timing.durration: unknown key"),
    "unknown_top_key": (lambda d: d.update(platfrom={}), None, "platfrom: unknown key"),
    "wrong_type": (set_in(["timing", "duration"], "fast"), None, "timing.duration: Input should be a valid number"),
    "units_in_string": (set_in(["timing", "duration"], "72 s"), None, "timing.duration: Input should be a valid number"),
    "degrees_under_radian_key": (lambda d: d["torch"].update(work_angle=45.0, work_angle_deg=None), None,
                                 "work_angle = 45.0 is in radians and looks like degrees; write work_angle_deg"),
    "non_positive_duration": (set_in(["timing", "duration"], -3.0), None, "timing.duration: Input should be greater than 0"),
    "nan": (set_in(["workpiece", "height"], float("nan")), None, "workpiece.height"),
    "inf": (set_in(["timing", "max_jerk"], float("inf")), None, "timing.max_jerk"),
    "empty_seam": (set_in(["seam"], {"type": "polyline", "points": []}), None, "seam.polyline.points"),
    "self_intersecting_seam": (set_in(["seam"], {"type": "polyline",
                                                 "points": [[0.45, -0.1], [0.52, 0.1], [0.52, -0.1], [0.45, 0.1]]}),
                               None, "seam: "),
    "missing_section": (lambda d: d.pop("timing"), None, "timing: Field required"),
    "both_duration_and_speed": (lambda d: d["timing"].update(travel_speed=0.01), None, "give exactly one of duration"),
    "too_short_duration": (set_in(["timing", "duration"], 0.5), None, "timing: "),
}


@pytest.mark.parametrize("kind", BAD)
def test_bad_problem_exit_2_one_line_nothing_written(tmp_path, capsys, kind):
    change, text, message = BAD[kind]
    path = mutated(tmp_path, change, text)
    out = tmp_path / "results"
    assert main(["solve", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "Traceback" not in err
    assert str(path) in err and message in err, err
    assert not out.exists()


def test_self_intersection_names_segments(tmp_path, capsys):
    """The polyline (0.45, −0.1) → (0.52, 0.1) → (0.52, −0.1) → (0.45, 0.1) has segments 0, 1, 2; the
    diagonals 0 and 2 cross at (0.485, 0) (segment 1 only touches each at a shared end point)."""
    path = mutated(tmp_path, BAD["self_intersecting_seam"][0])
    assert main(["check", str(path)]) == 2
    captured = capsys.readouterr()
    assert "segments 0 and 2 intersect" in captured.err, captured.err
    assert captured.err.count("\n") == 1 and str(path) in captured.err
    assert captured.out == ""


def test_unreachable_seam_names_point_and_distance(tmp_path, capsys):
    """The paper's method alone cannot leave its given path: it names the seam point and the distance.
    (With the optimizer, which moves the platform, such a problem still plans: see test_basins.)"""
    path = mutated(tmp_path, set_in(["seam"], {"type": "line", "start": [0.485, -0.22], "end": [0.70, 0.22]}))
    out = tmp_path / "results"
    assert main(["solve", str(path), "--planner", "baseline", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "seam point at s =" in err and "mm beyond the arm's reach" in err and "targets out of reach" in err
    assert not out.exists()


def test_check_describes_without_solving(capsys, tmp_path):
    assert main(["check", str(CASE)]) == 0
    text = capsys.readouterr().out
    assert "length 440.0 mm" in text and "72.00 s" in text and "reach margin along the seam" in text

"""A URDF arm whose limits or inertias are missing is refused, naming the joint or link and the key that
supplies it, never treated as unlimited or massless; from a problem file the CLI exits 2 with one line."""

import contextlib
import io
from pathlib import Path

import pytest
import yaml

from omniwmr_opt.cli import main
from omniwmr_opt.errors import ModelError, ProblemError
from omniwmr_opt.model import load_robot_model
from omniwmr_opt.problem import load_problem

ARMS = Path(__file__).resolve().parents[1] / "problems" / "arms"
PROBLEMS = ARMS.parent
TOOL = {"tip": [0.0, 0.0, 0.15], "axis": [0.0, 0.0, 1.0], "mass": 0.8, "com": [0.0, 0.0, 0.07]}
UR5 = (ARMS / "ur5.urdf").read_text()
ELBOW_LIMIT = '<limit effort="150.0" lower="-3.14159265359" upper="3.14159265359" velocity="3.15"/>'
FOREARM_INERTIAL = """    <inertial>
      <mass value="2.275"/>
      <origin rpy="0 0 0" xyz="0.0 0.0 0.25"/>
      <inertia ixx="0.049443313556" ixy="0.0" ixz="0.0" iyy="0.049443313556" iyz="0.0" izz="0.004095"/>
    </inertial>
"""

BROKEN = {
    "missing_effort": (ELBOW_LIMIT, '<limit lower="-3.14159265359" upper="3.14159265359" velocity="3.15"/>'),
    "zero_velocity": (ELBOW_LIMIT, '<limit effort="150.0" lower="-3.14159265359" upper="3.14159265359" velocity="0"/>'),
    "no_inertia": (FOREARM_INERTIAL, ""),
    "negative_mass": ('<mass value="2.275"/>', '<mass value="-2.275"/>'),
}
EXPECTED = {
    "missing_effort": ("joint 'elbow_joint'", "effort", "arm.limits.elbow_joint.effort"),
    "zero_velocity": ("joint 'elbow_joint'", "velocity", "arm.limits.elbow_joint.velocity"),
    "no_inertia": ("link 'forearm_link'", "no mass", "arm.inertias.forearm_link"),
    "negative_mass": ("link 'forearm_link'", "negative mass", "arm.inertias.forearm_link"),
}
SUPPLIES = {
    "missing_effort": {"limits": {"elbow_joint": {"effort": 150.0}}},
    "zero_velocity": {"limits": {"elbow_joint": {"velocity": 3.15}}},
    "no_inertia": {"inertias": {"forearm_link": {"mass": 2.275, "com": [0, 0, 0.25],
                                                 "inertia": [0.0494, 0.0494, 0.0041, 0, 0, 0]}}},
}
SUPPLIES["negative_mass"] = SUPPLIES["no_inertia"]


def broken_ur5(tmp_path, kind) -> Path:
    old, new = BROKEN[kind]
    assert old in UR5
    path = tmp_path / f"ur5_{kind}.urdf"
    path.write_text(UR5.replace(old, new))
    return path


def arm_spec(path, **extra):
    return {"urdf": path.name, "base_link": "base_link", "tip_link": "tool0", "tool": TOOL, **extra}


@pytest.mark.parametrize("kind", sorted(BROKEN))
def test_model_refuses_and_names_the_key(tmp_path, kind):
    path = broken_ur5(tmp_path, kind)
    with pytest.raises(ModelError) as err:
        load_robot_model(arm=arm_spec(path), arm_base_dir=tmp_path)
    message = str(err.value)
    assert "\n" not in message
    for part in EXPECTED[kind]:
        assert part in message
    # the key the message names supplies what the file lacks
    model = load_robot_model(arm=arm_spec(path, **SUPPLIES[kind]), arm_base_dir=tmp_path)
    assert model.arm.n_joints == 6


def problem_file(tmp_path, urdf: Path) -> Path:
    data = yaml.safe_load((PROBLEMS / "case1_straight_440.yaml").read_text())
    data["robot"] = {"arm": arm_spec(urdf)}
    path = tmp_path / "problem.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.parametrize("kind", sorted(BROKEN))
def test_cli_exits_2_with_one_line(tmp_path, kind, capsys):
    problem = problem_file(tmp_path, broken_ur5(tmp_path, kind))
    code = main(["export-urdf", str(problem), "-o", str(tmp_path / "out.urdf")])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("omniwmr-opt: error: ")
    for part in EXPECTED[kind]:
        assert part in err


def test_problem_reads_the_urdf_relative_to_itself(tmp_path):
    (tmp_path / "arms").mkdir()
    (tmp_path / "arms" / "ur5.urdf").write_text(UR5)
    data = yaml.safe_load((PROBLEMS / "case1_straight_440.yaml").read_text())
    data["robot"] = {"arm": {**arm_spec(Path("ur5.urdf")), "urdf": "arms/ur5.urdf"}}
    path = tmp_path / "problem.yaml"
    path.write_text(yaml.safe_dump(data))
    problem = load_problem(path)
    assert problem.model.arm.n_joints == 6
    assert problem.limits.joint_torque.tolist() == [150.0, 150.0, 150.0, 28.0, 28.0, 28.0]
    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer):
        assert main(["export-urdf", str(path), "-o", str(tmp_path / "out.urdf")]) == 0
    assert '<joint name="q6" type="revolute">' in (tmp_path / "out.urdf").read_text()


def test_five_joint_limits_for_a_six_joint_arm_are_refused(tmp_path):
    data = yaml.safe_load((PROBLEMS / "case1_straight_440.yaml").read_text())
    data["robot"] = {"arm": {**arm_spec(Path("ur5.urdf")), "urdf": str(ARMS / "ur5.urdf")}}
    data["limits"] = {"joint_torque": [10.0] * 5}
    path = tmp_path / "problem.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ProblemError, match=r"limits.joint_torque: 5 values for an arm of 6 joints"):
        load_problem(path)


def test_model_yaml_names_its_urdf_relative_to_itself(tmp_path):
    """A model file whose arm is a URDF: the path is the model file's, the platform its own."""
    from omniwmr_opt.model import DEFAULT_MODEL_PATH

    data = yaml.safe_load(DEFAULT_MODEL_PATH.read_text())
    del data["torch"]
    data["name"] = "ur5_on_my_platform"
    data["arm"] = {"urdf": "arms/ur5.urdf", "base_link": "base_link", "tip_link": "tool0", "tool": TOOL,
                   "limits": {"wrist_3_joint": {"lower": -3.0, "upper": 3.0}}}
    (tmp_path / "arms").mkdir()
    (tmp_path / "arms" / "ur5.urdf").write_text(UR5)
    path = tmp_path / "model.yaml"
    path.write_text(yaml.safe_dump(data))
    model = load_robot_model(path)
    assert model.name == "ur5_on_my_platform" and model.torch is None
    assert model.arm.position_limits[-1].tolist() == [-3.0, 3.0]
    assert model.total_mass == pytest.approx(model.platform.mass + model.arm.mass + TOOL["mass"])
    data["torch"] = {"mass": 0.8, "com_from_flange": 0.06, "inertia": [0.001, 0.001, 0.0001],
                     "tcp_from_flange": 0.13, "rated_payload": 1.0}
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ModelError, match="torch: .*URDF arm's torch is its arm.tool"):
        load_robot_model(path)

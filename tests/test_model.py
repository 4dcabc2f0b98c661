"""The robot model file: totals, derived limits, overrides and clear errors."""

import numpy as np
import pytest

from omniwmr_opt.errors import ModelError
from omniwmr_opt.model import load_robot_model


def test_arm_totals_manual_weight(model):
    assert model.arm.mass == pytest.approx(10.8, abs=1e-9)  # SCORBOT manual: 10.8 kg


def test_torque_limits_follow_drive_data(model):
    d = model.arm.drives
    np.testing.assert_allclose(model.arm.torque_limits, 0.106 * np.array(d.gear_ratios) * d.efficiency)
    assert model.arm.torque_limits[1] == pytest.approx(0.106 * 127.1 * 3.6 * 0.6, rel=1e-3)


def test_overrides_merge_and_validate():
    m = load_robot_model(overrides={"torch": {"mass": 0.5}, "mount_offset": [0.0, 0.1]})
    assert m.torch.mass == 0.5 and m.mount_offset == (0.0, 0.1)
    assert m.torch.tcp_from_flange == load_robot_model().torch.tcp_from_flange


@pytest.mark.parametrize("overrides, message", [
    ({"torch": {"mas": 0.5}}, "torch.mas: unknown key"),
    ({"platform": {"wheel_radius": -0.1}}, "platform.wheel_radius: Input should be greater than 0"),
    ({"platform": {"wheel_radius": "big"}}, "platform.wheel_radius"),
    ({"mount_offset": [0.5, 0.0]}, "mount_offset x = 0.5 m lies outside mount_bounds.x"),
    ({"arm": {"base": {"inertia": [1.0, 0.1, 0.1, 0, 0, 0]}}}, "triangle inequality"),
    ({"gravity": float("nan")}, "gravity"),
])
def test_bad_model_values_are_named(overrides, message):
    with pytest.raises(ModelError, match=message.replace("(", r"\(")) as err:
        load_robot_model(overrides=overrides)
    assert "scorbot_er4_mecanum.yaml" in str(err.value)

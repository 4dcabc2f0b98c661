"""The robot model file: the cited datasheet numbers, derived limits, overrides and clear errors."""

import numpy as np
import pytest

from omniwmr_opt.errors import ModelError
from omniwmr_opt.model import load_robot_model


# The datasheet / source numbers the model YAML cites (shared/reference/parameters.md, section in brackets),
# written here as literals so a typo in the YAML or a changed formula fails a test.


def test_dh_table_is_the_usna_table(model):
    """[1a] ScorDHtable.m, mm: d = 349, 0, 0, 0, 145.125; a = 16, 221, 221, 0, 0; α = π/2, 0, 0, π/2, 0;
    θ offsets 0, 0, 0, π/2, 0."""
    dh = model.arm.dh
    np.testing.assert_allclose([r.d for r in dh], [0.349, 0.0, 0.0, 0.0, 0.145125], atol=1e-12)
    np.testing.assert_allclose([r.a for r in dh], [0.016, 0.221, 0.221, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose([r.alpha for r in dh], [np.pi / 2, 0.0, 0.0, np.pi / 2, 0.0], atol=1e-12)
    np.testing.assert_allclose([r.theta_offset for r in dh], [0.0, 0.0, 0.0, np.pi / 2, 0.0], atol=1e-12)


def test_travel_and_speed_limits_are_the_manual_values(model):
    """[1b] manual travel ±155, +130/−35, ±130, ±130, ±570 deg; datasheet speeds 20, 26.3, 26.3, 83, 106 deg/s."""
    np.testing.assert_allclose(model.arm.position_limits_deg,
                               [[-155, 155], [-35, 130], [-130, 130], [-130, 130], [-570, 570]])
    np.testing.assert_allclose(model.arm.position_limits[0], [-2.7052603, 2.7052603], rtol=1e-7)  # 155° in rad
    np.testing.assert_allclose(model.arm.speed_limits_deg_s, [20.0, 26.3, 26.3, 83.0, 106.0])
    np.testing.assert_allclose(model.arm.speed_limits[0], 0.34906585, rtol=1e-7)  # 20°/s in rad/s


def test_gear_ratios_are_the_manuals_gearheads_times_final_stages(model):
    """[1c] gearheads 127.1:1 (motors 1–3) and 65.5:1 (motors 4–5); final stages base 120/24 = 5,
    shoulder/elbow 72/20 = 3.6, wrist 23/12: 635.5, 457.56, 457.56, 125.54, 125.54."""
    d = model.arm.drives
    np.testing.assert_allclose(d.gear_ratios, [635.5, 457.56, 457.56, 125.54, 125.54], rtol=1e-12)
    np.testing.assert_allclose(d.gear_ratios, [127.1 * 120 / 24, 127.1 * 72 / 20, 127.1 * 72 / 20,
                                               65.5 * 23 / 12, 65.5 * 23 / 12], rtol=5e-5)
    assert d.differential_joints == (4, 5)  # pitch and roll share motors 4 and 5 [1a]


def test_torque_limits_follow_drive_data(model):
    """[1c] motor stall torque 15 oz·in = 15 × 0.0070615518 N·m = 0.10592 ≈ 0.106 N·m; with η = 0.6 (in the
    suggested 0.5–0.7) the link-side limits are
        base          0.106 × 635.5  × 0.6 = 40.4178 N·m
        shoulder/elbow 0.106 × 457.56 × 0.6 = 29.1008 N·m
        pitch/roll    0.106 × 125.54 × 0.6 =  7.9843 N·m (one wrist motor each)."""
    d = model.arm.drives
    assert d.motor_stall_torque == pytest.approx(15 * 0.0070615518, rel=1e-3)
    assert d.motor_stall_torque == 0.106
    assert 0.5 <= d.efficiency <= 0.7 and d.efficiency == 0.6
    np.testing.assert_allclose(model.arm.torque_limits, [40.4178, 29.100816, 29.100816, 7.984344, 7.984344],
                               rtol=1e-6)
    # parameters.md's ideal stall torques at the joint (η = 1): base ≈ 67, shoulder/elbow ≈ 48–54, wrist ≈ 13 N·m
    ideal = model.arm.torque_limits / d.efficiency
    assert ideal[0] == pytest.approx(67.0, abs=0.5)
    assert 48.0 <= ideal[1] == ideal[2] <= 54.0
    assert ideal[3] == ideal[4] == pytest.approx(13.0, abs=0.5)


def test_link_masses_are_the_cad_values_and_the_arm_weighs_the_manuals_10_8_kg(model):
    """[1d] AnagramaUPP CAD: base 5.644, body 0.761, upper arm 0.451, forearm 0.335, wrist 0.440, gripper
    0.115 kg (7.746 kg); the manual's 10.8 kg [1b] minus 7.746 kg = 3.054 kg as five motors of 0.6108 kg."""
    arm = model.arm
    assert arm.base.mass == 5.644
    np.testing.assert_allclose([link.mass for link in arm.links], [0.761, 0.451, 0.335, 0.440, 0.115], rtol=1e-12)
    np.testing.assert_allclose([m.mass for m in arm.motors], [(10.8 - 7.746) / 5] * 5, rtol=1e-12)
    np.testing.assert_allclose([m.mass for m in arm.motors], [0.6108] * 5, rtol=1e-12)
    assert arm.mass == pytest.approx(10.8, abs=1e-9)  # SCORBOT manual: 10.8 kg
    # CAD centres of mass (mm, link frame) and principal inertias, e.g. the upper arm (105.4, 0, 16.2)
    np.testing.assert_allclose(arm.links[1].com, [0.1054, 0.0, 0.0162], atol=1e-12)
    np.testing.assert_allclose(arm.base.com, [0.0006, 0.0, 0.0861], atol=1e-12)
    np.testing.assert_allclose(arm.base.inertia[:3], [0.0316, 0.0316, 0.0269], atol=1e-12)
    assert model.torch.rated_payload == 1.0  # manual: 1 kg payload including gripper


def test_platform_is_the_suggested_default(model):
    """[2e] m = 30 kg, 0.60 × 0.45 m, I_z = 30·(0.60² + 0.45²)/12 = 1.40625 kg·m², r = 0.076 m, lx = 0.25 m,
    ly = 0.20 m (k = 0.45 m), wheels 1.5 kg with I_w = 0.003 kg·m²; [2c] C_rr 0.02–0.03, viscous
    0.01 N·m·s/rad. Robot mass 30 + 4·1.5 + 10.8 + 0.8 (torch) = 47.6 kg."""
    p = model.platform
    assert (p.chassis_mass, tuple(p.footprint)) == (30.0, (0.60, 0.45))
    assert p.chassis_inertia_z == pytest.approx(1.40625, abs=1e-12)
    assert (p.wheel_radius, p.lx, p.ly, p.wheel_mass, p.wheel_spin_inertia) == (0.076, 0.25, 0.20, 1.5, 0.003)
    assert p.k == pytest.approx(0.45, abs=1e-12)
    assert 0.02 <= p.rolling_resistance <= 0.03 and p.rolling_resistance == 0.025
    assert p.viscous_damping == 0.01
    assert model.total_mass == pytest.approx(47.6, abs=1e-9)
    assert tuple(model.mount_offset) == (0.125, 0.0)  # the seed paper's 0.125 m offset [2e]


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

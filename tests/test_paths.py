"""Seam geometry and jerk-limited time laws: checks against closed-form truths."""

from __future__ import annotations

import numpy as np
import pytest

from omniwmr_opt.paths import (
    ArcSegment,
    LineSegment,
    Seam,
    arc_seam,
    line_seam,
    make_segment_trajectory,
    polyline_seam,
    rest_to_rest,
    sample_seam,
    seam_distance,
    stationary,
    torch_angles,
    torch_axis,
)

Z = np.array([0.0, 0.0, 1.0])


def mixed_seam() -> Seam:
    """Line along +x, a tangent CCW quarter arc, then a line leaving the arc at a corner."""
    line1 = LineSegment([0.0, 0.0, 0.02], [0.3, 0.0, 0.02])
    arc = ArcSegment([0.3, 0.1, 0.02], 0.1, -np.pi / 2, np.pi / 2)
    line2 = LineSegment(arc.end, arc.end + np.array([-0.1, 0.2, 0.0]))
    return Seam((line1, arc, line2))


# --------------------------------------------------------------------------- seam geometry


@pytest.mark.parametrize("radius, sweep", [(0.1, np.pi / 2), (0.25, -1.3), (0.05, 2 * np.pi)])
def test_arc_length_is_radius_times_sweep(radius, sweep):
    seam = arc_seam([0.1, -0.2, 0.3], radius, 0.4, sweep)
    assert seam.length == pytest.approx(radius * abs(sweep), rel=1e-14)
    # The end point is where the polar angle start_angle + sweep puts it.
    end = seam.point(seam.length)
    assert np.allclose(end, [0.1 + radius * np.cos(0.4 + sweep), -0.2 + radius * np.sin(0.4 + sweep), 0.3])


def test_polyline_length_is_sum_of_chords():
    pts = np.array([[0, 0, 0], [0.3, 0.4, 0], [0.3, 0.4, 0.12], [1.0, 0.4, 0.12]], dtype=float)
    seam = polyline_seam(pts)
    chords = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    assert np.allclose(seam.segment_lengths, [0.5, 0.12, 0.7])
    assert seam.length == pytest.approx(chords.sum(), rel=1e-14)
    assert np.allclose(seam.segment_starts, [0.0, 0.5, 0.62])


def test_tangent_is_unit_and_the_derivative_of_point():
    seam = mixed_seam()
    s = np.linspace(0, seam.length, 2001)
    # Stay clear of the boundaries, where the derivative is one-sided.
    edges = np.concatenate([seam.segment_starts, [seam.length]])
    s = s[np.min(np.abs(s[:, None] - edges[None]), axis=1) > 1e-4]
    h = 1e-6
    fd = (seam.point(s + h) - seam.point(s - h)) / (2 * h)
    tan = seam.tangent(s)
    assert tan.shape == (len(s), 3)
    assert np.allclose(np.linalg.norm(tan, axis=1), 1.0, atol=1e-14)
    assert np.allclose(fd, tan, atol=1e-7)


def test_points_at_segment_starts_and_boundary_ownership():
    seam = mixed_seam()
    starts = np.array([seg.start for seg in seam.segments])
    assert np.allclose(seam.point(seam.segment_starts), starts, atol=1e-15)
    assert np.allclose(seam.point(seam.length), seam.segments[-1].end, atol=1e-15)
    # s at a boundary belongs to the later segment: its tangent is the later segment's start tangent.
    assert np.allclose(seam.tangent(seam.segment_starts[2]), seam.segments[2].tangent(0.0))
    assert np.allclose(seam.tangent(seam.length), seam.segments[2].tangent(seam.segments[2].length))
    # Clipping outside [0, length].
    assert np.allclose(seam.point([-1.0, seam.length + 1.0]), [starts[0], seam.segments[-1].end])


def test_arc_direction_and_tangent():
    seam = arc_seam([0, 0, 0.1], 0.2, 0.0, -np.pi)  # clockwise half turn from +x
    assert np.allclose(seam.point(0.0), [0.2, 0, 0.1])
    assert np.allclose(seam.tangent(0.0), [0, -1, 0])
    assert np.allclose(seam.point(seam.length / 2), [0, -0.2, 0.1])


def test_corners():
    square = polyline_seam([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]])
    assert square.corners().tolist() == [1, 2]
    # Line 0 → arc 1 is tangent-continuous; arc 1 → line 2 is a corner.
    assert mixed_seam().corners().tolist() == [2]
    assert polyline_seam([[0, 0, 0], [1, 0, 0], [2, 0, 0]]).corners().tolist() == []
    assert line_seam([0, 0, 0], [1, 0, 0]).corners().tolist() == []


def test_bow_tie_raises_naming_segments():
    with pytest.raises(ValueError, match="segments 0 and 2"):
        polyline_seam([[0, 0, 0], [1, 1, 0], [1, 0, 0], [0, 1, 0]])


def test_other_self_intersections_raise():
    # Folding straight back over the previous segment.
    with pytest.raises(ValueError, match="segments 0 and 1"):
        polyline_seam([[0, 0, 0], [1, 0, 0], [0.5, 0, 0]])
    # A line crossing an earlier arc (non-adjacent).
    arc = ArcSegment([0, 0, 0], 0.1, 0.0, 1.5 * np.pi)
    down = LineSegment(arc.end, arc.end + [0.0, 0.05, 0.0])
    across = LineSegment(down.end, [0.0, 0.3, 0.0])  # crosses the arc at (0, 0.1)
    with pytest.raises(ValueError, match="segments 0 and 2"):
        Seam((arc, down, across))
    # Crossing in the XY projection counts even at different heights.
    with pytest.raises(ValueError, match="segments 0 and 2"):
        polyline_seam([[0, 0, 0], [1, 1, 0], [1, 0, 0.5], [0, 1, 0.5]])
    # Past a vertical segment, going back over the same XY line is a crossing too.
    with pytest.raises(ValueError, match="segments 0 and 2"):
        polyline_seam([[0, 0, 0], [1, 0, 0], [1, 0, 0.1], [0.5, 0, 0.1]])
    # Ending on an earlier segment's XY track (a T-junction) counts as touching.
    with pytest.raises(ValueError, match="segments 0 and 2"):
        polyline_seam([[0, 0, 0], [1, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.2]])


def test_closed_and_touching_seams_are_accepted():
    square = polyline_seam([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 0]])
    assert square.closed
    circle = Seam((ArcSegment([0, 0, 0], 0.1, 0.0, np.pi), ArcSegment([0, 0, 0], 0.1, np.pi, np.pi)))
    assert circle.length == pytest.approx(2 * np.pi * 0.1)
    # Vertical steps: the segments on either side meet at the step's XY point.
    polyline_seam([[0, 0, 0], [0.3, 0, 0], [0.3, 0, 0.05], [0.3, 0, 0.1], [0.3, 0.2, 0.1]])
    # An arc followed by a line that leaves it tangentially.
    arc = ArcSegment([0, 0, 0], 0.1, -np.pi / 2, np.pi)
    Seam((arc, LineSegment(arc.end, arc.end + [-0.3, 0.0, 0.0])))


def test_concatenate():
    first = line_seam([0, 0, 0], [0.2, 0, 0])
    second = arc_seam([0.2, 0.1, 0], 0.1, -np.pi / 2, np.pi)
    both = Seam.concatenate(first, second)
    assert both.n_segments == 2
    assert both.length == pytest.approx(0.2 + 0.1 * np.pi)
    with pytest.raises(ValueError, match="gap"):
        Seam.concatenate(second, first)


def test_gap_raises_with_indices_and_mm():
    a = LineSegment([0, 0, 0], [1, 0, 0])
    b = LineSegment([1.002, 0, 0], [2, 0, 0])
    with pytest.raises(ValueError, match=r"segment 0 .* segment 1 .*gap of 2 mm"):
        Seam((a, b))


def test_empty_and_zero_length_raise():
    with pytest.raises(ValueError, match="at least one segment"):
        Seam(())
    with pytest.raises(ValueError, match="segment 1 has length"):
        polyline_seam([[0, 0, 0], [1, 0, 0], [1, 0, 0], [2, 0, 0]])
    with pytest.raises(ValueError, match="at least 2 points"):
        polyline_seam([[0, 0, 0]])
    with pytest.raises(ValueError, match="radius"):
        ArcSegment([0, 0, 0], 0.0, 0.0, 1.0)


def test_sample_seam_contains_boundaries_and_is_uniform_per_segment():
    seam = polyline_seam([[0, 0, 0], [0.1, 0, 0], [0.1, 0.9, 0], [0.4, 0.9, 0]])
    s = sample_seam(seam, 14)
    assert len(s) == 14 and s[0] == 0.0 and s[-1] == seam.length
    assert np.all(np.diff(s) > 0)
    assert set(seam.segment_starts.tolist()) <= set(s.tolist())
    # Spacing is constant inside each segment, and the widest spacing is the minimax value: 13
    # intervals over lengths (0.1, 0.9, 0.3) → (1, 9, 3) intervals of 0.1 m.
    assert np.allclose(np.diff(s), 0.1)
    with pytest.raises(ValueError, match="at least 4 samples"):
        sample_seam(seam, 3)
    s = sample_seam(mixed_seam(), 50)
    assert len(s) == 50 and set(mixed_seam().segment_starts.tolist()) <= set(s.tolist())


# --------------------------------------------------------------------------- torch axis


def test_torch_axis_straight_down():
    t = np.array([[1.0, 0, 0], [0, 1.0, 0]])
    axis = torch_axis(t, Z, np.pi / 2, 0.0)
    assert np.allclose(axis, [[0, 0, -1], [0, 0, -1]], atol=1e-15)


def test_torch_axis_broadcasts_one_frame_over_many_angles():
    work = np.linspace(0.3, 2.8, 6)
    axis = torch_axis([2.0, 0, 0], Z, work, 0.0)
    assert axis.shape == (6, 3)
    assert np.allclose(torch_angles(axis, [1.0, 0, 0], Z)[0], work)


def test_torch_axis_push_angle():
    t = np.array([np.cos(0.3), np.sin(0.3), 0.0])
    axis = torch_axis(t, Z, np.pi / 2, np.deg2rad(10.0))
    assert np.linalg.norm(axis) == pytest.approx(1.0)
    assert axis[0] @ t == pytest.approx(np.sin(np.deg2rad(10.0)), rel=1e-12)
    assert axis[0, 2] < 0


def test_torch_axis_work_angle_tilts_toward_binormal():
    # Work 45° tilts the torch body toward b = n × t; the axis then has a -b component.
    t = np.array([1.0, 0, 0])
    axis = torch_axis(t, Z, np.pi / 4, 0.0)[0]
    b = np.cross(Z, t)
    assert np.allclose(axis, -(np.sin(np.pi / 4) * Z + np.cos(np.pi / 4) * b))


def test_torch_angles_round_trip():
    rng = np.random.default_rng(1)
    n = 500
    tang = rng.normal(size=(n, 3))
    tang[:, 2] = 0.0
    normal = np.tile(Z, (n, 1))
    work = rng.uniform(0.05, np.pi - 0.05, n)
    travel = rng.uniform(-1.2, 1.2, n)
    axis = torch_axis(tang, normal, work, travel)
    assert np.allclose(np.linalg.norm(axis, axis=1), 1.0)
    w, tr = torch_angles(axis, tang, normal)
    assert np.allclose(w, work, atol=1e-12)
    assert np.allclose(tr, travel, atol=1e-12)


# --------------------------------------------------------------------------- seam distance


def test_seam_distance_zero_on_seam():
    seam = mixed_seam()
    s = np.linspace(0, seam.length, 301)
    assert np.max(seam_distance(seam.point(s), seam)) < 1e-12


def test_seam_distance_known_offsets():
    line = line_seam([0, 0, 0], [0.44, 0, 0])
    d = seam_distance([[0.2, 0, 0.003], [0.5, 0, 0], [-0.003, 0.004, 0]], line)
    assert np.allclose(d, [0.003, 0.06, 0.005], atol=1e-15)
    arc = arc_seam([0.1, 0.2, 0.05], 0.1, 0.0, np.pi / 2)
    th = 0.7
    radial = np.array([np.cos(th), np.sin(th), 0.0])
    pts = np.array([[0.1, 0.2, 0.05] + 0.102 * radial,  # 2 mm radially outside
                    [0.1, 0.2, 0.05] + 0.098 * radial + [0, 0, 0.004],  # 2 mm inside, 4 mm up
                    [0.1, 0.2, 0.05],  # the centre: r away from every arc point
                    [0.2, 0.15, 0.05]])  # beyond the start: nearest is the start point (0.2, 0.2)
    assert np.allclose(seam_distance(pts, arc), [0.002, np.hypot(0.002, 0.004), 0.1, 0.05], atol=1e-14)


def test_seam_distance_matches_dense_sampling():
    seam = mixed_seam()
    rng = np.random.default_rng(3)
    pts = rng.uniform([-0.1, -0.2, -0.05], [0.5, 0.5, 0.1], size=(200, 3))
    dense = seam.point(np.linspace(0, seam.length, 200001))
    brute = np.array([np.min(np.linalg.norm(dense - p, axis=1)) for p in pts])
    d = seam_distance(pts, seam)
    # Dense sampling can only overestimate, by at most half the sample spacing.
    assert np.all(d <= brute + 1e-12)
    assert np.all(brute - d < 0.5 * seam.length / 200000 + 1e-12)


# --------------------------------------------------------------------------- time laws

LIMITS = {"v_max": 0.05, "a_max": 0.05, "j_max": 0.5}


def check_law(law, v_max, a_max, j_max, dt=2e-4):
    """Limits, boundary states and consistency of s, sd, sdd on a dense grid."""
    t = np.linspace(0, law.duration, int(law.duration / dt) + 1)
    s, sd, sdd = law.sample(t)
    assert np.max(np.abs(sd)) <= v_max * (1 + 1e-9)
    assert np.max(np.abs(sdd)) <= a_max * (1 + 1e-9)
    h = t[1] - t[0]
    # sdd is continuous and piecewise linear, so every secant slope is bounded by the jerk limit.
    assert np.max(np.abs(np.diff(sdd)) / h) <= j_max * (1 + 1e-3)
    assert np.max(np.abs(law.jerk(t))) <= j_max * (1 + 1e-12)
    # Integrals, within the trapezoid rule's error bounds. For s = ∫sd the error is at most
    # h²/12 · ∫|d²sd/dt²| dt = h²/12 · ∫|jerk| dt. sdd is piecewise linear, so for sd = ∫sdd the rule is
    # exact except on steps holding a jerk switch, each off by at most h²/8 · |jump of jerk|.
    jerk = law.jerk(t)
    tol_s = h**2 / 12 * np.sum(np.abs(jerk)) * h * 1.01 + 1e-12
    tol_sd = h**2 / 8 * np.sum(np.abs(np.diff(jerk))) * 1.01 + 1e-12
    assert abs(np.trapezoid(sd, t) - law.length) <= tol_s
    s_int = np.concatenate([[0.0], np.cumsum(0.5 * (sd[1:] + sd[:-1]) * h)])
    assert np.max(np.abs(s_int - s)) <= tol_s
    sd_int = np.concatenate([[0.0], np.cumsum(0.5 * (sdd[1:] + sdd[:-1]) * h)])
    assert np.max(np.abs(sd_int - sd)) <= tol_sd
    # Rest at the start, the end and every segment boundary.
    tb = np.concatenate([law.segment_times, [law.duration]])
    sb, sdb, sddb = law.sample(tb)
    assert np.allclose(sb, np.concatenate([[0.0], np.cumsum(law.segment_lengths)]), atol=1e-12)
    assert np.max(np.abs(sdb)) < 1e-12 and np.max(np.abs(sddb)) < 1e-12
    assert law.sample(np.array([0.0]))[0][0] == 0.0
    assert law.sample(np.array([law.duration]))[0][0] == pytest.approx(law.length, abs=1e-12)
    # The speed never reverses.
    assert np.min(sd) > -1e-12


def test_time_optimal_law_respects_limits_and_cruises_at_v_max():
    lengths = [0.2, 0.001, 0.05, 0.3]
    law = rest_to_rest(lengths, **LIMITS)
    check_law(law, **LIMITS)
    assert law.length == pytest.approx(sum(lengths))
    assert law.cruise_speed == LIMITS["v_max"]
    peaks = law.segment_peak_speeds
    assert peaks[0] == pytest.approx(0.05, rel=1e-12) and peaks[3] == pytest.approx(0.05, rel=1e-12)
    assert peaks[1] < 0.05
    # A long segment: ramp of v/a + a/j seconds each way, then L/v - (v/a + a/j) of cruise.
    law1 = rest_to_rest([0.44], **LIMITS)
    v, a, j = LIMITS.values()
    assert law1.duration == pytest.approx(0.44 / v + v / a + a / j, rel=1e-12)


def test_law_matches_ruckig_at_time():
    law = rest_to_rest([0.1, 0.25], **LIMITS)
    rng = np.random.default_rng(0)
    traj = make_segment_trajectory(0.25, **LIMITS)
    t_local = rng.uniform(0, traj.duration, 50)
    s, sd, sdd = law.sample(law.segment_times[1] + t_local)
    ref = np.array([[x[0] for x in traj.at_time(tt)] for tt in t_local])
    assert np.allclose(s - 0.1, ref[:, 0], atol=1e-13)
    assert np.allclose(sd, ref[:, 1], atol=1e-13)
    assert np.allclose(sdd, ref[:, 2], atol=1e-13)


def test_prescribed_duration_common_cruise_speed():
    lengths = [0.12, 0.3, 0.2]
    law = rest_to_rest(lengths, **LIMITS, duration=30.0)
    assert law.duration == pytest.approx(30.0, abs=1e-6)
    check_law(law, **LIMITS)
    v = law.cruise_speed
    assert v < LIMITS["v_max"]
    assert np.allclose(law.segment_peak_speeds, v, rtol=1e-12)
    # Mid-segment the law cruises at v in every segment.
    mids = law.segment_times + 0.5 * law.segment_durations
    assert np.allclose(law.sample(mids)[1], v, rtol=1e-12)


def test_440mm_in_72s_cruises_near_average_speed():
    law = rest_to_rest([0.44], **LIMITS, duration=72.0)
    assert law.duration == pytest.approx(72.0, abs=1e-6)
    assert law.cruise_speed == pytest.approx(0.44 / 72.0, rel=0.01)
    # Exact: v > a²/j, so the ramps reach a_max and v solves L/v + v/a + a/j = T.
    v, a, j, L, T = law.cruise_speed, 0.05, 0.5, 0.44, 72.0
    assert v > a**2 / j
    assert L / v + v / a + a / j == pytest.approx(T, rel=1e-9)
    check_law(law, **LIMITS, dt=1e-3)


def test_too_short_duration_raises_with_minimum():
    fastest = rest_to_rest([0.2, 0.2], **LIMITS).duration
    with pytest.raises(ValueError, match="minimum duration is") as err:
        rest_to_rest([0.2, 0.2], **LIMITS, duration=0.9 * fastest)
    assert f"{fastest:.6g}" in str(err.value)


@pytest.mark.parametrize("kwargs, msg", [
    ({"segment_lengths": [0.1, 0.0]}, "segment 1"),
    ({"segment_lengths": []}, "non-empty"),
    ({"segment_lengths": [0.1], "v_max": 0.0}, "v_max"),
    ({"segment_lengths": [0.1], "a_max": np.inf}, "a_max"),
    ({"segment_lengths": [0.1], "j_max": -1.0}, "j_max"),
    ({"segment_lengths": [0.1], "duration": np.nan}, "duration"),
    ({"segment_lengths": [0.1], "duration": -3.0}, "duration"),
])
def test_invalid_time_law_input(kwargs, msg):
    args = dict(LIMITS, **kwargs)
    with pytest.raises(ValueError, match=msg):
        rest_to_rest(**args)


def test_stationary():
    law = stationary(5.0)
    s, sd, sdd = law.sample(np.linspace(-1, 6, 50))
    assert law.duration == 5.0 and law.length == 0.0
    assert not s.any() and not sd.any() and not sdd.any()
    with pytest.raises(ValueError, match="duration"):
        stationary(0.0)


def test_seam_law_drives_the_seam():
    # End to end: the time law's boundaries land on the seam's corners.
    seam = polyline_seam([[0, 0, 0], [0.2, 0, 0], [0.2, 0.15, 0]])
    law = rest_to_rest(seam.segment_lengths, **LIMITS, duration=10.0)
    s, _, _ = law.sample(law.segment_times)
    assert np.allclose(seam.point(s), [seg.start for seg in seam.segments], atol=1e-12)

"""Jerk-limited rest-to-rest time laws s(t) along a segmented path, computed with ruckig.

The law stops (v = a = 0) at every segment boundary: a seam corner cannot be turned at non-zero
speed with finite acceleration. Inside a segment it is ruckig's time-optimal single-DoF profile
from rest to rest under |v| ≤ v, |a| ≤ a_max, |j| ≤ j_max: jerk up, (constant acceleration),
jerk down, cruise at v, and the mirror image to stop.

Only ruckig's offline state-to-state API is used (one DoF, no intermediate waypoints, which the
community edition would forward to a remote service). The resulting profiles are piecewise cubic
in time with known knots, so they are stored as a phase table and evaluated exactly and
vectorized, instead of calling ``Trajectory.at_time`` per sample.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from ruckig import InputParameter, Result, Ruckig, RuckigError, Trajectory

from .splines import monotone_root

_DURATION_RTOL = 1e-9


def _segment_trajectory(otg: Ruckig, inp: InputParameter, length: float, v_max: float, a_max: float,
                        j_max: float) -> Trajectory:
    """Time-optimal rest-to-rest ruckig trajectory over ``length`` (m) for one DoF."""
    inp.current_position, inp.current_velocity, inp.current_acceleration = [0.0], [0.0], [0.0]
    inp.target_position, inp.target_velocity, inp.target_acceleration = [float(length)], [0.0], [0.0]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [float(v_max)], [float(a_max)], [float(j_max)]
    traj = Trajectory(1)
    try:
        result = otg.calculate(inp, traj)
    except RuckigError as exc:  # raised on invalid input, before any result is returned
        raise ValueError(f"ruckig rejected the segment of length {length} m: {str(exc).strip()}") from exc
    if result not in (Result.Working, Result.Finished):
        raise ValueError(f"ruckig could not plan the segment of length {length} m with v_max={v_max} m/s, "
                         f"a_max={a_max} m/s², j_max={j_max} m/s³ (result {result})")
    return traj


def make_segment_trajectory(length: float, v_max: float, a_max: float, j_max: float) -> Trajectory:
    """The ruckig :class:`Trajectory` of one rest-to-rest segment (for inspection and cross-checks)."""
    return _segment_trajectory(Ruckig(1), InputParameter(1), length, v_max, a_max, j_max)


def _phases(traj: Trajectory) -> np.ndarray:
    """Phase table (7, 5) of a one-section, one-DoF trajectory: duration, jerk, and a, v, p at the
    phase start."""
    if len(traj.profiles) != 1:
        raise RuntimeError(f"expected a single ruckig section, got {len(traj.profiles)}")
    prof = traj.profiles[0][0]
    # From rest, inside the limits, ruckig needs no pre-/post-braking; a non-empty brake profile
    # would shift the phases, so refuse it rather than evaluate the law wrongly.
    for name in ("brake", "accel"):
        extra = getattr(prof, name, None)
        if extra is not None and extra.duration > 0:
            raise RuntimeError(f"unexpected ruckig {name} profile of {extra.duration} s in a rest-to-rest segment")
    return np.column_stack([prof.t, prof.j, prof.a[:7], prof.v[:7], prof.p[:7]])


def _validate_positive(name: str, value: float, unit: str) -> float:
    value = float(value)
    if not np.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be a finite number > 0 {unit}, got {value}")
    return value


@dataclass(frozen=True, eq=False)
class TimeLaw:
    """Progress s(t) (m) along a path of segments, at rest at every segment boundary.

    Attributes
    ----------
    segment_lengths : (n,) m
    segment_times : (n,) s, start time of each segment (the first is 0)
    segment_durations : (n,) s
    duration : s, total time
    limits : (v_max, a_max, j_max) requested, in m/s, m/s², m/s³
    cruise_speed : m/s, the speed limit actually given to every segment (v_max, or lower when the
        law was stretched to a prescribed duration); segments too short to reach it peak below it.
    """

    segment_lengths: np.ndarray
    segment_times: np.ndarray
    segment_durations: np.ndarray
    duration: float
    limits: tuple[float, float, float]
    cruise_speed: float
    # Global phase table: start time (s), jerk, and s, sd, sdd at the phase start.
    _t0: np.ndarray = field(repr=False)
    _j: np.ndarray = field(repr=False)
    _a0: np.ndarray = field(repr=False)
    _v0: np.ndarray = field(repr=False)
    _p0: np.ndarray = field(repr=False)

    def __post_init__(self):
        for name in ("segment_lengths", "segment_times", "segment_durations", "_t0", "_j", "_a0", "_v0", "_p0"):
            arr = np.array(getattr(self, name), dtype=float)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @property
    def length(self) -> float:
        """Total path length (m)."""
        return float(self.segment_lengths.sum())

    @property
    def n_segments(self) -> int:
        return len(self.segment_lengths)

    def _phase(self, t) -> tuple[np.ndarray, np.ndarray]:
        t = np.clip(np.asarray(t, dtype=float), 0.0, self.duration)
        # side="right" skips zero-duration phases, whose start equals the next phase's start.
        k = np.clip(np.searchsorted(self._t0, t, side="right") - 1, 0, len(self._t0) - 1)
        return k, t - self._t0[k]

    def sample(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Path position s (m), speed sd (m/s) and acceleration sdd (m/s²) at times t (s).

        t is clipped to [0, duration]; the outputs have the shape of t.
        """
        k, dt = self._phase(t)
        j, a, v = self._j[k], self._a0[k], self._v0[k]
        s = self._p0[k] + dt * (v + dt * (a / 2 + dt * j / 6))
        sd = v + dt * (a + dt * j / 2)
        sdd = a + dt * j
        return s, sd, sdd

    @property
    def phase_starts(self) -> np.ndarray:
        """Start times (s) of the law's constant-jerk phases (zero-duration ones included)."""
        return self._t0.copy()

    def jerk(self, t) -> np.ndarray:
        """Jerk (m/s³) at times t (s); at a switching instant the value of the phase that starts there."""
        k, _ = self._phase(t)
        return self._j[k].copy()

    @property
    def segment_peak_speeds(self) -> np.ndarray:
        """Highest speed (m/s) reached in each segment."""
        if self.n_segments == 0:
            return np.zeros(0)
        # Per phase, the speed is quadratic in time: its maximum is at a phase end or where sdd = 0.
        dur = np.diff(np.append(self._t0, self.duration))
        with np.errstate(divide="ignore", invalid="ignore"):
            tau = np.where(self._j != 0, -self._a0 / self._j, 0.0)
        tau = np.clip(tau, 0.0, dur)
        v_end = self._v0 + dur * (self._a0 + dur * self._j / 2)
        v_mid = self._v0 + tau * (self._a0 + tau * self._j / 2)
        vmax = np.maximum(np.maximum(self._v0, v_end), v_mid)
        owner = np.clip(np.searchsorted(self.segment_times, self._t0, side="right") - 1, 0, self.n_segments - 1)
        peak = np.zeros(self.n_segments)
        np.maximum.at(peak, owner, vmax)
        return peak


def _build(lengths: np.ndarray, v: float, limits: tuple[float, float, float]) -> TimeLaw:
    _, a_max, j_max = limits
    otg, inp = Ruckig(1), InputParameter(1)
    trajs = [_segment_trajectory(otg, inp, L, v, a_max, j_max) for L in lengths]
    tables = [_phases(tr) for tr in trajs]
    durations = np.array([tr.duration for tr in trajs])
    starts = np.concatenate([[0.0], np.cumsum(durations)[:-1]])
    offsets = np.concatenate([[0.0], np.cumsum(lengths)[:-1]])
    tab = np.concatenate(tables)
    seg = np.repeat(np.arange(len(lengths)), 7)
    local_t0 = np.concatenate([np.concatenate([[0.0], np.cumsum(t[:, 0])[:-1]]) for t in tables])
    return TimeLaw(
        segment_lengths=lengths, segment_times=starts, segment_durations=durations,
        duration=float(durations.sum()), limits=limits, cruise_speed=float(v),
        _t0=starts[seg] + local_t0, _j=tab[:, 1], _a0=tab[:, 2], _v0=tab[:, 3], _p0=offsets[seg] + tab[:, 4])


def _total_time(lengths: np.ndarray, v: float, a_max: float, j_max: float) -> float:
    otg, inp = Ruckig(1), InputParameter(1)
    return float(sum(_segment_trajectory(otg, inp, L, v, a_max, j_max).duration for L in lengths))


def rest_to_rest(segment_lengths, v_max: float, a_max: float, j_max: float, duration: float | None = None) -> TimeLaw:
    """Jerk-limited time law stopping at every segment boundary.

    Parameters
    ----------
    segment_lengths : sequence of float
        Length of each segment (m), all > 0.
    v_max, a_max, j_max : float
        Speed (m/s), acceleration (m/s²) and jerk (m/s³) limits, > 0.
    duration : float, optional
        Total time (s). If None, every segment is time-optimal. Otherwise one common cruise speed
        v ≤ v_max is found (bisection on the monotone total time, to 1e-9 relative) so that the total
        time equals ``duration``; every segment long enough to reach v then welds at v.

    Raises
    ------
    ValueError
        On invalid input, or if ``duration`` is shorter than the time-optimal duration.
    """
    lengths = np.atleast_1d(np.asarray(segment_lengths, dtype=float))
    if lengths.ndim != 1 or lengths.size == 0:
        raise ValueError(f"segment_lengths must be a non-empty 1-D sequence of lengths in m, got shape {lengths.shape}")
    bad = np.flatnonzero(~np.isfinite(lengths) | (lengths <= 0))
    if bad.size:
        raise ValueError(f"segment lengths must be finite and > 0 m; segment {int(bad[0])} has {lengths[bad[0]]}")
    limits = (_validate_positive("v_max", v_max, "m/s"), _validate_positive("a_max", a_max, "m/s²"),
              _validate_positive("j_max", j_max, "m/s³"))
    v_max, a_max, j_max = limits
    fastest = _build(lengths, v_max, limits)
    if duration is None:
        return fastest
    duration = _validate_positive("duration", duration, "s")
    if fastest.duration > duration * (1 + _DURATION_RTOL):
        raise ValueError(f"duration {duration:.6g} s is too short: with v_max={v_max:g} m/s, a_max={a_max:g} m/s² "
                         f"and j_max={j_max:g} m/s³ the minimum duration is {fastest.duration:.6g} s")
    if fastest.duration >= duration * (1 - _DURATION_RTOL):
        return fastest
    # Every segment needs at least L/v, so this lower bound on v takes at least twice `duration`.
    v_lo = 0.5 * lengths.sum() / duration
    v = monotone_root(lambda vv: _total_time(lengths, vv, a_max, j_max) - duration, v_lo, v_max, xtol=1e-15 * v_max)
    law = _build(lengths, v, limits)
    if abs(law.duration - duration) > 10 * _DURATION_RTOL * duration:
        raise RuntimeError(f"time-law duration search ended at {law.duration} s instead of {duration} s")
    return law


def stationary(duration: float) -> TimeLaw:
    """A zero-length law lasting ``duration`` (s) whose samples are all zero (a platform at rest)."""
    duration = _validate_positive("duration", duration, "s")
    zero = np.zeros(1)
    return TimeLaw(segment_lengths=np.zeros(0), segment_times=np.zeros(0), segment_durations=np.zeros(0),
                   duration=duration, limits=(0.0, 0.0, 0.0), cruise_speed=0.0,
                   _t0=zero, _j=zero, _a0=zero, _v0=zero, _p0=zero)

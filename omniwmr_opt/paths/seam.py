"""Weld seam geometry: lines and horizontal arcs chained by arclength, and the torch axis along them.

Everything is in the world frame, in metres and radians. A :class:`Seam` is a chain of
:class:`LineSegment` and :class:`ArcSegment` pieces parametrised by the global arclength
``s`` in [0, length]; segments are validated on construction (connected, non-degenerate, and not
crossing themselves in the XY projection).

Torch convention (see :func:`torch_axis`): with t the unit seam tangent (travel direction), n the
unit workpiece normal (pointing out of the material) and b = n × t, the torch's "up" vector (wire tip
to torch body) is ``u = cos(travel)·(sin(work)·n + cos(work)·b) − sin(travel)·t`` and the torch axis
(body to tip) is ``−u``. Work 90°, travel 0 points straight down onto the plate; a positive travel
angle is a push angle.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from itertools import pairwise

import numpy as np

#: Two consecutive segments count as connected when their end/start points are this close (m).
CONNECT_TOL = 1e-6
#: Shortest segment accepted (m).
MIN_SEGMENT_LENGTH = 1e-6
#: A tangent direction change larger than this (rad) at a segment boundary is a corner.
CORNER_TOL = 1e-6
#: Two non-adjacent pieces closer than this (m, in the XY projection) are taken to intersect.
_INTERSECT_TOL = 1e-9
#: Arcs are replaced by chords for the intersection test; the chords deviate at most this much (m).
_ARC_SAGITTA = 1e-6
_ARC_MAX_STEP = np.deg2rad(1.0)
_ARC_MAX_CHORDS = 20000


def _vec3(value, name: str) -> np.ndarray:
    arr = np.array(value, dtype=float)
    if arr.shape != (3,):
        raise ValueError(f"{name} must be a 3-vector (x, y, z) in metres, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    arr.setflags(write=False)
    return arr


def _fmt(p: np.ndarray) -> str:
    return "(" + ", ".join(f"{x:.6g}" for x in p) + ")"


@dataclass(frozen=True, eq=False)
class LineSegment:
    """Straight seam piece from ``start`` to ``end`` (world frame, m).

    ``point(u)`` / ``tangent(u)`` take the local arclength u (m, 0 at ``start``); arrays of u give
    arrays of shape ``u.shape + (3,)``. Values of u outside [0, length] extrapolate the line.
    """

    start: np.ndarray
    end: np.ndarray

    def __post_init__(self):
        object.__setattr__(self, "start", _vec3(self.start, "line start"))
        object.__setattr__(self, "end", _vec3(self.end, "line end"))

    @property
    def length(self) -> float:
        """Segment length (m)."""
        return float(np.linalg.norm(self.end - self.start))

    @property
    def direction(self) -> np.ndarray:
        """Unit direction start → end (zero vector for a degenerate segment)."""
        d = self.end - self.start
        n = np.linalg.norm(d)
        return d / n if n > 0 else np.zeros(3)

    def point(self, u) -> np.ndarray:
        """Points (m) at local arclength u (m)."""
        u = np.asarray(u, dtype=float)
        return self.start + u[..., None] * self.direction

    def tangent(self, u) -> np.ndarray:
        """Unit tangents at local arclength u (constant along a line)."""
        u = np.asarray(u, dtype=float)
        return np.broadcast_to(self.direction, u.shape + (3,)).copy()


@dataclass(frozen=True, eq=False)
class ArcSegment:
    """Circular seam piece in the horizontal plane z = center[2] (world frame).

    Parameters
    ----------
    center : 3-vector (m)
    radius : float (m), > 0
    start_angle : float (rad), polar angle of the start point about +z, from world +x
    sweep : float (rad), signed swept angle, positive = counter-clockwise seen from +z, |sweep| ≤ 2π
    """

    center: np.ndarray
    radius: float
    start_angle: float
    sweep: float

    def __post_init__(self):
        object.__setattr__(self, "center", _vec3(self.center, "arc center"))
        for name in ("radius", "start_angle", "sweep"):
            val = float(getattr(self, name))
            if not np.isfinite(val):
                raise ValueError(f"arc {name} must be finite, got {val}")
            object.__setattr__(self, name, val)
        if self.radius <= 0:
            raise ValueError(f"arc radius must be > 0 m, got {self.radius}")
        if self.sweep == 0:
            raise ValueError("arc sweep must be non-zero (rad; positive = counter-clockwise)")
        if abs(self.sweep) > 2 * np.pi + 1e-12:
            raise ValueError(f"arc |sweep| must be at most 2π rad (one full turn), got {self.sweep}")

    @property
    def length(self) -> float:
        """Arc length r·|sweep| (m)."""
        return self.radius * abs(self.sweep)

    @property
    def _sign(self) -> float:
        return 1.0 if self.sweep > 0 else -1.0

    def _angle(self, u) -> np.ndarray:
        return self.start_angle + self._sign * np.asarray(u, dtype=float) / self.radius

    def point(self, u) -> np.ndarray:
        """Points (m) at local arclength u (m); u outside [0, length] continues the circle."""
        th = self._angle(u)
        return np.stack(
            [self.center[0] + self.radius * np.cos(th), self.center[1] + self.radius * np.sin(th),
             np.full_like(th, self.center[2])], axis=-1)

    def tangent(self, u) -> np.ndarray:
        """Unit tangents (travel direction) at local arclength u."""
        th = self._angle(u)
        return self._sign * np.stack([-np.sin(th), np.cos(th), np.zeros_like(th)], axis=-1)

    @property
    def start(self) -> np.ndarray:
        """Start point (m)."""
        return self.point(0.0)

    @property
    def end(self) -> np.ndarray:
        """End point (m)."""
        return self.point(self.length)


Segment = LineSegment | ArcSegment


def _xy_chords(seg: Segment) -> np.ndarray:
    """Vertices (K+1, 2) of a polyline approximating the segment's XY projection."""
    if isinstance(seg, LineSegment):
        return np.stack([seg.start[:2], seg.end[:2]])
    # Chord count chosen from the sagitta so that near-touching pieces are not missed.
    step = min(_ARC_MAX_STEP, 2.0 * np.arccos(max(1.0 - _ARC_SAGITTA / seg.radius, -1.0)))
    k = int(min(_ARC_MAX_CHORDS, max(4, np.ceil(abs(seg.sweep) / step))))
    return seg.point(np.linspace(0.0, seg.length, k + 1))[:, :2]


def _point_edge_dist(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance from points p to edges a–b (all (..., 2))."""
    ab = b - a
    den = np.einsum("...i,...i->...", ab, ab)
    t = np.clip(np.einsum("...i,...i->...", p - a, ab) / np.where(den > 0, den, 1.0), 0.0, 1.0)
    return np.linalg.norm(p - a - t[..., None] * ab, axis=-1)


def _edge_edge_dist(a0, a1, b0, b1) -> np.ndarray:
    """Distance between 2-D edges a0–a1 and b0–b1 (arrays (..., 2)); 0 where they cross."""
    r, s, qp = a1 - a0, b1 - b0, b0 - a0
    den = r[..., 0] * s[..., 1] - r[..., 1] * s[..., 0]
    ok = np.abs(den) > 0
    safe = np.where(ok, den, 1.0)
    ta = (qp[..., 0] * s[..., 1] - qp[..., 1] * s[..., 0]) / safe
    tb = (qp[..., 0] * r[..., 1] - qp[..., 1] * r[..., 0]) / safe
    crossing = ok & (ta >= 0) & (ta <= 1) & (tb >= 0) & (tb <= 1)
    d = np.minimum(np.minimum(_point_edge_dist(a0, b0, b1), _point_edge_dist(a1, b0, b1)),
                   np.minimum(_point_edge_dist(b0, a0, a1), _point_edge_dist(b1, a0, a1)))
    return np.where(crossing, 0.0, d)


def _find_intersection(segments: Sequence[Segment], closed: bool) -> tuple[int, int] | None:
    """First pair (i, j), i < j, of segments whose XY projections meet where they should not."""
    n = len(segments)
    verts = [_xy_chords(s) for s in segments]
    a0 = np.concatenate([v[:-1] for v in verts])
    a1 = np.concatenate([v[1:] for v in verts])
    owner = np.concatenate([np.full(len(v) - 1, i) for i, v in enumerate(verts)])
    first = np.concatenate([[0], np.cumsum([len(v) - 1 for v in verts])[:-1]])
    last = first + np.array([len(v) - 2 for v in verts])

    # Joints: (last chord of i, first chord of k) share a vertex, so there they may only touch.
    # Vertical lines project to a point, so segments linked through them also share a vertex.
    flat = [isinstance(seg, LineSegment) and np.linalg.norm(seg.end[:2] - seg.start[:2]) <= _INTERSECT_TOL
            for seg in segments]
    joints = []
    for i in range(n):
        for step in range(1, n):
            k = i + step
            if k >= n:
                if not closed:
                    break
                k -= n
            joints.append((i, k))
            if not flat[k]:
                break
    joint_edges = {(int(last[i]), int(first[k])) for i, k in joints if i != k}
    joint_edges |= {(e2, e1) for e1, e2 in joint_edges}

    hits: list[tuple[int, int]] = []
    for lo, hi in joint_edges:
        if lo > hi:
            continue
        # Two chords sharing an end point meet elsewhere only if they are collinear and fold back.
        r, s = a1[lo] - a0[lo], a1[hi] - a0[hi]
        collinear = abs(r[0] * s[1] - r[1] * s[0]) <= _INTERSECT_TOL * np.linalg.norm(r) * np.linalg.norm(s)
        if collinear and np.dot(r, s) < 0 and _overlap(a0[lo], a1[lo], a0[hi], a1[hi]):
            hits.append((int(owner[lo]), int(owner[hi])))

    # Sweep and prune along x: only chords whose x-ranges overlap are compared in detail.
    lo_box = np.minimum(a0, a1) - _INTERSECT_TOL
    hi_box = np.maximum(a0, a1) + _INTERSECT_TOL
    order = np.argsort(lo_box[:, 0], kind="stable")
    lo_sorted = lo_box[order, 0]
    stop = np.searchsorted(lo_sorted, hi_box[order, 0], side="right")
    count = stop - np.arange(len(order)) - 1
    budget = 2_000_000
    row = 0
    while row < len(order):
        # Rows [row, nxt) hold at most `budget` candidate pairs (at least one row).
        cum = np.cumsum(count[row:])
        nxt = row + max(1, int(np.searchsorted(cum, budget, side="right")))
        reps = count[row:nxt]
        ii_s = np.repeat(np.arange(row, nxt), reps)
        jj_s = ii_s + 1 + (np.arange(reps.sum()) - np.repeat(np.cumsum(reps) - reps, reps))
        row = nxt
        ii, jj = order[ii_s], order[jj_s]
        keep = (owner[ii] != owner[jj]) & (lo_box[ii, 1] <= hi_box[jj, 1]) & (lo_box[jj, 1] <= hi_box[ii, 1])
        ii, jj = ii[keep], jj[keep]
        if ii.size == 0:
            continue
        bad = np.flatnonzero(_edge_edge_dist(a0[ii], a1[ii], a0[jj], a1[jj]) <= _INTERSECT_TOL)
        hits.extend((int(owner[ii[k]]), int(owner[jj[k]])) for k in bad
                    if (int(ii[k]), int(jj[k])) not in joint_edges)
    if not hits:
        return None
    return min((min(p), max(p)) for p in hits)


def _overlap(a0, a1, b0, b1) -> bool:
    """Whether two collinear edges share more than a single point."""
    r = a1 - a0
    rr = float(np.dot(r, r))
    tb = sorted((float(np.dot(b0 - a0, r)) / rr, float(np.dot(b1 - a0, r)) / rr))
    overlap = min(1.0, tb[1]) - max(0.0, tb[0])
    return overlap * np.sqrt(rr) > _INTERSECT_TOL


@dataclass(frozen=True, eq=False)
class Seam:
    """A weld seam: a connected chain of line and arc segments, parametrised by arclength s (m).

    Validated on construction; raises ValueError naming the offending segment indices. The
    self-intersection test works in the XY projection: only consecutive segments may touch, at
    their shared point (a vertical line projects to that point too, so the segments on either side
    of a vertical step count as consecutive); the last and first segment of a closed seam are
    consecutive.
    ``point(s)`` / ``tangent(s)`` clip s to [0, length]; at a boundary s belongs to the later
    segment (except s = length, which belongs to the last).
    """

    segments: tuple
    _starts: np.ndarray = field(init=False, repr=False)
    _lengths: np.ndarray = field(init=False, repr=False)
    _params: dict = field(init=False, repr=False)

    def __post_init__(self):
        segs = tuple(self.segments) if not isinstance(self.segments, (LineSegment, ArcSegment)) else (
            self.segments,)
        object.__setattr__(self, "segments", segs)
        if len(segs) == 0:
            raise ValueError("a seam needs at least one segment")
        for i, seg in enumerate(segs):
            if not isinstance(seg, (LineSegment, ArcSegment)):
                raise TypeError(f"segment {i} must be a LineSegment or ArcSegment, got {type(seg).__name__}")
            if not seg.length > MIN_SEGMENT_LENGTH:
                raise ValueError(f"segment {i} has length {seg.length:.3g} m; every segment must be longer than "
                                 f"{MIN_SEGMENT_LENGTH:g} m (remove repeated points)")
        for i in range(len(segs) - 1):
            gap = float(np.linalg.norm(segs[i].end - segs[i + 1].start))
            if gap > CONNECT_TOL:
                raise ValueError(f"segment {i} ends at {_fmt(segs[i].end)} m but segment {i + 1} starts at "
                                 f"{_fmt(segs[i + 1].start)} m: gap of {gap * 1e3:.4g} mm (max "
                                 f"{CONNECT_TOL * 1e3:g} mm)")
        closed = len(segs) >= 2 and float(np.linalg.norm(segs[-1].end - segs[0].start)) <= CONNECT_TOL
        if len(segs) >= 2:
            hit = _find_intersection(segs, closed)
            if hit is not None:
                raise ValueError(f"seam crosses itself: segments {hit[0]} and {hit[1]} intersect in the XY "
                                 "projection (adjacent segments may only touch at their shared point)")

        lengths = np.array([s.length for s in segs])
        starts = np.concatenate([[0.0], np.cumsum(lengths)[:-1]])
        lengths.setflags(write=False)
        starts.setflags(write=False)
        object.__setattr__(self, "_lengths", lengths)
        object.__setattr__(self, "_starts", starts)
        object.__setattr__(self, "_params", self._gather(segs))

    @staticmethod
    def _gather(segs) -> dict:
        # Per-segment parameters as arrays so point/tangent evaluate all samples at once.
        is_arc = np.array([isinstance(s, ArcSegment) for s in segs])
        origin = np.array([s.center if isinstance(s, ArcSegment) else s.start for s in segs])
        direction = np.array([np.zeros(3) if isinstance(s, ArcSegment) else s.direction for s in segs])
        radius = np.array([s.radius if isinstance(s, ArcSegment) else 1.0 for s in segs])
        angle0 = np.array([s.start_angle if isinstance(s, ArcSegment) else 0.0 for s in segs])
        sign = np.array([np.sign(s.sweep) if isinstance(s, ArcSegment) else 0.0 for s in segs])
        return {"is_arc": is_arc, "origin": origin, "direction": direction, "radius": radius, "angle0": angle0,
                "sign": sign}

    @classmethod
    def concatenate(cls, *seams: Seam) -> Seam:
        """Chain several seams (each must start where the previous one ends)."""
        if not seams:
            raise ValueError("concatenate needs at least one seam")
        return cls(tuple(seg for sm in seams for seg in sm.segments))

    @property
    def length(self) -> float:
        """Total arclength (m)."""
        return float(self._starts[-1] + self._lengths[-1])

    @property
    def segment_lengths(self) -> np.ndarray:
        """Length of each segment (m), shape (n_segments,)."""
        return self._lengths

    @property
    def segment_starts(self) -> np.ndarray:
        """Arclength at the start of each segment (m), shape (n_segments,); the first is 0."""
        return self._starts

    @property
    def n_segments(self) -> int:
        return len(self.segments)

    @property
    def closed(self) -> bool:
        """Whether the seam ends where it starts (within the connection tolerance)."""
        return float(np.linalg.norm(self.segments[-1].end - self.segments[0].start)) <= CONNECT_TOL

    def locate(self, s) -> tuple[np.ndarray, np.ndarray]:
        """Segment index and local arclength (m) of global arclengths s (clipped to [0, length])."""
        s = np.clip(np.asarray(s, dtype=float), 0.0, self.length)
        idx = np.clip(np.searchsorted(self._starts, s, side="right") - 1, 0, self.n_segments - 1)
        return idx, s - self._starts[idx]

    def point(self, s) -> np.ndarray:
        """Seam points (m, world) at global arclength s; shape ``s.shape + (3,)``."""
        idx, u = self.locate(s)
        p = self._params
        line = p["origin"][idx] + u[..., None] * p["direction"][idx]
        th = p["angle0"][idx] + p["sign"][idx] * u / p["radius"][idx]
        r = p["radius"][idx]
        arc = p["origin"][idx] + np.stack([r * np.cos(th), r * np.sin(th), np.zeros_like(th)], axis=-1)
        return np.where(p["is_arc"][idx][..., None], arc, line)

    def tangent(self, s) -> np.ndarray:
        """Unit seam tangents (travel direction) at global arclength s; shape ``s.shape + (3,)``."""
        idx, u = self.locate(s)
        p = self._params
        th = p["angle0"][idx] + p["sign"][idx] * u / p["radius"][idx]
        arc = p["sign"][idx][..., None] * np.stack([-np.sin(th), np.cos(th), np.zeros_like(th)], axis=-1)
        return np.where(p["is_arc"][idx][..., None], arc, p["direction"][idx])

    def curvature(self, s) -> np.ndarray:
        """Curvature (1/m) at global arclength s: 0 on lines, 1/radius on arcs; shape of ``s``."""
        idx, _ = self.locate(s)
        p = self._params
        return np.where(p["is_arc"][idx], 1.0 / p["radius"][idx], 0.0)

    def corners(self) -> np.ndarray:
        """Indices k (1 ≤ k < n_segments) of the boundaries at the start of segment k where the tangent
        direction jumps by more than 1e-6 rad."""
        if self.n_segments < 2:
            return np.zeros(0, dtype=int)
        t_out = np.array([seg.tangent(seg.length) for seg in self.segments[:-1]])
        t_in = np.array([seg.tangent(0.0) for seg in self.segments[1:]])
        ang = np.arctan2(np.linalg.norm(np.cross(t_out, t_in), axis=1), np.einsum("ij,ij->i", t_out, t_in))
        return np.flatnonzero(ang > CORNER_TOL) + 1


def line_seam(start, end) -> Seam:
    """A single straight seam from ``start`` to ``end`` (m)."""
    return Seam((LineSegment(start, end),))


def polyline_seam(points) -> Seam:
    """A seam through ``points`` (M ≥ 2, each (x, y, z) in m) joined by straight segments."""
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"polyline points must have shape (M, 3) in metres, got {pts.shape}")
    if len(pts) < 2:
        raise ValueError(f"a polyline needs at least 2 points, got {len(pts)}")
    return Seam(tuple(LineSegment(a, b) for a, b in pairwise(pts)))


def arc_seam(center, radius: float, start_angle: float, sweep: float) -> Seam:
    """A single horizontal arc seam (see :class:`ArcSegment`)."""
    return Seam((ArcSegment(center, radius, start_angle, sweep),))


def sample_seam(seam: Seam, n: int) -> np.ndarray:
    """``n`` increasing arclengths (m) containing 0, ``seam.length`` and every segment boundary
    exactly, spaced uniformly inside each segment with the largest spacing as small as possible."""
    n = int(n)
    m = seam.n_segments
    if n < m + 1:
        raise ValueError(f"need at least {m + 1} samples to include all {m + 1} segment boundaries, got {n}")
    lengths = seam.segment_lengths
    total = n - 1

    def count(h: float) -> np.ndarray:
        return np.maximum(1, np.ceil(lengths / h - 1e-12)).astype(int)

    # Smallest spacing h whose interval counts still fit in n - 1 intervals (minimax spacing).
    lo, hi = 0.0, float(lengths.max())
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid <= 0 or count(mid).sum() > total:
            lo = mid
        else:
            hi = mid
        if hi - lo <= 1e-15 * hi:
            break
    k = count(hi)
    spare = total - int(k.sum())
    if spare > 0:
        # Fewer than m left over: give one more interval to the segments with the widest spacing.
        order = np.argsort(-(lengths / k), kind="stable")
        k[order[:spare]] += 1
    seg = np.repeat(np.arange(m), k)
    j = np.arange(total) - np.repeat(np.concatenate([[0], np.cumsum(k)[:-1]]), k)
    s = seam.segment_starts[seg] + j * (lengths[seg] / k[seg])
    return np.append(s, seam.length)


def _unit_rows(v, name: str) -> np.ndarray:
    v = np.atleast_2d(np.asarray(v, dtype=float))
    if v.ndim != 2 or v.shape[1] != 3:
        raise ValueError(f"{name} must be a 3-vector or an (N, 3) array, got shape {v.shape}")
    norm = np.linalg.norm(v, axis=1, keepdims=True)
    if not np.all(np.isfinite(norm)) or np.any(norm <= 1e-12):
        raise ValueError(f"{name} must be finite, non-zero vectors")
    return v / norm


def _frame(tangent, surface_normal, *others) -> tuple[np.ndarray, ...]:
    """Orthonormal (t, n, b) rows, broadcast against each other and against the row counts of others."""
    t = _unit_rows(tangent, "tangent")
    n = _unit_rows(surface_normal, "surface_normal")
    rows = np.broadcast_shapes((len(t),), (len(n),), *((len(o),) for o in others))[0]
    t, n = np.broadcast_to(t, (rows, 3)), np.broadcast_to(n, (rows, 3))
    # Remove any tangential part of n so (t, n, b) is orthonormal even for slightly inconsistent input.
    n = n - np.sum(n * t, axis=1, keepdims=True) * t
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    if np.any(norm < 1e-6):
        raise ValueError("surface_normal is parallel to the seam tangent; the torch frame is undefined")
    n = n / norm
    return t, n, np.cross(n, t)


def torch_axis(tangent, surface_normal, work_angle, travel_angle) -> np.ndarray:
    """Unit torch axes (N, 3), pointing from the torch body toward the wire tip (world frame).

    Parameters
    ----------
    tangent : (N, 3) or (3,)
        Seam tangent t (travel direction), any non-zero length.
    surface_normal : (N, 3) or (3,)
        Workpiece normal n pointing out of the material; its component along t is discarded.
    work_angle, travel_angle : float or (N,)
        Angles (rad). Work π/2 and travel 0 give −n; positive travel is a push angle
        (axis·t = sin(travel)).
    """
    w = np.atleast_1d(np.asarray(work_angle, dtype=float))
    tr = np.atleast_1d(np.asarray(travel_angle, dtype=float))
    if w.ndim != 1 or tr.ndim != 1:
        raise ValueError("work_angle and travel_angle must be scalars or 1-D arrays (rad)")
    t, n, b = _frame(tangent, surface_normal, w, tr)
    w, tr = np.broadcast_to(w, (len(t),))[:, None], np.broadcast_to(tr, (len(t),))[:, None]
    up = np.cos(tr) * (np.sin(w) * n + np.cos(w) * b) - np.sin(tr) * t
    return -up


def torch_angles(axis, tangent, surface_normal) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of :func:`torch_axis`: (work_angle, travel_angle) arrays (rad) of torch axes (N, 3).

    travel ∈ [−π/2, π/2]; work ∈ (−π, π]. The work angle is undefined (returned as atan2(0, 0) = 0)
    when the axis is along ±t.
    """
    up = -_unit_rows(axis, "axis")
    t, n, b = _frame(tangent, surface_normal, up)
    up = np.broadcast_to(up, t.shape)
    un, ub, ut = (np.sum(up * e, axis=1) for e in (n, b, t))
    return np.arctan2(un, ub), np.arctan2(-ut, np.hypot(un, ub))


def mean_square_tip_acceleration(seam: Seam, law, window: float | None = None) -> float:
    """(1/T)∫|p̈|² dt (m²/s⁴) of a point driven along ``seam`` by the time law ``law`` (a
    :class:`.timelaw.TimeLaw`): the scheduled torch tip's own acceleration scale. p̈ = s̈·t + ṡ²κ·n, so
    |p̈|² = s̈² + ṡ⁴κ²; within a phase of constant jerk that is a polynomial of degree 8 at most, and
    five Gauss–Legendre points per phase integrate it exactly. It grows as (speed)⁴ and (size)² on
    the same geometry. With ``window`` (s) shorter than the law's duration T: the larger of that mean
    and the largest mean over any stretch of the window's length, max_t (1/w)∫_t^(t+w)|p̈|² dt. It does
    not fall as 1/T on a long seam that accelerates only at its ends, and it never falls as the seam
    grows: equal to the whole mean up to T = w, and on a straight seam until T = 2w (decision 0028)."""
    if law.duration <= 0:
        raise ValueError(f"the time law must last > 0 s, got {law.duration}")
    edges = np.unique(np.concatenate([law.phase_starts, [0.0, law.duration]]))
    edges = edges[(edges >= 0.0) & (edges <= law.duration)]
    if window is not None and not window > 0:
        raise ValueError(f"the averaging window must be > 0 s, got {window}")
    whole = float(np.sum(_weighted_square_acceleration(seam, law, edges[:-1], edges[1:])) / law.duration)
    if window is None or window >= law.duration:
        return whole
    # pieces no longer than window/64 and never across a phase edge, so each integrates exactly
    pieces = [np.linspace(a, b, int(np.ceil((b - a) * 64 / window)) + 1)[:-1] for a, b in zip(edges[:-1], edges[1:])]
    nodes = np.append(np.concatenate(pieces), law.duration)
    pieces_integral = np.sum(_weighted_square_acceleration(seam, law, nodes[:-1], nodes[1:]), axis=1)
    cumulative = np.concatenate([[0.0], np.cumsum(pieces_integral)])

    def integral_to(t):
        k = np.clip(np.searchsorted(nodes, t, side="right") - 1, 0, len(nodes) - 2)
        return cumulative[k] + np.sum(_weighted_square_acceleration(seam, law, nodes[k], t), axis=1)

    # a window's mean is largest where its ends see equal |p̈|²; its starts on a node, or ending on one,
    # are within a piece of every such place, and 65 more cover the starts when T - w is under a piece
    span = law.duration - window
    starts = np.clip(np.concatenate([nodes, nodes - window, np.linspace(0.0, span, 65)]), 0.0, span)
    densest = float(np.max(integral_to(starts + window) - integral_to(starts)) / window)
    return max(densest, whole)


def _weighted_square_acceleration(seam: Seam, law, a, b) -> np.ndarray:
    """|p̈|² (m²/s⁴) at five Gauss–Legendre points of each stretch [a, b] of times (s) within one phase of
    ``law``, times their quadrature weights (s), (len(a), 5): a row sums to ∫_a^b |p̈|² dt, exactly
    (:func:`mean_square_tip_acceleration`)."""
    x, w = np.polynomial.legendre.leggauss(5)
    a, b = np.atleast_1d(np.asarray(a, float)), np.atleast_1d(np.asarray(b, float))
    half = (b - a) / 2
    t = (a + half)[:, None] + half[:, None] * x[None, :]
    s, sd, sdd = law.sample(t)
    return half[:, None] * w[None, :] * (sdd**2 + sd**4 * seam.curvature(s) ** 2)


def seam_distance(points, seam: Seam) -> np.ndarray:
    """Distance (m) from each point (N, 3) to the nearest point of the seam, in closed form."""
    pts = np.atleast_2d(np.asarray(points, dtype=float))
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"points must have shape (N, 3) in metres, got {pts.shape}")
    lines = [s for s in seam.segments if isinstance(s, LineSegment)]
    arcs = [s for s in seam.segments if isinstance(s, ArcSegment)]
    out = np.full(len(pts), np.inf)
    # Chunk over points so the (points × segments) work arrays stay small.
    chunk = max(1, 1_000_000 // max(1, len(seam.segments)))
    if lines:
        a = np.array([s.start for s in lines])
        e = np.array([s.end - s.start for s in lines])
        ee = np.einsum("ij,ij->i", e, e)
    if arcs:
        c = np.array([s.center for s in arcs])
        r = np.array([s.radius for s in arcs])
        a0 = np.array([s.start_angle for s in arcs])
        sg = np.array([np.sign(s.sweep) for s in arcs])
        sw = np.array([abs(s.sweep) for s in arcs])
        ends = np.stack([np.array([s.start for s in arcs]), np.array([s.end for s in arcs])], axis=1)
    for k in range(0, len(pts), chunk):
        p = pts[k:k + chunk]
        best = np.full(len(p), np.inf)
        if lines:
            d = p[:, None, :] - a[None]
            tt = np.clip(np.einsum("nmi,mi->nm", d, e) / ee, 0.0, 1.0)
            best = np.minimum(best, np.linalg.norm(d - tt[..., None] * e, axis=-1).min(axis=1))
        if arcs:
            q = p[:, None, :] - c[None]
            rho = np.hypot(q[..., 0], q[..., 1])
            # Angular offset from the arc start, measured in the sweep direction, in [0, 2π).
            delta = np.mod(sg * (np.arctan2(q[..., 1], q[..., 0]) - a0), 2 * np.pi)
            inside = delta <= sw
            d_circle = np.hypot(rho - r, q[..., 2])
            d_ends = np.linalg.norm(p[:, None, None, :] - ends[None], axis=-1).min(axis=2)
            best = np.minimum(best, np.where(inside, d_circle, d_ends).min(axis=1))
        out[k:k + chunk] = best
    return out

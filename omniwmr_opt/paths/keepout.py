"""Platform footprint against the workpiece footprint, in the world's XY plane (m).

The platform is a rectangle (``footprint`` = length along its x, width along its y) centred on its
pose; the workpiece is an axis-aligned box. The clearance is the signed distance between the two:
positive = gap, negative = overlap (minus the smallest push-out depth along the separating axes).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class WorkpieceEdge:
    """A side of the workpiece box: the box is ``normal · p <= offset``; the platform stands beyond it."""

    name: str  # "x-", "x+", "y-", "y+"
    normal: np.ndarray  # (2,) outward unit normal, world
    offset: float  # m


def workpiece_edges(workpiece) -> tuple[WorkpieceEdge, ...]:
    """The four sides of the workpiece footprint (``workpiece.x``, ``workpiece.y``: world intervals, m)."""
    x, y = workpiece.x, workpiece.y
    return (WorkpieceEdge("x-", np.array([-1.0, 0.0]), -x[0]), WorkpieceEdge("x+", np.array([1.0, 0.0]), x[1]),
            WorkpieceEdge("y-", np.array([0.0, -1.0]), -y[0]), WorkpieceEdge("y+", np.array([0.0, 1.0]), y[1]))


def platform_corners(pose, footprint) -> np.ndarray:
    """Corners (N, 4, 2) of the platform rectangle for poses (N, 3) = (x, y, yaw), counter-clockwise."""
    pose = np.atleast_2d(np.asarray(pose, float))
    half = np.asarray(footprint, float) / 2
    local = np.array([[half[0], half[1]], [-half[0], half[1]], [-half[0], -half[1]], [half[0], -half[1]]])
    c, s = np.cos(pose[:, 2]), np.sin(pose[:, 2])
    rot = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)  # (N, 2, 2)
    return pose[:, None, :2] + np.einsum("nij,kj->nki", rot, local)


def furthest_edges(poses, footprint, workpiece) -> np.ndarray:
    """(N,) the index into :func:`workpiece_edges` of the side each platform footprint at ``poses`` (N, 3)
    = (x, y, yaw) is furthest beyond (the largest gap between its corners and the side's line)."""
    corners = platform_corners(poses, footprint)  # (N, 4, 2)
    gaps = np.stack([np.min(corners @ e.normal, axis=1) - e.offset for e in workpiece_edges(workpiece)], axis=1)
    return np.argmax(gaps, axis=1)


def furthest_edge(pose, footprint, workpiece) -> WorkpieceEdge:
    """The side (:func:`workpiece_edges`) one platform footprint at ``pose`` (x, y, yaw) is furthest beyond
    (:func:`furthest_edges`)."""
    return workpiece_edges(workpiece)[int(furthest_edges(np.asarray(pose, float)[None], footprint, workpiece)[0])]


def _box_corners(x, y) -> np.ndarray:
    return np.array([[x[1], y[1]], [x[0], y[1]], [x[0], y[0]], [x[1], y[0]]], float)


def _point_segment_distance(p, a, b):
    """Distances (..., ) from points p (..., 2) to segments a-b (..., 2)."""
    ab = b - a
    u = np.clip(np.einsum("...i,...i", p - a, ab) / np.einsum("...i,...i", ab, ab), 0.0, 1.0)
    return np.linalg.norm(p - (a + u[..., None] * ab), axis=-1)


def _axes(poly: np.ndarray) -> np.ndarray:
    """Unit edge normals (..., 4, 2) of quadrilaterals (..., 4, 2)."""
    edges = np.roll(poly, -1, axis=-2) - poly
    normals = np.stack([edges[..., 1], -edges[..., 0]], -1)
    return normals / np.linalg.norm(normals, axis=-1, keepdims=True)


def keepout_clearance(pose, footprint, box_x, box_y) -> np.ndarray:
    """Signed clearance (N,) m between the platform at ``pose`` (N, 3) and the box [x] × [y]."""
    plat = platform_corners(pose, footprint)  # (N, 4, 2)
    box = np.broadcast_to(_box_corners(box_x, box_y), plat.shape)
    # separating-axis overlap depth (positive when the rectangles overlap on every axis)
    axes = np.concatenate([_axes(plat), _axes(box)], axis=1)  # (N, 8, 2)
    proj_p = np.einsum("nak,nck->nac", axes, plat)
    proj_b = np.einsum("nak,nck->nac", axes, box)
    overlap = np.minimum(proj_p.max(-1) - proj_b.min(-1), proj_b.max(-1) - proj_p.min(-1))  # (N, 8)
    depth = overlap.min(-1)
    # gap: the nearest corner-to-edge distance in either direction (exact for disjoint convex polygons)
    a_p, b_p = plat, np.roll(plat, -1, axis=1)
    a_b, b_b = box, np.roll(box, -1, axis=1)
    d1 = _point_segment_distance(box[:, :, None, :], a_p[:, None], b_p[:, None]).min(axis=(1, 2))
    d2 = _point_segment_distance(plat[:, :, None, :], a_b[:, None], b_b[:, None]).min(axis=(1, 2))
    gap = np.minimum(d1, d2)
    return np.where(depth > 0, -depth, gap)

"""The communication area: the sender's field of view widened by 1.0 m on each side.

The paper: "the communication area of each agent is denoted as the area where each side of
its field of view extends 1.0 meter outwards"; only agents inside it receive the sender's
map. On the floor plane the field of view is a triangle: apex at the sender, opening
90 degrees around its heading (the camera's horizontal field of view), cut at
:data:`COMM_DEPTH` metres along the heading. The area is every point within
:data:`COMM_MARGIN` of that triangle (the triangle grown by 1.0 m in all directions, so it
also reaches 1.0 m behind the sender). Walls do not block it: it models radio range and
attention, not line of sight.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from sb3_mavsn.world.camera import FIELD_OF_VIEW_DEG

COMM_MARGIN = 1.0
"""How far the area extends beyond each side of the field of view (metres, the paper's 1.0 m)."""
COMM_DEPTH = 5.0
"""Depth of the field-of-view triangle along the heading (metres): the semantic map's
range, beyond which a sender's view carries no map information."""


Point = tuple[float, float]


def _corners(x: float, z: float, yaw_deg: float, depth: float) -> tuple[Point, Point, Point]:
    """:func:`view_triangle`'s corners as plain floats (apex, then the far corners)."""
    yaw = math.radians(yaw_deg)
    forward_x, forward_z = math.sin(yaw), math.cos(yaw)
    right_x, right_z = math.cos(yaw), -math.sin(yaw)
    half = depth * math.tan(math.radians(FIELD_OF_VIEW_DEG) / 2)
    far_x, far_z = x + depth * forward_x, z + depth * forward_z
    return (x, z), (far_x - half * right_x, far_z - half * right_z), (far_x + half * right_x, far_z + half * right_z)


def view_triangle(x: float, z: float, yaw_deg: float, depth: float = COMM_DEPTH) -> np.ndarray:
    """Corners ``(3, 2)`` (``x``, ``z``) of the floor-plane field of view of an agent at ``(x, z)``."""
    return np.array(_corners(float(x), float(z), float(yaw_deg), float(depth)))


def _segment_distance(px: float, pz: float, a: Point, b: Point) -> float:
    ab_x, ab_z = b[0] - a[0], b[1] - a[1]
    t = min(max(((px - a[0]) * ab_x + (pz - a[1]) * ab_z) / (ab_x * ab_x + ab_z * ab_z), 0.0), 1.0)
    dx, dz = px - (a[0] + t * ab_x), pz - (a[1] + t * ab_z)
    return math.sqrt(dx * dx + dz * dz)


def _triangle_distance(px: float, pz: float, tri: Sequence[Point]) -> float:
    """:func:`distance_to_triangle` on plain floats: called for every sender and agent pair of
    every step, where numpy's per-call cost on 2-vectors was most of the work."""
    signs = [
        (tri[(k + 1) % 3][0] - tri[k][0]) * (pz - tri[k][1]) - (tri[(k + 1) % 3][1] - tri[k][1]) * (px - tri[k][0])
        for k in range(3)
    ]
    if all(s >= 0 for s in signs) or all(s <= 0 for s in signs):
        return 0.0
    return min(_segment_distance(px, pz, tri[k], tri[(k + 1) % 3]) for k in range(3))


def distance_to_triangle(p: np.ndarray, tri: np.ndarray) -> float:
    """Euclidean distance from point ``p`` to the (filled) triangle ``tri`` (0 inside)."""
    corners = [(float(c[0]), float(c[1])) for c in np.asarray(tri, dtype=np.float64)]
    return _triangle_distance(float(p[0]), float(p[1]), corners)


def in_comm_area(
    sender_x: float,
    sender_z: float,
    sender_yaw: float,
    x: float,
    z: float,
    margin: float = COMM_MARGIN,
    depth: float = COMM_DEPTH,
) -> bool:
    """Whether floor point ``(x, z)`` lies in the communication area of the sender."""
    area = _corners(float(sender_x), float(sender_z), float(sender_yaw), float(depth))
    return _triangle_distance(float(x), float(z), area) <= margin


def receivers(positions: np.ndarray, yaws: np.ndarray, sender: int) -> list[int]:
    """Indices of the agents (other than ``sender``) inside the sender's communication area.

    :param positions: ``(N, 2)`` floor positions ``(x, z)`` of all agents.
    :param yaws: ``(N,)`` yaws in degrees.
    :raises ValueError: for mismatched shapes or a sender index out of range.
    """
    positions = np.asarray(positions, dtype=np.float64)
    if positions.ndim != 2 or positions.shape[1] != 2 or len(yaws) != len(positions):
        raise ValueError(f"positions {positions.shape} and yaws ({len(yaws)},) must be (N, 2) and (N,)")
    if not 0 <= sender < len(positions):
        raise ValueError(f"sender {sender!r} is out of range 0..{len(positions) - 1}")
    points = positions.tolist()
    area = _corners(*points[sender], float(yaws[sender]), COMM_DEPTH)  # once per sender, as in_comm_area draws it
    return [a for a, (x, z) in enumerate(points) if a != sender and _triangle_distance(x, z, area) <= COMM_MARGIN]

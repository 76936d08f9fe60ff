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

import numpy as np

from sb3_mavsn.world.camera import FIELD_OF_VIEW_DEG

COMM_MARGIN = 1.0
"""How far the area extends beyond each side of the field of view (metres, the paper's 1.0 m)."""
COMM_DEPTH = 5.0
"""Depth of the field-of-view triangle along the heading (metres): the semantic map's
range, beyond which a sender's view carries no map information."""


def view_triangle(x: float, z: float, yaw_deg: float, depth: float = COMM_DEPTH) -> np.ndarray:
    """Corners ``(3, 2)`` (``x``, ``z``) of the floor-plane field of view of an agent at ``(x, z)``."""
    yaw = math.radians(yaw_deg)
    forward = np.array([math.sin(yaw), math.cos(yaw)])
    right = np.array([math.cos(yaw), -math.sin(yaw)])
    half = depth * math.tan(math.radians(FIELD_OF_VIEW_DEG) / 2)
    apex = np.array([x, z])
    return np.stack([apex, apex + depth * forward - half * right, apex + depth * forward + half * right])


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    ab = b - a
    t = float(np.clip(np.dot(p - a, ab) / np.dot(ab, ab), 0.0, 1.0))
    return float(np.linalg.norm(p - (a + t * ab)))


def distance_to_triangle(p: np.ndarray, tri: np.ndarray) -> float:
    """Euclidean distance from point ``p`` to the (filled) triangle ``tri`` (0 inside)."""
    signs = []
    for k in range(3):
        edge, rel = tri[(k + 1) % 3] - tri[k], p - tri[k]
        signs.append(edge[0] * rel[1] - edge[1] * rel[0])
    if all(s >= 0 for s in signs) or all(s <= 0 for s in signs):
        return 0.0
    return min(_segment_distance(p, tri[k], tri[(k + 1) % 3]) for k in range(3))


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
    return distance_to_triangle(np.array([x, z]), view_triangle(sender_x, sender_z, sender_yaw, depth)) <= margin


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
    sx, sz = positions[sender]
    area = view_triangle(sx, sz, float(yaws[sender]))  # once per sender, as in_comm_area draws it
    return [a for a in range(len(positions)) if a != sender and distance_to_triangle(positions[a], area) <= COMM_MARGIN]

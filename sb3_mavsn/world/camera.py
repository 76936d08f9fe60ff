"""Camera geometry shared by the renderer, the mappers and the Found rule: the pinhole model of
AI2-THOR's default camera and the world-frame ray of every pixel for each orientation."""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

FIELD_OF_VIEW_DEG = 90.0
"""Horizontal field of view, as AI2-THOR's default camera."""


def camera_rotation(yaw_deg: float, horizon_deg: float) -> np.ndarray:
    """Camera-to-world rotation; columns are the camera's right, up and forward axes.

    Yaw 0 faces ``+z``, 90 faces ``+x``; a positive horizon looks down (AI2-THOR).
    """
    yaw, pitch = math.radians(yaw_deg), math.radians(horizon_deg)
    sy, cy, sp, cp = math.sin(yaw), math.cos(yaw), math.sin(pitch), math.cos(pitch)
    right = (cy, 0.0, -sy)
    up = (sy * sp, cp, cy * sp)
    forward = (sy * cp, -sp, cy * cp)
    return np.array([right, up, forward], dtype=np.float64).T.copy()


def pixel_directions(width: int, height: int) -> tuple[np.ndarray, float]:
    """Camera-frame ray of every pixel centre with ``z = 1``, and the focal length in pixels."""
    focal = 0.5 * width / math.tan(math.radians(FIELD_OF_VIEW_DEG) / 2)
    cols = (np.arange(width) + 0.5 - width / 2) / focal
    rows = -(np.arange(height) + 0.5 - height / 2) / focal
    dirs = np.empty((height, width, 3), dtype=np.float64)
    dirs[:, :, 0] = cols[None, :]
    dirs[:, :, 1] = rows[:, None]
    dirs[:, :, 2] = 1.0
    return dirs, focal


@lru_cache(maxsize=128)
def direction_table(
    width: int, height: int, yaw_deg: float, horizon_deg: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World-frame ray directions ``(H*W, 3)`` of every pixel, their inverses and the rotation.

    Cached per orientation: agents only ever use 4 yaws x 4 horizons, so rendering never
    rotates rays. Inverse components of axis-parallel rays are a huge finite number.
    """
    rotation = camera_rotation(yaw_deg, horizon_deg)
    dirs_cam, _ = pixel_directions(width, height)
    dirs = np.ascontiguousarray(dirs_cam.reshape(-1, 3) @ rotation.T)
    with np.errstate(divide="ignore"):
        inv = np.where(dirs != 0.0, 1.0 / np.where(dirs != 0.0, dirs, 1.0), 1e30)
    for array in (dirs, inv, rotation):
        array.setflags(write=False)
    return dirs, inv, rotation

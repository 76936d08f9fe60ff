"""Labels of teammates' bodies from their broadcast positions (``teammate_radius``).

With a learned segmenter a team maps more wrong target cells than one agent: a teammate fills a
ninth of an average frame at N = 3 (rooms), and the pixels of it the network labels as some
object become class cells where the teammate stood (docs/perception.md, "Teammates in view").
Dilating the network's own ``Agent`` regions does not catch them (whole regions are wrong, not
their edges). Every agent knows where its teammates stand when each broadcasts its grid position
every primitive step (:data:`~sb3_mavsn.comm.bandwidth.POSE_EVENT_BYTES`, counted like found
events), so a pixel whose back-projected point lies within ``radius`` metres (horizontally) of
a teammate's position is labelled ``Agent``: it then marks no class, no obstacle and votes for
``Agent`` in a votes map.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numba import njit

from sb3_mavsn.checks import is_number
from sb3_mavsn.world.camera import direction_table
from sb3_mavsn.world.labels import AGENT_LABEL


def check_radius(radius: object) -> float:
    """``radius`` as a float if it is a finite number in ``0 .. 2`` metres.

    :raises ValueError: naming the value otherwise.
    """
    if not is_number(radius) or not 0.0 <= float(radius) <= 2.0:  # type: ignore[arg-type]
        raise ValueError(f"teammate_radius is {radius!r}; expected a number of metres in 0..2 (0: off)")
    return float(radius)  # type: ignore[arg-type]


def label_teammates(
    labels: np.ndarray,
    depth: np.ndarray,
    position: tuple[float, float],
    yaw: float,
    horizon: float,
    teammates: Sequence[tuple[float, float]],
    radius: float,
) -> int:
    """Set ``labels`` ``(H, W)`` to ``Agent`` (in place) where the pixel's point lies within
    ``radius`` of one of ``teammates`` (x, z in metres); returns how many pixels changed label.

    :param depth: the view's depth ``(H, W)`` (metres along each pixel's ray).
    :param position: the camera's (x, z); ``yaw``, ``horizon``: its orientation (degrees).
    """
    if not labels.flags.c_contiguous or labels.shape != depth.shape:
        raise ValueError(
            f"labels are {labels.shape} (C-contiguous: {labels.flags.c_contiguous}); expected a C-contiguous "
            f"array of the depth's shape {depth.shape} (it is written in place)"
        )
    if not len(teammates) or radius <= 0.0:
        return 0
    height, width = depth.shape
    directions, _, _ = direction_table(width, height, float(yaw), float(horizon))
    points = np.asarray(teammates, dtype=np.float64).reshape(-1, 2)
    return _label_near(labels.reshape(-1), depth.reshape(-1), directions, position[0], position[1], points, radius)


@njit(cache=True)
def _label_near(
    labels: np.ndarray, depth: np.ndarray, directions: np.ndarray, x: float, z: float, points: np.ndarray, radius: float
) -> int:
    changed, limit = 0, radius * radius
    for p in range(labels.size):
        if labels[p] == AGENT_LABEL:
            continue
        px, pz = x + directions[p, 0] * depth[p], z + directions[p, 2] * depth[p]
        for t in range(points.shape[0]):
            if (px - points[t, 0]) ** 2 + (pz - points[t, 1]) ** 2 < limit:
                labels[p] = AGENT_LABEL
                changed += 1
                break
    return changed

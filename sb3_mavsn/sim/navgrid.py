"""The 0.25 m navigation grid: which grid points an agent can stand on.

Grid point ``(gx, gz)`` sits at ``x = x0 + (gx + 0.5) * GRID_SIZE``,
``z = z0 + (gz + 0.5) * GRID_SIZE`` where ``(x0, z0)`` is the scene's outer corner. A point is
free when a disc of :data:`AGENT_RADIUS` around it touches no wall, no furniture and no object
standing on the floor. Adjacent free points are always joined by a free straight move (walls
are thicker than ``GRID_SIZE - 2 * AGENT_RADIUS``), so the free points with 4-neighbour
adjacency are the reachable floor.
"""

from __future__ import annotations

import cv2
import numpy as np
from numba import njit

from sb3_mavsn.world.model import Rect, Scene

GRID_SIZE = 0.25
"""Step length of MoveAhead and spacing of the navigation grid (metres)."""
AGENT_RADIUS = 0.2
"""Radius of an agent's body for collisions with the scene (metres)."""
YAWS = (0, 90, 180, 270)
HORIZONS = (-30, 0, 30, 60)
"""Camera horizons in degrees: -30 looks up, 60 looks down (AI2-THOR's limits)."""
YAW_STEP = {0: (0, 1), 90: (1, 0), 180: (0, -1), 270: (-1, 0)}
"""Grid offset ``(dgx, dgz)`` of one MoveAhead at each yaw."""


def grid_shape(bounds: Rect) -> tuple[int, int]:
    """Number of grid points ``(nx, nz)`` inside ``bounds``."""
    x0, z0, x1, z1 = bounds
    return round((x1 - x0) / GRID_SIZE), round((z1 - z0) / GRID_SIZE)


def grid_to_world(bounds: Rect, gx: int | np.ndarray, gz: int | np.ndarray) -> tuple:
    """World ``(x, z)`` of grid point(s) ``(gx, gz)``."""
    return bounds[0] + (np.asarray(gx) + 0.5) * GRID_SIZE, bounds[1] + (np.asarray(gz) + 0.5) * GRID_SIZE


def obstacle_rects(scene: Scene) -> list[Rect]:
    """Floor footprints that block walking: interior walls, furniture and floor objects."""
    rects: list[Rect] = [(w[0], w[2], w[3], w[5]) for w in scene.walls]
    rects += [obj.footprint for obj in scene.objects if obj.relation == "floor"]
    return rects


def free_mask(bounds: Rect, rects: list[Rect], radius: float = AGENT_RADIUS) -> np.ndarray:
    """Boolean ``(nx, nz)`` mask of grid points whose disc of ``radius`` clears every rect and the shell."""
    nx, nz = grid_shape(bounds)
    px, pz = grid_to_world(bounds, np.arange(nx)[:, None], np.arange(nz)[None, :])
    x0, z0, x1, z1 = bounds
    free = (px - x0 >= radius) & (x1 - px >= radius) & (pz - z0 >= radius) & (z1 - pz >= radius)
    r2 = radius * radius
    for rx0, rz0, rx1, rz1 in rects:
        dx = np.maximum(np.maximum(rx0 - px, 0.0), px - rx1)
        dz = np.maximum(np.maximum(rz0 - pz, 0.0), pz - rz1)
        free &= dx * dx + dz * dz >= r2
    return free


def components(mask: np.ndarray) -> np.ndarray:
    """Label the 4-connected components of ``mask`` (0 = not in mask, then 1, 2, ...)."""
    if mask.size == 0:
        return np.zeros(mask.shape, dtype=np.int32)
    _, labels = cv2.connectedComponents(mask.astype(np.uint8), connectivity=4)
    return labels.astype(np.int32)


def num_components(mask: np.ndarray) -> int:
    """Number of 4-connected components of ``mask`` (0 for an empty mask)."""
    return int(components(mask).max(initial=0))


def reachable_mask(scene: Scene) -> np.ndarray:
    """Free grid points of ``scene`` (in a valid scene they form one connected component)."""
    return free_mask(scene.bounds, obstacle_rects(scene))


@njit(cache=True)
def _multi_source_bfs(free: np.ndarray, sources: np.ndarray) -> np.ndarray:
    nx, nz = free.shape
    dist = np.full((nx, nz), -1, dtype=np.int64)
    queue = np.empty(nx * nz, dtype=np.int64)
    tail = 0
    for x in range(nx):
        for z in range(nz):
            if sources[x, z] and free[x, z]:
                dist[x, z] = 0
                queue[tail] = x * nz + z
                tail += 1
    head = 0
    while head < tail:
        cur = queue[head]
        head += 1
        x, z = cur // nz, cur % nz
        for dx, dz in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            ax, az = x + dx, z + dz
            if 0 <= ax < nx and 0 <= az < nz and free[ax, az] and dist[ax, az] < 0:
                dist[ax, az] = dist[x, z] + 1
                queue[tail] = ax * nz + az
                tail += 1
    return dist


def geodesic_steps(free: np.ndarray, sources: np.ndarray) -> np.ndarray:
    """MoveAhead steps from every free grid point to the nearest free source point (-1: unreachable).

    :raises ValueError: if the two masks differ in shape.
    """
    if free.shape != sources.shape:
        raise ValueError(f"free {free.shape} and sources {sources.shape} masks differ in shape")
    return _multi_source_bfs(free.astype(np.bool_), sources.astype(np.bool_))

"""Breadth-first search to a sub-goal on the agent's own map, replanned every primitive step.

The agent moves on the 0.25 m navigation grid (:mod:`sb3_mavsn.sim.navgrid`), so the planner
searches that grid. A grid point is blocked when an occupied 5 cm map cell lies closer than
the agent's radius to it (the obstacles inflated by the agent's radius); cells not yet seen
count as free, so the agent explores optimistically and replans when it sees more. Points
where a MoveAhead failed (an obstacle the map missed, another agent) can be passed in as
extra blocks. When the sub-goal cannot be reached on the current map, the planner heads for
the reachable point nearest to it.
"""

from __future__ import annotations

from collections.abc import Iterable
from functools import lru_cache

import numpy as np
from numba import njit

from sb3_mavsn.mapping.semantic_map import CELL_SIZE
from sb3_mavsn.sim.navgrid import AGENT_RADIUS, GRID_SIZE, YAW_STEP, grid_shape
from sb3_mavsn.sim.simulator import Action
from sb3_mavsn.world.pose import Pose

_CELLS_PER_POINT = round(GRID_SIZE / CELL_SIZE)
_STEPS = np.array([(1, 0), (-1, 0), (0, 1), (0, -1)], dtype=np.int64)
_YAW_OF_STEP = {step: yaw for yaw, step in YAW_STEP.items()}


OBSTACLE_MODELS = ("cells", "centres")
"""How the planner reads an occupied 5 cm map cell (``EnvConfig.planner_obstacles``): ``"cells"``
keeps the agent's radius from every point of the cell, ``"centres"`` from the cell's centre. An
obstacle's surface lies somewhere inside its cell, so ``"cells"`` blocks every grid point the
simulator blocks and some free ones too, enough to cut narrow passages and leave targets out of
reach; ``"centres"`` blocks almost no free point but lets the planner try a few the simulator
refuses (docs/methods.md, "The planner's obstacles")."""


@lru_cache(maxsize=8)
def _inflation_offsets(radius: float, model: str = "cells") -> np.ndarray:
    """Offsets ``(K, 2)``, from the cell a grid point lies in, of the cells that block the point when
    occupied (read-only: cached, as the planner asks every primitive step).

    Grid point ``g`` lies at the centre of cell ``5 g + 2`` (points sit 0.125 m into each 0.25 m
    step, cells are 0.05 m), so a cell ``d`` cells away along an axis has its nearest point
    ``max(0, |d| - 0.5)`` cells from the point and its centre ``|d|`` cells: under ``"cells"`` a
    cell blocks when its nearest point lies closer than ``radius``, under ``"centres"`` when its
    centre does.
    """
    reach = int(np.ceil(radius / CELL_SIZE)) + 1
    slack = 0.5 if model == "cells" else 0.0
    out = []
    for di in range(-reach, reach + 1):
        for dj in range(-reach, reach + 1):
            gap_x = max(0.0, abs(di) - slack) * CELL_SIZE
            gap_z = max(0.0, abs(dj) - slack) * CELL_SIZE
            if gap_x * gap_x + gap_z * gap_z < radius * radius:
                out.append((di, dj))
    offsets = np.array(out, dtype=np.int64).reshape(-1, 2)
    offsets.flags.writeable = False
    return offsets


@njit(cache=True)
def _blocked_kernel(occupied: np.ndarray, nx: int, nz: int, offsets: np.ndarray, base: int) -> np.ndarray:
    """``blocked[g]``: whether an occupied cell lies at one of ``offsets`` from grid point ``g``'s cell
    (cells outside the map count as free)."""
    rows, cols = occupied.shape
    blocked = np.zeros((nx, nz), dtype=np.bool_)
    for gx in range(nx):
        for gz in range(nz):
            ci, cj = gx * _CELLS_PER_POINT + base, gz * _CELLS_PER_POINT + base
            for k in range(offsets.shape[0]):
                i, j = ci + offsets[k, 0], cj + offsets[k, 1]
                if 0 <= i < rows and 0 <= j < cols and occupied[i, j]:
                    blocked[gx, gz] = True
                    break
    return blocked


def blocked_points(
    occupied: np.ndarray, grid: tuple[int, int], radius: float = AGENT_RADIUS, model: str = "cells"
) -> np.ndarray:
    """Grid points ``(nx, nz)`` that an occupied map cell ``(L, W)`` lies closer than ``radius`` to
    (its nearest point, or its centre, as ``model`` of :data:`OBSTACLE_MODELS` says).

    :raises ValueError: if ``occupied`` is not a 2-D map covering the grid, or for an unknown model.
    """
    if model not in OBSTACLE_MODELS:
        raise ValueError(f"model is {model!r}; expected one of {OBSTACLE_MODELS}")
    nx, nz = grid
    if occupied.ndim != 2 or occupied.shape[0] < nx * _CELLS_PER_POINT or occupied.shape[1] < nz * _CELLS_PER_POINT:
        raise ValueError(f"occupied map has shape {occupied.shape}; expected (L, W) covering {nx}x{nz} grid points")
    offsets = _inflation_offsets(radius, model)
    base = _CELLS_PER_POINT // 2  # the cell the point lies at the centre of: index 5 g + 2
    return _blocked_kernel(np.ascontiguousarray(occupied, dtype=np.bool_), nx, nz, offsets, base)


@njit(cache=True)
def _bfs_first_step(blocked: np.ndarray, sx: int, sz: int, gx: int, gz: int, steps: np.ndarray) -> tuple[int, int, int]:
    """BFS from the start; returns (first step index or -1, target x, target z).

    The target is the goal if reachable, else the reached point nearest to the goal
    (Euclidean, ties broken by path length).
    """
    nx, nz = blocked.shape
    parent = np.full((nx, nz), -2, dtype=np.int64)
    queue = np.empty(nx * nz, dtype=np.int64)
    parent[sx, sz] = -1
    queue[0] = sx * nz + sz
    head, tail = 0, 1
    best, best_d2 = sx * nz + sz, (sx - gx) ** 2 + (sz - gz) ** 2
    while head < tail:
        cur = queue[head]
        head += 1
        x, z = cur // nz, cur % nz
        d2 = (x - gx) ** 2 + (z - gz) ** 2
        if d2 < best_d2:
            best, best_d2 = cur, d2
            if d2 == 0:
                break
        for k in range(4):
            ax, az = x + steps[k, 0], z + steps[k, 1]
            if 0 <= ax < nx and 0 <= az < nz and parent[ax, az] == -2 and not blocked[ax, az]:
                parent[ax, az] = cur
                queue[tail] = ax * nz + az
                tail += 1
    tx, tz = best // nz, best % nz
    if best == sx * nz + sz:
        return -1, tx, tz
    cur = best
    while parent[cur // nz, cur % nz] != sx * nz + sz:
        cur = parent[cur // nz, cur % nz]
    dx, dz = cur // nz - sx, cur % nz - sz
    for k in range(4):
        if steps[k, 0] == dx and steps[k, 1] == dz:
            return k, tx, tz
    return -1, tx, tz


def next_action(
    pose: Pose,
    goal: tuple[int, int],
    occupied: np.ndarray,
    bounds: tuple[float, float, float, float],
    extra_blocked: Iterable[tuple[int, int]] = (),
    horizon: int | None = None,
    obstacles: str = "cells",
) -> Action | None:
    """The primitive action that heads from ``pose`` towards grid point ``goal``.

    :param occupied: the agent's occupied layer ``(L, W)`` (non-zero = obstacle), in the map
        frame of ``bounds``.
    :param extra_blocked: grid points known to be blocked although the map shows them free.
    :param horizon: camera horizon to restore first (``None`` leaves the horizon alone).
    :param obstacles: how occupied cells block grid points (:data:`OBSTACLE_MODELS`).
    :returns: ``None`` when the agent stands at the goal, or at the reachable point nearest
        to it (nothing left to do for this sub-goal).
    """
    if horizon is not None and pose.horizon != horizon:
        return Action.LOOK_DOWN if pose.horizon < horizon else Action.LOOK_UP
    grid = grid_shape(bounds)
    blocked = blocked_points(occupied, grid, model=obstacles)
    for point in extra_blocked:
        blocked[point] = True
    blocked[pose.gx, pose.gz] = False
    gx = min(max(int(goal[0]), 0), grid[0] - 1)
    gz = min(max(int(goal[1]), 0), grid[1] - 1)
    step, _, _ = _bfs_first_step(blocked, pose.gx, pose.gz, gx, gz, _STEPS)
    if step < 0:
        return None
    want = _YAW_OF_STEP[(int(_STEPS[step, 0]), int(_STEPS[step, 1]))]
    turn = (want - pose.yaw) % 360
    if turn == 0:
        return Action.MOVE_AHEAD
    return Action.ROTATE_LEFT if turn == 270 else Action.ROTATE_RIGHT

"""The optimal team schedule length ``L_i`` of SPL: the fewest primitive steps for N agents to
find every target.

Definitions (the paper leaves the details open; these are ours):

- The pose graph has one node per free grid point x yaw x horizon; its edges are the
  primitive actions MoveAhead, RotateRight/Left and LookUp/Down, each costing one step.
- A *found pose* of a target category is a pose from which the simulator's Found would find
  it in an otherwise empty scene (no other agent in view; same resolution and pixel rule).
  Found costs one step and finds every still-unfound target visible from that pose.
- Each agent ends with Done (one step). ``L_i`` is the minimum, over the ways to split the
  targets among the agents and over the agents' routes, of the *last* agent's Done step: the
  makespan, comparable to the paper's ``D_i`` (the step of the last agent's Done). An agent
  that is assigned no target just performs Done (1 step).

Each agent's cheapest route for every subset of targets comes from one breadth-first search
over (pose, targets-found-so-far); the split is then searched exhaustively (at most
``5 ** 5`` assignments).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from functools import lru_cache

import numpy as np
from numba import njit

from sb3_mavsn.sim.navgrid import HORIZONS, YAW_STEP, YAWS, grid_to_world, reachable_mask
from sb3_mavsn.sim.render import Renderer
from sb3_mavsn.sim.simulator import FOUND_DISTANCE, footprint_distance, found_min_pixels
from sb3_mavsn.world.model import Scene
from sb3_mavsn.world.pose import Pose

_UNREACHED = np.iinfo(np.int32).max


def found_pose_masks(scene: Scene, targets: Sequence[str], width: int = 128, height: int = 128) -> np.ndarray:
    """Boolean ``(M, nx, nz, 4 yaws, 4 horizons)``: poses from which Found finds target ``m``.

    Each pose within reach of some target's instance counts the pixels of those instances once
    (:meth:`Renderer.instance_pixels`, which casts only the rays that can see them).
    """
    free = reachable_mask(scene)
    renderer = Renderer(scene, width, height)
    min_pixels = found_min_pixels(width, height)
    masks = np.zeros((len(targets), *free.shape, len(YAWS), len(HORIZONS)), dtype=bool)
    gx, gz = np.nonzero(free)
    wx, wz = grid_to_world(scene.bounds, gx, gz)
    instances: list[tuple[int, int, tuple[float, float, float, float]]] = []  # (target m, instance id, footprint)
    for m, target in enumerate(targets):
        found = [
            (m, renderer.object_instance(k), o.footprint) for k, o in enumerate(scene.objects) if o.category == target
        ]
        if not found:
            raise ValueError(f"target {target!r} is not present in {scene.name}")
        instances += found
    for p in range(len(gx)):
        x, z = float(wx[p]), float(wz[p])
        near = [(m, ident) for m, ident, rect in instances if footprint_distance(x, z, rect) < FOUND_DISTANCE]
        if not near:
            continue
        owners = np.array([m for m, _ in near])
        idents = np.array([ident for _, ident in near])
        for yi, yaw in enumerate(YAWS):
            for hi, horizon in enumerate(HORIZONS):
                seen = renderer.instance_pixels(x, z, yaw, horizon, idents) >= min_pixels
                masks[owners[seen], gx[p], gz[p], yi, hi] = True
    return masks


@njit(cache=True)
def _route_costs(free: np.ndarray, finds: np.ndarray, start: np.ndarray, steps: np.ndarray) -> np.ndarray:
    """BFS over (pose, found-subset); returns, per subset, the fewest steps to have found it.

    ``finds[x, z, yaw, horizon]`` is the bit mask of targets a Found there would find.
    """
    nx, nz = free.shape
    n_subsets = 1 << 5
    dist = np.full((nx, nz, 4, 4, n_subsets), -1, dtype=np.int32)
    queue = np.empty((nx * nz * 16 * n_subsets, 5), dtype=np.int32)
    head, tail = 0, 0
    dist[start[0], start[1], start[2], start[3], 0] = 0
    queue[tail, :4] = start
    queue[tail, 4] = 0
    tail += 1
    best = np.full(n_subsets, np.iinfo(np.int32).max, dtype=np.int32)
    while head < tail:
        x, z, y, h, s = queue[head, 0], queue[head, 1], queue[head, 2], queue[head, 3], queue[head, 4]
        head += 1
        d = dist[x, z, y, h, s]
        if d < best[s]:
            best[s] = d
        for action in range(6):
            ax, az, ay, ah, as_ = x, z, y, h, s
            if action == 0:
                ax, az = x + steps[y, 0], z + steps[y, 1]
                if ax < 0 or az < 0 or ax >= nx or az >= nz or not free[ax, az]:
                    continue
            elif action == 1:
                ay = (y + 1) % 4
            elif action == 2:
                ay = (y + 3) % 4
            elif action == 3:
                if h == 0:
                    continue
                ah = h - 1
            elif action == 4:
                if h == 3:
                    continue
                ah = h + 1
            else:
                as_ = s | finds[x, z, y, h]
                if as_ == s:
                    continue
            if dist[ax, az, ay, ah, as_] < 0:
                dist[ax, az, ay, ah, as_] = d + 1
                queue[tail, 0], queue[tail, 1], queue[tail, 2], queue[tail, 3], queue[tail, 4] = ax, az, ay, ah, as_
                tail += 1
    # A route that found a superset also covers the subset.
    for s in range(n_subsets - 1, -1, -1):
        for t in range(n_subsets):
            if t & s == s and best[t] < best[s]:
                best[s] = best[t]
    return best


def optimal_steps(
    scene: Scene, targets: Sequence[str], starts: Sequence[Pose], width: int = 128, height: int = 128
) -> int:
    """``L_i``: the fewest primitive steps until the last of ``len(starts)`` agents is Done with every target found.

    :raises ValueError: for more than 5 targets, a target absent from the scene, or a target
        no reachable pose can find.
    """
    if not 1 <= len(targets) <= 5:
        raise ValueError(f"got {len(targets)} targets; expected 1..5")
    masks = _cached_masks(scene, tuple(targets), width, height)
    for m, target in enumerate(targets):
        if not masks[m].any():
            raise ValueError(f"target {target!r} cannot be found from any reachable pose of {scene.name}")
    finds = np.zeros(masks.shape[1:], dtype=np.int32)
    for m in range(len(targets)):
        finds |= masks[m].astype(np.int32) << m
    free = reachable_mask(scene)
    steps = np.array([YAW_STEP[y] for y in YAWS], dtype=np.int32)
    per_agent = [
        _route_costs(free, finds, np.array([p.gx, p.gz, YAWS.index(p.yaw), HORIZONS.index(p.horizon)], np.int32), steps)
        for p in starts
    ]
    best = _UNREACHED
    for assignment in itertools.product(range(len(starts)), repeat=len(targets)):
        subsets = [0] * len(starts)
        for m, agent in enumerate(assignment):
            subsets[agent] |= 1 << m
        makespan = max(int(per_agent[a][subsets[a]]) + 1 for a in range(len(starts)))
        best = min(best, makespan)
    if best >= _UNREACHED:
        raise ValueError(f"targets {list(targets)} cannot all be reached from the start poses in {scene.name}")
    return best


@lru_cache(maxsize=64)
def _cached_masks(scene: Scene, targets: tuple[str, ...], width: int, height: int) -> np.ndarray:
    return found_pose_masks(scene, targets, width, height)

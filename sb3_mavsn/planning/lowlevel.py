"""The low level of the hierarchical decision: what one agent does inside a sub-goal, and the
macro step that runs every agent's low level in lock-step.

Rules, in order, for an agent that is not Done:

1. **Done** once the agent knows every target is found (found events reach every agent).
2. **Found** when its own perception shows an unfound target covering at least ``min_pixels``
   pixels whose nearest pixel lies closer than :data:`~sb3_mavsn.sim.simulator.FOUND_DISTANCE`
   horizontally (:func:`found_claims`), unless a Found already failed there
   (:class:`~sb3_mavsn.planning.found_memory.FoundMemory`); the simulator then judges it on
   ground truth.
3. Otherwise the BFS step towards the sub-goal on the agent's own map
   (:func:`~sb3_mavsn.planning.bfs.next_action`). At the sub-goal the first step of a macro step
   turns right (a decision always acts); a later one reports the sub-goal reached (``None``).

A macro step (:func:`macro_step`) runs up to ``d`` primitive steps and ends early when any agent
reaches its sub-goal, a target is found, or the episode's step budget runs out.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from functools import lru_cache

import numpy as np

from sb3_mavsn.planning.bfs import next_action
from sb3_mavsn.planning.found_memory import FoundMemory
from sb3_mavsn.sim.simulator import FOUND_DISTANCE, Action
from sb3_mavsn.world.camera import direction_table
from sb3_mavsn.world.labels import category_label
from sb3_mavsn.world.model import Rect
from sb3_mavsn.world.pose import Pose


@lru_cache(maxsize=64)
def _horizontal_scale(width: int, height: int, yaw: float, horizon: float) -> np.ndarray:
    """Horizontal distance per metre of z-depth of every pixel's ray."""
    dirs, _, _ = direction_table(width, height, yaw, horizon)
    scale = np.hypot(dirs[:, 0], dirs[:, 2]).reshape(height, width)
    scale.setflags(write=False)
    return scale


def found_claims(
    semantic: np.ndarray,
    depth: np.ndarray,
    pose: Pose,
    targets: tuple[str, ...],
    min_pixels: int,
    memory: FoundMemory | None = None,
    position: tuple[float, float] | None = None,
) -> dict[str, np.ndarray]:
    """What a Found would claim: the targets the agent's *own perception* shows in view closer than
    the Found distance, each with its labelled pixels within reach (``(H, W)`` bool).

    A target counts when its label covers at least ``min_pixels`` pixels, the nearest of them
    lies less than :data:`FOUND_DISTANCE` away horizontally (from depth and ray direction) and
    ``memory`` (the agent's failed Founds; ``position`` is its floor position) allows its pixels
    within reach. The simulator then judges the Found on ground truth.

    :raises ValueError: when ``memory`` is given without ``position``.
    """
    if memory is not None and position is None:
        raise ValueError("position is None; expected the agent's floor (x, z) to place its pixels in the memory")
    claims = {}
    for target in targets:
        near = _pixels_in_reach(semantic, depth, pose, target, min_pixels)
        if near is None:
            continue
        if memory is None or memory.allows(target, near, depth, position, pose.yaw, pose.horizon, min_pixels):  # type: ignore[arg-type]
            claims[target] = near
    return claims


def _pixels_in_reach(
    semantic: np.ndarray, depth: np.ndarray, pose: Pose, target: str, min_pixels: int
) -> np.ndarray | None:
    """The pixels labelled ``target`` closer than :data:`FOUND_DISTANCE` horizontally, or ``None``
    unless the label covers ``min_pixels`` pixels and one of them is that close."""
    H, W = semantic.shape
    mask = semantic == category_label(target)
    if np.count_nonzero(mask) < min_pixels:
        return None
    near = mask & (_horizontal_scale(W, H, float(pose.yaw), float(pose.horizon)) * depth < FOUND_DISTANCE)
    return near if near.any() else None


def remember_failed_found(
    memory: FoundMemory,
    claims: dict[str, np.ndarray],
    found: tuple[str, ...],
    depth: np.ndarray,
    pose: Pose,
    position: tuple[float, float],
) -> None:
    """After a Found with ``claims`` (:func:`found_claims`), record in ``memory`` the pixels within
    reach of the targets the simulator did not find (those pixels made the claim; farther ones may
    be a true target)."""
    for target, near in claims.items():
        if target not in found:
            memory.reject(target, near, depth, position, pose.yaw, pose.horizon)


def low_level_action(
    pose: Pose,
    semantic: np.ndarray,
    depth: np.ndarray,
    remaining: tuple[str, ...],
    occupied: np.ndarray,
    goal: tuple[int, int],
    bounds: Rect,
    blocked: Iterable[tuple[int, int]],
    min_pixels: int,
    horizon: int | None,
    first: bool,
    memory: FoundMemory | None = None,
    position: tuple[float, float] | None = None,
    obstacles: str = "cells",
) -> int | None:
    """One agent's primitive action under the rules of the module docstring (``None``: sub-goal reached).

    :param remaining: the targets the agent does not know to be found.
    :param occupied: the agent's own occupied layer, in the map frame of ``bounds``.
    :param goal: the sub-goal's navigation-grid point.
    :param blocked: grid points where a MoveAhead of this sub-goal failed.
    :param horizon: the camera horizon BFS steps restore before moving (``None``: leave it).
    :param first: whether this is the macro step's first primitive step.
    :param memory: the agent's failed Founds; ``position`` its floor position.
    :param obstacles: how the planner reads occupied cells (:data:`~sb3_mavsn.planning.bfs.OBSTACLE_MODELS`).
    """
    if not remaining:
        return int(Action.DONE)
    if found_claims(semantic, depth, pose, remaining, min_pixels, memory, position):
        return int(Action.FOUND)
    action = next_action(pose, goal, occupied, bounds, blocked, horizon=horizon, obstacles=obstacles)
    if action is None:
        return int(Action.ROTATE_RIGHT) if first else None
    return int(action)


def macro_step(
    d: int,
    can_continue: Callable[[], bool],
    plan: Callable[[bool], list[int | None]],
    apply: Callable[[list[int]], bool],
) -> None:
    """Run up to ``d`` lock-step primitive steps of every agent's low level.

    :param can_continue: whether another primitive step may run (step budget left, someone not Done).
    :param plan: every agent's action given whether this is the first step (``None``: sub-goal reached).
    :param apply: performs one primitive step of all agents; returns whether a target was found.
    """
    for k in range(d):
        if not can_continue():
            return
        planned = plan(k == 0)
        if any(p is None for p in planned):
            return
        if apply([int(p) for p in planned]):  # type: ignore[arg-type]
            return

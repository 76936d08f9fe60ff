"""Semantic-mapping figures for ``python -m sb3_mavsn.bench``: speed and oracle-label quality.

- :func:`mapping_ms`: milliseconds of one :meth:`SemanticMap.update` of a 128x128 frame, on the
  calling thread (the kernel is serial: one core), after JIT warm-up. Frames come from the
  scripted tour of the first test scene of each family and are rendered before timing.
- :func:`map_occupied_iou`: occupied IoU of oracle-label tour maps against the ground truth,
  inside the explored area (:mod:`sb3_mavsn.mapping.groundtruth`), averaged over
  ``scenes_per_family`` test scenes of each family.
- :func:`planner_floor`: how the low level's BFS reads a perfect occupied map under each obstacle
  model (:data:`~sb3_mavsn.planning.bfs.OBSTACLE_MODELS`), against the simulator's free points.
"""

from __future__ import annotations

import time

import numpy as np

from sb3_mavsn.mapping.groundtruth import ground_truth_map, oracle_tour_map, score_map, tour_poses
from sb3_mavsn.mapping.semantic_map import OCCUPIED, MapFrame, SemanticMap
from sb3_mavsn.planning.bfs import OBSTACLE_MODELS, blocked_points
from sb3_mavsn.scenes.families import FAMILIES, load_scene
from sb3_mavsn.sim.navgrid import grid_shape, grid_to_world, num_components, reachable_mask
from sb3_mavsn.sim.render import Renderer

FAMILY_NAMES = ("rooms", "apartments")


def _test_scenes(family: str, count: int) -> list[int]:
    test = FAMILIES[family].test
    return [test[i] for i in np.unique(np.linspace(0, len(test) - 1, count).astype(int))]


def mapping_ms(resolution: int = 128, frames_per_family: int = 200, repeats: int = 5) -> float:
    """Best-of-``repeats`` mean time of one map update, in milliseconds.

    :param resolution: side of the square frames in pixels.
    :param frames_per_family: frames taken from each family's first test scene.
    :param repeats: timed passes over all frames; the fastest counts (the others absorb noise
        from other processes).
    """
    jobs = []
    for family in FAMILY_NAMES:
        scene = load_scene(family, FAMILIES[family].test[0])
        renderer = Renderer(scene, resolution, resolution)
        poses = tour_poses(scene)
        frames = []
        for pose in poses[:: max(1, len(poses) // frames_per_family)][:frames_per_family]:
            x, z = (float(v) for v in grid_to_world(scene.bounds, pose.gx, pose.gz))
            view = renderer.render(x, z, pose.yaw, pose.horizon, rgb=False)
            frames.append((view.semantic, view.depth, x, z, pose.yaw, pose.horizon, scene.camera_height))
        jobs.append((MapFrame.of(scene), frames))
    for frame, frames in jobs:
        SemanticMap(frame).update(*frames[0])
    best = float("inf")
    for _ in range(repeats):
        elapsed, count = 0.0, 0
        for frame, frames in jobs:
            semantic_map = SemanticMap(frame)
            start = time.perf_counter()
            for args in frames:
                semantic_map.update(*args)
            elapsed += time.perf_counter() - start
            count += len(frames)
        best = min(best, 1e3 * elapsed / count)
    return best


def family_occupied_iou(family: str, scenes_per_family: int = 3, stride: int = 2, resolution: int = 128) -> float:
    """Mean occupied IoU of oracle tour maps over ``scenes_per_family`` test scenes of ``family``.

    :param family: ``"rooms"`` or ``"apartments"``.
    :param scenes_per_family: test scenes, spread evenly over the family's test split.
    :param stride: tour stride in grid points (:func:`~sb3_mavsn.mapping.groundtruth.tour_poses`).
    :param resolution: side of the square views in pixels.
    """
    scores = []
    for index in _test_scenes(family, scenes_per_family):
        scene = load_scene(family, index)
        semantic_map = oracle_tour_map(scene, tour_poses(scene, stride), resolution=resolution)
        scores.append(score_map(semantic_map.data, ground_truth_map(scene)).occupied_iou)
    return float(np.mean(scores))


def map_occupied_iou(scenes_per_family: int = 3, stride: int = 2, resolution: int = 128) -> float:
    """Mean of :func:`family_occupied_iou` over both families.

    :param scenes_per_family: test scenes per family.
    :param stride: tour stride in grid points.
    :param resolution: side of the square views in pixels.
    """
    return float(np.mean([family_occupied_iou(f, scenes_per_family, stride, resolution) for f in FAMILY_NAMES]))


def planner_floor(family: str) -> dict[str, dict[str, float]]:
    """The planner's reading of ground-truth occupied maps over every test scene of ``family``,
    per obstacle model (:data:`~sb3_mavsn.planning.bfs.OBSTACLE_MODELS`): the percentage of the
    simulator's free grid points it blocks (``free_blocked_pct``), the points it plans through that
    the simulator blocks (``tries_blocked``, a failed MoveAhead each when walked) and the scenes
    whose free floor it cuts into pieces (``floors_cut``). Each scene and its map are built once
    for all models."""
    counts = {model: {"free_blocked": 0, "tries": 0, "cut": 0} for model in OBSTACLE_MODELS}
    free_points = 0
    for index in FAMILIES[family].test:
        scene = load_scene(family, index)
        free = reachable_mask(scene)
        occupied, grid = ground_truth_map(scene)[OCCUPIED], grid_shape(scene.bounds)
        free_points += int(free.sum())
        for model, count in counts.items():
            blocked = blocked_points(occupied, grid, model=model)
            count["free_blocked"] += int((free & blocked).sum())
            count["tries"] += int((~free & ~blocked).sum())
            count["cut"] += num_components(free & ~blocked) > 1
    return {
        model: {
            "free_blocked_pct": round(100 * count["free_blocked"] / free_points, 2),
            "tries_blocked": count["tries"],
            "floors_cut": count["cut"],
            "scenes": len(FAMILIES[family].test),
        }
        for model, count in counts.items()
    }

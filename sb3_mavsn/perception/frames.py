"""Sampling egocentric frames with ground-truth labels from a family's scenes.

A share of the frames (``agents_in_view``) also shows other agents' bodies, placed on
reachable points in front of the camera, so that the segmenter can learn and be scored on
the ``Agent`` label: in a multi-agent episode teammates are often in view.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sb3_mavsn.checks import is_real
from sb3_mavsn.scenes.families import family_spec, load_scene
from sb3_mavsn.sim.navgrid import HORIZONS, YAWS, grid_to_world, reachable_mask
from sb3_mavsn.sim.render import Renderer

MAX_OTHER_AGENTS = 3
"""Most other agents drawn into one frame."""
OTHER_AGENT_RANGE = (0.5, 3.0)
"""Distances (metres) from the camera at which other agents are placed."""
OTHER_AGENT_HALF_ANGLE = 40.0
"""Other agents stand within this angle (degrees) of the viewing direction."""


@dataclass(frozen=True)
class Frames:
    """A batch of frames: ``rgb`` ``(n, H, W, 3)`` uint8, ``depth`` ``(n, H, W)`` float32,
    ``semantic`` ``(n, H, W)`` int16 label ids and the camera ``horizon`` ``(n,)`` in degrees."""

    rgb: np.ndarray
    depth: np.ndarray
    semantic: np.ndarray
    horizon: np.ndarray


def sample_frames(
    family: str, split: str, count: int, seed: int = 0, resolution: int = 128, agents_in_view: float = 0.0
) -> Frames:
    """Render ``count`` frames from uniformly random reachable poses, cycling over the split's scenes.

    :param agents_in_view: probability that a frame shows 1 .. :data:`MAX_OTHER_AGENTS` other
        agents (fewer where the scene has too few reachable points in front of the camera).
    :raises ValueError: for an unknown family or split, a non-positive count or a probability
        outside 0 .. 1.
    """
    if count <= 0:
        raise ValueError(f"count is {count!r}; expected a positive number of frames")
    if not is_real(agents_in_view) or not 0.0 <= agents_in_view <= 1.0:
        raise ValueError(f"agents_in_view is {agents_in_view!r}; expected a probability in 0..1")
    scenes = family_spec(family).split(split)
    rng = np.random.default_rng(seed)
    rgb = np.empty((count, resolution, resolution, 3), dtype=np.uint8)
    depth = np.empty((count, resolution, resolution), dtype=np.float32)
    semantic = np.empty((count, resolution, resolution), dtype=np.int16)
    horizon = np.empty(count, dtype=np.float64)
    per_scene = -(-count // len(scenes))
    k = 0
    for index in scenes:
        if k == count:
            break
        scene = load_scene(family, index)
        renderer = Renderer(scene, resolution, resolution)
        gx, gz = np.nonzero(reachable_mask(scene))
        points = np.stack(grid_to_world(scene.bounds, gx, gz), axis=1)
        for _ in range(min(per_scene, count - k)):
            p = int(rng.integers(len(gx)))
            yaw, horizon_deg = int(rng.choice(YAWS)), int(rng.choice(HORIZONS))
            others = None
            if agents_in_view > 0.0 and rng.random() < agents_in_view:
                others = _other_agents(renderer, points, p, yaw, rng)
            view = renderer.render(float(points[p, 0]), float(points[p, 1]), yaw, horizon_deg, others=others)
            rgb[k], depth[k], semantic[k], horizon[k] = view.rgb, view.depth, view.semantic, horizon_deg
            k += 1
    return Frames(rgb[:k], depth[:k], semantic[:k], horizon[:k])


def _other_agents(
    renderer: Renderer, points: np.ndarray, camera: int, yaw: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """Bodies of 1 .. :data:`MAX_OTHER_AGENTS` agents on reachable ``points`` in front of ``points[camera]``."""
    offset = points - points[camera]
    distance = np.hypot(offset[:, 0], offset[:, 1])
    bearing = np.degrees(np.arctan2(offset[:, 0], offset[:, 1]))  # yaw 0 faces +z, 90 faces +x
    off_axis = np.abs((bearing - yaw + 180.0) % 360.0 - 180.0)
    lo, hi = OTHER_AGENT_RANGE
    candidates = np.flatnonzero((distance >= lo) & (distance <= hi) & (off_axis <= OTHER_AGENT_HALF_ANGLE))
    wanted = int(rng.integers(1, MAX_OTHER_AGENTS + 1))
    chosen: list[int] = []
    for c in rng.permutation(candidates):
        if len(chosen) == wanted:
            break
        if all(math.dist(points[c], points[o]) >= 0.5 for o in chosen):
            chosen.append(int(c))
    positions = np.concatenate([points[[camera]], points[chosen]]) if chosen else points[[camera]]
    return renderer.agent_boxes(positions, skip=0)

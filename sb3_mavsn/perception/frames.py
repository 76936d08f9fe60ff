"""Sampling egocentric frames with ground-truth labels from a family's scenes."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sb3_mavsn.scenes.families import family_spec, load_scene
from sb3_mavsn.sim.navgrid import HORIZONS, YAWS, grid_to_world, reachable_mask
from sb3_mavsn.sim.render import Renderer


@dataclass(frozen=True)
class Frames:
    """A batch of frames: ``rgb`` ``(n, H, W, 3)`` uint8, ``depth`` ``(n, H, W)`` float32 and
    ``semantic`` ``(n, H, W)`` int16 label ids."""

    rgb: np.ndarray
    depth: np.ndarray
    semantic: np.ndarray


def sample_frames(family: str, split: str, count: int, seed: int = 0, resolution: int = 128) -> Frames:
    """Render ``count`` frames from uniformly random reachable poses, cycling over the split's scenes.

    :raises ValueError: for an unknown family or split, or a non-positive count.
    """
    if count <= 0:
        raise ValueError(f"count is {count!r}; expected a positive number of frames")
    scenes = family_spec(family).split(split)
    rng = np.random.default_rng(seed)
    rgb = np.empty((count, resolution, resolution, 3), dtype=np.uint8)
    depth = np.empty((count, resolution, resolution), dtype=np.float32)
    semantic = np.empty((count, resolution, resolution), dtype=np.int16)
    per_scene = -(-count // len(scenes))
    k = 0
    for index in scenes:
        if k == count:
            break
        scene = load_scene(family, index)
        renderer = Renderer(scene, resolution, resolution)
        gx, gz = np.nonzero(reachable_mask(scene))
        for _ in range(min(per_scene, count - k)):
            p = int(rng.integers(len(gx)))
            x, z = grid_to_world(scene.bounds, gx[p], gz[p])
            view = renderer.render(float(x), float(z), int(rng.choice(YAWS)), int(rng.choice(HORIZONS)))
            rgb[k], depth[k], semantic[k] = view.rgb, view.depth, view.semantic
            k += 1
    return Frames(rgb[:k], depth[:k], semantic[:k])

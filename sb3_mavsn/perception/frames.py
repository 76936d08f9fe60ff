"""Sampling egocentric frames with ground-truth labels from a family's scenes.

A share of the frames (``agents_in_view``) also shows other agents' bodies, placed on
reachable points in front of the camera, so that the segmenter can learn and be scored on
the ``Agent`` label: in a multi-agent episode teammates are often in view.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from sb3_mavsn.checks import is_real
from sb3_mavsn.scenes.families import GENERATED, family_spec, generated_scene, load_scene
from sb3_mavsn.sim.navgrid import HORIZONS, YAWS, grid_to_world, reachable_mask
from sb3_mavsn.sim.render import Renderer
from sb3_mavsn.world.model import Scene

MAX_OTHER_AGENTS = 3
"""Most other agents drawn into one frame."""
OTHER_AGENT_RANGE = (0.5, 3.0)
"""Distances (metres) from the camera at which other agents are placed."""
OTHER_AGENT_HALF_ANGLE = 40.0
"""Other agents stand within this angle (degrees) of the viewing direction."""
GENERATED_FRAMES_PER_SCENE = 8
"""Frames drawn from each scene of the ``"generated"`` pool."""


@dataclass(frozen=True)
class Frames:
    """A batch of frames of one family: ``rgb`` ``(n, H, W, 3)`` uint8, ``depth`` ``(n, H, W)``
    float32, ``semantic`` ``(n, H, W)`` int16 label ids, the camera ``horizon`` ``(n,)`` in
    degrees and the family's ``camera_height`` above the floor in metres."""

    rgb: np.ndarray
    depth: np.ndarray
    semantic: np.ndarray
    horizon: np.ndarray
    camera_height: float

    @property
    def camera_heights(self) -> np.ndarray:
        """``(n,)`` float64: :attr:`camera_height` for every frame."""
        return np.full(len(self.horizon), self.camera_height)


def sample_frames(
    family: str,
    split: str,
    count: int,
    seed: int = 0,
    resolution: int = 128,
    agents_in_view: float = 0.0,
    first_scene: int = 0,
) -> Frames:
    """Render ``count`` frames from uniformly random reachable poses, cycling over the split's scenes.

    :param split: ``"train"`` or ``"test"`` (the family's scenes), or ``"generated"``: the
        scenes ``first_scene``, ``first_scene + 1``, ... of
        :func:`~sb3_mavsn.scenes.families.generated_scene`, :data:`GENERATED_FRAMES_PER_SCENE`
        frames each.
    :param agents_in_view: probability that a frame shows 1 .. :data:`MAX_OTHER_AGENTS` other
        agents (fewer where the scene has too few reachable points in front of the camera).
    :raises ValueError: for an unknown family or split, a non-positive count or a probability
        outside 0 .. 1.
    """
    if count <= 0:
        raise ValueError(f"count is {count!r}; expected a positive number of frames")
    if not is_real(agents_in_view) or not 0.0 <= agents_in_view <= 1.0:
        raise ValueError(f"agents_in_view is {agents_in_view!r}; expected a probability in 0..1")
    num_scenes, scenes = _scenes(family, split, count, first_scene)
    rng = np.random.default_rng(seed)
    rgb = np.empty((count, resolution, resolution, 3), dtype=np.uint8)
    depth = np.empty((count, resolution, resolution), dtype=np.float32)
    semantic = np.empty((count, resolution, resolution), dtype=np.int16)
    horizon = np.empty(count, dtype=np.float64)
    per_scene = -(-count // num_scenes)
    k = 0
    for scene in scenes:
        if k == count:
            break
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
    return Frames(rgb[:k], depth[:k], semantic[:k], horizon[:k], family_spec(family).camera_height)


def _scenes(family: str, split: str, count: int, first_scene: int) -> tuple[int, Iterator[Scene]]:
    """How many scenes :func:`sample_frames` draws ``count`` frames from, and the scenes (lazily)."""
    if split == GENERATED:
        n = -(-count // GENERATED_FRAMES_PER_SCENE)
        return n, (generated_scene(family, first_scene + j) for j in range(n))
    indices = family_spec(family).split(split)
    return len(indices), (load_scene(family, i) for i in indices)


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

"""Semantic maps for pretraining and scoring the map autoencoder, gathered with oracle labels.

The paper puts "an agent in every reachable pose" of 20 training scenes and maps each view.
Agents, however, send their *accumulated* maps, so a scene contributes two kinds of map:

- **single views** (:data:`VIEW`): the map of one frame from a reachable pose (every free grid
  point x 4 yaws x 4 horizons); ``views`` of those poses are drawn uniformly without
  replacement (a full apartment has about 11,000 poses whose 0.25 m neighbours see nearly
  the same thing);
- **tours** (:data:`TOUR`): accumulated maps of random-walking teams of 1-3 agents sharing one
  map (as merged messages make it), recorded after :data:`CHECKPOINTS` steps, plus one
  full-coverage map per scene (:func:`~sb3_mavsn.mapping.groundtruth.tour_poses`, every 0.5 m,
  4 yaws, horizons 0 and 30).

Views are rendered at 128 x 128 with the renderer's labels and exact depth (no other agents'
bodies in view) and mapped with :class:`~sb3_mavsn.mapping.semantic_map.SemanticMap` in the
scene's own frame (``MapFrame.of(scene)``). A walker moves ahead with probability 0.65 (turning
when blocked), turns left or right with 0.25, and tilts the camera with 0.1.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
from tqdm import tqdm

from sb3_mavsn.checks import is_integer
from sb3_mavsn.mapping.groundtruth import tour_poses
from sb3_mavsn.mapping.semantic_map import MAP_CAP, NUM_CHANNELS, MapFrame, SemanticMap
from sb3_mavsn.scenes.families import FAMILIES
from sb3_mavsn.scenes.families import load_scene as _load_scene
from sb3_mavsn.sim.navgrid import HORIZONS, YAW_STEP, YAWS, grid_to_world, reachable_mask
from sb3_mavsn.sim.render import Renderer
from sb3_mavsn.world.catalog import ROOM_TYPES
from sb3_mavsn.world.model import Scene

VIEW = 0
"""Kind of a single-view map."""
TOUR = 1
"""Kind of an accumulated (partial or full tour) map."""
CHECKPOINTS = (8, 24, 64, 160, 400)
"""Walk steps after which a tour's accumulated map is recorded."""
RESOLUTION = 128
"""Side of the rendered views in pixels (the environments' default)."""
_ROOMS_PER_TYPE = 30


def _rooms_of_split(split: str) -> list[list[int]]:
    indices = FAMILIES["rooms"].split(split)
    return [[i for i in indices if i // _ROOMS_PER_TYPE == t] for t in range(len(ROOM_TYPES))]


def choose_scenes(count: int, split: str = "train") -> list[tuple[str, int]]:
    """``count`` scenes of ``split``: ``count - count // 2`` rooms, ``count // 2`` apartments.

    Rooms go round-robin over the four room types (kitchen, living room, bedroom, bathroom);
    apartments take one variant of each wall layout before a second variant of any.

    :raises ValueError: if ``count`` is not in ``1 ..`` the number of scenes in ``split``.
    """
    rooms = _rooms_of_split(split)
    apartments = FAMILIES["apartments"].split(split)
    layouts = sorted({i // 5 for i in apartments})
    by_layout = [[i for i in apartments if i // 5 == layout] for layout in layouts]
    available = sum(map(len, rooms)) + len(apartments)
    if not is_integer(count) or not 1 <= count <= available:
        raise ValueError(f"scenes is {count!r}; expected an integer in 1..{available} ({split} scenes)")
    n_rooms, n_apartments = count - count // 2, count // 2
    chosen = [("rooms", rooms[k % len(rooms)][k // len(rooms)]) for k in range(n_rooms)]
    chosen += [("apartments", by_layout[k % len(by_layout)][k // len(by_layout)]) for k in range(n_apartments)]
    return chosen


@dataclass(frozen=True)
class MapSet:
    """Semantic maps stored sparse.

    Map ``k`` is uint8 ``(NUM_CHANNELS, *shapes[k])``; its non-zero cells are the flat indices
    ``index[offsets[k]:offsets[k + 1]]`` with values ``values[offsets[k]:offsets[k + 1]]``.
    ``kinds[k]`` is :data:`VIEW` or :data:`TOUR`; ``scenes[k]`` indexes ``scene_names``.
    """

    shapes: np.ndarray
    offsets: np.ndarray
    index: np.ndarray
    values: np.ndarray
    kinds: np.ndarray
    scenes: np.ndarray
    scene_names: tuple[str, ...]

    def __len__(self) -> int:
        return len(self.shapes)

    def entries(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """Flat indices and values of map ``k``'s non-zero cells."""
        lo, hi = self.offsets[k], self.offsets[k + 1]
        return self.index[lo:hi], self.values[lo:hi]

    def dense(self, k: int) -> np.ndarray:
        """Map ``k`` as a fresh uint8 ``(NUM_CHANNELS, L, W)`` array."""
        out = np.zeros((NUM_CHANNELS, *self.shapes[k]), dtype=np.uint8)
        index, values = self.entries(k)
        out.reshape(-1)[index] = values
        return out

    @classmethod
    def from_dense(cls, maps: Iterable[np.ndarray], kinds: Iterable[int], scenes: Iterable[int],
                   scene_names: Sequence[str]) -> MapSet:  # fmt: skip
        """Pack dense ``(NUM_CHANNELS, L, W)`` uint8 maps."""
        shapes, index, values, counts = [], [], [], [0]
        for m in maps:
            flat = np.flatnonzero(m)
            shapes.append(m.shape[1:])
            index.append(flat.astype(np.int32))
            values.append(m.reshape(-1)[flat])
            counts.append(len(flat))
        return cls(
            shapes=np.array(shapes, dtype=np.int64).reshape(-1, 2),
            offsets=np.cumsum(counts, dtype=np.int64),
            index=np.concatenate(index) if index else np.empty(0, np.int32),
            values=np.concatenate(values) if values else np.empty(0, np.uint8),
            kinds=np.fromiter(kinds, dtype=np.uint8),
            scenes=np.fromiter(scenes, dtype=np.int64),
            scene_names=tuple(scene_names),
        )

    @classmethod
    def concat(cls, parts: Sequence[MapSet]) -> MapSet:
        """One set holding every map of ``parts`` in order (scene names are joined)."""
        names: list[str] = []
        scenes = []
        for part in parts:
            scenes.append(part.scenes + len(names))
            names.extend(part.scene_names)
        sizes = [part.offsets[-1] for part in parts]
        starts = np.concatenate([[0], np.cumsum(sizes)])
        return cls(
            shapes=np.concatenate([p.shapes for p in parts]),
            offsets=np.concatenate([[0]] + [p.offsets[1:] + s for p, s in zip(parts, starts[:-1], strict=True)]),
            index=np.concatenate([p.index for p in parts]),
            values=np.concatenate([p.values for p in parts]),
            kinds=np.concatenate([p.kinds for p in parts]),
            scenes=np.concatenate(scenes),
            scene_names=tuple(names),
        )

    def subset(self, keep: np.ndarray) -> MapSet:
        """The maps ``keep`` (indices), in that order."""
        keep = np.asarray(keep, dtype=np.int64)
        spans = [np.arange(self.offsets[k], self.offsets[k + 1]) for k in keep]
        take = np.concatenate(spans) if spans else np.empty(0, np.int64)
        counts = self.offsets[keep + 1] - self.offsets[keep]
        return MapSet(
            shapes=self.shapes[keep],
            offsets=np.concatenate([[0], np.cumsum(counts)]).astype(np.int64),
            index=self.index[take],
            values=self.values[take],
            kinds=self.kinds[keep],
            scenes=self.scenes[keep],
            scene_names=self.scene_names,
        )


class _Mapper:
    """Renders and maps views of one scene."""

    def __init__(self, scene: Scene, cap: int) -> None:
        self.scene = scene
        self.frame = MapFrame.of(scene)
        self.renderer = Renderer(scene, RESOLUTION, RESOLUTION)
        self.cap = cap

    def add(self, target: SemanticMap, gx: int, gz: int, yaw: int, horizon: int) -> None:
        x, z = grid_to_world(self.scene.bounds, gx, gz)
        view = self.renderer.render(float(x), float(z), yaw, horizon, rgb=False)
        target.update(view.semantic, view.depth, float(x), float(z), yaw, horizon, self.scene.camera_height)

    def new(self) -> SemanticMap:
        return SemanticMap(self.frame, cap=self.cap)


def _walk(mapper: _Mapper, free: np.ndarray, agents: int, steps: int, rng: np.random.Generator) -> list[np.ndarray]:
    """Accumulated maps of ``agents`` random walkers after each checkpoint up to ``steps``."""
    gx, gz = np.nonzero(free)
    start = rng.choice(len(gx), size=agents, replace=len(gx) < agents)
    walkers = [[int(gx[s]), int(gz[s]), int(rng.choice(YAWS)), int(rng.choice((0, 30)))] for s in start]
    shared = mapper.new()
    out = []
    for step in range(1, steps + 1):
        for w in walkers:
            r = rng.random()
            if r < 0.65:
                dx, dz = YAW_STEP[w[2]]
                nx, nz = w[0] + dx, w[1] + dz
                if 0 <= nx < free.shape[0] and 0 <= nz < free.shape[1] and free[nx, nz]:
                    w[0], w[1] = nx, nz
                else:
                    w[2] = (w[2] + int(rng.choice((90, 270)))) % 360
            elif r < 0.9:
                w[2] = (w[2] + int(rng.choice((90, 270)))) % 360
            else:
                w[3] = int(np.clip(w[3] + int(rng.choice((-30, 30))), HORIZONS[0], HORIZONS[-1]))
            mapper.add(shared, *w)
        if step in CHECKPOINTS or step == steps:
            out.append(shared.data)
    return out


def gather_scene(
    family: str, index: int, views: int, walks: int, walk_steps: int = CHECKPOINTS[-1], seed: int = 0,
    cap: int = MAP_CAP,
) -> MapSet:  # fmt: skip
    """Single-view and tour maps of one scene (see the module docstring).

    :param views: single-view maps to draw from the scene's reachable poses.
    :param walks: random walks (teams of 1-3 agents) to record tour maps from.
    :param walk_steps: length of each walk; its map is recorded at each checkpoint and at the end.
    :param seed: seeds the pose draw and the walks.
    :raises ValueError: for a negative count or an unknown scene.
    """
    for name, value in (("views", views), ("walks", walks), ("walk_steps", walk_steps)):
        if not is_integer(value) or value < 0:
            raise ValueError(f"{name} is {value!r}; expected a non-negative integer")
    scene = _load_scene(family, index)
    rng = np.random.default_rng([seed, index, len(family)])
    mapper = _Mapper(scene, cap)
    free = reachable_mask(scene)
    gx, gz = np.nonzero(free)
    poses = [(int(x), int(z), yaw, h) for x, z in zip(gx, gz, strict=True) for yaw in YAWS for h in HORIZONS]
    maps: list[np.ndarray] = []
    for p in rng.choice(len(poses), size=min(views, len(poses)), replace=False):
        single = mapper.new()
        mapper.add(single, *poses[p])
        maps.append(single.data)
    n_views = len(maps)
    for _ in range(walks):
        maps.extend(_walk(mapper, free, int(rng.integers(1, 4)), walk_steps, rng))
    if walks:
        full = mapper.new()
        for pose in tour_poses(scene):
            mapper.add(full, pose.gx, pose.gz, pose.yaw, pose.horizon)
        maps.append(full.data)
    kinds = [VIEW] * n_views + [TOUR] * (len(maps) - n_views)
    return MapSet.from_dense(maps, kinds, [0] * len(maps), [scene.name])


def gather_maps(
    scenes: Sequence[tuple[str, int]], views: int, walks: int, walk_steps: int = CHECKPOINTS[-1], seed: int = 0,
    progress: bool = False,
) -> MapSet:  # fmt: skip
    """:func:`gather_scene` over ``scenes`` ``[(family, index), ...]``, concatenated."""
    parts = [
        gather_scene(family, index, views, walks, walk_steps, seed)
        for family, index in tqdm(scenes, desc="gathering maps", unit="scene", disable=not progress)
    ]
    return MapSet.concat(parts)

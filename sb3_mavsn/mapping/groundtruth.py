"""Ground-truth top-down maps drawn from scene geometry, and the oracle-label mapping check.

:func:`ground_truth_map` draws the map the semantic mapper should converge to, in the same
:class:`~sb3_mavsn.mapping.semantic_map.MapFrame` and channels, with values 0/1:

- class channels: the floor footprint of every object of the category (all heights);
- occupied: footprints of interior walls and of every object whose box meets the obstacle
  band (:data:`~sb3_mavsn.mapping.semantic_map.OCCUPIED_MIN_HEIGHT` ..
  ``camera_height +`` :data:`~sb3_mavsn.mapping.semantic_map.OCCUPIED_HEADROOM`), plus the
  one-cell rim inside the bounds where the mapper puts the implicit outer walls;
- explored: every cell inside the scene bounds.

A footprint covers the cells whose interior it overlaps. :func:`oracle_tour_map` maps a
scripted tour with the renderer's own labels, and :func:`score_map` compares a map with the
ground truth **inside the explored area of the map** only: cells the tour never saw (the inside
of furniture taller than the camera, say) are no mapping error.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from sb3_mavsn.checks import is_integer
from sb3_mavsn.mapping.semantic_map import (
    CELL_SIZE,
    EXPLORED,
    MAP_CAP,
    NUM_CHANNELS,
    OCCUPIED,
    OCCUPIED_HEADROOM,
    OCCUPIED_MIN_HEIGHT,
    MapFrame,
    SemanticMap,
)
from sb3_mavsn.sim.navgrid import YAWS, grid_to_world, reachable_mask
from sb3_mavsn.sim.render import Renderer
from sb3_mavsn.world.labels import CATEGORY_IDS, CATEGORY_NAMES
from sb3_mavsn.world.model import Rect, Scene
from sb3_mavsn.world.pose import Pose

TOUR_HORIZONS = (0, 30)
"""Camera horizons of the scripted tour (degrees)."""


def footprint_cells(frame: MapFrame, rect: Rect) -> tuple[slice, slice]:
    """Index slices ``(i, j)`` of the cells whose interior overlaps ``rect`` ``(x0, z0, x1, z1)``."""
    x0, z0 = frame.bounds[0], frame.bounds[1]
    tol = 1e-6
    i0 = max(0, math.floor((rect[0] - x0) / CELL_SIZE + tol))
    j0 = max(0, math.floor((rect[1] - z0) / CELL_SIZE + tol))
    i1 = min(frame.shape[0], math.ceil((rect[2] - x0) / CELL_SIZE - tol))
    j1 = min(frame.shape[1], math.ceil((rect[3] - z0) / CELL_SIZE - tol))
    return slice(i0, max(i0, i1)), slice(j0, max(j0, j1))


def ground_truth_map(scene: Scene, frame: MapFrame | None = None) -> np.ndarray:
    """The scene's ground-truth map, uint8 0/1 ``(K + 2, L, W)`` (see the module docstring).

    :param scene: the scene.
    :param frame: the map frame; ``MapFrame.of(scene)`` when ``None``.
    """
    frame = MapFrame.of(scene) if frame is None else frame
    if frame.bounds != tuple(float(v) for v in scene.bounds):
        raise ValueError(f"frame bounds {frame.bounds} are not the bounds {scene.bounds} of {scene.name}")
    truth = np.zeros((NUM_CHANNELS, *frame.shape), dtype=np.uint8)
    inside = footprint_cells(frame, scene.bounds)
    truth[(EXPLORED, *inside)] = 1
    rim = truth[OCCUPIED, inside[0], inside[1]]
    rim[0, :] = rim[-1, :] = rim[:, 0] = rim[:, -1] = 1
    for wall in scene.walls:
        truth[(OCCUPIED, *footprint_cells(frame, (wall[0], wall[2], wall[3], wall[5])))] = 1
    band_hi = scene.camera_height + OCCUPIED_HEADROOM
    for obj in scene.objects:
        cells = footprint_cells(frame, obj.footprint)
        truth[(CATEGORY_IDS[obj.category], *cells)] = 1
        if obj.box[1] <= band_hi and obj.box[4] >= OCCUPIED_MIN_HEIGHT:
            truth[(OCCUPIED, *cells)] = 1
    return truth


def tour_poses(
    scene: Scene, stride: int = 2, yaws: Sequence[int] = YAWS, horizons: Sequence[int] = TOUR_HORIZONS
) -> list[Pose]:
    """Every free grid point whose indices are multiples of ``stride``, at every yaw and horizon.

    :param scene: the scene.
    :param stride: grid points between visited points along each axis (2 = every 0.5 m).
    :param yaws: yaws to look at from each point.
    :param horizons: camera horizons to look at from each point and yaw.
    """
    if not is_integer(stride) or stride < 1:
        raise ValueError(f"stride is {stride!r}; expected a positive integer")
    free = reachable_mask(scene)
    points = [
        (int(gx), int(gz)) for gx, gz in zip(*np.nonzero(free), strict=True) if gx % stride == 0 and gz % stride == 0
    ]
    return [Pose(gx, gz, int(yaw), int(h)) for gx, gz in points for yaw in yaws for h in horizons]


def oracle_tour_map(
    scene: Scene,
    poses: Sequence[Pose],
    frame: MapFrame | None = None,
    resolution: int = 128,
    cap: int = MAP_CAP,
) -> SemanticMap:
    """Map ``poses`` of ``scene`` with the renderer's semantic labels and exact depth (no other agents).

    :param scene: the scene.
    :param poses: the views to map, e.g. :func:`tour_poses`.
    :param frame: the map frame; ``MapFrame.of(scene)`` when ``None``.
    :param resolution: side of the square views in pixels.
    :param cap: the map's saturation (see :class:`SemanticMap`).
    """
    semantic_map = SemanticMap(MapFrame.of(scene) if frame is None else frame, cap=cap)
    renderer = Renderer(scene, resolution, resolution)
    for pose in poses:
        x, z = grid_to_world(scene.bounds, pose.gx, pose.gz)
        view = renderer.render(float(x), float(z), pose.yaw, pose.horizon, rgb=False)
        semantic_map.update(view.semantic, view.depth, float(x), float(z), pose.yaw, pose.horizon, scene.camera_height)
    return semantic_map


@dataclass(frozen=True)
class MapScores:
    """Agreement of a map with the ground truth inside the map's explored area."""

    occupied_iou: float
    """IoU of the occupied cells (``nan`` when neither map has any)."""
    class_iou: dict[str, float]
    """IoU per category present in either map (inside the explored area)."""
    mean_class_iou: float
    """Mean of :attr:`class_iou` (``nan`` when empty)."""
    explored_fraction: float
    """Share of the ground truth's explored cells that the map explored."""


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    union = np.count_nonzero(a | b)
    return float(np.count_nonzero(a & b) / union) if union else math.nan


def score_map(predicted: np.ndarray, truth: np.ndarray) -> MapScores:
    """Occupied and per-class IoU of ``predicted`` against ``truth``, both ``(K + 2, L, W)``.

    A cell counts as marked when its value is above 0; only cells with ``predicted`` explored
    are compared.

    :param predicted: a map, e.g. ``SemanticMap.data``.
    :param truth: :func:`ground_truth_map` of the same frame.
    :raises ValueError: when the shapes differ or are not ``(K + 2, L, W)``.
    """
    for name, array in (("predicted", predicted), ("truth", truth)):
        if not isinstance(array, np.ndarray) or array.ndim != 3 or array.shape[0] != NUM_CHANNELS:
            what = f"array of shape {array.shape}" if isinstance(array, np.ndarray) else type(array).__name__
            raise ValueError(f"{name} is a {what}; expected a ({NUM_CHANNELS}, L, W) map")
    if predicted.shape != truth.shape:
        raise ValueError(f"predicted has shape {predicted.shape} but truth has shape {truth.shape}")
    seen = predicted[EXPLORED] > 0
    pred = (predicted > 0) & seen
    gt = (truth > 0) & seen
    present = np.flatnonzero((pred[:OCCUPIED] | gt[:OCCUPIED]).any(axis=(1, 2)))
    class_iou = {CATEGORY_NAMES[c]: _iou(pred[c], gt[c]) for c in present}
    explorable = np.count_nonzero(truth[EXPLORED])
    return MapScores(
        occupied_iou=_iou(pred[OCCUPIED], gt[OCCUPIED]),
        class_iou=class_iou,
        mean_class_iou=float(np.mean(list(class_iou.values()))) if class_iou else math.nan,
        explored_fraction=float(np.count_nonzero(seen & (truth[EXPLORED] > 0)) / explorable)
        if explorable
        else math.nan,
    )

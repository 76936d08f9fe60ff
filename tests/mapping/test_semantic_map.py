"""Semantic map: back-projection into the right cells, channel semantics, merging, validation,
and the ground-truth map with the oracle-label tour."""

from __future__ import annotations

import numpy as np
import pytest

from sb3_mavsn.benchmarks.mapping import family_occupied_iou, map_occupied_iou, mapping_ms
from sb3_mavsn.mapping.groundtruth import footprint_cells, ground_truth_map, oracle_tour_map, score_map, tour_poses
from sb3_mavsn.mapping.semantic_map import (
    EXPLORED,
    MAP_CAP,
    MAX_DEPTH,
    NUM_CHANNELS,
    OCCUPIED,
    MapFrame,
    SemanticMap,
)
from sb3_mavsn.sim.render import Renderer, View
from sb3_mavsn.world.labels import AGENT_LABEL, CATEGORY_IDS, CEILING_LABEL, FLOOR_LABEL, NUM_LABELS
from sb3_mavsn.world.model import Box, ObjectInstance, Room, Scene, Surface

PLAIN = Surface((200, 200, 200), "plain")
CAMERA_HEIGHT = 1.5


def make_scene(objects: list[tuple[str, Box]] = (), walls: tuple[Box, ...] = (), size: float = 4.0) -> Scene:
    """One 4 x 4 m room with plain surfaces holding exactly ``objects``."""
    instances = tuple(
        ObjectInstance(f"{cat}|{k}", cat, box, (120, 60, 30), "plain", "floor" if box[1] == 0.0 else "on", None, 0)
        for k, (cat, box) in enumerate(objects)
    )
    return Scene(
        family="handmade",
        index=0,
        bounds=(0.0, 0.0, size, size),
        wall_height=2.5,
        camera_height=CAMERA_HEIGHT,
        rooms=(Room("LivingRoom", (0.0, 0.0, size, size)),),
        walls=walls,
        objects=instances,
        floor=PLAIN,
        wall=PLAIN,
        ceiling=PLAIN,
    )


def render(scene: Scene, x: float, z: float, yaw: float, horizon: float, size: int = 128) -> View:
    return Renderer(scene, size, size).render(x, z, yaw, horizon, rgb=False)


def mapped(scene: Scene, views: list[tuple[float, float, float, float]], size: int = 128) -> SemanticMap:
    semantic_map = SemanticMap(MapFrame.of(scene))
    for x, z, yaw, horizon in views:
        view = render(scene, x, z, yaw, horizon, size)
        semantic_map.update(view.semantic, view.depth, x, z, yaw, horizon, scene.camera_height)
    return semantic_map


def cells_of(frame: MapFrame, box: Box) -> np.ndarray:
    mask = np.zeros(frame.shape, dtype=bool)
    mask[footprint_cells(frame, (box[0], box[2], box[3], box[5]))] = True
    return mask


def dilate(mask: np.ndarray) -> np.ndarray:
    out = mask.copy()
    out[1:] |= mask[:-1]
    out[:-1] |= mask[1:]
    out[:, 1:] |= out[:, :-1].copy()
    out[:, :-1] |= out[:, 1:].copy()
    return out


DRESSER: Box = (1.53, 0.0, 2.47, 2.38, 0.9, 3.12)


# ------------------------------------------------------------------------ frame
def test_frame_fits_the_bounds_or_a_fixed_shape() -> None:
    scene = make_scene()
    frame = MapFrame.of(scene)
    assert frame.shape == (80, 80)
    assert SemanticMap(frame).shape == (NUM_CHANNELS, 80, 80)
    assert MapFrame.of(scene, (100, 90)).shape == (100, 90)
    assert frame.cell_of(0.07, 3.99) == (1, 79)
    assert frame.cell_of(-1.0, 9.0) == (0, 79)
    assert frame.cell_centre(1, 79) == pytest.approx((0.075, 3.975))
    with pytest.raises(ValueError, match="shape"):
        MapFrame.of(scene, (79, 80))
    with pytest.raises(ValueError, match="bounds"):
        MapFrame((1.0, 0.0, 1.0, 2.0), (10, 10))


# ------------------------------------------------------------------- projection
# Views about 0.7 m from the box: farther away, 128 pixels sample its top more sparsely than 5 cm.
@pytest.mark.parametrize("x, z, yaw", [(2.0, 1.8, 0), (0.8, 2.8, 90), (3.1, 2.8, 270)])
def test_box_lands_in_its_footprint(x: float, z: float, yaw: float) -> None:
    scene = make_scene([("Dresser", DRESSER)])
    semantic_map = mapped(scene, [(x, z, yaw, 30)])
    footprint = cells_of(semantic_map.frame, DRESSER)
    marked = semantic_map.marked([CATEGORY_IDS["Dresser"]])
    assert marked.any()
    assert not (marked & ~dilate(footprint)).any(), "class cells outside the footprint (plus one cell)"
    # The camera is above the 0.9 m top, so the whole top is seen: the marked cells span the footprint.
    rows, cols = np.nonzero(marked)
    frows, fcols = np.nonzero(footprint)
    assert abs(rows.min() - frows.min()) <= 1 and abs(rows.max() - frows.max()) <= 1
    assert abs(cols.min() - fcols.min()) <= 1 and abs(cols.max() - fcols.max()) <= 1
    assert not (marked & ~semantic_map.marked([OCCUPIED])).any(), "the 0.9 m box lies inside the obstacle band"


def test_wall_faces_on_cell_boundaries_fill_exactly_the_wall_cells() -> None:
    wall: Box = (2.0, 0.0, 0.0, 2.1, 2.5, 2.0)  # faces at x = 2.0 and 2.1, cells 40 and 41
    scene = make_scene(walls=(wall,))
    semantic_map = mapped(scene, [(1.0, 1.0, 90, 0), (3.0, 1.0, 270, 0)])
    occupied = semantic_map.data[OCCUPIED]
    columns = np.nonzero(occupied[:, 5:35].any(axis=1))[0]
    assert set(columns) - {0, 79} == {40, 41}


def test_floor_only_pixels_are_explored_not_occupied() -> None:
    scene = make_scene()
    view = render(scene, 2.0, 0.5, 0, 60)
    semantic = np.where(view.semantic == FLOOR_LABEL, FLOOR_LABEL, CEILING_LABEL).astype(np.int16)
    assert (semantic == FLOOR_LABEL).mean() > 0.5
    semantic_map = SemanticMap(MapFrame.of(scene))
    semantic_map.update(semantic, view.depth, 2.0, 0.5, 0, 60, CAMERA_HEIGHT)
    data = semantic_map.data
    assert data[EXPLORED].sum() > 100
    assert set(np.unique(data[EXPLORED])) == {0, 1}
    assert not data[:EXPLORED].any()


def test_tall_box_is_occupied_and_counts_saturate() -> None:
    fridge: Box = (1.6, 0.0, 2.6, 2.4, 1.8, 3.3)
    scene = make_scene([("Fridge", fridge)])
    semantic_map = mapped(scene, [(2.0, 0.8, 0, 0)])
    data = semantic_map.data
    front_row = footprint_cells(semantic_map.frame, (fridge[0], fridge[2], fridge[3], fridge[2] + 0.01))
    assert (data[OCCUPIED][front_row] == MAP_CAP).all(), "a 1.8 m tall face saturates the count"
    assert (data[CATEGORY_IDS["Fridge"]][front_row] == MAP_CAP).all()
    assert data.max() == MAP_CAP
    # Nothing occupied between the camera and the fridge's front face.
    assert not data[OCCUPIED, 35:45, 5:50].any()


def test_binary_cap() -> None:
    scene = make_scene([("Dresser", DRESSER)])
    view = render(scene, 2.0, 1.0, 0, 30)
    binary = SemanticMap(MapFrame.of(scene), cap=1)
    binary.update(view.semantic, view.depth, 2.0, 1.0, 0, 30, CAMERA_HEIGHT)
    counts = mapped(scene, [(2.0, 1.0, 0, 30)])
    assert binary.data.max() == 1
    np.testing.assert_array_equal(binary.data > 0, counts.data > 0)


def test_ceiling_far_and_agent_pixels() -> None:
    scene = make_scene([("Dresser", DRESSER)])
    view = render(scene, 2.0, 1.0, 0, 30)
    frame = MapFrame.of(scene)
    ceiling = SemanticMap(frame)
    ceiling.update(np.full_like(view.semantic, CEILING_LABEL), view.depth, 2.0, 1.0, 0, 30, CAMERA_HEIGHT)
    assert not ceiling.data.any()
    far = SemanticMap(frame)
    far.update(view.semantic, np.full_like(view.depth, MAX_DEPTH + 0.1), 2.0, 1.0, 0, 30, CAMERA_HEIGHT)
    assert not far.data.any()
    agents = SemanticMap(frame)
    agents.update(np.full_like(view.semantic, AGENT_LABEL), view.depth, 2.0, 1.0, 0, 30, CAMERA_HEIGHT)
    assert agents.data[EXPLORED].any() and not agents.data[:EXPLORED].any()


# ---------------------------------------------------------------------- merging
def test_two_half_views_merge_to_the_union() -> None:
    scene = make_scene([("Dresser", DRESSER), ("Chair", (0.5, 0.0, 2.9, 0.95, 0.9, 3.4))])
    view = render(scene, 2.0, 1.0, 0, 30)
    args = (view.depth, 2.0, 1.0, 0, 30, CAMERA_HEIGHT)
    frame = MapFrame.of(scene)
    full, left, right = SemanticMap(frame), SemanticMap(frame), SemanticMap(frame)
    full.update(view.semantic, *args)
    half = view.semantic.shape[1] // 2
    left_sem, right_sem = view.semantic.copy(), view.semantic.copy()
    left_sem[:, half:] = CEILING_LABEL
    right_sem[:, :half] = CEILING_LABEL
    left.update(left_sem, *args)
    right.update(right_sem, *args)
    a, b = left.data, right.data
    assert (a != b).any()
    left.merge(right)
    right.merge(a)
    np.testing.assert_array_equal(left.data, right.data)  # commutative
    np.testing.assert_array_equal(left.data > 0, full.data > 0)  # the union
    assert (left.data <= full.data).all()
    merged = left.data
    left.merge(b)
    np.testing.assert_array_equal(left.data, merged)  # idempotent


def test_view_is_the_map_itself_read_only() -> None:
    scene = make_scene([("Dresser", DRESSER)])
    semantic_map = SemanticMap(MapFrame.of(scene))
    view = semantic_map.view
    assert not view.flags.writeable and not view.any()
    with pytest.raises(ValueError, match="read-only"):
        view[0, 0, 0] = 1
    shot = render(scene, 2.0, 1.0, 0, 30)
    semantic_map.update(shot.semantic, shot.depth, 2.0, 1.0, 0, 30, CAMERA_HEIGHT)
    assert view.any() and np.array_equal(view, semantic_map.data)  # no copy: it follows the map


def test_merge_rejects_other_frames_shapes_dtypes_and_values() -> None:
    scene = make_scene()
    semantic_map = SemanticMap(MapFrame.of(scene))
    shape = semantic_map.shape
    with pytest.raises(ValueError, match="uint8"):
        semantic_map.merge(np.zeros(shape, dtype=np.float32))
    with pytest.raises(ValueError, match=r"shape \(88, 80, 80\)"):
        semantic_map.merge(np.zeros((88, 80, 81), dtype=np.uint8))
    with pytest.raises(ValueError, match="cap"):
        semantic_map.merge(np.full(shape, MAP_CAP + 1, dtype=np.uint8))
    with pytest.raises(ValueError, match="frame"):
        semantic_map.merge(SemanticMap(MapFrame.of(scene, (81, 80))))


# ------------------------------------------------------------------- validation
@pytest.mark.parametrize(
    "semantic, depth, match",
    [
        (np.zeros((8, 8), np.float32), np.ones((8, 8), np.float32), "semantic is a float32"),
        (np.zeros((8, 8), np.int16), np.ones((8, 8), np.int32), "depth is a int32"),
        (np.zeros((8, 8, 1), np.int16), np.ones((8, 8), np.float32), r"semantic .* shape \(8, 8, 1\)"),
        (np.zeros((8, 8), np.int16), np.ones((8, 9), np.float32), r"shape \(8, 9\)"),
        (np.full((8, 8), NUM_LABELS, np.int16), np.ones((8, 8), np.float32), "labels"),
        ([[0]], np.ones((1, 1), np.float32), "semantic is a list"),
    ],
)
def test_update_rejects_bad_arrays(semantic: object, depth: object, match: str) -> None:
    semantic_map = SemanticMap(MapFrame.of(make_scene()))
    with pytest.raises(ValueError, match=match):
        semantic_map.update(semantic, depth, 2.0, 2.0, 0, 0, CAMERA_HEIGHT)  # type: ignore[arg-type]


def test_update_rejects_bad_pose_and_cap() -> None:
    semantic_map = SemanticMap(MapFrame.of(make_scene()))
    frame = (np.zeros((8, 8), np.int16), np.ones((8, 8), np.float32))
    with pytest.raises(ValueError, match="yaw"):
        semantic_map.update(*frame, 2.0, 2.0, float("nan"), 0, CAMERA_HEIGHT)
    with pytest.raises(ValueError, match="cap"):
        SemanticMap(MapFrame.of(make_scene()), cap=255)
    with pytest.raises(ValueError, match="channels"):
        semantic_map.marked([NUM_CHANNELS])


def test_deterministic_and_fresh() -> None:
    scene = make_scene([("Dresser", DRESSER)])
    views = [(2.0, 1.0, 0, 30), (0.6, 2.8, 90, 0)]
    first, second = mapped(scene, views), mapped(scene, views)
    np.testing.assert_array_equal(first.data, second.data)
    data = first.data
    data[:] = 0
    assert first.data.any()
    assert first.data is not first.data


# ------------------------------------------------------------------ ground truth
def test_ground_truth_channels() -> None:
    floating: Box = (0.3, 1.7, 0.3, 0.6, 1.9, 0.6)  # above the band (camera 1.5 + 0.1)
    wall: Box = (0.0, 0.0, 2.0, 1.0, 2.5, 2.1)
    scene = make_scene([("Dresser", DRESSER), ("Vase", floating)], walls=(wall,))
    truth = ground_truth_map(scene)
    frame = MapFrame.of(scene)
    dresser = cells_of(frame, DRESSER)
    assert dresser.sum() == 18 * 14  # x 1.53..2.38 -> cells 30..47, z 2.47..3.12 -> cells 49..62
    np.testing.assert_array_equal(truth[CATEGORY_IDS["Dresser"]] > 0, dresser)
    assert truth[CATEGORY_IDS["Vase"]].sum() == 36
    occupied = truth[OCCUPIED] > 0
    assert occupied[dresser].all() and not occupied[cells_of(frame, floating)].any()
    assert occupied[cells_of(frame, wall)].all()
    assert occupied[0].all() and occupied[-1].all() and occupied[:, 0].all() and occupied[:, -1].all()
    assert truth[EXPLORED].all()
    assert truth.max() == 1 and truth.dtype == np.uint8


def test_padded_frames_hold_the_same_map() -> None:
    scene = make_scene([("Dresser", DRESSER)])
    padded = ground_truth_map(scene, MapFrame.of(scene, (100, 90)))
    np.testing.assert_array_equal(padded[:, :80, :80], ground_truth_map(scene))
    assert not padded[:, 80:].any() and not padded[:, :, 80:].any()
    view = render(scene, 2.0, 1.8, 0, 30)
    exact, wide = SemanticMap(MapFrame.of(scene)), SemanticMap(MapFrame.of(scene, (100, 90)))
    for semantic_map in (exact, wide):
        semantic_map.update(view.semantic, view.depth, 2.0, 1.8, 0, 30, CAMERA_HEIGHT)
    np.testing.assert_array_equal(wide.data[:, :80, :80], exact.data)
    assert not wide.data[:, 80:].any() and not wide.data[:, :, 80:].any()


def test_oracle_tour_of_a_handmade_scene() -> None:
    scene = make_scene(
        [
            ("Dresser", DRESSER),
            ("Fridge", (0.1, 0.0, 0.1, 0.9, 1.8, 0.8)),
            ("Apple", (1.9, 0.9, 2.6, 1.98, 0.98, 2.68)),
        ],
        walls=((2.8, 0.0, 0.0, 2.9, 2.5, 1.5),),
    )
    semantic_map = oracle_tour_map(scene, tour_poses(scene, stride=2))
    scores = score_map(semantic_map.data, ground_truth_map(scene))
    assert scores.occupied_iou >= 0.9
    assert scores.explored_fraction >= 0.9
    assert set(scores.class_iou) == {"Dresser", "Fridge", "Apple"}
    assert scores.mean_class_iou >= 0.7


def test_score_map_checks_shapes() -> None:
    truth = ground_truth_map(make_scene())
    with pytest.raises(ValueError, match="predicted"):
        score_map(truth[:-1], truth)
    with pytest.raises(ValueError, match="shape"):
        score_map(truth[:, :-1], truth)


@pytest.mark.parametrize("family", ["rooms", "apartments"])
def test_family_tour_reaches_the_iou_target(family: str) -> None:
    assert family_occupied_iou(family, scenes_per_family=1, stride=3) >= 0.8


def test_mapping_ms_runs() -> None:
    assert 0.0 < mapping_ms(resolution=32, frames_per_family=4, repeats=1) < 100.0


@pytest.mark.expensive
def test_oracle_maps_of_both_families_reach_the_iou_target() -> None:
    assert map_occupied_iou(scenes_per_family=3) >= 0.8

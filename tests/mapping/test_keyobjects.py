"""Key-object map: the target and related layers from the view and from the semantic map."""

from __future__ import annotations

import numpy as np
import pytest

from sb3_mavsn.mapping.groundtruth import footprint_cells
from sb3_mavsn.mapping.keyobjects import RELATED_LAYER, TARGET_LAYER, KeyObjectMapper
from sb3_mavsn.mapping.semantic_map import MapFrame, SemanticMap
from sb3_mavsn.sim.render import Renderer
from sb3_mavsn.world.labels import category_label
from sb3_mavsn.world.model import Box, ObjectInstance, Room, Scene, Surface

PLAIN = Surface((200, 200, 200), "plain")
TABLE: Box = (1.2, 0.0, 2.4, 2.8, 0.75, 3.3)
APPLE: Box = (1.9, 0.75, 2.8, 1.98, 0.83, 2.88)
CHAIR: Box = (0.6, 0.0, 2.7, 1.05, 0.9, 3.15)
SOFA: Box = (1.0, 0.0, 0.1, 3.0, 0.8, 1.0)
FACING_TABLE, FACING_SOFA = (2.0, 1.5, 0, 30), (2.0, 1.5, 180, 30)
FACING_WALL = (3.5, 1.8, 90, 0)
"""Half a metre from the +x wall: the view holds nothing but wall."""


@pytest.fixture(scope="module")
def scene() -> Scene:
    objects = (
        ("DiningTable", TABLE, "floor"),
        ("Apple", APPLE, "on"),
        ("Chair", CHAIR, "floor"),
        ("Sofa", SOFA, "floor"),
    )
    return Scene(
        family="handmade",
        index=0,
        bounds=(0.0, 0.0, 4.0, 4.0),
        wall_height=2.5,
        camera_height=1.5,
        rooms=(Room("LivingRoom", (0.0, 0.0, 4.0, 4.0)),),
        walls=(),
        objects=tuple(
            ObjectInstance(f"{cat}|0", cat, box, (120, 60, 30), "plain", relation, 0 if relation == "on" else None, 0)
            for cat, box, relation in objects
        ),
        floor=PLAIN,
        wall=PLAIN,
        ceiling=PLAIN,
    )


def args(scene: Scene, x: float, z: float, yaw: float, horizon: float) -> tuple:
    """``compute``'s frame and pose arguments for the view from ``(x, z, yaw, horizon)``."""
    v = Renderer(scene).render(x, z, yaw, horizon, rgb=False)
    return (v.semantic, v.depth, x, z, yaw, horizon, scene.camera_height)


def near(frame: MapFrame, box: Box) -> np.ndarray:
    """The box's footprint cells grown by one cell."""
    mask = np.zeros(frame.shape, dtype=bool)
    mask[footprint_cells(frame, (box[0] - 0.05, box[2] - 0.05, box[3] + 0.05, box[5] + 0.05))] = True
    return mask


def test_view_layers_mark_targets_and_related_only(scene: Scene) -> None:
    frame = MapFrame.of(scene)
    semantic, *_ = args(scene, *FACING_TABLE)
    assert (semantic == category_label("Chair")).any(), "the unrelated chair is in view"
    mapper = KeyObjectMapper(targets=["Apple"], related=["DiningTable"])
    layers = mapper.compute(SemanticMap(frame), *args(scene, *FACING_TABLE))
    assert layers.dtype == np.uint8 and layers.shape == (2, *frame.shape)
    assert set(np.unique(layers)) == {0, 1}
    target, related = layers[TARGET_LAYER] > 0, layers[RELATED_LAYER] > 0
    assert target.any() and not (target & ~near(frame, APPLE)).any()
    assert related.sum() > 100 and not (related & ~near(frame, TABLE)).any()
    assert not ((target | related) & near(frame, CHAIR) & ~near(frame, TABLE)).any()


def test_view_projection_agrees_with_the_semantic_map(scene: Scene) -> None:
    frame = MapFrame.of(scene)
    mapper = KeyObjectMapper(["Apple"], ["DiningTable"])
    from_view = mapper.compute(SemanticMap(frame), *args(scene, *FACING_TABLE))
    semantic_map = SemanticMap(frame)
    semantic_map.update(*args(scene, *FACING_TABLE))
    from_map = mapper.compute(semantic_map, *args(scene, *FACING_WALL))
    np.testing.assert_array_equal(from_view, from_map)


def test_instances_on_the_semantic_map_persist(scene: Scene) -> None:
    semantic_map = SemanticMap(MapFrame.of(scene))
    semantic_map.update(*args(scene, *FACING_SOFA))
    mapper = KeyObjectMapper(["Apple"], ["Sofa", "DiningTable"])
    layers = mapper.compute(semantic_map, *args(scene, *FACING_TABLE))
    sofa = near(semantic_map.frame, SOFA)
    assert (layers[RELATED_LAYER] > 0)[sofa].sum() > 100, "the sofa behind the agent stays marked"
    assert (layers[RELATED_LAYER] > 0)[near(semantic_map.frame, TABLE)].any()
    assert layers[TARGET_LAYER].any()


def test_in_view_only_follows_the_papers_text(scene: Scene) -> None:
    semantic_map = SemanticMap(MapFrame.of(scene))
    semantic_map.update(*args(scene, *FACING_SOFA))
    mapper = KeyObjectMapper(["Apple"], ["Sofa"], in_view_only=True)
    assert not mapper.compute(semantic_map, *args(scene, *FACING_WALL)).any(), "no key object in view: all zero"
    layers = mapper.compute(semantic_map, *args(scene, *FACING_TABLE))
    assert layers[TARGET_LAYER].any()
    assert not layers[RELATED_LAYER].any(), "the sofa is not in view"
    assert mapper.compute(semantic_map, *args(scene, *FACING_SOFA))[RELATED_LAYER].any()
    persistent = KeyObjectMapper(["Apple"], ["Sofa"]).compute(semantic_map, *args(scene, *FACING_WALL))
    assert persistent[RELATED_LAYER].any() and not persistent[TARGET_LAYER].any()


def test_a_target_named_as_related_stays_a_target() -> None:
    mapper = KeyObjectMapper(["Apple", "Mug"], ["Apple", "DiningTable", "DiningTable"])
    assert mapper.targets == ("Apple", "Mug")
    assert mapper.related == ("DiningTable",)


def test_rejects_bad_names_maps_and_arrays(scene: Scene) -> None:
    with pytest.raises(ValueError, match="Unicorn"):
        KeyObjectMapper(["Unicorn"], [])
    with pytest.raises(ValueError, match="targets is the string"):
        KeyObjectMapper("Apple", [])
    mapper = KeyObjectMapper(["Apple"], ["DiningTable"])
    semantic, depth, *pose = args(scene, *FACING_TABLE)
    with pytest.raises(ValueError, match="semantic_map"):
        mapper.compute(np.zeros((88, 80, 80), np.uint8), semantic, depth, *pose)  # type: ignore[arg-type]
    semantic_map = SemanticMap(MapFrame.of(scene))
    with pytest.raises(ValueError, match="semantic is a float64"):
        mapper.compute(semantic_map, semantic.astype(np.float64), depth, *pose)
    with pytest.raises(ValueError, match=r"depth has shape \(128, 127\)"):
        mapper.compute(semantic_map, semantic, depth[:, :-1], *pose)


def test_deterministic_and_fresh(scene: Scene) -> None:
    semantic_map = SemanticMap(MapFrame.of(scene))
    semantic_map.update(*args(scene, *FACING_SOFA))
    mapper = KeyObjectMapper(["Apple"], ["Sofa"])
    first = mapper.compute(semantic_map, *args(scene, *FACING_TABLE))
    second = mapper.compute(semantic_map, *args(scene, *FACING_TABLE))
    np.testing.assert_array_equal(first, second)
    first[:] = 0
    assert mapper.compute(semantic_map, *args(scene, *FACING_TABLE)).any()

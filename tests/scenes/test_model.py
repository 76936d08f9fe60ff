"""The scene model's JSON form: exact round trips and precise errors for malformed input."""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Any

import pytest

from sb3_mavsn.scenes.families import load_scene
from sb3_mavsn.testing import box_room
from sb3_mavsn.world.labels import CATEGORY_IDS
from sb3_mavsn.world.model import SCENE_FORMAT_VERSION, Scene, scene_from_json

FIXTURE_OBJECTS = [
    ("Sofa", (0.5, 0.0, 0.5, 2.0, 0.8, 1.3)),
    ("Pillow", (0.7, 0.8, 0.6, 1.0, 1.0, 0.9)),
    ("Mug", (3.0, 0.9, 3.0, 3.1, 1.0, 3.1)),
    ("Mug", (3.2, 0.0, 3.2, 3.3, 0.1, 3.3)),
]


@pytest.fixture(scope="module")
def fixture_scene() -> Scene:
    return box_room(5.0, 3.5, objects=FIXTURE_OBJECTS, walls=[(2.5, 0.0, 0.0, 2.6, 2.5, 2.0)], camera_height=0.9)


@pytest.fixture(scope="module", params=[("rooms", 0), ("apartments", 60), None], ids=["rooms0", "apartments60", "box"])
def scene(request: pytest.FixtureRequest, fixture_scene: Scene) -> Scene:
    return fixture_scene if request.param is None else load_scene(*request.param)


def test_round_trip_is_exact(scene: Scene) -> None:
    text = scene.to_json()
    back = scene_from_json(text)
    assert back == scene
    assert back.to_json() == text
    assert back.name == scene.name and back.categories() == scene.categories()
    # Not just equal: the same Python types, so a loaded scene hashes and prints the same.
    assert all(type(v) is float for v in back.bounds) and type(back.index) is int
    assert all(type(c) is int for o in back.objects for c in o.color)
    assert hash(back.objects) == hash(scene.objects)


def test_json_is_canonical(scene: Scene) -> None:
    data = json.loads(scene.to_json())
    assert data["format_version"] == SCENE_FORMAT_VERSION
    assert "meta" not in data
    assert list(data) == sorted(data)
    assert json.dumps(data, sort_keys=True, separators=(",", ":")) == scene.to_json()


def test_meta_is_not_serialised_nor_compared(fixture_scene: Scene) -> None:
    tagged = Scene(**{**fixture_scene.__dict__, "meta": {"note": "x"}})
    assert tagged == fixture_scene
    assert tagged.to_json() == fixture_scene.to_json()
    assert scene_from_json(tagged.to_json()).meta == {}


def test_fixture_contents(fixture_scene: Scene) -> None:
    s = fixture_scene
    assert s.bounds == (0.0, 0.0, 5.0, 3.5) and s.camera_height == 0.9 and s.wall_height == 2.5
    assert [r.room_type for r in s.rooms] == ["LivingRoom"] and s.rooms[0].rect == s.bounds
    assert [o.object_id for o in s.objects] == ["Sofa|0", "Pillow|0", "Mug|0", "Mug|1"]
    assert [o.relation for o in s.objects] == ["floor", "on", "on", "floor"]
    assert all(o.parent is None and o.room == 0 for o in s.objects)
    assert s.walls == ((2.5, 0.0, 0.0, 2.6, 2.5, 2.0),)
    assert s.floor.texture == s.wall.texture == s.ceiling.texture == "plain"


@pytest.mark.parametrize(
    ("kwargs", "text"),
    [
        ({"objects": [("Unicorn", (1, 0, 1, 2, 1, 2))]}, "'Unicorn'"),
        ({"objects": [("Mug", (2, 0, 1, 1, 1, 2))]}, r"objects\[0\] box"),
        ({"objects": [("Mug", (1, 0, 1, 2, 1))]}, r"objects\[0\] box"),
        ({"objects": [("Mug", (3.5, 0, 1, 4.5, 1, 2))]}, "leaves the room"),
        ({"walls": [(1, 0, 1, 2, 3.0, 2)]}, r"walls\[0\].*leaves the room"),
        ({"width": 0.0}, "width is 0.0"),
        ({"camera_height": 3.0}, "camera_height 3.0"),
    ],
)
def test_box_room_rejects_bad_input(kwargs: dict[str, Any], text: str) -> None:
    with pytest.raises(ValueError, match=text):
        box_room(**kwargs)


# ------------------------------------------------------------------------- malformed
def _mutated(scene: Scene, change: Callable[[dict[str, Any]], None]) -> str:
    data = json.loads(scene.to_json())
    change(data)
    return json.dumps(data)


def _set(path: str, value: Any) -> Callable[[dict[str, Any]], None]:
    *parents, last = path.split(".")

    def change(data: dict[str, Any]) -> None:
        node: Any = data
        for key in parents:
            node = node[int(key)] if key.isdigit() else node[key]
        node[int(last) if last.isdigit() else last] = value

    return change


def _delete(path: str) -> Callable[[dict[str, Any]], None]:
    *parents, last = path.split(".")

    def change(data: dict[str, Any]) -> None:
        node: Any = data
        for key in parents:
            node = node[int(key)] if key.isdigit() else node[key]
        del node[last]

    return change


MALFORMED = [
    # Missing fields, at every level.
    (_delete("wall_height"), r"scene has no field 'wall_height'"),
    (_delete("format_version"), r"scene has no field 'format_version'"),
    (_delete("objects.1.box"), r"objects\[1\] has no field 'box'"),
    (_delete("rooms.0.rect"), r"rooms\[0\] has no field 'rect'"),
    (_delete("floor.texture"), r"floor has no field 'texture'"),
    (_delete("ceiling.color"), r"ceiling has no field 'color'"),
    # Bad names.
    (_set("objects.2.category", "Unicorn"), r"objects\[2\]\.category is 'Unicorn'"),
    (_set("rooms.0.room_type", "Garage"), r"rooms\[0\]\.room_type is 'Garage'"),
    (_set("objects.0.texture", "marble"), r"objects\[0\]\.texture is 'marble'"),
    (_set("wall.texture", "marble"), r"wall\.texture is 'marble'"),
    (_set("objects.0.relation", "under"), r"objects\[0\]\.relation is 'under'"),
    # Bad boxes.
    (_set("objects.1.box", [1.0, 0.0, 1.0, 0.5, 1.0, 2.0]), r"objects\[1\]\.box is \[1\.0, 0\.0, 1\.0, 0\.5"),
    (_set("objects.1.box", [1.0, 1.0, 1.0, 2.0, 1.0, 2.0]), r"objects\[1\]\.box .*expected x0<x1"),
    (_set("objects.1.box", [1.0, 0.0, 1.0, 2.0]), r"objects\[1\]\.box is .*a list of 6 numbers"),
    (_set("objects.1.box", [1.0, 0.0, 1.0, 2.0, "top", 2.0]), r"objects\[1\]\.box is .*'top'"),
    (_set("walls.0", [2.6, 0.0, 0.0, 2.5, 2.5, 2.0]), r"walls\[0\] is \[2\.6"),
    (_set("bounds", [0.0, 0.0, 5.0]), r"bounds is \[0\.0, 0\.0, 5\.0\]"),
    (_set("rooms.0.rect", "everywhere"), r"rooms\[0\]\.rect is 'everywhere'"),
    # Colours.
    (_set("objects.3.color", [300, 0, 0]), r"objects\[3\]\.color is \[300, 0, 0\]"),
    (_set("floor.color", [1, 2]), r"floor\.color is \[1, 2\]"),
    # Versions and indices.
    (_set("format_version", 2), r"format_version 2, expected 1"),
    (_set("format_version", "1"), r"format_version '1'"),
    (_set("objects.1.parent", 5), r"objects\[1\]\.parent is 5"),
    (_set("objects.1.parent", 1), r"objects\[1\]\.parent is 1"),  # itself
    (_set("objects.1.parent", -1), r"objects\[1\]\.parent is -1"),
    (_set("objects.1.parent", "0"), r"objects\[1\]\.parent is '0'"),
    (_set("objects.0.room", 1), r"objects\[0\]\.room is 1, expected 0\.\.0"),
    (_set("objects.0.room", None), r"objects\[0\]\.room is None"),
    (_set("index", "0"), r"index is '0'"),
    # Wrong shapes.
    (_set("rooms.0", "LivingRoom"), r"rooms\[0\] has no field 'room_type'"),
    (_set("objects.0", [1, 2]), r"objects\[0\] has no field 'category'"),
]


@pytest.mark.parametrize(("change", "text"), MALFORMED)
def test_malformed_json_raises_naming_the_field(fixture_scene: Scene, change: Callable, text: str) -> None:
    with pytest.raises(ValueError, match=text):
        scene_from_json(_mutated(fixture_scene, change))


@pytest.mark.parametrize("text", ["", "not json", "{", '{"a": 1}', "[]", "null", "3"])
def test_text_that_is_not_a_scene_raises(text: str) -> None:
    with pytest.raises(ValueError, match="malformed scene JSON"):
        scene_from_json(text)


def test_parent_may_name_an_earlier_object(fixture_scene: Scene) -> None:
    back = scene_from_json(_mutated(fixture_scene, _set("objects.1.parent", 0)))
    assert back.objects[1].parent == 0
    assert back != fixture_scene


def test_every_catalog_category_loads(fixture_scene: Scene) -> None:
    def every(data: dict[str, Any]) -> None:
        template = data["objects"][0]
        data["objects"] = [{**template, "category": name, "object_id": f"{name}|0"} for name in CATEGORY_IDS]

    back = scene_from_json(_mutated(fixture_scene, every))
    assert [o.category for o in back.objects] == list(CATEGORY_IDS)


@pytest.mark.parametrize(
    ("field", "value"),
    [("wall_height", None), ("camera_height", "high"), ("objects", 5), ("rooms", None), ("walls", None)],
)
def test_ill_typed_fields_raise_value_error_naming_them(fixture_scene: Scene, field: str, value: Any) -> None:
    with pytest.raises(ValueError, match=field):
        scene_from_json(_mutated(fixture_scene, _set(field, value)))


@pytest.mark.parametrize(("field", "value"), [("bounds", [5.0, 0.0, 0.0, 3.5]), ("rooms.0.rect", [5.0, 3.5, 0.0, 0.0])])
def test_unordered_rects_are_rejected(fixture_scene: Scene, field: str, value: Any) -> None:
    with pytest.raises(ValueError, match=field.split(".")[0]):
        scene_from_json(_mutated(fixture_scene, _set(field, value)))

"""Scene families: determinism, bad input, splits, camera heights, target supply and validity."""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys

import pytest

from sb3_mavsn.scenes.families import (
    FAMILIES,
    clear_scene_cache,
    family_spec,
    generated_scene,
    load_scene,
    room_type_of,
    scene_split,
)
from sb3_mavsn.scenes.validity import check_scene
from sb3_mavsn.sim.navgrid import GRID_SIZE
from sb3_mavsn.testing import box_room
from sb3_mavsn.world.catalog import ROOM_TYPES
from sb3_mavsn.world.categories import KNOWN_TARGETS, UNKNOWN_TARGETS
from sb3_mavsn.world.model import Scene

ROOM_SIDES = {"Kitchen": (4.0, 7.0), "LivingRoom": (4.5, 8.0), "Bedroom": (3.5, 6.0), "Bathroom": (2.5, 4.0)}
SAMPLE = [("rooms", 0), ("rooms", 95), ("apartments", 60)]
ALL = [("rooms", i) for i in range(120)] + [("apartments", i) for i in range(75)]


def _sha(scene: Scene) -> str:
    return hashlib.sha256(scene.to_json().encode()).hexdigest()


# ------------------------------------------------------------------------ determinism
@pytest.mark.parametrize(("family", "index"), [("rooms", 37), ("apartments", 61)])
def test_regeneration_is_identical(family: str, index: int) -> None:
    clear_scene_cache()
    first = load_scene(family, index)
    assert load_scene(family, index) is first, "load_scene caches"
    clear_scene_cache()
    second = load_scene(family, index)
    assert second is not first
    assert second == first
    assert second.to_json() == first.to_json()


def test_generation_does_not_depend_on_the_process() -> None:
    # String hashing is salted per process: set iteration order must not leak into scenes.
    code = (
        "import hashlib; from sb3_mavsn.scenes.families import load_scene; "
        "print(hashlib.sha256(load_scene('rooms', 95).to_json().encode()).hexdigest())"
    )
    env = {**os.environ, "PYTHONHASHSEED": "12345"}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True, timeout=120)
    assert out.stdout.strip() == _sha(load_scene("rooms", 95))


def test_scenes_differ_across_indices() -> None:
    assert load_scene("rooms", 0).to_json() != load_scene("rooms", 1).to_json()
    assert load_scene("rooms", 0).name == "rooms/0"


# -------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("family", ["hotels", "Rooms", "", "room"])
def test_unknown_family_raises_naming_it(family: str) -> None:
    with pytest.raises(ValueError, match=rf"unknown scene family {family!r}"):
        load_scene(family, 0)
    with pytest.raises(ValueError, match=rf"{family!r}"):
        family_spec(family)


@pytest.mark.parametrize(
    ("family", "index", "text"),
    [
        ("rooms", -1, "-1"),
        ("rooms", 120, "120"),
        ("apartments", 75, "75"),
        ("apartments", -5, "-5"),
        ("rooms", "3", "'3'"),
        ("rooms", 3.5, "3.5"),
        ("rooms", None, "None"),
    ],
)
def test_index_out_of_range_raises_naming_it(family: str, index: object, text: str) -> None:
    with pytest.raises(ValueError, match=rf"scene index {text} is out of range for {family!r}"):
        load_scene(family, index)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=rf"scene index {text}"):
        scene_split(family, index)  # type: ignore[arg-type]


@pytest.mark.parametrize("index", [True, 2.0])
def test_non_int_index_raises_on_a_cold_cache(index: object) -> None:
    clear_scene_cache()
    with pytest.raises(ValueError, match=rf"scene index {index!r}"):
        load_scene("rooms", index)  # type: ignore[arg-type]


@pytest.mark.parametrize("index", [True, 1.0])
def test_non_int_index_raises_on_a_warm_cache(index: object) -> None:
    load_scene("rooms", 1)
    with pytest.raises(ValueError, match="scene index"):
        load_scene("rooms", index)  # type: ignore[arg-type]


def test_unknown_split_raises() -> None:
    with pytest.raises(ValueError, match="split 'val'"):
        family_spec("rooms").split("val")


# ----------------------------------------------------------------------------- splits
def test_rooms_split_sizes() -> None:
    spec = family_spec("rooms")
    assert spec.num_scenes == 120
    assert len(spec.split("train")) == 80 and len(spec.split("test")) == 40
    assert set(spec.train) | set(spec.test) == set(range(120)) and not set(spec.train) & set(spec.test)
    for t, room_type in enumerate(ROOM_TYPES):
        indices = range(30 * t, 30 * t + 30)
        assert {room_type_of(i) for i in indices} == {room_type}
        assert [scene_split("rooms", i) for i in indices] == ["train"] * 20 + ["test"] * 10


def test_apartments_split_sizes() -> None:
    spec = family_spec("apartments")
    assert spec.num_scenes == 75
    assert spec.split("train") == tuple(range(60)) and spec.split("test") == tuple(range(60, 75))
    assert scene_split("apartments", 59) == "train" and scene_split("apartments", 60) == "test"
    assert sorted(FAMILIES) == ["apartments", "rooms"]


def test_camera_heights() -> None:
    assert family_spec("rooms").camera_height == 1.5
    assert family_spec("apartments").camera_height == 0.9
    for family, index in SAMPLE:
        assert load_scene(family, index).camera_height == family_spec(family).camera_height


@pytest.mark.parametrize("index", [0, 29, 30, 95])
def test_rooms_are_single_rooms_of_their_type(index: int) -> None:
    scene = load_scene("rooms", index)
    assert scene.family == "rooms" and scene.index == index
    assert len(scene.rooms) == 1 and scene.rooms[0].room_type == room_type_of(index)
    lo, hi = ROOM_SIDES[room_type_of(index)]
    x0, z0, x1, z1 = scene.bounds
    assert (x0, z0) == (0.0, 0.0)
    for side in (x1, z1):
        assert lo <= side <= hi
        assert side / GRID_SIZE == round(side / GRID_SIZE)
    assert scene.walls == ()
    assert scene.camera_height < scene.wall_height


def test_apartment_variants_share_their_layout() -> None:
    a, b = load_scene("apartments", 60), load_scene("apartments", 61)
    assert a.bounds == b.bounds
    assert [r.rect for r in a.rooms] == [r.rect for r in b.rooms]
    # Free-standing wall blocks are drawn with the furnishing; the 0.1 m partitions are the layout.
    partitions = {w for w in a.walls if w[4] - w[1] == 3.0 and min(w[3] - w[0], w[5] - w[2]) == pytest.approx(0.1)}
    assert partitions and partitions <= set(b.walls)
    assert a.objects != b.objects
    assert len(a.rooms) >= 4


# --------------------------------------------------------------- targets and validity
def _assert_target_supply(scene: Scene) -> None:
    present = scene.categories()
    assert len(present & KNOWN_TARGETS) >= 5, f"{scene.name}: known targets {sorted(present & KNOWN_TARGETS)}"
    assert len(present & UNKNOWN_TARGETS) >= 5, f"{scene.name}: unknown targets {sorted(present & UNKNOWN_TARGETS)}"


def _assert_valid(scene: Scene) -> None:
    report = check_scene(scene)
    assert report.connected, scene.name
    assert report.free_points > 0, scene.name
    assert report.unfindable == (), f"{scene.name}: {report.unfindable}"
    assert report.valid


@pytest.mark.parametrize(("family", "index"), SAMPLE)
def test_sample_scenes_are_valid_and_hold_enough_targets(family: str, index: int) -> None:
    scene = load_scene(family, index)
    _assert_target_supply(scene)
    _assert_valid(scene)
    assert len({o.object_id for o in scene.objects}) == len(scene.objects), "object ids are unique"


@pytest.mark.expensive
@pytest.mark.parametrize(("family", "index"), ALL, ids=[f"{f}{i}" for f, i in ALL])
def test_every_scene_is_valid_and_holds_enough_targets(family: str, index: int) -> None:
    scene = load_scene(family, index)
    assert scene.camera_height == family_spec(family).camera_height
    _assert_target_supply(scene)
    _assert_valid(scene)
    assert len({o.object_id for o in scene.objects}) == len(scene.objects)


def test_validity_catches_a_cut_floor() -> None:
    report = check_scene(box_room(walls=[(1.9, 0.0, 0.0, 2.1, 2.5, 4.0)]))
    assert not report.connected and report.free_points > 0 and not report.valid


def test_validity_catches_a_hidden_object() -> None:
    scene = box_room(objects=[("Safe", (1.5, 0.0, 1.5, 2.5, 1.0, 2.5)), ("Apple", (1.9, 0.4, 1.9, 2.0, 0.5, 2.0))])
    report = check_scene(scene)
    assert report.connected
    assert report.unfindable == ("Apple|0",)
    assert not report.valid


def test_validity_catches_a_room_with_no_floor() -> None:
    report = check_scene(box_room(0.25, 0.25))
    assert report.free_points == 0 and not report.valid


def test_an_empty_fixture_room_is_valid() -> None:
    assert check_scene(box_room(objects=[("Sofa", (1.0, 0.0, 3.0, 3.0, 0.8, 3.8))])).valid


def test_validity_of_a_room_smaller_than_one_grid_cell() -> None:
    report = check_scene(box_room(0.1, 0.1))  # grid_shape (0, 0)
    assert report.free_points == 0 and not report.valid


# ---------------------------------------------------------------------- generated scenes
@pytest.mark.parametrize(("family", "count"), [("rooms", 4), ("apartments", 2)])
def test_generated_scenes_are_reproducible_valid_and_none_is_a_family_scene(family: str, count: int) -> None:
    spec = family_spec(family)
    generated = [generated_scene(family, k) for k in range(count)]
    assert [g.index for g in generated] == [spec.num_scenes + k for k in range(count)]
    assert generated_scene(family, 1) == generated[1], "a generated scene is a pure function of (family, k)"
    own = {load_scene(family, i).objects for i in range(spec.num_scenes)}
    for scene in generated:
        assert scene.objects not in own
        _assert_valid(scene)
    if family == "rooms":
        assert [g.rooms[0].room_type for g in generated] == list(ROOM_TYPES)


@pytest.mark.parametrize("k", [-1, 1.5, "0"])
def test_a_bad_generated_scene_number_is_refused_naming_it(k: object) -> None:
    with pytest.raises(ValueError, match=f"generated scene {k!r} is invalid"):
        generated_scene("rooms", k)  # type: ignore[arg-type]

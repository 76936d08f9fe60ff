"""The published task sets: pinned checksums, sizes, and the rules every task obeys."""

from __future__ import annotations

import pytest

from sb3_mavsn.scenes.families import FAMILIES, load_scene
from sb3_mavsn.scenes.tasks import (
    MAX_TARGETS,
    NUM_STARTS,
    TASK_SET_SIZES,
    generate_task_set,
    load_task_set,
    read_task_set_text,
    task_set_checksum,
    task_set_json,
)
from sb3_mavsn.sim.navgrid import YAWS, reachable_mask
from sb3_mavsn.world.categories import KNOWN_TARGETS, UNKNOWN_TARGETS

PINNED = {
    ("rooms", "train", "known"): "3b19e92a52258eb041c91a4a4b242ed737bb332c70cb39f7eb3054c1f4f554be",
    ("rooms", "test", "known"): "7384b16378d74cd4093c634f146af9b6c44f46a64c596211402a0c91fdfa78c7",
    ("rooms", "test", "unknown"): "eb930e54a59e6b1103be80213bf42500809598d04ca96dad0eecd58b8bad21cc",
    ("apartments", "train", "known"): "b23b7fdfc0ec3dd209d83b03319d68e0e519f60650603c88988d65404b4e6079",
    ("apartments", "test", "known"): "8ed7354dda5e9ac27b1dd19300df90d5de73be1e9be48dc5117df97acd3660c8",
    ("apartments", "test", "unknown"): "afeae397058d0e7dc9f8d848b17dc137b09aa14de0cffd6b710b63f562178880",
}
"""Changing any published set needs a new environment version; then update these pins."""


@pytest.mark.parametrize("key", sorted(TASK_SET_SIZES))
def test_frozen_set_checksum_and_size(key: tuple[str, str, str]) -> None:
    assert task_set_checksum(read_task_set_text(*key)) == PINNED[key]
    assert len(load_task_set(*key)) == TASK_SET_SIZES[key]


def test_published_sizes_match_the_paper() -> None:
    assert TASK_SET_SIZES[("rooms", "train", "known")] == 7900
    assert TASK_SET_SIZES[("rooms", "test", "known")] + TASK_SET_SIZES[("rooms", "test", "unknown")] == 4000
    assert TASK_SET_SIZES[("apartments", "train", "known")] == 5940
    assert TASK_SET_SIZES[("apartments", "test", "known")] + TASK_SET_SIZES[("apartments", "test", "unknown")] == 1485


@pytest.mark.parametrize("key", sorted(TASK_SET_SIZES))
def test_every_task_obeys_the_rules(key: tuple[str, str, str]) -> None:
    family, split, objects = key
    pool = KNOWN_TARGETS if objects == "known" else UNKNOWN_TARGETS
    scenes = set(FAMILIES[family].split(split))
    sizes = set()
    free_cache: dict[int, object] = {}
    for task in load_task_set(*key):
        assert task.scene in scenes
        scene = load_scene(family, task.scene)
        assert 1 <= len(task.targets) <= MAX_TARGETS and len(set(task.targets)) == len(task.targets)
        assert set(task.targets) <= pool & scene.categories()
        sizes.add(len(task.targets))
        assert len(task.starts) == NUM_STARTS
        assert len({(p.gx, p.gz) for p in task.starts}) == NUM_STARTS
        free = free_cache.setdefault(task.scene, reachable_mask(scene))
        for p in task.starts:
            assert free[p.gx, p.gz] and p.yaw in YAWS and p.horizon == 0  # type: ignore[index]
    assert sizes == set(range(1, MAX_TARGETS + 1))


def test_training_never_targets_unknown_objects() -> None:
    for family in FAMILIES:
        targets = {t for task in load_task_set(family, "train", "known") for t in task.targets}
        assert not targets & UNKNOWN_TARGETS


@pytest.mark.parametrize("objects", ["known", "unknown"])
def test_rooms_test_sets_regenerate_identically(objects: str) -> None:
    tasks = generate_task_set("rooms", "test", objects)
    assert task_set_checksum(task_set_json("rooms", "test", objects, tasks)) == PINNED[("rooms", "test", objects)]


@pytest.mark.expensive
@pytest.mark.parametrize("key", sorted(TASK_SET_SIZES))
def test_every_set_regenerates_identically(key: tuple[str, str, str]) -> None:
    assert task_set_checksum(task_set_json(*key, generate_task_set(*key))) == PINNED[key]


@pytest.mark.parametrize(
    ("args", "named"),
    [
        (("rooms", "train", "unknown"), "training uses known objects"),
        (("houses", "train", "known"), "'houses'"),
        (("rooms", "val", "known"), "'val'"),
        (("rooms", "test", "seen"), "'seen'"),
    ],
)
def test_bad_task_set_names_raise(args: tuple[str, str, str], named: str) -> None:
    with pytest.raises(ValueError, match=named):
        load_task_set(*args)

"""DistanceFields: the reward's distance fields and the teacher's target choice."""

from __future__ import annotations

import numpy as np

from sb3_mavsn.envs.rewards import DistanceFields
from sb3_mavsn.scenes import load_scene, load_task_set
from sb3_mavsn.sim.navgrid import reachable_mask


def _fields(task_index: int, as_generators: bool = False) -> tuple[DistanceFields, object, tuple[str, ...]]:
    task = load_task_set("rooms", "train", "known")[task_index]
    scene = load_scene("rooms", task.scene)
    related = tuple(c for c in scene.categories() if c not in task.targets)[:2]
    if as_generators:
        return DistanceFields(scene, reachable_mask(scene), iter(task.targets), iter(related)), scene, task.targets
    return DistanceFields(scene, reachable_mask(scene), task.targets, related), scene, task.targets


def test_generators_give_the_same_fields_as_tuples() -> None:
    plain, _, _ = _fields(5)
    lazy, _, _ = _fields(5, as_generators=True)
    for a, b in ((plain.to_field, lazy.to_field), (plain.ko_field, lazy.ko_field)):
        assert a is not None and np.array_equal(np.nan_to_num(a, nan=-1), np.nan_to_num(b, nan=-1))


def test_nearest_target_centre_is_a_remaining_targets_centre_and_none_once_all_are_found() -> None:
    task_index = next(i for i, t in enumerate(load_task_set("rooms", "train", "known")) if len(t.targets) >= 2)
    fields, scene, targets = _fields(task_index)
    gx, gz = np.argwhere(fields.free)[0]
    for found in range(len(targets)):
        remaining = targets[found:]
        centres = {
            ((o.footprint[0] + o.footprint[2]) / 2, (o.footprint[1] + o.footprint[3]) / 2)
            for o in scene.objects
            if o.category in remaining
        }
        assert fields.nearest_target_centre(int(gx), int(gz)) in centres
        fields.update_found(targets[: found + 1])
    assert fields.nearest_target_centre(int(gx), int(gz)) is None

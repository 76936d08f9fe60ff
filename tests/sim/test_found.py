"""Ground-truth Found judging: in view, closer than 1.0 m, enough pixels, a target not found yet."""

from __future__ import annotations

import numpy as np
import pytest

from sb3_mavsn.sim.navgrid import grid_to_world
from sb3_mavsn.sim.simulator import FOUND_DISTANCE, Action, Pose, Simulator, footprint_distance, found_min_pixels
from sb3_mavsn.testing import box_room
from sb3_mavsn.world.model import Scene

A = Action
# Agents stand at x = 1.875 (gx 7); the fridge's near face is at z = 1.375, so from gz 1
# (z = 0.375) it is exactly FOUND_DISTANCE away, from gz 2 (z = 0.625) 0.75 m.
FRIDGE = (1.625, 0.0, 1.375, 2.125, 1.8, 1.875)
VASE = (1.8, 1.8, 1.5, 1.95, 2.1, 1.65)  # floats on top of the fridge
TINY_APPLE = (0.865, 1.4, 1.2, 0.885, 1.42, 1.22)  # in view of (3, 2) but only a few pixels
# Behind an occluder seen from (19, 2) at x = 4.875, z = 0.625.
CAN = (4.625, 0.0, 1.375, 5.125, 1.0, 1.875)
OCCLUDERS = {
    "wall": {"walls": [(4.3, 0.0, 1.0, 5.45, 2.5, 1.1)]},
    "box": {"objects": [("Dresser", (4.3, 0.0, 0.95, 5.45, 2.0, 1.15))]},
}


def _scene(occluder: str | None = None) -> Scene:
    extra = OCCLUDERS.get(occluder, {}) if occluder else {}
    objects = [("Fridge", FRIDGE), ("Vase", VASE), ("Apple", TINY_APPLE), ("GarbageCan", CAN)]
    objects += list(extra.get("objects", []))
    return box_room(width=6.0, depth=4.0, objects=objects, walls=extra.get("walls", []))


@pytest.fixture(scope="module")
def scene() -> Scene:
    return _scene()


def make(scene: Scene, poses: list[Pose], targets: list[str]) -> Simulator:
    sim = Simulator(scene, len(poses))
    sim.reset(poses, targets)
    for p in poses:
        assert sim.free[p.gx, p.gz], p
    return sim


def pixels(sim: Simulator, a: int, category: str) -> int:
    k = next(k for k, o in enumerate(sim.scene.objects) if o.category == category)
    return int(np.count_nonzero(sim.view(a, rgb=False).instance == sim.renderer.object_instance(k)))


def test_found_threshold_scales_with_image_area() -> None:
    assert found_min_pixels(128, 128) == 10
    assert found_min_pixels(64, 64) == 3
    assert found_min_pixels(96, 64) == 4
    assert found_min_pixels(8, 8) == 1
    assert FOUND_DISTANCE == 1.0


def test_the_poses_sit_where_the_geometry_says(scene: Scene) -> None:
    assert grid_to_world(scene.bounds, 7, 1) == (1.875, 0.375)
    assert grid_to_world(scene.bounds, 7, 2) == (1.875, 0.625)
    assert footprint_distance(1.875, 0.375, (FRIDGE[0], FRIDGE[2], FRIDGE[3], FRIDGE[5])) == 1.0
    assert footprint_distance(1.875, 0.625, (FRIDGE[0], FRIDGE[2], FRIDGE[3], FRIDGE[5])) == 0.75
    assert footprint_distance(1.8, 1.5, (FRIDGE[0], FRIDGE[2], FRIDGE[3], FRIDGE[5])) == 0.0


@pytest.mark.parametrize("gz", [2, 3, 4])
def test_visible_and_near_is_found_and_credited(scene: Scene, gz: int) -> None:
    sim = make(scene, [Pose(7, gz, 0)], ["Fridge"])
    assert pixels(sim, 0, "Fridge") >= sim.min_pixels
    assert sim.visible_targets(0) == ("Fridge",)
    result = sim.step([A.FOUND])
    assert result.success == (True,)
    assert result.found == (("Fridge",),)
    assert sim.found_by == {"Fridge": 0}
    assert sim.all_found and not sim.success
    assert sim.poses == (Pose(7, gz, 0),)
    assert sim.step([A.DONE]).success == (True,)
    assert sim.success


def test_credit_goes_to_the_agent_that_found(scene: Scene) -> None:
    sim = make(scene, [Pose(3, 8, 180), Pose(7, 2, 0)], ["Fridge"])
    result = sim.step([A.FOUND, A.FOUND])
    assert result.success == (False, True)
    assert result.found == ((), ("Fridge",))
    assert sim.found_by == {"Fridge": 1}


def test_too_far_is_not_found(scene: Scene) -> None:
    # Exactly FOUND_DISTANCE is too far: the rule is a strict "closer than".
    sim = make(scene, [Pose(7, 1, 0)], ["Fridge"])
    assert pixels(sim, 0, "Fridge") >= sim.min_pixels, "the fridge must be in plain view"
    assert sim.visible_targets(0) == ()
    assert sim.step([A.FOUND]).success == (False,)
    assert sim.found_by == {}
    # One step closer it is found.
    sim.step([A.MOVE_AHEAD])
    assert sim.step([A.FOUND]).found == (("Fridge",),)


def test_out_of_view_is_not_found_until_turned(scene: Scene) -> None:
    sim = make(scene, [Pose(7, 2, 180)], ["Fridge"])
    assert pixels(sim, 0, "Fridge") == 0
    assert sim.step([A.FOUND]).success == (False,)
    sim.step([A.ROTATE_RIGHT])
    sim.step([A.ROTATE_RIGHT])
    assert sim.step([A.FOUND]).success == (True,)


def test_looking_up_hides_a_target_below_the_view(scene: Scene) -> None:
    # The 1 m can, 0.75 m ahead, lies entirely more than 45 degrees below a camera at -30.
    sim = make(scene, [Pose(19, 2, 0, -30)], ["GarbageCan"])
    assert pixels(sim, 0, "GarbageCan") == 0
    assert sim.step([A.FOUND]).success == (False,)
    sim.step([A.LOOK_DOWN])
    assert sim.step([A.FOUND]).success == (True,)


@pytest.mark.parametrize("occluder", ["wall", "box"])
def test_occluded_is_not_found(occluder: str) -> None:
    pose = Pose(19, 2, 0)
    clear = make(_scene(), [pose], ["GarbageCan"])
    assert pixels(clear, 0, "GarbageCan") >= clear.min_pixels
    assert clear.step([A.FOUND]).success == (True,), "without the occluder the can is found"
    hidden = make(_scene(occluder), [pose], ["GarbageCan"])
    assert pixels(hidden, 0, "GarbageCan") == 0
    assert hidden.step([A.FOUND]).success == (False,)
    assert hidden.found_by == {}


def test_another_agent_occludes_and_found_sees_the_state_before_moves(scene: Scene) -> None:
    sim = make(scene, [Pose(7, 2, 0), Pose(7, 3, 90)], ["Fridge"])
    assert pixels(sim, 0, "Fridge") == 0, "agent 1's body hides the fridge from agent 0"
    # Agent 1 walks away in the same step: Found is still judged on the occluded view.
    result = sim.step([A.FOUND, A.MOVE_AHEAD])
    assert result.success == (False, True)
    assert sim.found_by == {}
    assert pixels(sim, 0, "Fridge") >= sim.min_pixels
    assert sim.step([A.FOUND, A.ROTATE_LEFT]).success == (True, True)
    assert sim.found_by == {"Fridge": 0}


def test_too_few_pixels_is_not_found(scene: Scene) -> None:
    sim = make(scene, [Pose(3, 2, 0)], ["Apple"])
    x, z = sim.position(0)
    assert footprint_distance(x, z, (TINY_APPLE[0], TINY_APPLE[2], TINY_APPLE[3], TINY_APPLE[5])) < FOUND_DISTANCE
    assert 1 <= pixels(sim, 0, "Apple") < sim.min_pixels
    assert sim.step([A.FOUND]).success == (False,)


def test_a_visible_non_target_is_not_found(scene: Scene) -> None:
    sim = make(scene, [Pose(7, 2, 0)], ["Apple"])
    assert pixels(sim, 0, "Fridge") >= sim.min_pixels
    result = sim.step([A.FOUND])
    assert result.success == (False,)
    assert result.found == ((),)
    assert sim.found_by == {}


def test_only_the_visible_targets_are_found(scene: Scene) -> None:
    sim = make(scene, [Pose(7, 2, 0)], ["Apple", "Fridge"])
    assert sim.step([A.FOUND]).found == (("Fridge",),)
    assert sim.found_by == {"Fridge": 0}
    assert not sim.all_found


def test_every_visible_target_is_found_at_once(scene: Scene) -> None:
    sim = make(scene, [Pose(7, 2, 0)], ["Vase", "Fridge"])
    assert pixels(sim, 0, "Vase") >= sim.min_pixels
    result = sim.step([A.FOUND])
    assert result.found == (("Vase", "Fridge"),)  # in task order
    assert sim.found_by == {"Vase": 0, "Fridge": 0}
    assert sim.all_found


def test_already_found_fails_the_second_time(scene: Scene) -> None:
    sim = make(scene, [Pose(7, 2, 0), Pose(9, 3, 0)], ["Fridge"])
    assert sim.step([A.FOUND, A.ROTATE_LEFT]).success == (True, True)
    sim.step([A.ROTATE_LEFT, A.ROTATE_RIGHT])
    sim.step([A.ROTATE_RIGHT, A.ROTATE_LEFT])
    assert sim.visible_targets(0) == () and sim.visible_targets(1) == ()
    result = sim.step([A.FOUND, A.FOUND])
    assert result.success == (False, False)
    assert result.found == ((), ())
    assert sim.found_by == {"Fridge": 0}


def test_two_agents_finding_one_target_in_one_step_credit_the_lower_index(scene: Scene) -> None:
    sim = make(scene, [Pose(9, 3, 0), Pose(7, 2, 0)], ["Fridge"])
    assert sim.visible_targets(0) == ("Fridge",) and sim.visible_targets(1) == ("Fridge",)
    result = sim.step([A.FOUND, A.FOUND])
    assert result.success == (True, False)
    assert result.found == (("Fridge",), ())
    assert sim.found_by == {"Fridge": 0}


def test_a_far_visible_and_a_near_hidden_instance_do_not_add_up() -> None:
    # Mug|0 is in plain view 2 m ahead, Mug|1 is 0.5 m behind the agent: no single
    # instance is both visible and near, so Found fails.
    near_behind = (1.8, 0.0, 0.05, 1.95, 1.2, 0.2)
    far_ahead = (1.6, 0.0, 2.8, 2.1, 1.4, 3.3)
    scene = box_room(objects=[("Mug", far_ahead), ("Mug", near_behind)])
    sim = make(scene, [Pose(7, 3, 0)], ["Mug"])
    counts = [int(np.count_nonzero(sim.view(0).instance == sim.renderer.object_instance(k))) for k in (0, 1)]
    assert counts[0] >= sim.min_pixels and counts[1] == 0
    assert sim.step([A.FOUND]).success == (False,)
    sim.step([A.ROTATE_LEFT])
    sim.step([A.ROTATE_LEFT])
    assert sim.step([A.FOUND]).success == (True,), "the near instance, once in view, is found"


def test_reset_clears_what_was_found(scene: Scene) -> None:
    sim = make(scene, [Pose(7, 2, 0)], ["Fridge"])
    sim.step([A.FOUND])
    sim.step([A.DONE])
    sim.reset([Pose(7, 2, 0)], ["Fridge"])
    assert sim.found_by == {} and sim.done == [False] and sim.steps == [0]
    assert sim.step([A.FOUND]).success == (True,)


def test_repeated_target_is_rejected_or_counted_once(scene: Scene) -> None:
    sim = Simulator(scene, 1)
    try:
        sim.reset([Pose(7, 2, 0)], ["Fridge", "Fridge"])
    except ValueError as exc:
        assert "Fridge" in str(exc)
        return
    result = sim.step([A.FOUND])
    assert result.found == (("Fridge",),)
    assert sim.all_found


def test_returned_views_are_read_only_so_found_cannot_be_tampered_with(scene: Scene) -> None:
    sim = make(scene, [Pose(7, 2, 0)], ["Fridge"])
    view = sim.view(0)
    for array in (view.rgb, view.depth, view.semantic, view.instance):
        with pytest.raises(ValueError, match="read-only"):
            array[:] = 0
    assert sim.step([A.FOUND]).success == (True,)

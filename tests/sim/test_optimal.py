"""The optimal team schedule L_i on hand-built scenes where it can be counted by hand."""

from __future__ import annotations

import pytest

from sb3_mavsn.sim.optimal import optimal_steps
from sb3_mavsn.sim.simulator import Pose
from sb3_mavsn.testing import box_room

# Grid point (gx, gz) sits at ((gx + 0.5) * 0.25, (gz + 0.5) * 0.25); the fridge's near face is z = 3.0.
FRIDGE = ("Fridge", (1.0, 0.0, 3.0, 1.8, 1.8, 3.7))
TV_STAND = ("TVStand", (2.6, 0.0, 0.3, 3.6, 1.2, 0.8))


@pytest.fixture(scope="module")
def room():
    return box_room(objects=[FRIDGE, TV_STAND])


def test_target_in_view_and_near_takes_found_then_done(room) -> None:
    # At z = 2.125 the fridge is 0.875 m ahead: Found, Done.
    assert optimal_steps(room, ["Fridge"], [Pose(5, 8, 0)]) == 2


def test_turning_around_costs_two_rotations(room) -> None:
    assert optimal_steps(room, ["Fridge"], [Pose(5, 8, 180)]) == 4


def test_too_far_needs_a_move_first(room) -> None:
    # At z = 1.875 the fridge is 1.125 m away: MoveAhead, Found, Done.
    assert optimal_steps(room, ["Fridge"], [Pose(5, 7, 0)]) == 3


def test_two_agents_split_the_targets_and_the_makespan_counts(room) -> None:
    single = optimal_steps(room, ["Fridge", "TVStand"], [Pose(5, 8, 0)])
    # Agent 2 stands in front of the TV stand (z = 1.125, 0.325 m away) facing it (yaw 180).
    team = optimal_steps(room, ["Fridge", "TVStand"], [Pose(5, 8, 0), Pose(12, 4, 180)])
    assert team == 2
    assert single > team


def test_bad_targets_raise(room) -> None:
    with pytest.raises(ValueError, match="'Sofa'"):
        optimal_steps(room, ["Sofa"], [Pose(5, 8, 0)])
    with pytest.raises(ValueError, match=r"1\.\.5"):
        optimal_steps(room, [], [Pose(5, 8, 0)])


def test_found_poses_are_those_whose_whole_view_shows_enough_target_pixels() -> None:
    """The masks (counted on the rays that can see the targets) against whole rendered views."""
    import numpy as np

    from sb3_mavsn.scenes.families import load_scene
    from sb3_mavsn.sim.navgrid import HORIZONS, YAWS, grid_to_world, reachable_mask
    from sb3_mavsn.sim.optimal import found_pose_masks
    from sb3_mavsn.sim.render import Renderer
    from sb3_mavsn.sim.simulator import FOUND_DISTANCE, footprint_distance, found_min_pixels

    scene = load_scene("rooms", 17)
    targets = sorted({o.category for o in scene.objects})[:3]
    masks = found_pose_masks(scene, targets)
    renderer, free = Renderer(scene, 128, 128), reachable_mask(scene)
    expected = np.zeros_like(masks)
    for gx, gz in zip(*np.nonzero(free), strict=True):
        x, z = (float(v) for v in grid_to_world(scene.bounds, gx, gz))
        for m, target in enumerate(targets):
            near = [
                renderer.object_instance(k)
                for k, o in enumerate(scene.objects)
                if o.category == target and footprint_distance(x, z, o.footprint) < FOUND_DISTANCE
            ]
            for yi, yaw in enumerate(YAWS):
                for hi, horizon in enumerate(HORIZONS):
                    if near:
                        view = renderer.render(x, z, yaw, horizon, rgb=False)
                        counts = np.bincount(view.instance.ravel(), minlength=renderer.num_instances)
                        expected[m, gx, gz, yi, hi] = counts[near].max() >= found_min_pixels(128, 128)
    assert expected.any(axis=(1, 2, 3, 4)).all()
    np.testing.assert_array_equal(masks, expected)

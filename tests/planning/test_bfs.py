"""The BFS low-level planner: inflation, routing around obstacles, turning, unreachable goals."""

from __future__ import annotations

import numpy as np
import pytest

from sb3_mavsn.benchmarks.mapping import planner_floor
from sb3_mavsn.mapping.groundtruth import ground_truth_map
from sb3_mavsn.mapping.semantic_map import OCCUPIED
from sb3_mavsn.planning.bfs import OBSTACLE_MODELS, blocked_points, next_action
from sb3_mavsn.scenes.families import load_scene
from sb3_mavsn.sim.navgrid import YAW_STEP, grid_shape, reachable_mask
from sb3_mavsn.sim.simulator import Action, Pose
from sb3_mavsn.testing import box_room

BOUNDS = (0.0, 0.0, 4.0, 4.0)
GRID = grid_shape(BOUNDS)  # 16 x 16 points, 80 x 80 cells


def empty_map() -> np.ndarray:
    return np.zeros((80, 80), dtype=np.uint8)


def test_inflation_matches_the_simulator_on_a_true_map() -> None:
    scene = load_scene("rooms", 3)
    occupied = ground_truth_map(scene)[OCCUPIED]
    blocked = blocked_points(occupied, grid_shape(scene.bounds))
    free = reachable_mask(scene)
    # The 5 cm map rounds footprints to cells, so a few points on obstacle edges may differ.
    assert np.mean(blocked == ~free) > 0.97


def test_one_occupied_cell_blocks_the_points_within_the_agent_radius() -> None:
    occupied = empty_map()
    occupied[40, 40] = 1  # the cell x, z in [2.00, 2.05)
    blocked = blocked_points(occupied, GRID)
    # Points at x = (g + 0.5) * 0.25; the cell is within 0.2 m of x = 1.875 and 2.125 (g = 7, 8).
    assert set(zip(*np.nonzero(blocked), strict=False)) == {(7, 7), (7, 8), (8, 7), (8, 8)}


def test_cell_centres_open_a_passage_that_whole_cells_close() -> None:
    # Walls 4 cells either side of the cell centred on points gx = 7 (cells 37 +- 4): their
    # nearest points lie 0.175 m from the points, their centres 0.2 m (the agent fits).
    occupied = empty_map()
    occupied[33, :] = occupied[41, :] = 1
    cells = blocked_points(occupied, GRID, model="cells")
    centres = blocked_points(occupied, GRID, model="centres")
    assert cells[7].all() and not centres[7].any()
    assert centres[6].all() and centres[8].all()  # 0.05 m and 0.05 m past the walls' centres: blocked either way


@pytest.mark.parametrize("family", ["rooms", "apartments"])
def test_cell_centres_keep_the_true_free_floor_in_one_piece(family: str) -> None:
    floor = planner_floor(family)
    assert set(floor) == set(OBSTACLE_MODELS)
    cells, centres = floor["cells"], floor["centres"]
    assert cells["tries_blocked"] == 0 and cells["floors_cut"] > 0  # never plans into the scene, but cuts floors
    assert centres["floors_cut"] == 0 and centres["free_blocked_pct"] < 0.5 < cells["free_blocked_pct"]


def test_unknown_obstacle_model_is_rejected() -> None:
    with pytest.raises(ValueError, match="model is 'corners'; expected one of"):
        blocked_points(empty_map(), GRID, model="corners")


def test_moves_straight_when_facing_a_free_goal() -> None:
    assert next_action(Pose(2, 2, 0), (2, 8), empty_map(), BOUNDS) == Action.MOVE_AHEAD


@pytest.mark.parametrize(
    ("yaw", "action"), [(90, Action.ROTATE_LEFT), (270, Action.ROTATE_RIGHT), (180, Action.ROTATE_RIGHT)]
)
def test_turns_the_short_way_towards_the_path(yaw: int, action: Action) -> None:
    assert next_action(Pose(2, 2, yaw), (2, 8), empty_map(), BOUNDS) == action


def test_reached_goal_and_horizon_restore() -> None:
    assert next_action(Pose(5, 5, 0), (5, 5), empty_map(), BOUNDS) is None
    assert next_action(Pose(5, 5, 0, 30), (5, 9), empty_map(), BOUNDS, horizon=0) == Action.LOOK_UP
    assert next_action(Pose(5, 5, 0, -30), (5, 9), empty_map(), BOUNDS, horizon=0) == Action.LOOK_DOWN


def test_walks_around_a_wall_to_the_goal_in_the_simulator() -> None:
    wall = (0.0, 0.0, 1.95, 3.0, 2.5, 2.05)  # a wall across the room with a gap at x > 3
    scene = box_room(walls=[wall])
    occupied = ground_truth_map(scene)[OCCUPIED]
    pose = Pose(4, 4, 0)
    free = reachable_mask(scene)
    for _ in range(60):
        action = next_action(pose, (4, 12), occupied, scene.bounds)
        if action is None:
            break
        if action == Action.MOVE_AHEAD:
            dx, dz = YAW_STEP[pose.yaw]
            assert free[pose.gx + dx, pose.gz + dz], "the planner walked into an obstacle"
            pose = Pose(pose.gx + dx, pose.gz + dz, pose.yaw)
        else:
            pose = Pose(pose.gx, pose.gz, (pose.yaw + (90 if action == Action.ROTATE_RIGHT else -90)) % 360)
    assert (pose.gx, pose.gz) == (4, 12)


def test_unreachable_goal_heads_for_the_nearest_reachable_point() -> None:
    occupied = empty_map()
    occupied[:, 40] = 1  # a full-width wall at z = 2.0
    action = next_action(Pose(4, 2, 0), (4, 12), occupied, BOUNDS)
    assert action == Action.MOVE_AHEAD
    assert next_action(Pose(4, 6, 0), (4, 12), occupied, BOUNDS) is None  # (4, 6) is as near as it gets


def test_wrong_map_shape_is_rejected() -> None:
    with pytest.raises(ValueError, match="shape"):
        next_action(Pose(2, 2, 0), (2, 8), np.zeros((10, 10), np.uint8), BOUNDS)

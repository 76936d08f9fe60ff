"""Action semantics of the simulator: poses, blocking, agent-agent collisions, Done, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sb3_mavsn.sim.navgrid import GRID_SIZE, YAW_STEP, YAWS, grid_to_world
from sb3_mavsn.sim.simulator import NUM_ACTIONS, Action, Pose, Simulator
from sb3_mavsn.testing import box_room
from sb3_mavsn.world.model import Scene

A = Action
# 4 m x 4 m: grid points 0..15 per axis, the shell leaves 1..14 free.
SOFA = (2.25, 0.0, 1.5, 3.0, 0.8, 2.25)  # blocks (8, 7): x = 2.125 is 0.125 from its side
WALL = (0.0, 0.0, 3.4, 1.0, 2.5, 3.5)  # blocks (2, 13): z = 3.375 lies inside it
MUG = (0.5, 0.9, 0.5, 0.6, 1.0, 0.6)  # floats above the floor: blocks nothing


@pytest.fixture(scope="module")
def scene() -> Scene:
    return box_room(objects=[("Sofa", SOFA), ("Mug", MUG)], walls=[WALL])


def make(scene: Scene, *poses: Pose) -> Simulator:
    sim = Simulator(scene, len(poses))
    sim.reset(list(poses), ["Sofa"])
    return sim


def test_grid_layout_of_the_fixture(scene: Scene) -> None:
    sim = Simulator(scene, 1)
    assert sim.free.shape == (16, 16)
    assert not sim.free[0, :].any() and not sim.free[15, :].any()
    assert not sim.free[:, 0].any() and not sim.free[:, 15].any()
    assert sim.free[7, 7] and not sim.free[8, 7] and not sim.free[2, 13]
    # The floating mug blocks nothing, although its footprint covers grid point (2, 2).
    assert sim.free[2, 2]
    assert grid_to_world(scene.bounds, 2, 2) == (0.625, 0.625)


def test_yaw_step_table() -> None:
    assert YAW_STEP == {0: (0, 1), 90: (1, 0), 180: (0, -1), 270: (-1, 0)}


@pytest.mark.parametrize("yaw", YAWS)
@pytest.mark.parametrize("horizon", [0, 30])
def test_move_ahead_goes_one_step_along_the_yaw(scene: Scene, yaw: int, horizon: int) -> None:
    sim = make(scene, Pose(5, 5, yaw, horizon))
    x0, z0 = sim.position(0)
    result = sim.step([A.MOVE_AHEAD])
    dgx, dgz = YAW_STEP[yaw]
    assert result.success == (True,)
    assert result.found == ((),)
    assert sim.poses == (Pose(5 + dgx, 5 + dgz, yaw, horizon),)
    # Yaw 0 faces +z and yaw 90 faces +x (AI2-THOR), 0.25 m per step.
    x1, z1 = sim.position(0)
    assert x1 - x0 == pytest.approx(GRID_SIZE * math.sin(math.radians(yaw)), abs=1e-12)
    assert z1 - z0 == pytest.approx(GRID_SIZE * math.cos(math.radians(yaw)), abs=1e-12)


@pytest.mark.parametrize(
    ("yaw", "action", "expected"),
    [
        (0, A.ROTATE_RIGHT, 90),
        (90, A.ROTATE_RIGHT, 180),
        (180, A.ROTATE_RIGHT, 270),
        (270, A.ROTATE_RIGHT, 0),
        (0, A.ROTATE_LEFT, 270),
        (270, A.ROTATE_LEFT, 180),
        (180, A.ROTATE_LEFT, 90),
        (90, A.ROTATE_LEFT, 0),
    ],
)
def test_rotations_turn_90_and_wrap(scene: Scene, yaw: int, action: Action, expected: int) -> None:
    sim = make(scene, Pose(5, 5, yaw, 30))
    assert sim.step([action]).success == (True,)
    assert sim.poses == (Pose(5, 5, expected, 30),)


def test_four_rotations_come_back(scene: Scene) -> None:
    sim = make(scene, Pose(5, 5, 90))
    for _ in range(4):
        sim.step([A.ROTATE_LEFT])
    assert sim.poses == (Pose(5, 5, 90),)


@pytest.mark.parametrize(
    ("horizon", "action", "expected", "ok"),
    [
        (0, A.LOOK_UP, -30, True),
        (30, A.LOOK_UP, 0, True),
        (60, A.LOOK_UP, 30, True),
        (-30, A.LOOK_UP, -30, False),
        (-30, A.LOOK_DOWN, 0, True),
        (0, A.LOOK_DOWN, 30, True),
        (30, A.LOOK_DOWN, 60, True),
        (60, A.LOOK_DOWN, 60, False),
    ],
)
def test_look_steps_of_30_within_limits(scene: Scene, horizon: int, action: Action, expected: int, ok: bool) -> None:
    sim = make(scene, Pose(5, 5, 180, horizon))
    assert sim.step([action]).success == (ok,)
    assert sim.poses == (Pose(5, 5, 180, expected),)


def test_found_with_nothing_in_view_fails_and_keeps_the_pose(scene: Scene) -> None:
    sim = make(scene, Pose(5, 5, 180))
    result = sim.step([A.FOUND])
    assert result.success == (False,)
    assert result.found == ((),)
    assert sim.poses == (Pose(5, 5, 180),)
    assert sim.found_by == {}
    assert sim.steps == [1]


@pytest.mark.parametrize(
    ("start", "what"),
    [
        (Pose(1, 7, 270), "shell -x"),
        (Pose(14, 7, 90), "shell +x"),
        (Pose(7, 1, 180), "shell -z"),
        (Pose(7, 14, 0), "shell +z"),
        (Pose(7, 7, 90), "sofa"),
        (Pose(2, 12, 0), "interior wall"),
    ],
)
def test_blocked_moves_fail_and_keep_the_pose(scene: Scene, start: Pose, what: str) -> None:
    sim = make(scene, start)
    dgx, dgz = YAW_STEP[start.yaw]
    assert sim.free[start.gx, start.gz] and not sim.free[start.gx + dgx, start.gz + dgz], what
    assert sim.step([A.MOVE_AHEAD]).success == (False,)
    assert sim.poses == (start,)


def test_walking_along_a_row_stops_at_the_shell(scene: Scene) -> None:
    sim = make(scene, Pose(1, 3, 90))
    outcomes = [sim.step([A.MOVE_AHEAD]).success[0] for _ in range(15)]
    assert outcomes == [True] * 13 + [False] * 2
    assert sim.poses[0] == Pose(14, 3, 90)


# ------------------------------------------------------------- agent-agent collisions
def test_moving_into_an_occupied_cell_fails(scene: Scene) -> None:
    sim = make(scene, Pose(5, 5, 90), Pose(6, 5, 0))
    result = sim.step([A.MOVE_AHEAD, A.ROTATE_RIGHT])
    assert result.success == (False, True)
    assert sim.poses == (Pose(5, 5, 90), Pose(6, 5, 90))


@pytest.mark.parametrize("winner_on_left", [True, False])
def test_two_agents_into_one_cell_lower_index_wins(scene: Scene, winner_on_left: bool) -> None:
    left, right = Pose(4, 5, 90), Pose(6, 5, 270)
    first, second = (left, right) if winner_on_left else (right, left)
    sim = make(scene, first, second)
    result = sim.step([A.MOVE_AHEAD, A.MOVE_AHEAD])
    assert result.success == (True, False)
    assert sim.poses == (Pose(5, 5, first.yaw), second)


def test_contest_between_higher_agents_goes_to_the_lower_of_them(scene: Scene) -> None:
    # Agent 0 is blocked by the shell and claims nothing; agents 1 and 2 contest (5, 5).
    sim = make(scene, Pose(1, 9, 270), Pose(5, 6, 180), Pose(5, 4, 0))
    result = sim.step([A.MOVE_AHEAD] * 3)
    assert result.success == (False, True, False)
    assert sim.poses == (Pose(1, 9, 270), Pose(5, 5, 180), Pose(5, 4, 0))


def test_swapping_places_fails_for_both(scene: Scene) -> None:
    a, b = Pose(5, 5, 90), Pose(6, 5, 270)
    sim = make(scene, a, b)
    assert sim.step([A.MOVE_AHEAD, A.MOVE_AHEAD]).success == (False, False)
    assert sim.poses == (a, b)


@pytest.mark.parametrize("leader", [0, 1])
def test_following_an_agent_that_moves_away_fails(scene: Scene, leader: int) -> None:
    # Documented rule: a cell occupied at the start of the step is blocked for the whole step.
    front, back = Pose(6, 3, 90), Pose(5, 3, 90)
    poses = [front, back] if leader == 0 else [back, front]
    sim = make(scene, *poses)
    result = sim.step([A.MOVE_AHEAD, A.MOVE_AHEAD])
    expected_success = [False, False]
    expected_success[leader] = True
    assert result.success == tuple(expected_success)
    expected = [back, back]
    expected[leader] = Pose(7, 3, 90)
    assert sim.poses == tuple(expected)
    # Next step the cell is empty, so the follower now moves.
    assert sim.step([A.MOVE_AHEAD, A.MOVE_AHEAD]).success == (True, True)


def test_a_line_of_three_only_the_head_moves(scene: Scene) -> None:
    sim = make(scene, Pose(5, 5, 0), Pose(5, 4, 0), Pose(5, 3, 0))
    assert sim.step([A.MOVE_AHEAD] * 3).success == (True, False, False)
    assert [(p.gx, p.gz) for p in sim.poses] == [(5, 6), (5, 4), (5, 3)]


def test_random_walks_never_stack_agents_and_replay_identically(scene: Scene) -> None:
    actions = np.random.default_rng(3).integers(0, 3, size=(60, 3)).tolist()
    traces = []
    for _ in range(2):
        sim = make(scene, Pose(4, 4, 0), Pose(5, 4, 0), Pose(4, 5, 90))
        traces.append([(sim.step(step).success, sim.poses) for step in actions])
    assert traces[0] == traces[1]
    assert any(not ok for success, _ in traces[0] for ok in success), "the walk never collided"
    for _, poses in traces[0]:
        assert len({(p.gx, p.gz) for p in poses}) == 3, "two agents ended on one grid point"
        assert all(sim.free[p.gx, p.gz] for p in poses)


# ------------------------------------------------------------------------------ Done
def test_done_freezes_the_agent(scene: Scene) -> None:
    sim = make(scene, Pose(5, 5, 0), Pose(5, 3, 0))
    assert sim.step([A.DONE, A.MOVE_AHEAD]).success == (True, True)
    assert sim.done == [True, False]
    frozen = sim.poses[0]
    for action in (A.MOVE_AHEAD, A.ROTATE_RIGHT, A.ROTATE_LEFT, A.LOOK_UP, A.LOOK_DOWN, A.FOUND, A.DONE):
        result = sim.step([action, A.ROTATE_RIGHT])
        assert result.success[0] is False, action.name
        assert result.found[0] == ()
        assert sim.poses[0] == frozen
    assert sim.steps == [1, 8]
    assert not sim.success  # the Sofa was never found


def test_a_done_agent_still_blocks_its_cell(scene: Scene) -> None:
    sim = make(scene, Pose(5, 5, 0), Pose(5, 4, 0))
    sim.step([A.DONE, A.ROTATE_LEFT])
    sim.step([A.MOVE_AHEAD, A.ROTATE_RIGHT])
    assert sim.step([A.MOVE_AHEAD, A.MOVE_AHEAD]).success == (False, False)
    assert sim.poses == (Pose(5, 5, 0), Pose(5, 4, 0))


def test_done_in_the_same_step_as_a_move_into_its_cell(scene: Scene) -> None:
    sim = make(scene, Pose(5, 5, 0), Pose(5, 4, 0))
    assert sim.step([A.DONE, A.MOVE_AHEAD]).success == (True, False)


# ------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(("action", "text"), [(7, "7"), (-1, "-1"), (2.5, "2.5"), (True, "True"), ("0", "'0'")])
def test_invalid_action_raises_naming_it(scene: Scene, action: object, text: str) -> None:
    sim = make(scene, Pose(5, 5, 0), Pose(5, 3, 0))
    with pytest.raises(ValueError, match=rf"agent 1: action {text} "):
        sim.step([A.MOVE_AHEAD, action])  # type: ignore[list-item]
    assert sim.poses == (Pose(5, 5, 0), Pose(5, 3, 0)), "a rejected step must change nothing"
    assert sim.steps == [0, 0]


def test_numpy_integer_actions_are_accepted(scene: Scene) -> None:
    sim = make(scene, Pose(5, 5, 0))
    assert sim.step(np.array([A.MOVE_AHEAD], dtype=np.int64)).success == (True,)
    assert NUM_ACTIONS == 7


@pytest.mark.parametrize("n", [0, 1, 3])
def test_wrong_number_of_actions_raises(scene: Scene, n: int) -> None:
    sim = make(scene, Pose(5, 5, 0), Pose(5, 3, 0))
    with pytest.raises(ValueError, match=rf"got {n} actions for 2 agents"):
        sim.step([A.ROTATE_LEFT] * n)


@pytest.mark.parametrize("a", [2, -1, 5])
def test_view_of_an_agent_out_of_range_raises(scene: Scene, a: int) -> None:
    sim = make(scene, Pose(5, 5, 0), Pose(5, 3, 0))
    with pytest.raises(ValueError, match=rf"agent index {a} is out of range 0\.\.1"):
        sim.view(a)
    with pytest.raises(ValueError, match=rf"agent index {a}"):
        sim.position(a)


@pytest.mark.parametrize("n", [0, 6, -1])
def test_num_agents_out_of_range_raises(scene: Scene, n: int) -> None:
    with pytest.raises(ValueError, match=rf"num_agents is {n};"):
        Simulator(scene, n)


def test_using_the_simulator_before_reset_raises(scene: Scene) -> None:
    sim = Simulator(scene, 1)
    with pytest.raises(RuntimeError, match="reset"):
        sim.step([A.ROTATE_LEFT])
    with pytest.raises(RuntimeError, match="reset"):
        sim.view(0)


@pytest.mark.parametrize(
    ("pose", "text"),
    [
        (Pose(0, 0, 0), r"\(0, 0\)"),
        (Pose(8, 7, 0), r"\(8, 7\)"),  # under the sofa
        (Pose(2, 13, 0), r"\(2, 13\)"),  # inside the interior wall
        (Pose(16, 5, 0), r"\(16, 5\)"),  # past the grid
        (Pose(-1, 5, 0), r"\(-1, 5\)"),  # negative indices must not wrap around
        (Pose(5, -3, 0), r"\(5, -3\)"),
    ],
)
def test_reset_off_the_free_floor_raises(scene: Scene, pose: Pose, text: str) -> None:
    sim = Simulator(scene, 1)
    with pytest.raises(ValueError, match=rf"agent 0: grid point {text} is not free floor"):
        sim.reset([pose], ["Sofa"])


def test_reset_with_duplicate_start_cells_raises(scene: Scene) -> None:
    sim = Simulator(scene, 2)
    with pytest.raises(ValueError, match=r"Pose\(gx=5, gz=5, yaw=0.*Pose\(gx=5, gz=5, yaw=90.*one grid point"):
        sim.reset([Pose(5, 5, 0), Pose(5, 5, 90)], ["Sofa"])


def test_reset_uses_only_the_first_poses_and_needs_enough(scene: Scene) -> None:
    sim = Simulator(scene, 2)
    with pytest.raises(ValueError, match="got 1 start poses for 2 agents"):
        sim.reset([Pose(5, 5, 0)], ["Sofa"])
    # A third pose is ignored, even a bad one or a repeat.
    sim.reset([Pose(5, 5, 0), Pose(6, 6, 0), Pose(5, 5, 0)], ["Sofa"])
    assert sim.poses == (Pose(5, 5, 0), Pose(6, 6, 0))


@pytest.mark.parametrize(
    ("pose", "text"),
    [
        (Pose(5, 5, 45), "yaw 45"),
        (Pose(5, 5, 360), "yaw 360"),
        (Pose(5, 5, -90), "yaw -90"),
        (Pose(5, 5, 0, 15), "horizon 15"),
        (Pose(5, 5, 0, 90), "horizon 90"),
        (Pose(5, 5, 0, -60), "horizon -60"),
    ],
)
def test_reset_with_bad_yaw_or_horizon_raises(scene: Scene, pose: Pose, text: str) -> None:
    sim = Simulator(scene, 2)
    with pytest.raises(ValueError, match=rf"agent 1: {text} is not one of"):
        sim.reset([Pose(3, 3, 0), pose], ["Sofa"])


@pytest.mark.parametrize(
    ("targets", "text"), [(["Bed"], "'Bed'"), (["Sofa", "Toilet"], "'Toilet'"), ([], "none given")]
)
def test_reset_with_an_absent_target_raises(scene: Scene, targets: list[str], text: str) -> None:
    sim = Simulator(scene, 1)
    with pytest.raises(ValueError, match=text):
        sim.reset([Pose(5, 5, 0)], targets)


def test_a_failed_reset_keeps_the_previous_episode(scene: Scene) -> None:
    sim = make(scene, Pose(5, 5, 0))
    with pytest.raises(ValueError):
        sim.reset([Pose(0, 0, 0)], ["Sofa"])
    assert sim.poses == (Pose(5, 5, 0),)
    assert sim.targets == ("Sofa",)


def test_reset_with_a_float_grid_point_raises_value_error(scene: Scene) -> None:
    sim = Simulator(scene, 1)
    with pytest.raises(ValueError, match=r"7\.5"):
        sim.reset([Pose(7.5, 7, 0)], ["Sofa"])  # type: ignore[arg-type]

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

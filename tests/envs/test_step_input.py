"""Strict step input (:func:`sb3_mavsn.envs.actions.validate_actions`) on its own, without an env."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium import spaces

from sb3_mavsn.envs.actions import validate_actions

POSSIBLE = ["agent_0", "agent_1", "agent_2"]
SPACES = {agent: spaces.Discrete(7) for agent in POSSIBLE}


def test_actions_come_back_as_ints_in_live_agent_order_whatever_the_dict_order() -> None:
    actions = {"agent_2": np.array(6), "agent_0": np.int32(0), "agent_1": 3}
    chosen = validate_actions(actions, POSSIBLE, POSSIBLE, SPACES)
    assert chosen == [0, 3, 6] and all(type(a) is int for a in chosen)


def test_an_agent_that_left_the_episode_is_named_apart_from_unknown_agents() -> None:
    live = ["agent_0", "agent_2"]
    assert validate_actions({"agent_0": 1, "agent_2": 2}, live, POSSIBLE, SPACES) == [1, 2]
    with pytest.raises(ValueError, match=r"agent\(s\) \['agent_1'\] no longer in the episode"):
        validate_actions({"agent_0": 1, "agent_1": 1, "agent_2": 2}, live, POSSIBLE, SPACES)


@pytest.mark.parametrize("value", [7, -1, True, np.bool_(True), 2.0, "2", np.array([2]), np.array(2.0), None])
def test_a_bad_value_names_it_the_agent_and_the_range(value: object) -> None:
    with pytest.raises(ValueError, match=r"of agent_1 is outside Discrete\(7\); expected an integer in 0\.\.6"):
        validate_actions({"agent_0": 0, "agent_1": value, "agent_2": 0}, POSSIBLE, POSSIBLE, SPACES)


def test_a_long_non_mapping_is_named_on_one_line() -> None:
    named = r"^actions is a ndarray \(array\(\[ 0,  1\.\.\., 97, 98, 99\]\)\); expected a dict"
    with pytest.raises(TypeError, match=named) as error:
        validate_actions(np.arange(100), POSSIBLE, POSSIBLE, SPACES)
    assert "\n" not in str(error.value)

"""Strict checking of the action dict a parallel ``step()`` receives."""

from __future__ import annotations

import reprlib
from collections.abc import Mapping, Sequence

import numpy as np
from gymnasium import spaces

from sb3_mavsn.checks import is_integer


def validate_actions(
    actions: object,
    live_agents: Sequence[str],
    possible_agents: Sequence[str],
    action_spaces: Mapping[str, spaces.Discrete],
) -> list[int]:
    """The actions of ``live_agents`` as plain ints, in that order.

    ``actions`` must be a mapping with exactly one key per live agent; a value is an int, a
    numpy integer or a 0-d integer array (what SB3's ``predict`` returns for one observation)
    inside the agent's ``Discrete`` space.

    :raises TypeError: when ``actions`` is not a mapping.
    :raises ValueError: for an unknown, finished or missing agent, or a bad value.
    """
    if not isinstance(actions, Mapping):
        raise TypeError(
            f"actions is a {type(actions).__name__} ({reprlib.repr(actions)}); "
            f"expected a dict with one action per agent in {list(live_agents)}"
        )
    unknown = [key for key in actions if key not in possible_agents]
    if unknown:
        raise ValueError(f"action for unknown agent(s) {unknown}; expected keys {list(live_agents)}")
    finished = [key for key in actions if key not in live_agents]
    if finished:
        raise ValueError(f"action for agent(s) {finished} no longer in the episode; expected keys {list(live_agents)}")
    missing = [agent for agent in live_agents if agent not in actions]
    if missing:
        raise ValueError(f"no action for {missing}; expected one per agent in {list(live_agents)}")
    chosen = []
    for agent in live_agents:
        act = actions[agent]
        if isinstance(act, np.ndarray) and act.shape == () and np.issubdtype(act.dtype, np.integer):
            act = act.item()
        space = action_spaces[agent]
        if not is_integer(act) or not 0 <= act < space.n:
            raise ValueError(f"action {act!r} of {agent} is outside {space}; expected an integer in 0..{space.n - 1}")
        chosen.append(int(act))
    return chosen

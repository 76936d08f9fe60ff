"""The low level's obstacle model (``planner_obstacles``): validation and the scene memory of ``"centres"``."""

from __future__ import annotations

import numpy as np
import pytest

import sb3_mavsn
from sb3_mavsn.envs.config import EnvConfig


def test_unknown_planner_obstacles_value_is_named() -> None:
    with pytest.raises(ValueError, match="planner_obstacles is 'corners'; expected one of"):
        EnvConfig(planner_obstacles="corners")


@pytest.mark.parametrize("model", ["cells", "centres"])
def test_remembered_walls_are_points_the_simulator_blocks(model: str) -> None:
    env = sb3_mavsn.parallel_env("MAVSN-v0", num_agents=2, split="test", planner_obstacles=model)
    rng = np.random.default_rng(0)
    walls = 0
    for task in range(6):
        env.reset(seed=task, options={"task_index": task})
        sim = env.unwrapped._sim
        while env.agents:
            env.step({a: int(rng.integers(env.action_space(a).n)) for a in env.agents})
            for know in env.unwrapped._know:
                assert not any(sim.free[p] for p in know.walls)
                if model == "centres":  # kept blocked across sub-goals
                    assert know.walls <= know.blocked
        walls += sum(len(k.walls) for k in env.unwrapped._know)
    if model == "centres":  # it tries points the simulator refuses; "cells" rarely does
        assert walls > 0

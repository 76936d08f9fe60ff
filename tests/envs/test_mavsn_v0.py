"""The PettingZoo family module :mod:`sb3_mavsn.envs.mavsn_v0` and the ``max_cycles`` option: PettingZoo's
module-level ``max_cycles_test`` and the AEC API test run on it."""

from __future__ import annotations

import functools
import types

import pytest
from pettingzoo.test import api_test, max_cycles_test, parallel_api_test
from pettingzoo.utils.conversions import parallel_to_aec_wrapper
from pettingzoo.utils.wrappers import OrderEnforcingWrapper

from sb3_mavsn.envs import mavsn_v0
from sb3_mavsn.envs.parallel import MAVSNParallelEnv
from sb3_mavsn.scenes import load_scene
from sb3_mavsn.sim.optimal import optimal_steps

MAX_CYCLES_TEST_DECISIONS = 4  # what pettingzoo.test.max_cycles_test asks for


@pytest.mark.parametrize(
    ("env_id", "num_agents", "task_index"), [("MAVSN-v0", 1, 2900), ("MAVSN-Apartments-v0", 3, 5032)]
)
def test_pettingzoos_max_cycles_test_passes_on_the_module(env_id: str, num_agents: int, task_index: int) -> None:
    # max_cycles_test fails an episode that ends early; random sub-goals can finish an easy task
    # in 4 decisions, so the test runs on a task that needs more primitive steps than 4 macro-steps.
    kwargs = {"env_id": env_id, "num_agents": num_agents, "task_range": (task_index, task_index + 1)}
    probe = mavsn_v0.parallel_env(**kwargs)
    task = probe.tasks[0]
    shortest = optimal_steps(load_scene(probe.config.family, task.scene), task.targets, task.starts[:num_agents])
    assert shortest > MAX_CYCLES_TEST_DECISIONS * probe.config.macro_steps
    module = types.SimpleNamespace(
        parallel_env=functools.partial(mavsn_v0.parallel_env, **kwargs), env=functools.partial(mavsn_v0.env, **kwargs)
    )
    max_cycles_test(module)


def test_the_module_builds_the_parallel_env_its_raw_aec_view_and_the_wrapped_one() -> None:
    par = mavsn_v0.parallel_env(num_agents=2, max_cycles=7, family="apartments")
    assert isinstance(par, MAVSNParallelEnv) and par.config.max_cycles == 7 and par.config.family == "apartments"
    raw = mavsn_v0.raw_env(num_agents=2)
    assert isinstance(raw, parallel_to_aec_wrapper) and raw.possible_agents == ["agent_0", "agent_1"]
    wrapped = mavsn_v0.env(num_agents=2, max_cycles=6)
    assert isinstance(wrapped, OrderEnforcingWrapper) and isinstance(wrapped.env, parallel_to_aec_wrapper)
    api_test(wrapped, num_cycles=8)
    parallel_api_test(mavsn_v0.parallel_env(num_agents=2, max_cycles=6), num_cycles=8)


def test_max_cycles_truncates_after_that_many_decisions_not_primitive_steps() -> None:
    env = mavsn_v0.parallel_env(num_agents=2, max_cycles=3, task_range=(2900, 2901))
    env.reset(seed=0)
    flags = []
    for _ in range(3):
        _, _, terms, truncs, infos = env.step({agent: 0 for agent in env.agents})
        flags.append((terms["agent_0"], truncs["agent_0"], truncs["agent_1"]))
    assert flags == [(False, False, False), (False, False, False), (False, True, True)]
    assert env.agents == [] and infos["agent_0"]["episode_steps"] > 3
    env.reset(seed=0)  # the budget starts again with every episode
    assert not any(env.step({agent: 0 for agent in env.agents})[3].values())


@pytest.mark.parametrize("value", [0, -1, 1.5, True, "4"])
def test_a_bad_max_cycles_raises_naming_it(value: object) -> None:
    with pytest.raises(ValueError, match=r"max_cycles is .*; expected None or an integer in 1\.\.100000"):
        mavsn_v0.parallel_env(max_cycles=value)

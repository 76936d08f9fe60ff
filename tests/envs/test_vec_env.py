"""Parameter sharing through SuperSuit (:mod:`sb3_mavsn.vec_env`): slots, seeding, truncation
flags, attribute access, the monitor, and a tiny deterministic PPO run."""

from __future__ import annotations

import pickle
from typing import Any

import numpy as np
import pytest
import torch
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecEnv, VecMonitor

import sb3_mavsn
from sb3_mavsn.sim.simulator import Action
from sb3_mavsn.world.labels import NUM_CATEGORIES

ENV_ID = "MAVSN-v0"


def make_vec(**options: Any) -> VecEnv:
    kwargs: dict[str, Any] = {"num_agents": 2, "n_envs": 2, "seed": 0, "codec": "raw"}
    kwargs.update(options)
    return sb3_mavsn.make_vec_env(ENV_ID, **kwargs)


def test_slots_and_dict_observations() -> None:
    vec = make_vec()
    assert isinstance(vec, VecMonitor)
    assert vec.num_envs == 4
    assert isinstance(vec.observation_space, spaces.Dict)
    assert vec.observation_space["map"].shape == (NUM_CATEGORIES + 4, 16, 16)
    assert vec.action_space == spaces.Discrete(16 * 16)
    obs = vec.reset()
    assert set(obs) == {"map", "pose", "last_action", "targets"}
    assert obs["map"].shape == (4, NUM_CATEGORIES + 4, 16, 16) and obs["map"].dtype == np.uint8
    for key, space in vec.observation_space.spaces.items():
        assert all(space.contains(obs[key][i]) for i in range(4)), key


def test_seed_gives_copy_i_the_task_of_seed_plus_i() -> None:
    vec = make_vec(seed=5)
    vec.reset()
    tasks = vec.get_attr("task")
    assert len(tasks) == 4
    assert tasks[0] == tasks[1] and tasks[2] == tasks[3]  # two agents share one copy
    for copy in range(2):
        env = sb3_mavsn.parallel_env(ENV_ID, num_agents=2, codec="raw")
        env.reset(seed=5 + copy)
        assert tasks[2 * copy] == env.task
    assert vec.get_attr("task", indices=[2]) == [tasks[2]]


def test_bad_n_envs_raises() -> None:
    with pytest.raises(ValueError, match="n_envs"):
        make_vec(n_envs=0)


def _learn(seed: int) -> tuple[dict[str, torch.Tensor], dict[str, torch.Tensor]]:
    """The policy weights before and after ``learn(32)``."""
    vec = make_vec()
    model = PPO("MultiInputPolicy", vec, n_steps=8, batch_size=16, n_epochs=1, seed=seed, device="cpu")
    before = {k: v.detach().clone() for k, v in model.policy.state_dict().items()}
    model.learn(32)
    assert model.num_timesteps == 32
    return before, {k: v.detach().clone() for k, v in model.policy.state_dict().items()}


def test_ppo_learns_and_is_reproducible_under_a_seed() -> None:
    (init_a, first), (init_b, second) = _learn(3), _learn(3)
    assert first.keys() == second.keys()
    for key in first:
        assert torch.equal(init_a[key], init_b[key]), key
        assert torch.equal(first[key], second[key]), key
    # The update did change the weights.
    assert any(not torch.equal(init_a[k], first[k]) for k in first)


def _step_until_done(vec: VecEnv, action: int, limit: int = 20) -> tuple[list[dict], list[np.ndarray], int]:
    rewards = []
    for k in range(limit):
        _, reward, dones, infos = vec.step(np.full(vec.num_envs, action, dtype=np.int64))
        rewards.append(reward)
        if dones.any():
            return infos, rewards, k + 1
    raise AssertionError("no episode ended")


def test_truncation_sets_time_limit_truncated_and_keeps_the_terminal_observation() -> None:
    vec = make_vec(n_envs=1, max_steps=4, macro_steps=2)
    vec.reset()
    infos, _, _ = _step_until_done(vec, action=0)
    for info in infos:
        assert info["TimeLimit.truncated"] is True
        terminal = info["terminal_observation"]
        assert vec.observation_space.contains({k: np.asarray(v) for k, v in terminal.items()})


def test_termination_is_not_flagged_as_truncation() -> None:
    vec = make_vec(n_envs=1, action_mode="primitive")
    vec.reset()
    _, _, dones, infos = vec.step(np.full(2, int(Action.DONE)))
    assert dones.all()
    assert [info["TimeLimit.truncated"] for info in infos] == [False, False]


def test_the_info_at_an_episode_end_describes_the_episode_that_ended() -> None:
    vec = make_vec(num_agents=1, n_envs=1, action_mode="primitive")
    vec.reset()
    task = vec.get_attr("task")[0]
    vec.step(np.array([int(Action.ROTATE_RIGHT)]))
    _, _, dones, infos = vec.step(np.array([int(Action.DONE)]))
    assert dones[0]
    assert infos[0]["done"] is True
    assert infos[0]["episode_steps"] == 2
    assert infos[0]["scene"] == task.scene


def test_get_attr_reads_the_render_mode_of_every_slot() -> None:
    assert make_vec().get_attr("render_mode") == [None] * 4
    vec = make_vec(n_envs=1, render_mode="rgb_array")
    assert vec.get_attr("render_mode") == ["rgb_array", "rgb_array"]
    vec.reset()
    frames = vec.env_method("render", indices=[0])
    assert frames[0].dtype == np.uint8 and frames[0].ndim == 3


def test_vec_monitor_reports_episode_return_and_length() -> None:
    vec = make_vec(n_envs=1, max_steps=6, macro_steps=2)
    vec.reset()
    infos, rewards, steps = _step_until_done(vec, action=37)
    for slot, info in enumerate(infos):
        episode = info["episode"]
        assert episode["l"] == steps
        assert episode["r"] == pytest.approx(sum(float(r[slot]) for r in rewards), abs=1e-5)
    # The next step starts a fresh episode: no episode info until it ends.
    _, _, dones, infos = vec.step(np.zeros(2, dtype=np.int64))
    assert not dones.any() and all("episode" not in info for info in infos)


def test_a_vec_env_pickles_mid_episode_and_the_copy_steps_like_the_original() -> None:
    assert pickle.dumps(sb3_mavsn.make_vec_env(ENV_ID, num_agents=2))  # the one-liner
    vec = make_vec()
    vec.reset()
    actions = np.array([5, 77, 130, 200])
    vec.step(actions)
    copy = pickle.loads(pickle.dumps(vec))
    assert type(copy) is type(vec) and copy.get_attr("render_mode") == [None] * 4
    for _ in range(3):
        (obs, rewards, dones, infos), (obs2, rewards2, dones2, infos2) = vec.step(actions), copy.step(actions)
        assert all(np.array_equal(obs[key], obs2[key]) for key in obs)
        assert np.array_equal(rewards, rewards2) and np.array_equal(dones, dones2)
        assert [info["pose"] for info in infos] == [info["pose"] for info in infos2]


def _trajectory(workers: int) -> list:
    vec = sb3_mavsn.make_vec_env("MAVSN-v0", num_agents=2, n_envs=3, seed=4, workers=workers, codec="raw")
    rng = np.random.default_rng(0)
    try:
        out = [vec.reset()]
        for _ in range(6):
            observations, rewards, dones, infos = vec.step(rng.integers(vec.action_space.n, size=vec.num_envs))
            out.append((observations, rewards, dones, [i.get("episode_steps") for i in infos]))
        out.append(vec.get_attr("task_index"))
        out.append(vec.env_method("teacher_subgoal", "agent_1", indices=[1, 4]))
        return out
    finally:
        vec.close()


def test_worker_processes_give_the_slots_and_results_of_one_process() -> None:
    def same(a: object, b: object) -> bool:
        if isinstance(a, dict):
            return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)  # type: ignore[union-attr]
        if isinstance(a, list | tuple):
            return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b, strict=True))  # type: ignore[arg-type]
        if isinstance(a, np.ndarray):
            return np.array_equal(a, b)
        return a == b

    one, two = _trajectory(0), _trajectory(2)
    assert same(one, two)
    assert len(one[-2]) == 6 and len(one[-1]) == 2


def test_workers_out_of_range_are_a_clear_error() -> None:
    with pytest.raises(ValueError, match="workers is 3"):
        sb3_mavsn.make_vec_env("MAVSN-v0", n_envs=2, workers=3)


def test_an_error_in_a_worker_is_raised_in_the_parent_and_the_workers_stay_usable() -> None:
    vec = sb3_mavsn.make_vec_env("MAVSN-v0", num_agents=1, n_envs=2, seed=0, workers=2, codec="raw")
    try:
        vec.reset()
        with pytest.raises(ValueError, match="teacher_subgoal"):
            vec.env_method("teacher_subgoal", "agent_7")
        with pytest.raises(AttributeError):
            vec.get_attr("no_such_attribute")
        observations, *_ = vec.step(np.zeros(vec.num_envs, dtype=np.int64))
        assert observations["map"].shape[0] == 2
    finally:
        vec.close()

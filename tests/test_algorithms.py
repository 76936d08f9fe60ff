"""PPO and A2C of ``python -m sb3_mavsn.train``: rollouts on one torch thread, updates on the process's."""

from __future__ import annotations

import pytest
import torch
from stable_baselines3.common.callbacks import BaseCallback

import sb3_mavsn
from sb3_mavsn.policies import MAVSNPolicy
from sb3_mavsn.training.algorithms import MAVSNA2C, MAVSNPPO
from sb3_mavsn.training.train import ALGOS


class _ThreadsSeen(BaseCallback):
    """Torch's thread count at every env step of the rollouts."""

    def __init__(self) -> None:
        super().__init__()
        self.seen: set[int] = set()

    def _on_step(self) -> bool:
        self.seen.add(torch.get_num_threads())
        return True


@pytest.mark.parametrize("algo", [MAVSNPPO, MAVSNA2C])
def test_rollouts_run_on_one_thread_and_the_updates_on_the_process_threads(algo: type) -> None:
    vec = sb3_mavsn.make_vec_env("MAVSN-v0", num_agents=1, n_envs=1, seed=0, codec="raw", max_steps=12)
    extra = {"batch_size": 8, "n_epochs": 1} if algo is MAVSNPPO else {}
    model = algo(MAVSNPolicy, vec, n_steps=8, seed=0, **extra)
    update_threads: list[int] = []
    train = model.train

    def recording_train() -> None:
        update_threads.append(torch.get_num_threads())
        train()

    model.train = recording_train
    threads = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        callback = _ThreadsSeen()
        model.learn(16, callback=callback)
        assert callback.seen == {1} and update_threads == [2, 2]
        assert torch.get_num_threads() == 2  # restored after every rollout
    finally:
        torch.set_num_threads(threads)
        vec.close()
    assert ALGOS == {"ppo": MAVSNPPO, "a2c": MAVSNA2C}

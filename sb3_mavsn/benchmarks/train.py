"""Training throughput: agent decisions per second of PPO end to end (rollouts and updates)."""

from __future__ import annotations

import time

from stable_baselines3.common.policies import ActorCriticPolicy

import sb3_mavsn
from sb3_mavsn.policies.policy import MAVSNPolicy


def ppo_decisions_per_second(
    policy: type[ActorCriticPolicy] = MAVSNPolicy,
    num_agents: int = 3,
    n_envs: int = 2,
    rollouts: int = 4,
    seed: int = 0,
    workers: int = 2,
) -> float:
    """Decisions/s of ``MAVSNPPO(policy)`` on ``MAVSN-v0`` with the zoo config's rollout shape, the env
    copies in ``workers`` processes (as ``python -m sb3_mavsn.train`` runs both; 0: in this process)."""
    from sb3_mavsn.training.algorithms import MAVSNPPO

    vec = sb3_mavsn.make_vec_env("MAVSN-v0", num_agents=num_agents, n_envs=n_envs, seed=seed, workers=workers)
    model = MAVSNPPO(policy, vec, n_steps=64, batch_size=128, n_epochs=4, learning_rate=1e-4, seed=seed)
    per_rollout = 64 * vec.num_envs
    model.learn(per_rollout)  # warm-up: JIT compilation and scene generation
    start = time.perf_counter()
    model.learn(rollouts * per_rollout, reset_num_timesteps=False)
    rate = rollouts * per_rollout / (time.perf_counter() - start)
    vec.close()
    return rate

"""Environment throughput: high-level agent decisions per second (sub-goal mode, N = 3).

A decision is one agent's sub-goal; each ``step()`` runs the BFS low level for up to d = 10
primitive steps with rendering, segmentation, mapping, key-object maps, communication and
the observations of every agent. Random sub-goals drive the env over several test tasks
(their resets are timed); a first reset and step (scene generation, loading every JIT kernel)
are not. Maps travel raw (the default codec), except for the ``_autoencoder`` figure and the
``_paper`` one: the paper's own setting, learned segmentation and the autoencoder channel.
"""

from __future__ import annotations

import time

import numpy as np

import sb3_mavsn


def decisions_per_second(
    segmentation: str = "oracle",
    env_id: str = "MAVSN-v0",
    num_agents: int = 3,
    decisions: int = 300,
    seed: int = 0,
    codec: str = "raw",
) -> float:
    """Agent decisions per second of ``env_id`` with random sub-goals."""
    env = sb3_mavsn.parallel_env(env_id, num_agents=num_agents, split="test", segmentation=segmentation, codec=codec)
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)  # untimed warm-up: scene generation and the first use of every kernel
    env.step({a: 0 for a in env.agents})
    steps, elapsed, episode = 0, 0.0, 0
    while steps * num_agents < decisions:
        start = time.perf_counter()
        env.reset(seed=seed + episode)
        while env.agents and steps * num_agents < decisions:
            env.step({a: int(rng.integers(env.action_space(a).n)) for a in env.agents})
            steps += 1
        elapsed += time.perf_counter() - start
        episode += 1
    return steps * num_agents / elapsed


def env_benchmark() -> dict[str, float]:
    """The ``bench env`` figures."""
    return {
        "agent_decisions_per_s_oracle": round(decisions_per_second("oracle"), 1),
        "agent_decisions_per_s_learned": round(decisions_per_second("learned"), 1),
        "agent_decisions_per_s_autoencoder": round(decisions_per_second("oracle", codec="autoencoder"), 1),
        "agent_decisions_per_s_paper": round(decisions_per_second("learned", codec="autoencoder"), 1),
    }

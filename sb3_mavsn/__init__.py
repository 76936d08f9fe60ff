"""sb3-mavsn: multi-agent embodied visual semantic navigation for Stable-Baselines3.

Importing the package registers the gymnasium ids (``MAVSN-v0``, ``MAVSN-Apartments-v0``);
:func:`parallel_env` and :func:`make_vec_env` build the multi-agent versions.
"""

from __future__ import annotations

from typing import Any

from sb3_mavsn.envs.registration import make_parallel_env, register_envs

__version__ = "0.1.0"
__all__ = ["make_vec_env", "parallel_env"]

register_envs()


def parallel_env(env_id: str, num_agents: int = 1, **options: Any) -> Any:
    """The PettingZoo ``ParallelEnv`` of a registered id with ``num_agents`` agents.

    :param options: any :class:`~sb3_mavsn.envs.config.EnvConfig` option or ``render_mode``,
        overriding the id's defaults.
    :raises ValueError: for an unknown id or option, or a bad value.
    """
    return make_parallel_env(env_id, num_agents, **options)


def make_vec_env(
    env_id: str, num_agents: int = 1, n_envs: int = 1, seed: int | None = None, workers: int = 0, **options: Any
) -> Any:
    """An SB3 ``VecEnv`` with one slot per agent per copy (parameter sharing through SuperSuit).

    See :func:`sb3_mavsn.vec_env.make_vec_env`.
    """
    from sb3_mavsn.vec_env import make_vec_env as _make

    return _make(env_id, num_agents=num_agents, n_envs=n_envs, seed=seed, workers=workers, **options)

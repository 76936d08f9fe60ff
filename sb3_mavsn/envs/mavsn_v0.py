"""MAVSN as a PettingZoo family module, in the shape of ``pettingzoo.mpe.simple_spread_v3``.

``parallel_env()`` is the native :class:`~sb3_mavsn.envs.parallel.MAVSNParallelEnv`;
``raw_env()`` its AEC view (``parallel_to_aec``) and ``env()`` that view with PettingZoo's
order-enforcing wrapper, so module-level checkers such as
``pettingzoo.test.max_cycles_test(mavsn_v0)`` run::

    from sb3_mavsn.envs import mavsn_v0

    env = mavsn_v0.parallel_env(num_agents=3, max_cycles=25)

Every function takes the keywords of :func:`sb3_mavsn.parallel_env`; ``max_cycles`` is the
decision budget of an episode (``None``: only ``max_steps`` primitive steps bound it).
"""

from __future__ import annotations

from typing import Any

from pettingzoo import AECEnv
from pettingzoo.utils.conversions import parallel_to_aec_wrapper
from pettingzoo.utils.wrappers import OrderEnforcingWrapper

from sb3_mavsn.envs.parallel import MAVSNParallelEnv
from sb3_mavsn.envs.registration import make_parallel_env

__all__ = ["env", "parallel_env", "raw_env"]


def parallel_env(
    env_id: str = "MAVSN-v0", num_agents: int = 1, max_cycles: int | None = None, **options: Any
) -> MAVSNParallelEnv:
    """The ``ParallelEnv`` of a registered id (rooms by default) with ``num_agents`` agents.

    :raises ValueError: for an unknown id or option, or a bad value.
    """
    return make_parallel_env(env_id, num_agents=num_agents, max_cycles=max_cycles, **options)


def raw_env(**kwargs: Any) -> AECEnv:
    """The AEC view of :func:`parallel_env` (same keywords), without wrappers."""
    return parallel_to_aec_wrapper(parallel_env(**kwargs))


def env(**kwargs: Any) -> AECEnv:
    """The AEC view of :func:`parallel_env` (same keywords) behind PettingZoo's ``OrderEnforcingWrapper``."""
    return OrderEnforcingWrapper(raw_env(**kwargs))

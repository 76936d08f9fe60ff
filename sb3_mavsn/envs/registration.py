"""The suite: one JSON spec per registered id in the suite folder (``envs/``), registered
with gymnasium under string entry points when ``sb3_mavsn`` is imported.

A spec holds the id, a one-line description and the default options of the id; every
keyword given to ``gymnasium.make`` or :func:`parallel_env` overrides them.
"""

from __future__ import annotations

import importlib.resources
import json
from functools import lru_cache
from typing import Any

import gymnasium

SINGLE_AGENT_ENTRY_POINT = "sb3_mavsn.envs.single:MAVSNEnv"


@lru_cache(maxsize=1)
def suite_specs() -> dict[str, dict[str, Any]]:
    """Every spec of the suite folder, by id."""
    specs = {}
    for resource in sorted(importlib.resources.files("sb3_mavsn.suite").iterdir(), key=lambda r: r.name):
        if resource.name.startswith("mavsn") and resource.name.endswith(".json"):
            spec = json.loads(resource.read_text())
            specs[spec["id"]] = spec
    return specs


def spec_options(env_id: str) -> dict[str, Any]:
    """The default options of a registered id.

    :raises ValueError: for an id that is not in the suite.
    """
    specs = suite_specs()
    if env_id not in specs:
        raise ValueError(f"unknown environment id {env_id!r}; expected one of {sorted(specs)}")
    return dict(specs[env_id]["options"])


def make_parallel_env(env_id: str, num_agents: int = 1, **options: Any) -> Any:
    """The PettingZoo ``ParallelEnv`` of a registered id with ``num_agents`` agents (what
    :func:`sb3_mavsn.parallel_env` returns).

    :param options: any :class:`~sb3_mavsn.envs.config.EnvConfig` option or ``render_mode``,
        overriding the id's defaults.
    :raises ValueError: for an unknown id or option, or a bad value.
    """
    from sb3_mavsn.envs.parallel import MAVSNParallelEnv  # not at import: ``import sb3_mavsn`` stays light

    return MAVSNParallelEnv(**{**spec_options(env_id), **options, "num_agents": num_agents})


def register_envs() -> None:
    """Register every suite id with gymnasium (idempotent)."""
    for env_id, spec in suite_specs().items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point=SINGLE_AGENT_ENTRY_POINT, kwargs=dict(spec["options"]))

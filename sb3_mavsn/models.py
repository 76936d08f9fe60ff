"""Which model file to load and how: the shipped policy by name, our ``.pt`` policy files and SB3
``.zip`` files without unpickling (:mod:`sb3_mavsn.safe_load`), or SB3's own loader when the user
trusts the file (docs/security.md)."""

from __future__ import annotations

import os
from pathlib import Path

from sb3_mavsn.envs.registration import make_parallel_env

PRETRAINED = "pretrained"
"""The ``--model`` name of the shipped policy."""
PRETRAINED_MODEL = Path(__file__).resolve().parent / "policies" / "weights" / "pretrained_ppo.pt"
"""The shipped trained policy, a :mod:`sb3_mavsn.safe_load` policy file (``python -m sb3_mavsn.training.shipping``)."""


def load_model(
    path: str | os.PathLike[str], trust: bool = False, env_id: str = "MAVSN-v0", **options: object
) -> object:
    """Load a policy on the CPU: ours (``.pt``) or a PPO/A2C ``.zip`` saved by ``sb3_mavsn.train``.

    ``"pretrained"`` names the policy shipped in the package (:data:`PRETRAINED_MODEL`). Nothing
    in the file is unpickled (:mod:`sb3_mavsn.safe_load`; a ``.zip`` is read for the spaces of
    ``env_id`` with ``options``) unless ``trust``: then a ``.zip`` goes to SB3's own loader,
    which unpickles, and so can run code from, the file.

    :raises ValueError: for a missing file, one that cannot be read, or one that needs unpickling without ``trust``.
    """
    import zipfile

    from stable_baselines3 import A2C, PPO

    from sb3_mavsn.safe_load import load_policy_file, load_sb3_zip

    path = os.fspath(path)
    if path == PRETRAINED:
        if not PRETRAINED_MODEL.is_file():
            raise ValueError(
                f"the shipped pretrained policy {str(PRETRAINED_MODEL)!r} is missing; "
                "ship one with python -m sb3_mavsn.training.shipping"
            )
        path = str(PRETRAINED_MODEL)
    if not os.path.isfile(path):
        raise ValueError(f"model file {path!r} does not exist")
    if path.endswith(".pt"):
        return load_policy_file(path)
    if not zipfile.is_zipfile(path):
        raise ValueError(f"model file {path!r} is not an SB3 .zip (corrupted or another format)")
    if not trust:
        given = f" with options {options}" if options else ""
        return load_sb3_zip(path, *env_spaces(env_id, **options), f"{env_id}{given}")
    errors = []
    for algo in (PPO, A2C):
        try:
            return algo.load(path, device="cpu")
        except Exception as exc:
            errors.append(f"{algo.__name__}: {type(exc).__name__}")
    raise ValueError(f"model file {path!r} could not be loaded ({', '.join(errors)})")


def env_spaces(env_id: str, **options: object) -> tuple[object, object]:
    """The observation and action spaces of one agent of ``env_id`` with ``options``."""
    env = make_parallel_env(env_id, split="test", **options)
    agent = env.possible_agents[0]
    found = env.observation_space(agent), env.action_space(agent)
    env.close()
    return found

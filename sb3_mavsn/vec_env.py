"""Parameter sharing through SuperSuit: a PettingZoo env as one SB3 ``VecEnv`` (one slot per agent).

SuperSuit's SB3 path (``pettingzoo_env_to_vec_env_v1`` then ``concat_vec_envs_v1``) has
gaps (docs/architecture.md, "Ecosystem facts"), all mended here in one place:

- ``seed()`` is missing (``PPO(seed=...)`` crashes): :class:`SeededSB3VecEnv` stores the
  seed and passes it to the next ``reset()``;
- it never sets ``TimeLimit.truncated``, so SB3 would treat a truncated episode as
  terminated and skip the value bootstrap: set from the truncation flags;
- ``get_attr``/``set_attr``/``env_method`` are missing (EvalCallback needs them): answered
  from the underlying PettingZoo envs;
- at an episode end the Markov wrapper merges the auto-reset's infos over the final step's,
  so ``info`` would describe the next episode: :class:`FinalInfoMarkovVectorEnv` keeps the
  final infos (as SB3's own VecEnvs do);
- SB3 adds no Monitor to a VecEnv: the result is wrapped in ``VecMonitor``;
- SB3's ``VecEnvWrapper`` caches its class's members (a ``mappingproxy`` among them), so
  ``pickle.dumps`` of a ``VecMonitor`` fails: :class:`PicklableVecMonitor` rebuilds that cache on load.
"""

from __future__ import annotations

import functools
import inspect
from typing import Any

import numpy as np
import supersuit
from stable_baselines3.common.vec_env import VecEnv, VecMonitor
from supersuit.vector.markov_vector_wrapper import MarkovVectorEnv
from supersuit.vector.sb3_vector_wrapper import SB3VecEnvWrapper

from sb3_mavsn.checks import is_int
from sb3_mavsn.envs.registration import make_parallel_env


class PicklableVecMonitor(VecMonitor):
    """SB3's ``VecMonitor`` that pickles without its cached ``class_attributes`` and rebuilds them on load."""

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        del state["class_attributes"]
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self.class_attributes = dict(inspect.getmembers(type(self)))


class FinalInfoMarkovVectorEnv(MarkovVectorEnv):
    """SuperSuit's PettingZoo-to-vector wrapper whose end-of-episode infos describe that episode."""

    def __init__(self, par_env: Any) -> None:
        super().__init__(par_env)
        self._stepping = False

    def step(self, actions: Any) -> Any:
        self._stepping = True
        try:
            return super().step(actions)
        finally:
            self._stepping = False

    def reset(self, seed: int | None = None, options: dict | None = None) -> Any:
        observations, infos = super().reset(seed=seed, options=options)
        if self._stepping:  # the auto-reset inside step(): keep the final infos of the episode
            return observations, [{} for _ in infos]
        return observations, infos


class SeededSB3VecEnv(SB3VecEnvWrapper):
    """SuperSuit's SB3 wrapper with ``seed``, the truncation flag and attribute access."""

    def __init__(self, venv: Any) -> None:
        super().__init__(venv)
        self._seed: int | None = None
        self._truncations = np.zeros(self.num_envs, dtype=bool)
        # Slot i belongs to PettingZoo env i // agents_per_env.
        self._par_envs = [markov.par_env for markov in venv.vec_envs]
        self._agents_per_env = self.num_envs // len(self._par_envs)

    def seed(self, seed: int | None = None) -> list[int | None]:
        """Remember ``seed`` for the next ``reset()`` (SB3 calls this from ``set_random_seed``)."""
        self._seed = seed
        return [None if seed is None else seed + i for i in range(self.num_envs)]

    def reset(self, seed: int | None = None, options: dict | None = None) -> Any:
        seed = self._seed if seed is None else seed
        self._seed = None
        observations, self.reset_infos = self.venv.reset(seed=seed, options=options)
        return observations

    def step_wait(self) -> tuple[Any, np.ndarray, np.ndarray, list[dict]]:
        observations, rewards, terminations, truncations, infos = self.venv.step_wait()
        dones = np.logical_or(terminations, truncations)
        for i, info in enumerate(infos):
            if dones[i]:
                info["TimeLimit.truncated"] = bool(truncations[i] and not terminations[i])
        return observations, rewards, dones, list(infos)

    def _slot_envs(self, indices: Any) -> list[Any]:
        slots = range(self.num_envs) if indices is None else ([indices] if isinstance(indices, int) else indices)
        return [self._par_envs[i // self._agents_per_env] for i in slots]

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        return [getattr(env, attr_name) for env in self._slot_envs(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        for env in self._slot_envs(indices):
            setattr(env, attr_name, value)

    def env_method(self, method_name: str, *args: Any, indices: Any = None, **kwargs: Any) -> list[Any]:
        return [getattr(env, method_name)(*args, **kwargs) for env in self._slot_envs(indices)]


def in_process_vec_env(env_id: str, num_agents: int, n_envs: int, options: dict[str, Any]) -> SeededSB3VecEnv:
    """``n_envs`` copies in this process, unmonitored (what a :class:`~sb3_mavsn.vec_workers.WorkerVecEnv`
    worker runs for its block)."""
    par_env = make_parallel_env(env_id, num_agents=num_agents, **options)
    markov = FinalInfoMarkovVectorEnv(par_env)
    return SeededSB3VecEnv(supersuit.concat_vec_envs_v1(markov, n_envs, num_cpus=0, base_class="gymnasium"))


def make_vec_env(
    env_id: str, num_agents: int = 1, n_envs: int = 1, seed: int | None = None, workers: int = 0, **options: Any
) -> VecEnv:
    """``n_envs`` copies of ``env_id`` with ``num_agents`` agents each as one monitored SB3 ``VecEnv``.

    The VecEnv has ``num_agents * n_envs`` slots that share one policy. With ``workers = 0`` the
    copies run in this process; with ``workers = k`` they run in ``k`` worker processes
    (:class:`~sb3_mavsn.vec_workers.WorkerVecEnv`), with the same slots, seeds and results.

    :param seed: seeds the first reset (copy ``i`` gets ``seed + i``); ``PPO(seed=...)`` works too.
    :param workers: worker processes, 0 .. ``n_envs``.
    :raises ValueError: for an unknown id or option, a bad value, ``n_envs < 1`` or a bad ``workers``.
    """
    if not is_int(n_envs) or n_envs < 1:
        raise ValueError(f"n_envs is {n_envs!r}; expected a positive integer")
    if not is_int(workers) or not 0 <= workers <= n_envs:
        raise ValueError(f"workers is {workers!r}; expected 0 (this process) .. n_envs ({n_envs})")
    if workers:
        make_parallel_env(env_id, num_agents=num_agents, **options).close()  # bad options fail here, in one line
        from sb3_mavsn.vec_workers import WorkerVecEnv

        build = functools.partial(in_process_vec_env, env_id, num_agents, options=options)
        vec: VecEnv = WorkerVecEnv(build, n_envs, workers)
    else:
        vec = in_process_vec_env(env_id, num_agents, n_envs, options)
    if seed is not None:
        vec.seed(seed)
    return PicklableVecMonitor(vec)

"""Environment copies on every core: a vector env whose copies of a ``MAVSNParallelEnv`` run in
worker processes.

Each worker runs the in-process stack of :func:`sb3_mavsn.vec_env.make_vec_env` for a contiguous
block of copies and the parent concatenates the blocks slot by slot, so the slots, their order,
the seeds (copy ``i`` gets ``seed + i``) and every observation, reward and info equal those of the
in-process vector env: worker processes change speed, not results. Workers are spawned (not
forked, so no torch or numba state is shared) and run one torch thread each, so that the
processes do not fight over cores.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
from collections.abc import Sequence
from multiprocessing.connection import Connection
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices


def _serve(remote: Connection, env_id: str, num_agents: int, n_envs: int, options: dict[str, Any]) -> None:
    """A worker: build a block of copies in this process and answer the parent's commands."""
    os.environ["OMP_NUM_THREADS"] = "1"
    import torch

    from sb3_mavsn.vec_env import in_process_vec_env

    torch.set_num_threads(1)
    try:
        vec = in_process_vec_env(env_id, num_agents, n_envs, options)
    except Exception as exc:  # reported to the parent, which raises it
        remote.send(_Failure(exc))
        return
    remote.send((vec.observation_space, vec.action_space, vec.num_envs))
    handlers = {
        "reset": lambda seed: (vec.seed(seed), (vec.reset(), vec.reset_infos))[1],
        "step": vec.step,
        "get_attr": lambda args: vec.get_attr(*args),
        "set_attr": lambda args: vec.set_attr(*args),
        "env_method": lambda args: vec.env_method(args[0], *args[1], indices=args[3], **args[2]),
    }
    while True:
        command, payload = remote.recv()
        if command == "close":
            vec.close()
            remote.send(None)
            return
        try:
            remote.send(handlers[command](payload))
        except Exception as exc:  # the worker stays up; the parent raises the error
            remote.send(_Failure(exc))


class _Failure:
    """An exception raised in a worker, carried to the parent."""

    def __init__(self, exc: Exception) -> None:
        self.exc = exc


def _answers(remotes: Sequence[Connection]) -> list[Any]:
    """Every worker's answer (all of them, so that the pipes stay in step), raising in the parent
    the first error a worker raised."""
    answers = [remote.recv() for remote in remotes]
    for answer in answers:
        if isinstance(answer, _Failure):
            raise answer.exc
    return answers


class WorkerVecEnv(VecEnv):
    """``n_envs`` copies of ``env_id`` with ``num_agents`` agents each, in ``workers`` processes.

    :param options: env options of every copy.
    :raises ValueError: for fewer copies than workers.
    """

    def __init__(self, env_id: str, num_agents: int, n_envs: int, workers: int, options: dict[str, Any]) -> None:
        if not 1 <= workers <= n_envs:
            raise ValueError(f"workers is {workers!r}; expected 1..n_envs ({n_envs})")
        self._blocks = [len(b) for b in np.array_split(np.arange(n_envs), workers)]
        self._first_copy = np.cumsum([0, *self._blocks[:-1]]).tolist()
        context = multiprocessing.get_context("spawn")
        self._remotes: list[Connection] = []
        self._processes = []
        for size in self._blocks:
            parent, child = context.Pipe()
            process = context.Process(target=_serve, args=(child, env_id, num_agents, size, options), daemon=True)
            process.start()
            child.close()
            self._remotes.append(parent)
            self._processes.append(process)
        try:
            answers = _answers(self._remotes)
        except Exception:
            for process in self._processes:
                process.terminate()
            raise
        observation_space, action_space, _ = answers[0]
        self._slots = [slots for _, _, slots in answers]
        self._seed: int | None = None
        self._actions: np.ndarray | None = None
        self._closed = False
        super().__init__(sum(self._slots), observation_space, action_space)

    # ------------------------------------------------------------------ slots
    def _split(self, values: np.ndarray) -> list[np.ndarray]:
        bounds = np.cumsum(self._slots)[:-1]
        return np.split(np.asarray(values), bounds)

    def _local(self, indices: VecEnvIndices) -> list[tuple[int, list[int]]]:
        """``(worker, its slot indices)`` for every worker holding one of ``indices``."""
        slots = range(self.num_envs) if indices is None else ([indices] if isinstance(indices, int) else indices)
        starts = np.cumsum([0, *self._slots])
        out: dict[int, list[int]] = {}
        for slot in slots:
            worker = int(np.searchsorted(starts, slot, side="right") - 1)
            out.setdefault(worker, []).append(int(slot - starts[worker]))
        return sorted(out.items())

    @staticmethod
    def _concat(observations: Sequence[Any]) -> Any:
        if isinstance(observations[0], dict):
            return {key: np.concatenate([o[key] for o in observations]) for key in observations[0]}
        return np.concatenate(observations)

    # -------------------------------------------------------------- VecEnv API
    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Remember ``seed`` for the next ``reset()`` (copy ``i`` is seeded ``seed + i``)."""
        self._seed = seed
        return [None if seed is None else seed + i for i in range(self.num_envs)]

    def reset(self) -> Any:
        seed, self._seed = self._seed, None
        for remote, first in zip(self._remotes, self._first_copy, strict=True):
            remote.send(("reset", None if seed is None else seed + first))
        answers = _answers(self._remotes)
        self.reset_infos = [info for _, infos in answers for info in infos]
        return self._concat([obs for obs, _ in answers])

    def step_async(self, actions: np.ndarray) -> None:
        for remote, part in zip(self._remotes, self._split(actions), strict=True):
            remote.send(("step", part))

    def step_wait(self) -> Any:
        answers = _answers(self._remotes)
        observations = self._concat([a[0] for a in answers])
        rewards = np.concatenate([a[1] for a in answers])
        dones = np.concatenate([a[2] for a in answers])
        infos = [info for a in answers for info in a[3]]
        return observations, rewards, dones, infos

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        out = []
        for worker, local in self._local(indices):
            self._remotes[worker].send(("get_attr", (attr_name, local)))
            out += _answers([self._remotes[worker]])[0]
        return out

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        for worker, local in self._local(indices):
            self._remotes[worker].send(("set_attr", (attr_name, value, local)))
            _answers([self._remotes[worker]])

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any
    ) -> list[Any]:
        out = []
        for worker, local in self._local(indices):
            self._remotes[worker].send(("env_method", (method_name, method_args, method_kwargs, local)))
            out += _answers([self._remotes[worker]])[0]
        return out

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        """No copy is wrapped in a gymnasium wrapper (they are PettingZoo envs)."""
        return [False for _, local in self._local(indices) for _ in local]

    def close(self) -> None:
        if self._closed:
            return
        for remote in self._remotes:
            remote.send(("close", None))
        for remote, process in zip(self._remotes, self._processes, strict=True):
            remote.recv()
            process.join(timeout=30)
        self._closed = True

    def __del__(self) -> None:
        if getattr(self, "_remotes", None) is not None and not getattr(self, "_closed", True):
            with contextlib.suppress(OSError, EOFError):  # the workers are gone already (shutdown)
                self.close()

    def __getstate__(self) -> dict[str, Any]:
        raise TypeError("a WorkerVecEnv holds worker processes and cannot be pickled; pickle a make_vec_env(workers=0)")

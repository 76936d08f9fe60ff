"""Environment copies on every core: a vector env whose copies of a ``MAVSNParallelEnv`` run in
worker processes.

Each worker builds, with the picklable ``build(n)`` it is given (the in-process stack of
:func:`sb3_mavsn.vec_env.make_vec_env`), a contiguous block of copies, and the parent
concatenates the blocks slot by slot. So the slots, their order, the seeds (copy ``i`` gets
``seed + i``) and every observation, reward and info equal those of the in-process vector env:
worker processes change speed, not results. Workers are spawned (not forked, so no torch or
numba state is shared) and run one torch thread each (:func:`~sb3_mavsn.processes.one_torch_thread`), so that the
processes do not fight over cores. An error in a worker is raised in the parent; a worker that
dies is named in the parent's error.
"""

from __future__ import annotations

import contextlib
import multiprocessing
from collections.abc import Callable, Sequence
from multiprocessing.connection import Connection
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices

from sb3_mavsn.processes import one_torch_thread


class _Failure:
    """An exception raised in a worker, carried to the parent (as text when it does not pickle)."""

    def __init__(self, exc: Exception) -> None:
        self.exc: Exception = exc

    @classmethod
    def picklable(cls, exc: Exception) -> _Failure:
        import pickle

        try:
            pickle.dumps(exc)
        except Exception:
            return cls(RuntimeError(f"{type(exc).__name__}: {exc}"))
        return cls(exc)


def _serve(remote: Connection, build: Callable[[int], VecEnv], n_envs: int) -> None:
    """A worker: build a block of ``n_envs`` copies in this process and answer the parent's commands."""
    one_torch_thread()
    try:
        vec = build(n_envs)
    except Exception as exc:  # reported to the parent, which raises it
        remote.send(_Failure.picklable(exc))
        return
    remote.send((vec.observation_space, vec.action_space, vec.num_envs))
    handlers: dict[str, Callable[[Any], Any]] = {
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
            remote.send(_Failure.picklable(exc))


class WorkerVecEnv(VecEnv):
    """``n_envs`` copies in ``workers`` processes; worker ``w`` runs ``build(n_w)`` for its block.

    :param build: picklable; ``build(n)`` returns an SB3 ``VecEnv`` of ``n`` copies with ``seed``
        and ``reset_infos`` (copy ``i`` of a block seeded ``seed + i``).
    :raises ValueError: for fewer copies than workers; the error of a worker that fails to start.
    """

    def __init__(self, build: Callable[[int], VecEnv], n_envs: int, workers: int) -> None:
        if not 1 <= workers <= n_envs:
            raise ValueError(f"workers is {workers!r}; expected 1..n_envs ({n_envs})")
        blocks = [len(b) for b in np.array_split(np.arange(n_envs), workers)]
        self._first_copy = np.cumsum([0, *blocks[:-1]]).tolist()
        context = multiprocessing.get_context("spawn")
        self._remotes: list[Connection] = []
        self._processes: list[Any] = []
        self._closed = False
        for size in blocks:
            parent, child = context.Pipe()
            process = context.Process(target=_serve, args=(child, build, size), daemon=True)
            process.start()
            child.close()
            self._remotes.append(parent)
            self._processes.append(process)
        try:
            answers = self._answers(range(workers))
        except Exception:
            for process in self._processes:  # the others wait for commands that will not come
                process.terminate()
            self._stop()
            raise
        observation_space, action_space, _ = answers[0]
        self._slots = [slots for _, _, slots in answers]
        self._starts = np.cumsum([0, *self._slots])
        self._seed: int | None = None
        super().__init__(sum(self._slots), observation_space, action_space)

    # ------------------------------------------------------------- messaging
    def _answers(self, workers: Sequence[int]) -> list[Any]:
        """The answers of ``workers`` (all read, so that the pipes stay in step); raises the first
        error a worker raised, or names a worker that died."""
        answers = []
        for w in workers:
            try:
                answers.append(self._remotes[w].recv())
            except (EOFError, ConnectionError) as exc:
                code = self._processes[w].exitcode
                raise RuntimeError(f"env worker {w} (pid {self._processes[w].pid}) died, exit code {code}") from exc
        for answer in answers:
            if isinstance(answer, _Failure):
                raise answer.exc
        return answers

    def _ask(self, worker: int, command: str, payload: Any) -> Any:
        self._remotes[worker].send((command, payload))
        return self._answers([worker])[0]

    def _locate(self, indices: VecEnvIndices) -> list[tuple[int, int]]:
        """``(worker, slot within it)`` of every slot of ``indices``, in the order asked."""
        slots = range(self.num_envs) if indices is None else ([indices] if isinstance(indices, int) else indices)
        out = []
        for slot in slots:
            worker = int(np.searchsorted(self._starts, slot, side="right") - 1)
            out.append((worker, int(slot - self._starts[worker])))
        return out

    def _per_slot(self, command: str, make_payload: Callable[[list[int]], Any], indices: VecEnvIndices) -> list[Any]:
        """One ``command`` per worker for its slots of ``indices``; the answers back in the order asked."""
        located = self._locate(indices)
        answers: dict[tuple[int, int], Any] = {}
        for worker in sorted({w for w, _ in located}):
            local = [s for w, s in located if w == worker]
            for slot, answer in zip(local, self._ask(worker, command, make_payload(local)), strict=True):
                answers[(worker, slot)] = answer
        return [answers[key] for key in located]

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
        answers = self._answers(range(len(self._remotes)))
        self.reset_infos = [info for _, infos in answers for info in infos]
        return self._concat([obs for obs, _ in answers])

    def step_async(self, actions: np.ndarray) -> None:
        parts = np.split(np.asarray(actions), self._starts[1:-1])
        for remote, part in zip(self._remotes, parts, strict=True):
            remote.send(("step", part))

    def step_wait(self) -> Any:
        answers = self._answers(range(len(self._remotes)))
        observations = self._concat([a[0] for a in answers])
        rewards = np.concatenate([a[1] for a in answers])
        dones = np.concatenate([a[2] for a in answers])
        infos = [info for a in answers for info in a[3]]
        return observations, rewards, dones, infos

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return self._per_slot("get_attr", lambda local: (attr_name, local), indices)

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        located = self._locate(indices)
        for worker in sorted({w for w, _ in located}):
            self._ask(worker, "set_attr", (attr_name, value, [s for w, s in located if w == worker]))

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any
    ) -> list[Any]:
        return self._per_slot("env_method", lambda local: (method_name, method_args, method_kwargs, local), indices)

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        """No copy is wrapped in a gymnasium wrapper (they are PettingZoo envs)."""
        return [False for _ in self._locate(indices)]

    def close(self) -> None:
        """Stop every worker (a dead one is skipped) and close the pipes."""
        if self._closed:
            return
        for remote in self._remotes:
            with contextlib.suppress(OSError):
                remote.send(("close", None))
        for remote in self._remotes:
            with contextlib.suppress(OSError, EOFError):
                remote.recv()
        self._stop()

    def _stop(self) -> None:
        for remote, process in zip(self._remotes, self._processes, strict=True):
            process.join(timeout=30)
            if process.is_alive():
                process.terminate()
            remote.close()
        self._closed = True

    def __del__(self) -> None:
        if not getattr(self, "_closed", True):
            with contextlib.suppress(Exception):  # interpreter shutdown: the workers may be gone
                self.close()

    def __getstate__(self) -> dict[str, Any]:
        raise TypeError("a WorkerVecEnv holds worker processes and cannot be pickled; pickle a make_vec_env(workers=0)")

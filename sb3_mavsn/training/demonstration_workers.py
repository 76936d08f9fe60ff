"""DAgger's student rounds on worker processes: the episodes one process plays, in its order.

Every shipped policy is trained by imitation alone (:mod:`sb3_mavsn.training.imitation`), and
three of its four rounds are episodes played by the student being trained, each one a pure
function of its seed and task: the student samples from a generator seeded with the episode's
seed and the episode's task is the round generator's next draw (the student rounds draw nothing
else from it). So the episodes can be played anywhere and put back in order: workers (spawned,
one torch thread each, :func:`~sb3_mavsn.processes.one_torch_thread`) get the student as one of
our policy files (:func:`~sb3_mavsn.safe_load.policy_file_bytes`, no pickle of the model) and
jobs of :data:`EPISODES_PER_JOB` episodes; the main process takes the results in episode order
and, once it has enough decisions, sets an event at which the jobs still running give up. A
trained policy's forward pass runs on one torch thread in every process
(:class:`~sb3_mavsn.controllers.PolicyController`), so a worker draws the actions the main
process would.
"""

from __future__ import annotations

import functools
import io
import multiprocessing
from collections import deque
from collections.abc import Iterator
from concurrent.futures import Future, ProcessPoolExecutor
from typing import Any

import numpy as np
import torch

import sb3_mavsn
from sb3_mavsn.controllers import PolicyController, step_actions
from sb3_mavsn.processes import one_torch_thread
from sb3_mavsn.safe_load import policy_file_bytes, policy_from_payload
from sb3_mavsn.training.imitation import Trajectories, play_episode

EPISODES_PER_JOB = 4
"""Episodes a worker plays per job: small, so that the pool stops soon after the last needed one."""
JOBS_PER_WORKER = 8
"""Jobs kept in flight per worker: while the main process waits for a long episode (one that runs
to the step limit takes a thousand decisions or more), the other workers go on with later jobs."""


def student_episodes(
    env_id: str,
    num_agents: int,
    options: dict[str, Any],
    student: Any,
    seed: int,
    rng: np.random.Generator,
    num_tasks: int,
    workers: int,
) -> Iterator[Trajectories]:
    """Episode ``k`` on task ``rng``'s ``k``-th draw with seed ``seed + k``, for ``k = 0, 1, ...``, played by
    ``student`` (an SB3 model) on ``workers`` processes; close the iterator to stop them."""
    policy = policy_file_bytes(student)
    settings = tuple(sorted(options.items()))
    context = multiprocessing.get_context("spawn")
    stop = context.Event()
    pool = ProcessPoolExecutor(workers, mp_context=context, initializer=_start_worker, initargs=(stop,))
    pending: deque[Future[list[Trajectories]]] = deque()
    first = 0

    def submit() -> None:
        nonlocal first
        jobs = [(first + i, int(rng.integers(num_tasks))) for i in range(EPISODES_PER_JOB)]
        first += EPISODES_PER_JOB
        pending.append(pool.submit(_play_jobs, env_id, num_agents, settings, policy, seed, jobs))

    try:
        for _ in range(JOBS_PER_WORKER * workers):
            submit()
        while True:
            done = pending.popleft().result()  # a worker that dies raises BrokenProcessPool here
            submit()
            yield from done
    finally:  # running jobs give up at their next step: one to the step limit takes 1,000+ decisions
        stop.set()
        pool.shutdown(wait=True, cancel_futures=True)


class _RoundOverError(Exception):
    """Raised in a worker's episode once the round has its decisions."""


_STOP: Any = None
"""A worker's stop event (set by :func:`student_episodes` when it needs no more episodes)."""


def _start_worker(stop: Any) -> None:
    """Worker start: one torch thread, and the round's stop event."""
    global _STOP
    one_torch_thread()
    _STOP = stop


def _play_jobs(
    env_id: str,
    num_agents: int,
    settings: tuple[tuple[str, Any], ...],
    policy: bytes,
    seed: int,
    jobs: list[tuple[int, int]],
) -> list[Trajectories]:
    """In a worker: the episodes ``(k, task index)`` of ``jobs``, each with seed ``seed + k``."""
    env, actor = _worker_state(env_id, num_agents, settings, policy)
    names = list(env.possible_agents)

    def students(observations: dict[str, dict[str, np.ndarray]], _: dict[str, int]) -> dict[str, int]:
        if _STOP is not None and _STOP.is_set():
            raise _RoundOverError
        return step_actions(actor, names, observations)

    played = []
    try:
        for episode, task_index in jobs:
            actor.reset(seed + episode)
            played.append(play_episode(env, seed + episode, task_index, students))
    except _RoundOverError:  # nobody reads this job any more
        return []
    return played


@functools.lru_cache(maxsize=1)
def _worker_state(
    env_id: str, num_agents: int, settings: tuple[tuple[str, Any], ...], policy: bytes
) -> tuple[Any, PolicyController]:
    """A worker's env and student, built once per round (the student's file is the cache key)."""
    env = sb3_mavsn.parallel_env(env_id, num_agents=num_agents, **dict(settings))
    payload = torch.load(io.BytesIO(policy), map_location="cpu", weights_only=True)
    return env, PolicyController(policy_from_payload(payload, "DAgger's student"))

"""Torch's thread count: the one setting every worker process starts with, and the one a trained
policy's forward pass always runs under."""

from __future__ import annotations

import contextlib
import multiprocessing
import os
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor


def one_torch_thread() -> None:
    """Start of a worker process: one thread for torch and OpenMP, so that workers do not fight
    over cores (the variable reaches libraries loaded later; torch is set directly)."""
    os.environ["OMP_NUM_THREADS"] = "1"
    import torch

    torch.set_num_threads(1)


def process_pool(workers: int) -> ProcessPoolExecutor:
    """``workers`` spawned worker processes on one torch thread each (spawn: no forked torch or
    numba state; a worker that dies raises ``BrokenProcessPool`` instead of hanging)."""
    context = multiprocessing.get_context("spawn")
    return ProcessPoolExecutor(workers, mp_context=context, initializer=one_torch_thread)


@contextlib.contextmanager
def torch_threads(count: int) -> Iterator[None]:
    """Run the block with torch on ``count`` threads, restoring the process's count afterwards.

    A forward pass can round differently with another thread count (the shipped apartments
    policy's probabilities move by up to 8e-6 between one and two threads), enough to flip a
    sampled action now and then; a fixed count makes evaluation the same in every process.
    """
    import torch

    threads = torch.get_num_threads()
    if threads != count:
        torch.set_num_threads(count)
    try:
        yield
    finally:
        if threads != count:
            torch.set_num_threads(threads)

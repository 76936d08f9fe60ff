"""Evaluation throughput: episodes per second of ``python -m sb3_mavsn.evaluate`` on worker processes.

Two figures, both on rooms known-object test tasks with N = 3 (and the N = 1 runs the EI
needs): the frontier controller with oracle labels and raw maps, and the shipped policy in the
paper's setting (learned segmentation, the autoencoder channel). Timing covers everything a
user waits for, the workers' start included.
"""

from __future__ import annotations

import time

from sb3_mavsn.evaluate import ControllerSpec, evaluate


def episodes_per_second(spec: ControllerSpec, episodes: int = 20, workers: int = 2, **options: object) -> float:
    """Episodes/s of ``episodes`` tasks per cell (N = 1 and 3) on ``workers`` processes."""
    start = time.perf_counter()
    records = evaluate("MAVSN-v0", spec, [3], ("known",), episodes, seed=0, progress=False, workers=workers, **options)
    return len(records) / (time.perf_counter() - start)


def evaluate_benchmark(workers: int = 2) -> dict[str, float | int]:
    """The ``bench evaluate`` figures."""
    paper = {"segmentation": "learned", "codec": "autoencoder"}
    frontier = episodes_per_second(ControllerSpec(controller="frontier"), workers=workers, codec="raw")
    pretrained = episodes_per_second(ControllerSpec(model="pretrained", options=tuple(sorted(paper.items()))),
                                     workers=workers, **paper)  # fmt: skip
    return {
        "episodes_per_s_frontier": round(frontier, 2),
        "episodes_per_s_pretrained_paper": round(pretrained, 2),
        "workers": workers,
    }

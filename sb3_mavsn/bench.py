"""``python -m sb3_mavsn.bench NAME [--json]``: print the project's throughput figures.

Benchmarks run on one core (the process pins itself to a single CPU where the OS allows;
``train`` and ``evaluate`` use every core), after warm-up, and print one JSON object with
``--json`` (else one ``key: value`` a line).

- ``sim``: primitive agent-steps/s of 3 agents with full 128x128 rendering, per family, with
  the simulator's view cache and (``..._no_view_cache``) without.
- ``miniworld``: MiniWorld-OneRoom's RGB-only 128x128 steps/s and ``sim``'s rooms figure in
  the same run on the same core, with their ratio (needs ``pip install miniworld``).
- ``perception``: segmenter and mapping cost per frame, segmentation mIoU (learned and
  nearest-colour), occupied IoU of oracle maps, autoencoder IoU and compression ratio.
- ``planner``: the low level's BFS on ground-truth occupied maps of every test scene, per family
  and obstacle model (``EnvConfig.planner_obstacles``): free points it blocks (%), points it
  plans through that the simulator blocks, scenes whose free floor it cuts apart.
- ``env``: high-level agent decisions/s of ``MAVSN-v0`` with 3 agents: oracle and learned segmentation
  (raw maps), oracle segmentation with the autoencoder codec, and the paper's setting (learned
  segmentation and the autoencoder codec).
- ``train``: PPO agent decisions/s end to end (3 agents x 2 copies in 2 worker processes, all
  cores) with the ``SpatialMAVSNPolicy`` of ``zoo_configs/ppo.yml``, as ``..._dense`` with
  ``MAVSNPolicy``, and as ``..._one_process`` with the copies in the training process.
- ``evaluate``: episodes/s of the evaluate command on 2 worker processes: the frontier controller
  (oracle) and the shipped policy in the paper's setting (learned segmentation, autoencoder).
- ``all``: every benchmark above, one process each, as one JSON object keyed by name.

Every figure set carries ``peak_rss_mib``: the peak resident memory of the benchmark's process
or of its worker processes.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import resource
import subprocess
import sys
from collections.abc import Callable

from sb3_mavsn.cli import run_cli


def _sim() -> dict:
    from sb3_mavsn.benchmarks.sim import sim_benchmark

    return sim_benchmark()


def _miniworld() -> dict:
    from sb3_mavsn.benchmarks.sim import agent_steps_per_second, miniworld_steps_per_second

    miniworld = miniworld_steps_per_second()
    rooms = agent_steps_per_second("rooms")
    return {
        "miniworld_steps_per_s": round(miniworld, 1),
        "rooms_agent_steps_per_s": round(rooms, 1),
        "rooms_over_miniworld": round(rooms / miniworld, 2),
    }


def _miou_key(segmenter: str, family: str) -> str:
    """``miou_rooms`` for the ``"learned"`` segmenter, ``miou_v2_rooms`` for ``"learned-v2"``, ..."""
    version = segmenter.removeprefix("learned").lstrip("-")
    return f"miou_{version}_{family}" if version else f"miou_{family}"


def _perception() -> dict:
    from sb3_mavsn.benchmarks.mapping import map_occupied_iou, mapping_ms
    from sb3_mavsn.comm.autoencoder import compression_ratio
    from sb3_mavsn.comm.training import autoencoder_iou
    from sb3_mavsn.perception.learned import learned_miou, segmenter_ms
    from sb3_mavsn.perception.nearest_colour import nearest_colour_miou
    from sb3_mavsn.perception.segmenters import LEARNED_WEIGHTS

    rooms, apartments = nearest_colour_miou("rooms"), nearest_colour_miou("apartments")
    learned = {
        _miou_key(name, family): round(learned_miou(family, weights=path), 4)
        for name, path in LEARNED_WEIGHTS.items()
        for family in ("rooms", "apartments")
    }
    return {
        "segmenter_ms": round(segmenter_ms(), 3),
        "mapping_ms": round(mapping_ms(), 3),
        **learned,
        "nearest_colour_miou": round((rooms + apartments) / 2, 4),
        "nearest_colour_miou_rooms": round(rooms, 4),
        "nearest_colour_miou_apartments": round(apartments, 4),
        "map_occupied_iou": round(map_occupied_iou(), 4),
        "autoencoder_iou": round(autoencoder_iou(), 4),
        "compression_ratio": round(compression_ratio(), 1),
    }


def _planner() -> dict:
    from sb3_mavsn.benchmarks.mapping import FAMILY_NAMES, planner_floor

    return {
        f"{family}_{model}_{key}": value
        for family in FAMILY_NAMES
        for model, figures in planner_floor(family).items()
        for key, value in figures.items()
    }


def _env() -> dict:
    from sb3_mavsn.benchmarks.env import env_benchmark

    return env_benchmark()


def _train() -> dict:
    from sb3_mavsn.benchmarks.train import ppo_decisions_per_second
    from sb3_mavsn.policies import MAVSNPolicy, SpatialMAVSNPolicy

    return {
        "ppo_agent_decisions_per_s": round(ppo_decisions_per_second(SpatialMAVSNPolicy), 1),
        "ppo_agent_decisions_per_s_dense": round(ppo_decisions_per_second(MAVSNPolicy), 1),
        "ppo_agent_decisions_per_s_one_process": round(ppo_decisions_per_second(SpatialMAVSNPolicy, workers=0), 1),
    }


def _evaluate() -> dict:
    from sb3_mavsn.benchmarks.evaluate import evaluate_benchmark

    return evaluate_benchmark()


def _all() -> dict:
    """Every benchmark, each in a process of its own (its own core pinning and peak RSS)."""
    out = {}
    for name in BENCHMARKS:
        if name == "all" or (name == "miniworld" and importlib.util.find_spec("miniworld") is None):
            continue
        command = [sys.executable, "-m", "sb3_mavsn.bench", name, "--json"]
        run = subprocess.run(command, capture_output=True, text=True, check=False)
        if run.returncode != 0:
            raise RuntimeError(f"bench {name} failed: {run.stderr.strip().splitlines()[-1:]}")
        out[name] = json.loads(run.stdout.strip().splitlines()[-1])
    return out


BENCHMARKS: dict[str, Callable[[], dict]] = {
    "sim": _sim,
    "miniworld": _miniworld,
    "perception": _perception,
    "planner": _planner,
    "env": _env,
    "train": _train,
    "evaluate": _evaluate,
    "all": _all,
}
ALL_CORES = {"train", "evaluate", "all"}
"""Benchmarks measured on every core (PPO and evaluation on 2 cores; ``all`` pins per benchmark)."""


def peak_rss_mib() -> float:
    """Peak resident memory of this process and of its finished children, MiB (Linux reports KiB)."""
    own = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    children = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    return round(max(own, children) / 1024, 1)


def pin_to_one_core() -> None:
    """Restrict this process (and its numeric libraries) to one CPU core."""
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
        os.environ[var] = "1"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m sb3_mavsn.bench", description=__doc__.splitlines()[0])
    parser.add_argument("name", help=f"one of {sorted(BENCHMARKS)}")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)
    if args.name not in BENCHMARKS:
        raise ValueError(f"unknown benchmark {args.name!r}; expected one of {sorted(BENCHMARKS)}")
    if args.name not in ALL_CORES:
        pin_to_one_core()
    result = BENCHMARKS[args.name]()
    if args.name != "all":
        result["peak_rss_mib"] = peak_rss_mib()
    if args.json:
        print(json.dumps(result))
    else:
        for key, value in result.items():
            print(f"{key}: {value}")
    return 0


if __name__ == "__main__":
    sys.exit(run_cli(main))

"""Fuzzed episodes of ``sb3_mavsn.parallel_env``: hypothesis draws the options, seeds and actions, and
every step is checked against the env's invariants (found targets are task targets, success is all
found and all Done, agents on distinct free cells, byte counts consistent, observations inside their
spaces, identical replays for identical seeds).

The default run fuzzes a few episodes with hypothesis; ``-m expensive`` soaks 10,000 episodes over
both suites and every mode, recording RSS every 500 episodes. The soak draws from the same option
table with a seeded numpy generator instead of hypothesis, so that hypothesis' own bookkeeping
stays out of the RSS. It also runs as a script (progress on stdout, one JSON line per RSS record,
a summary with the growth per 1,000 episodes at the end)::

    python tests/envs/test_fuzz.py --episodes 10000 [--log rss.jsonl]
"""

from __future__ import annotations

import argparse
import gc
import hashlib
import itertools
import json
import math
import sys
import time
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import sb3_mavsn
from sb3_mavsn.comm.bandwidth import FOUND_EVENT_BYTES, POSE_EVENT_BYTES, raw_map_bytes
from sb3_mavsn.comm.inbox import RECEIVED_MAPS
from sb3_mavsn.envs.config import ACTION_MODES, CODECS, MAP_EVIDENCE, MAP_EXTENT, OBSERVATIONS, SEGMENTATIONS, SHARING
from sb3_mavsn.envs.registration import suite_specs
from sb3_mavsn.mapping.semantic_map import CELL_SIZE
from sb3_mavsn.processes import torch_threads
from sb3_mavsn.scenes import load_scene
from sb3_mavsn.sim.navgrid import reachable_mask

ENV_IDS = ("MAVSN-v0", "MAVSN-Apartments-v0")
MODES = tuple(itertools.product(ENV_IDS, ACTION_MODES, OBSERVATIONS, SHARING))
"""Every suite and mode: (env id, action mode, observation, sharing)."""
CHOICES: dict[str, tuple[Any, ...]] = {
    "num_agents": (1, 2, 3, 4, 5),
    "split_objects": (("train", "known"), ("test", "known"), ("test", "unknown")),
    "prior": (True, False),
    "segmentation": SEGMENTATIONS,
    "codec": CODECS,
    "map_evidence": MAP_EVIDENCE,
    "received_maps": RECEIVED_MAPS,
    "teammate_radius": (0.0, 0.0, 0.4),
    "resolution": (16, 24, 32),
    "max_steps": tuple(range(1, 41)),
    "macro_steps": (1, 3, 10),
    "max_cycles": (None, None, 1, 4, 10),
    "horizon": (-30, 0, 30, 60),
    "step_penalty": (0.0, 0.01),
    "found_reward": (0.0, 1.0),
    "success_reward": (0.0, 5.0),
}
"""Every other option and the values fuzzed (small images and budgets keep episodes short)."""
TEACHER = (0.0, 0.5, 1.0)
"""Chance that an agent takes the env's teacher sub-goal instead of a random action (sub-goal mode)."""
RSS_EVERY = 500
WARM_UP = 2000
"""Episodes before the RSS growth is measured: every scene and task set is cached by then."""


def make_env(mode: tuple[str, str, str, str], choice: Mapping[str, Any]) -> Any:
    """The env of one mode with one choice of the other options."""
    env_id, action_mode, observation, sharing = mode
    options = dict(choice)
    split, objects = options.pop("split_objects")
    num_agents = options.pop("num_agents")
    return sb3_mavsn.parallel_env(
        env_id,
        num_agents=num_agents,
        action_mode=action_mode,
        observation=observation,
        sharing=sharing,
        split=split,
        objects=objects,
        **options,
    )


def _draw_action(env: Any, agent: str, rng: np.random.Generator, teacher: float) -> Any:
    if env.config.action_mode == "subgoal" and rng.random() < teacher:
        action = env.teacher_subgoal(agent)
    else:
        action = int(rng.integers(env.action_space(agent).n))
    kind = int(rng.integers(3))  # an int, a numpy integer or what SB3's predict returns
    return action if kind == 0 else (np.int64(action) if kind == 1 else np.array(action))


def _check_state(env: Any, free: np.ndarray, observations: dict, infos: dict) -> None:
    """Invariants of any moment of an episode."""
    names, targets = env.possible_agents, set(env.task.targets)
    n = len(names)
    assert set(observations) == set(infos) == set(names)
    for agent in names:
        assert env.observation_space(agent).contains(observations[agent]), f"observation of {agent}"
    found_by = infos[names[0]]["found_by"]
    assert all(infos[agent]["found_by"] == found_by for agent in names)
    assert set(found_by) <= targets, f"found {sorted(found_by)}, targets {sorted(targets)}"
    assert all(0 <= finder < n for finder in found_by.values())
    done = [infos[agent]["done"] for agent in names]
    assert infos[names[0]]["success"] == (set(found_by) == targets and all(done))
    poses = [infos[agent]["pose"] for agent in names]
    assert all(free[p.gx, p.gz] for p in poses), f"a pose off the free floor: {poses}"
    assert len({(p.gx, p.gz) for p in poses}) == n, f"two agents in one cell: {poses}"
    sent = [infos[agent]["bytes_sent"] for agent in names]
    received = [infos[agent]["bytes_received"] for agent in names]
    assert min(sent + received) >= 0 and sum(sent) == sum(received)
    found_bytes = FOUND_EVENT_BYTES * (n - 1) * len(found_by)
    pose_bytes = env._comm.meter.pose_bytes
    assert pose_bytes % (POSE_EVENT_BYTES * max(n - 1, 1)) == 0
    assert (pose_bytes > 0) == (env.config.teammate_radius > 0 and n > 1)
    map_bytes = sum(sent) - found_bytes - pose_bytes
    cfg = env.config
    if cfg.sharing != "comm" or n == 1:
        assert map_bytes == 0, f"{map_bytes} map bytes under sharing={cfg.sharing!r} with {n} agent(s)"
    elif cfg.codec == "raw":  # every map message is one raw map
        cells = round(MAP_EXTENT[cfg.family] / CELL_SIZE)
        assert map_bytes >= 0 and map_bytes % raw_map_bytes((cells, cells)) == 0
    else:
        assert map_bytes >= 0


def _check_step(env: Any, before: dict, rewards: dict, terms: dict, truncs: dict, infos: dict, cycles: int) -> None:
    """Invariants of one step, given the infos ``before`` it."""
    names, cfg = env.possible_agents, env.config
    old_found = before[names[0]]["found_by"].items()
    assert old_found <= infos[names[0]]["found_by"].items(), "a found target was lost or changed finder"
    for agent in names:
        was, now = before[agent], infos[agent]
        assert now["bytes_sent"] >= was["bytes_sent"] and now["bytes_received"] >= was["bytes_received"]
        assert isinstance(rewards[agent], float) and math.isfinite(rewards[agent])
        if was["done"]:
            assert now["done"] and now["pose"] == was["pose"] and rewards[agent] == 0.0, f"{agent} moved after Done"
    assert len(set(terms.values())) == len(set(truncs.values())) == 1
    terminated, truncated = terms[names[0]], truncs[names[0]]
    steps = infos[names[0]]["episode_steps"]
    assert before[names[0]]["episode_steps"] <= steps <= cfg.max_steps
    assert terminated == all(infos[agent]["done"] for agent in names)
    out_of_budget = steps >= cfg.max_steps or (cfg.max_cycles is not None and cycles >= cfg.max_cycles)
    assert truncated == (not terminated and out_of_budget)
    assert env.agents == ([] if terminated or truncated else names)


def run_episode(env: Any, seed: int, action_seed: int, teacher: float) -> tuple[str, int]:
    """Play one episode, checking every invariant at every step.

    :returns: a digest of everything the env returned, and the number of decisions.
    """
    rng = np.random.default_rng(action_seed)
    observations, infos = env.reset(seed=seed)
    free = reachable_mask(load_scene(env.config.family, env.task.scene))
    _check_state(env, free, observations, infos)
    digest = hashlib.sha256(repr((env.task_index, sorted(infos["agent_0"].items()))).encode())
    cycles = 0
    while env.agents:
        actions = {agent: _draw_action(env, agent, rng, teacher) for agent in env.agents}
        before = infos
        observations, rewards, terms, truncs, infos = env.step(actions)
        cycles += 1
        _check_state(env, free, observations, infos)
        _check_step(env, before, rewards, terms, truncs, infos, cycles)
        for agent in env.possible_agents:
            for key in sorted(observations[agent]):
                digest.update(observations[agent][key].tobytes())
            digest.update(repr((rewards[agent], terms[agent], truncs[agent], sorted(infos[agent].items()))).encode())
    return digest.hexdigest(), cycles


# --------------------------------------------------------------------------- default run
@pytest.fixture(autouse=True, scope="module")
def one_torch_thread() -> Any:
    """The learned segmenter on one thread: on a shared 2-core machine two threads run it 10x slower."""
    with torch_threads(1):
        yield


@settings(max_examples=12, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    mode=st.sampled_from(MODES),
    choice=st.fixed_dictionaries({key: st.sampled_from(values) for key, values in CHOICES.items()}),
    seed=st.integers(0, 2**31 - 1),
    action_seed=st.integers(0, 2**31 - 1),
    teacher=st.sampled_from(TEACHER),
)
def test_fuzzed_episodes_keep_every_invariant_and_replay_identically_in_a_fresh_env(
    mode: tuple[str, str, str, str], choice: dict[str, Any], seed: int, action_seed: int, teacher: float
) -> None:
    first = run_episode(make_env(mode, choice), seed, action_seed, teacher)
    assert run_episode(make_env(mode, choice), seed, action_seed, teacher) == first


def test_the_fuzzed_ids_are_the_registry() -> None:
    assert sorted(ENV_IDS) == sorted(suite_specs())


def test_the_invariants_catch_a_broken_episode() -> None:
    """The checker is not vacuous: a target the task does not have, or two agents in one cell, fail it."""
    env = make_env(MODES[0], {key: values[0] for key, values in CHOICES.items()} | {"num_agents": 2})
    observations, infos = env.reset(seed=0)
    free = reachable_mask(load_scene(env.config.family, env.task.scene))
    _check_state(env, free, observations, infos)
    wrong = {agent: {**info, "found_by": {"NotATarget": 0}} for agent, info in infos.items()}
    with pytest.raises(AssertionError, match="NotATarget"):
        _check_state(env, free, observations, wrong)
    stacked = {agent: {**info, "pose": infos["agent_0"]["pose"]} for agent, info in infos.items()}
    with pytest.raises(AssertionError, match="two agents in one cell"):
        _check_state(env, free, observations, stacked)


# --------------------------------------------------------------------------- soak
def _rss_mib() -> float:
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    raise RuntimeError("no VmRSS line in /proc/self/status")


def growth_per_thousand(records: list[dict[str, float]], warm_up: int = WARM_UP) -> float:
    """Least-squares RSS growth in MiB per 1,000 episodes over the records after ``warm_up`` episodes."""
    points = [(r["episodes"], r["rss_mib"]) for r in records if r["episodes"] >= warm_up]
    if len(points) < 2:
        raise ValueError(f"{len(points)} RSS records after {warm_up} episodes; expected at least 2")
    x, y = np.array(points, dtype=np.float64).T
    return float(np.polyfit(x, y, 1)[0] * 1000)


def soak(episodes: int, seed: int = 0, replay_every: int = 10, report: Callable = print) -> dict[str, Any]:
    """Fuzz ``episodes`` episodes, cycling through :data:`MODES`; RSS every :data:`RSS_EVERY` episodes.

    Every episode gets a new env with newly drawn options (so the memory alive at an RSS record
    does not depend on which options a pool of envs happens to hold); every ``replay_every``-th
    episode is replayed on its env after a reset and must repeat exactly. Raises AssertionError
    at the first broken invariant; returns the RSS records and counts.
    """
    rng = np.random.default_rng(seed)
    records, decisions, replays, start = [], 0, 0, time.perf_counter()
    for episode in range(episodes):
        mode = MODES[episode % len(MODES)]
        env = make_env(mode, {key: values[int(rng.integers(len(values)))] for key, values in CHOICES.items()})
        spec = (int(rng.integers(2**31)), int(rng.integers(2**31)), TEACHER[int(rng.integers(len(TEACHER)))])
        digest, cycles = run_episode(env, *spec)
        decisions += cycles
        if episode % replay_every == 0:
            assert run_episode(env, *spec) == (digest, cycles), f"episode {episode} {env.config} did not replay"
            replays += 1
        env.close()
        if (episode + 1) % RSS_EVERY == 0:
            del env
            gc.collect()
            elapsed = round(time.perf_counter() - start)
            record = {"episodes": episode + 1, "decisions": decisions, "rss_mib": round(_rss_mib(), 1), "s": elapsed}
            records.append(record)
            report(json.dumps(record))
    return {"episodes": episodes, "decisions": decisions, "replays": replays, "records": records}


@pytest.mark.expensive
def test_ten_thousand_fuzzed_episodes_break_no_invariant_and_memory_stays_flat() -> None:
    result = soak(10_000)
    growth = growth_per_thousand(result["records"])
    print(f"RSS growth after {WARM_UP} episodes: {growth:.2f} MiB per 1,000 episodes")
    assert growth < 5.0


def main(argv: list[str] | None = None) -> int:
    """The soak as a script: ``python tests/envs/test_fuzz.py --episodes N [--seed S] [--log FILE]``."""
    parser = argparse.ArgumentParser(description=main.__doc__)
    parser.add_argument("--episodes", type=int, default=10_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--log", help="append every RSS record (one JSON line) to this file")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)

    def report(line: str) -> None:
        print(line, flush=True)
        if args.log:
            with open(args.log, "a") as log:
                log.write(line + "\n")

    result = soak(args.episodes, seed=args.seed, report=report)
    summary = {key: result[key] for key in ("episodes", "decisions", "replays")} | {"invariants_broken": 0}
    if len([r for r in result["records"] if r["episodes"] >= WARM_UP]) >= 2:
        summary["rss_growth_mib_per_1000_after_warm_up"] = round(growth_per_thousand(result["records"]), 3)
    report(json.dumps(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Simulator throughput: primitive agent-steps per second with full rendering.

Each measured step applies one random action per agent (MoveAhead, turns, looks or Found,
uniformly) and then renders every agent's RGB, depth, semantic and instance images, which
is what an environment does per primitive step. JIT compilation is done before timing.
The ``..._no_view_cache`` figures draw every view whole (no reuse of the body-less views of
camera poses seen before, see :class:`~sb3_mavsn.sim.render.Renderer`).

The yardstick is MiniWorld-OneRoom's RGB-only 128x128 steps on the same core
(:func:`miniworld_steps_per_second`; needs the optional ``miniworld`` package, rendered
headless through Mesa's EGL).
"""

from __future__ import annotations

import os
import time

import numpy as np

from sb3_mavsn.scenes.families import family_spec, load_scene
from sb3_mavsn.scenes.tasks import load_task_set
from sb3_mavsn.sim.simulator import VIEW_CACHE, Action, Simulator


def agent_steps_per_second(
    family: str,
    num_agents: int = 3,
    steps_per_task: int = 200,
    num_tasks: int = 10,
    resolution: int = 128,
    seed: int = 0,
    view_cache: int = VIEW_CACHE,
) -> float:
    """Agent-steps/s over ``num_tasks`` test tasks of ``family`` (spread over its test scenes).

    :param view_cache: the simulators' view cache (0: every view drawn whole).
    """
    family_spec(family)
    tasks = load_task_set(family, "test", "known")
    picked = [tasks[i] for i in np.linspace(0, len(tasks) - 1, num_tasks).astype(int)]
    rng = np.random.default_rng(seed)
    elapsed = 0.0
    for task in picked:
        sim = Simulator(load_scene(family, task.scene), num_agents, resolution, resolution, view_cache)
        sim.reset(task.starts, task.targets)
        sim.observe()
        actions = rng.integers(0, int(Action.FOUND) + 1, size=(steps_per_task, num_agents))
        start = time.perf_counter()
        for row in actions:
            sim.step(row.tolist())
            sim.observe()
        elapsed += time.perf_counter() - start
    return num_agents * steps_per_task * len(picked) / elapsed


def sim_benchmark(resolution: int = 128, num_agents: int = 3) -> dict[str, float | int]:
    """The ``bench sim`` figures for both families, with the simulator's view cache and without."""
    result: dict[str, float | int] = {}
    for suffix, view_cache in (("", VIEW_CACHE), ("_no_view_cache", 0)):
        for family in ("rooms", "apartments"):
            rate = agent_steps_per_second(family, num_agents, resolution=resolution, view_cache=view_cache)
            result[f"{family}_agent_steps_per_s{suffix}"] = round(rate, 1)
    return {**result, "num_agents": num_agents, "resolution": resolution}


def miniworld_steps_per_second(steps: int = 3000, resolution: int = 128, seed: int = 0) -> float:
    """Random-action steps/s of ``MiniWorld-OneRoom-v0`` with ``resolution`` x ``resolution`` RGB observations.

    :raises ModuleNotFoundError: when ``miniworld`` is not installed (``pip install miniworld``).
    """
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
    try:
        import pyglet

        pyglet.options["headless"] = True  # before anything imports pyglet.gl: no X display here
        import miniworld  # noqa: F401  (registers the environments)
    except ImportError as exc:
        raise ModuleNotFoundError(f"MiniWorld is not installed ({exc}): pip install miniworld") from exc
    import gymnasium as gym

    env = gym.make("MiniWorld-OneRoom-v0", obs_width=resolution, obs_height=resolution)
    env.reset(seed=seed)
    actions = np.random.default_rng(seed).integers(0, env.action_space.n, size=steps + 100)
    start = 0.0
    for i, action in enumerate(actions):
        if i == 100:  # after warm-up
            start = time.perf_counter()
        _, _, terminated, truncated, _ = env.step(int(action))
        if terminated or truncated:
            env.reset()
    elapsed = time.perf_counter() - start
    env.close()
    return steps / elapsed

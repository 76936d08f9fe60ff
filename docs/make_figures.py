"""Regenerate the README figures: ``python docs/make_figures.py`` (deterministic)."""

from __future__ import annotations

import os

import numpy as np

import sb3_mavsn
from sb3_mavsn.scenes import load_scene, load_task_set
from sb3_mavsn.sim.simulator import Simulator
from sb3_mavsn.sim.topdown import draw_topdown, write_png
from sb3_mavsn.world.labels import NUM_LABELS

OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "images")


def _palette() -> np.ndarray:
    rng = np.random.default_rng(3)
    return rng.integers(40, 256, size=(NUM_LABELS, 3)).astype(np.uint8)


def views_strip(family: str, index: int) -> np.ndarray:
    """RGB, depth and semantic views of the first three agents of the scene's first test task."""
    task = next(t for t in load_task_set(family, "test", "known") if t.scene == index)
    sim = Simulator(load_scene(family, index), 3)
    sim.reset(task.starts, task.targets)
    rows = []
    for view in sim.observe():
        depth = (255 * (1 - np.clip(view.depth / 8.0, 0, 1))).astype(np.uint8)
        rows.append(np.concatenate([view.rgb, np.repeat(depth[..., None], 3, 2), _palette()[view.semantic]], axis=1))
    return np.concatenate(rows, axis=0)


def episode_gif(path: str, width: int = 360) -> None:
    """The first rooms test task (N = 3, known objects) that ``ours`` solves in the paper's setting
    in 6 to 25 decisions, as a GIF: a frame per decision, the top view above the agents' views."""
    from PIL import Image

    from sb3_mavsn.evaluate import run_episode
    from sb3_mavsn.methods import SUITES, method

    ours = method("ours")
    env = sb3_mavsn.parallel_env(SUITES["rooms"], 3, split="test", render_mode="rgb_array", **ours.options)
    controller = ours.spec("rooms")(env.config)  # type: ignore[misc]
    for index in range(env.num_tasks):
        frames: list[np.ndarray] = []
        success, _ = run_episode(env, controller, index, index, frames.append)
        if success and 7 <= len(frames) <= 26:
            break
    height = round(frames[0].shape[0] * width / frames[0].shape[1])
    images = [Image.fromarray(f).resize((width, height), Image.Resampling.LANCZOS) for f in frames]
    images[0].save(path, save_all=True, append_images=images[1:], duration=400, loop=0, optimize=True)
    print(f"{path}: rooms test task {index}, {len(frames) - 1} decisions")


def main() -> None:
    for family, index in (("rooms", 20), ("apartments", 60)):
        task = next(t for t in load_task_set(family, "test", "known") if t.scene == index)
        picture = draw_topdown(load_scene(family, index), targets=task.targets, paths=[[p] for p in task.starts[:3]])
        write_png(os.path.join(OUT, f"{family}.png"), picture)
        write_png(os.path.join(OUT, f"{family}_views.png"), views_strip(family, index))
    episode_gif(os.path.join(OUT, "episode.gif"))


if __name__ == "__main__":
    main()

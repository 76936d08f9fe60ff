"""Registry-driven checks: every id of the suite through gymnasium and SB3 ``check_env``, plugin
loading without an import, rendering, pickling and seeding."""

from __future__ import annotations

import pickle
import re
import subprocess
import sys
import warnings
from pathlib import Path
from typing import Any

import cv2
import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gymnasium_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import sb3_mavsn  # noqa: F401  (registers the ids)
from sb3_mavsn.envs.config import MAP_EXTENT, SUBGOAL_CELL
from sb3_mavsn.envs.registration import suite_specs
from sb3_mavsn.world.labels import NUM_CATEGORIES

IDS = sorted(suite_specs())
# SB3's checker warns that the channel-first uint8 map "is an image" with bounds other than
# [0, 255]; docs/architecture.md explains the choice (high=4) so SB3 leaves the map alone.
EXPECTED_SB3_WARNINGS = re.compile(r"image|channels-last|minimal resolution", re.IGNORECASE)


@pytest.fixture(params=IDS)
def env_id(request: pytest.FixtureRequest) -> str:
    return request.param


def test_the_suite_is_registered_and_nonempty() -> None:
    assert {"MAVSN-v0", "MAVSN-Apartments-v0"} <= set(IDS)
    for env_id in IDS:
        assert env_id in gymnasium.registry
        assert gymnasium.registry[env_id].entry_point == "sb3_mavsn.envs.single:MAVSNEnv"


def test_spaces_follow_the_family_of_the_id(env_id: str) -> None:
    env = gymnasium.make(env_id)
    family = suite_specs()[env_id]["options"].get("family", "rooms")
    grid = round(MAP_EXTENT[family] / SUBGOAL_CELL)
    assert env.observation_space["map"].shape == (NUM_CATEGORIES + 4, grid, grid)
    assert env.observation_space["map"].dtype == np.uint8
    assert env.action_space == gymnasium.spaces.Discrete(grid * grid)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)


def test_gymnasium_check_env(env_id: str) -> None:
    env = gymnasium.make(env_id)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        gymnasium_check_env(env.unwrapped)
    assert [str(w.message) for w in caught] == []


def test_sb3_check_env(env_id: str) -> None:
    env = gymnasium.make(env_id)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sb3_check_env(env.unwrapped, warn=True)
    unexpected = [str(w.message) for w in caught if not EXPECTED_SB3_WARNINGS.search(str(w.message))]
    assert unexpected == []


def test_make_with_module_prefix_works_in_a_fresh_interpreter(tmp_path: Path) -> None:
    script = f"""
import sys
import gymnasium
assert "sb3_mavsn" not in sys.modules
env = gymnasium.make("sb3_mavsn:MAVSN-v0")
obs, info = env.reset(seed=0)
assert env.observation_space.contains(obs)
obs, reward, terminated, truncated, info = env.step(0)
assert isinstance(reward, float) and not terminated and info["episode_steps"] > 0
for env_id in {IDS!r}:
    gymnasium.make("sb3_mavsn:" + env_id)
print("ok", sorted(k for k in gymnasium.registry if k.startswith("MAVSN")))
"""
    result = subprocess.run(
        [sys.executable, "-c", script], cwd=tmp_path, capture_output=True, text=True, timeout=120, check=False
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == f"ok {IDS!r}"


def _top_and_view(frame: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Split a single-agent frame into the top view and the (square) egocentric view below it."""
    side = frame.shape[1]  # the square view is scaled to the frame's width
    return frame[:-side], frame[-side:]


def test_rgb_array_render_stacks_the_top_view_above_the_egocentric_view(env_id: str) -> None:
    env = gymnasium.make(env_id, render_mode="rgb_array", observation="rgb", resolution=32)
    assert env.unwrapped.render_mode == "rgb_array"
    obs, info = env.reset(seed=1)
    start = info["pose"]
    frame = env.render()
    assert isinstance(frame, np.ndarray) and frame.dtype == np.uint8
    assert frame.ndim == 3 and frame.shape[2] == 3
    H, W, _ = frame.shape
    assert H > W  # the top view sits above a square view as wide as the frame
    top, view = _top_and_view(frame)
    assert top.shape[0] > 0
    # The lower block is the agent's own camera image, scaled up.
    ego = np.ascontiguousarray(obs["rgb"].transpose(1, 2, 0))
    shrunk = cv2.resize(view, (32, 32), interpolation=cv2.INTER_AREA)
    assert np.abs(shrunk.astype(int) - ego.astype(int)).mean() < 5
    # ... and the top view is something else (a floor plan, not another copy of the camera).
    assert not np.array_equal(cv2.resize(top, (32, 32), interpolation=cv2.INTER_AREA), shrunk)

    before = frame.copy()
    obs2, _, _, _, info = env.step(37)
    assert info["pose"] != start
    after = env.render()
    assert after.shape == before.shape  # same scene, same frame size
    top2, view2 = _top_and_view(after)
    assert not np.array_equal(top, top2), "the top view should show the agent's new pose and path"
    assert not np.array_equal(obs["rgb"], obs2["rgb"])
    assert not np.array_equal(view, view2)


def test_render_frames_keep_one_even_size_across_tasks(env_id: str) -> None:
    env = gymnasium.make(env_id, render_mode="rgb_array", resolution=16)
    shapes = set()
    for seed in range(3):
        env.reset(seed=seed)
        shapes.add(env.render().shape)
    assert len(shapes) == 1
    (shape,) = shapes
    assert shape[0] % 2 == 0 and shape[1] % 2 == 0


def test_the_top_view_fills_most_of_its_panel(env_id: str) -> None:
    # Drawn at a fixed 60 px/m on the family's canvas, a rooms scene filled about a fifth of it.
    env = gymnasium.make(env_id, render_mode="rgb_array", resolution=16)
    for seed in range(3):
        env.reset(seed=seed)
        top, _ = _top_and_view(env.render())
        drawn = (top != 30).any(axis=2)  # 30: the canvas around the scene
        assert drawn.mean() > 0.6, f"seed {seed}: the scene covers {drawn.mean():.0%} of the top view"
        rows, cols = np.nonzero(drawn)
        margins = (rows.min(), top.shape[0] - 1 - rows.max(), cols.min(), top.shape[1] - 1 - cols.max())
        assert abs(margins[0] - margins[1]) <= 1 and abs(margins[2] - margins[3]) <= 1  # centred
        # along its longer side it spans the panel (whole pixels per metre leave under 2%)
        assert min(margins[0] + margins[1], margins[2] + margins[3]) < top.shape[0] / 50


def test_render_without_render_mode_returns_none(env_id: str) -> None:
    env = gymnasium.make(env_id)
    env.reset(seed=0)
    assert env.render() is None


def _rollout(env: gymnasium.Env, actions: list[int]) -> list[Any]:
    out: list[Any] = []
    for action in actions:
        obs, reward, terminated, truncated, info = env.step(action)
        out.append((obs, reward, terminated, truncated, info["pose"], info["episode_steps"]))
        if terminated or truncated:
            break
    return out


def _assert_same(a: Any, b: Any) -> None:
    if isinstance(a, dict):
        assert a.keys() == b.keys()
        for key in a:
            _assert_same(a[key], b[key])
    elif isinstance(a, tuple | list):
        assert len(a) == len(b)
        for x, y in zip(a, b, strict=True):
            _assert_same(x, y)
    elif isinstance(a, np.ndarray):
        assert a.dtype == b.dtype and np.array_equal(a, b)
    else:
        assert a == b


def test_pickle_round_trip_resets_steps_and_continues_identically(env_id: str) -> None:
    env = gymnasium.make(env_id)
    clone = pickle.loads(pickle.dumps(env))
    obs, _ = clone.reset(seed=3)
    assert clone.observation_space.contains(obs)
    clone.step(0)
    # Pickled mid-episode, the copy carries on exactly like the original.
    env.reset(seed=2)
    env.step(17)
    copy = pickle.loads(pickle.dumps(env))
    actions = [40, 3, 99]
    _assert_same(_rollout(env, actions), _rollout(copy, actions))
    # ... including the task drawn by the next unseeded reset (the np_random state travels).
    _, info_a = env.reset()
    _, info_b = copy.reset()
    assert info_a["task_index"] == info_b["task_index"]


def test_same_seed_same_actions_same_episode(env_id: str) -> None:
    env_a, env_b = gymnasium.make(env_id), gymnasium.make(env_id)
    obs_a, info_a = env_a.reset(seed=2)
    obs_b, info_b = env_b.reset(seed=2)
    _assert_same(obs_a, obs_b)
    assert info_a == info_b
    actions = [int(a) for a in np.random.default_rng(0).integers(env_a.action_space.n, size=4)]
    run_a, run_b = _rollout(env_a, actions), _rollout(env_b, actions)
    assert len(run_a) == len(run_b) > 0
    _assert_same(run_a, run_b)
    # The primitive steps did happen: the agent moved or turned.
    assert run_a[-1][5] > 0


def test_different_seeds_draw_different_tasks(env_id: str) -> None:
    env = gymnasium.make(env_id)
    drawn = set()
    for seed in range(4):
        obs, info = env.reset(seed=seed)
        drawn.add((info["task_index"], info["pose"], obs["targets"].tobytes()))
    assert len(drawn) > 1


def test_sb3s_generic_multi_input_policy_builds_silently_and_flattens_the_map() -> None:
    """README, Training: the decision on ``PPO("MultiInputPolicy", ...)`` (kept as SB3's flat baseline)."""
    from stable_baselines3 import PPO

    env = gymnasium.make("MAVSN-v0", resolution=16)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        model = PPO("MultiInputPolicy", env, n_steps=4, batch_size=4, n_epochs=1, seed=0)
    space = env.observation_space
    flat = sum(int(np.prod(space[key].shape)) for key in space.spaces)
    assert model.policy.features_dim == flat == (NUM_CATEGORIES + 4) * 16 * 16 + 7 + 5 + NUM_CATEGORIES == 23_138
    extractors = model.policy.features_extractor.extractors.values()
    assert all(type(extractor).__name__ == "Flatten" for extractor in extractors)
    params = sum(p.numel() for p in model.policy.parameters())
    assert 2.9e6 < params < 3.1e6  # the README's "3.0 M parameters"

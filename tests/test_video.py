"""Episode videos: ``evaluate --video DIR`` writes one readable MP4 per episode and changes no result."""

from __future__ import annotations

import re
from pathlib import Path

import cv2
import numpy as np
import pytest

import sb3_mavsn
from sb3_mavsn.controllers import make_controller
from sb3_mavsn.evaluate import ControllerSpec, evaluate, run_episode
from sb3_mavsn.video import episode_video_name, write_video

SHORT = {"max_steps": 30}


def _frames(path: Path) -> list[np.ndarray]:
    capture, out = cv2.VideoCapture(str(path)), []
    while True:
        ok, frame = capture.read()
        if not ok:
            return out
        out.append(frame)


def test_videos_are_one_per_episode_and_leave_the_records_alone(tmp_path: Path) -> None:
    spec = ControllerSpec(controller="frontier")
    plain = evaluate("MAVSN-v0", spec, [2], episodes=2, progress=False, **SHORT)
    filmed = evaluate("MAVSN-v0", spec, [2], episodes=2, progress=False, video=str(tmp_path / "v"), **SHORT)
    assert filmed == plain
    names = sorted(p.name for p in (tmp_path / "v").iterdir())
    assert names == sorted(episode_video_name("known", r.num_agents, r.task_index) for r in plain)
    env = sb3_mavsn.parallel_env("MAVSN-v0", 2, split="test", render_mode="rgb_array", **SHORT)
    frames: list[np.ndarray] = []
    record = next(r for r in plain if r.num_agents == 2)
    run_episode(env, make_controller("frontier", env.config), record.task_index, record.task_index, frames.append)
    decoded = _frames(tmp_path / "v" / episode_video_name("known", 2, record.task_index))
    assert len(decoded) == len(frames) >= 2 and decoded[0].shape == frames[0].shape
    # MP4 is lossy: the decoded first frame is close to the rendered one (BGR back to RGB)
    assert np.abs(decoded[0][:, :, ::-1].astype(int) - frames[0]).mean() < 12


@pytest.mark.parametrize(
    ("frames", "named"),
    [
        ([], "frames is empty"),
        ([np.zeros((8, 8, 3), np.uint8), np.zeros((8, 9, 3), np.uint8)], "frame 1 is uint8 (8, 9, 3)"),
        ([np.zeros((8, 8), np.float32)], "frame 0 is float32 (8, 8)"),
    ],
)
def test_bad_frames_are_named(frames: list[np.ndarray], named: str, tmp_path: Path) -> None:
    with pytest.raises(ValueError, match=re.escape(named)):
        write_video(tmp_path / "x.mp4", frames)
    assert not list(tmp_path.iterdir())


def test_a_missing_folder_is_named(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match=r"output folder .* does not exist"):
        write_video(tmp_path / "no" / "x.mp4", [np.zeros((8, 8, 3), np.uint8)])

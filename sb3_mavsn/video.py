"""Episode videos (``python -m sb3_mavsn.evaluate --video DIR``): frames to an MP4 file, written atomically."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from sb3_mavsn.atomic import atomic_write_bytes

FRAMES_PER_SECOND = 4
"""Playback rate: one frame per decision, so a sub-goal takes a quarter of a second."""


def episode_video_name(objects: str, num_agents: int, task_index: int) -> str:
    """The file name of one evaluation episode's video."""
    return f"{objects}-N{num_agents}-task{task_index:04d}.mp4"


def write_video(path: str | os.PathLike[str], frames: Sequence[np.ndarray], fps: int = FRAMES_PER_SECOND) -> None:
    """Encode RGB ``frames`` (``(H, W, 3)`` uint8, all the same size) as an MP4 (``mp4v``) at ``path``.

    :raises ValueError: for no frames, frames of another shape or dtype, or a missing folder.
    """
    import cv2

    if not frames:
        raise ValueError("frames is empty; expected at least one (H, W, 3) uint8 frame")
    shape = frames[0].shape
    for index, frame in enumerate(frames):
        if frame.dtype != np.uint8 or frame.ndim != 3 or frame.shape[2] != 3 or frame.shape != shape:
            raise ValueError(
                f"frame {index} is {frame.dtype} {frame.shape}; expected uint8 (H, W, 3) like frame 0 {shape}"
            )
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise ValueError(f"output folder {folder!r} does not exist")
    with tempfile.TemporaryDirectory(dir=folder, prefix=".tmp-video-") as scratch:
        encoded = os.path.join(scratch, "episode.mp4")
        writer = cv2.VideoWriter(encoded, cv2.VideoWriter_fourcc(*"mp4v"), fps, (shape[1], shape[0]))
        if not writer.isOpened():
            raise ValueError(f"OpenCV cannot write MP4 (mp4v) files here; no video written to {os.fspath(path)!r}")
        for frame in frames:
            writer.write(np.ascontiguousarray(frame[:, :, ::-1]))  # OpenCV takes BGR
        writer.release()
        atomic_write_bytes(path, Path(encoded).read_bytes())

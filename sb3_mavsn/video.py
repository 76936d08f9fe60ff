"""Episode videos (``python -m sb3_mavsn.evaluate --video DIR``): frames streamed into an MP4 file
that appears only once complete (a temporary file in the same folder, then a rename)."""

from __future__ import annotations

import os
import uuid
from collections.abc import Sequence
from types import TracebackType

import numpy as np

FRAMES_PER_SECOND = 4
"""Playback rate: one frame per decision, so a sub-goal takes a quarter of a second."""


def episode_video_name(objects: str, num_agents: int, task_index: int) -> str:
    """The file name of one evaluation episode's video."""
    return f"{objects}-N{num_agents}-task{task_index:04d}.mp4"


class VideoWriter:
    """RGB frames (``(H, W, 3)`` uint8, all the same size) encoded one by one as an MP4 (``mp4v``)
    at ``path``; only :meth:`close` (or leaving the ``with`` block without an error) puts the file
    there, so no frame is held in memory and a reader never sees a torn video.

    :raises ValueError: for a missing folder.
    """

    def __init__(self, path: str | os.PathLike[str], fps: int = FRAMES_PER_SECOND) -> None:
        self.path = os.fspath(path)
        folder = os.path.dirname(os.path.abspath(self.path))
        if not os.path.isdir(folder):
            raise ValueError(f"output folder {folder!r} does not exist")
        self.fps = fps
        self._partial = os.path.join(folder, f".tmp-{uuid.uuid4().hex}-{os.path.basename(self.path)}")
        self._writer = None
        self._shape: tuple[int, ...] | None = None
        self.frames = 0

    def add(self, frame: np.ndarray) -> None:
        """Append one frame.

        :raises ValueError: for a frame that is not uint8 ``(H, W, 3)`` or not the size of the first.
        """
        import cv2

        shape = self._shape or frame.shape
        if frame.dtype != np.uint8 or frame.ndim != 3 or frame.shape[2] != 3 or frame.shape != shape:
            raise ValueError(
                f"frame {self.frames} is {frame.dtype} {frame.shape}; expected uint8 (H, W, 3) like frame 0 {shape}"
            )
        if self._writer is None:
            self._shape = frame.shape
            self._writer = cv2.VideoWriter(self._partial, cv2.VideoWriter_fourcc(*"mp4v"), self.fps, shape[1::-1])
            if not self._writer.isOpened():
                raise ValueError(f"OpenCV cannot write MP4 (mp4v) files here; no video written to {self.path!r}")
        self._writer.write(np.ascontiguousarray(frame[:, :, ::-1]))  # OpenCV takes BGR
        self.frames += 1

    def close(self) -> None:
        """Finish the file and move it to ``path``.

        :raises ValueError: when no frame was added.
        """
        if self._writer is None:
            raise ValueError("frames is empty; expected at least one (H, W, 3) uint8 frame")
        self._writer.release()
        os.replace(self._partial, self.path)

    def discard(self) -> None:
        """Drop the unfinished file (``path`` is left as it was)."""
        if self._writer is not None:
            self._writer.release()
        if os.path.exists(self._partial):
            os.unlink(self._partial)

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(
        self, kind: type[BaseException] | None, error: BaseException | None, trace: TracebackType | None
    ) -> None:
        if kind is None:
            self.close()
        else:
            self.discard()


def write_video(path: str | os.PathLike[str], frames: Sequence[np.ndarray], fps: int = FRAMES_PER_SECOND) -> None:
    """Encode ``frames`` as an MP4 at ``path`` (see :class:`VideoWriter`).

    :raises ValueError: for no frames, frames of another shape or dtype, or a missing folder.
    """
    with VideoWriter(path, fps) as writer:
        for frame in frames:
            writer.add(frame)

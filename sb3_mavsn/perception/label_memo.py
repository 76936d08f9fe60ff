"""Labels of frames seen before: the learned segmenter's labels are a pure function of a frame
(its colour and depth images, camera horizon and height), and agents see the same frame again
often (turning back, walking a cell twice, a blocked move): about half the frames of an episode
with random sub-goals repeat an earlier one exactly. A frame seen again takes its labels from
here instead of the region graph and the network.

Keys are :func:`~sb3_mavsn.memo.array_digest` of the frame (about 35 us for a 128 x 128 RGB-D
frame, where segmenting it costs about 2 ms).
"""

from __future__ import annotations

import numpy as np

from sb3_mavsn.memo import Memo, array_digest

DEFAULT_CAPACITY = 512
"""Frames kept (labels of 128 x 128 frames: 16 MiB)."""


def frame_key(rgb: np.ndarray, depth: np.ndarray, horizon: float, camera_height: float | None) -> bytes:
    """Digest of everything the segmenter reads of one frame."""
    return array_digest(rgb, depth, salt=(horizon, camera_height))


class LabelMemo(Memo[np.ndarray]):
    """Labels by :func:`frame_key`, kept as read-only copies (the labels handed out may be changed)."""

    def put(self, key: bytes, value: np.ndarray) -> None:
        """Keep a read-only copy of the labels ``value`` for ``key``."""
        kept = np.array(value, copy=True)
        kept.flags.writeable = False
        super().put(key, kept)

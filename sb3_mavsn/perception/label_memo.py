"""Labels of frames seen before: the learned segmenter's labels are a pure function of a frame
(its colour and depth images, camera horizon and height), and agents see the same frame again
often (turning back, walking a cell twice, a blocked move): about half the frames of an episode
with random sub-goals repeat an earlier one exactly. A frame seen again takes its labels from
here instead of the region graph and the network.

Keys are SHA-1 digests of the frame's bytes (about 70 us for a 128 x 128 RGB-D frame, where
segmenting it costs about 2 ms); the memo keeps the most recently used frames first.
"""

from __future__ import annotations

import hashlib
from collections import OrderedDict

import numpy as np

DEFAULT_CAPACITY = 512
"""Frames kept (labels of 128 x 128 frames: 16 MiB)."""


def frame_key(rgb: np.ndarray, depth: np.ndarray, horizon: float, camera_height: float | None) -> bytes:
    """Digest of everything the segmenter reads of one frame (its shapes and dtypes included)."""
    digest = hashlib.sha1(repr((rgb.shape, rgb.dtype.str, depth.dtype.str, horizon, camera_height)).encode())
    digest.update(np.ascontiguousarray(rgb).data)
    digest.update(np.ascontiguousarray(depth).data)
    return digest.digest()


class LabelMemo:
    """Labels by :func:`frame_key`, least recently used out first.

    :param capacity: frames kept; 0 keeps none.
    :raises ValueError: for a negative or non-integer capacity.
    """

    def __init__(self, capacity: int = DEFAULT_CAPACITY) -> None:
        if not isinstance(capacity, int) or isinstance(capacity, bool) or capacity < 0:
            raise ValueError(f"capacity is {capacity!r}; expected an integer >= 0")
        self.capacity = capacity
        self._labels: OrderedDict[bytes, np.ndarray] = OrderedDict()
        self.hits = self.misses = 0

    def __len__(self) -> int:
        return len(self._labels)

    def get(self, key: bytes) -> np.ndarray | None:
        """The labels kept for ``key`` (read-only), or ``None``."""
        labels = self._labels.get(key)
        if labels is None:
            self.misses += 1
            return None
        self.hits += 1
        self._labels.move_to_end(key)
        return labels

    def put(self, key: bytes, labels: np.ndarray) -> None:
        """Keep a read-only copy of ``labels`` for ``key``."""
        if not self.capacity:
            return
        kept = np.array(labels, copy=True)
        kept.flags.writeable = False
        self._labels[key] = kept
        self._labels.move_to_end(key)
        while len(self._labels) > self.capacity:
            self._labels.popitem(last=False)

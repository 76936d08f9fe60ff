"""What an agent learns from a Found that found nothing, so that it does not repeat it.

A Found that fails tells the agent something: the simulator judged no target of the kind it
saw within reach (found events reach every agent, so a Found without one failed). With a
learned segmenter the usual cause is a mislabelled object, and an agent that still sees it
would otherwise issue Found at every step until its episode runs out: in the paper's setting
(learned segmentation, autoencoder channel) this loop caused most failed episodes
(docs/perception.md).

:class:`FoundMemory` records, per target category, the map cells of the pixels that made a
failed Found (the ones labelled as the target within reach; farther ones may be a true target)
and how many they were. A later Found is allowed when its pixels within reach

- number at least ``min_pixels`` *outside* rejected cells (new evidence), or
- number at least :data:`RETRY_GROWTH` times the largest failed attempt on the cells they
  cover (the agent came closer: a true target that was too small in view at the first try is
  found after all).

Each retry on the same object at least doubles its pixel count, so a mislabelled object costs
a handful of steps rather than the rest of the episode.
"""

from __future__ import annotations

import numpy as np

from sb3_mavsn.mapping.semantic_map import MapFrame
from sb3_mavsn.world.camera import direction_table

RETRY_GROWTH = 2
"""A rejected object is tried again once it shows this many times the pixels of the failed Found."""
REJECT_MARGIN = 2
"""Rejected cells are grown by this many cells (5 cm each), so another view of the same surface
(which projects a few cells aside) stays rejected."""


class FoundMemory:
    """Per target category, the cells of failed Founds and their pixel counts (see the module docstring).

    :param frame: the agent's map frame (cells are those of its semantic map).
    """

    def __init__(self, frame: MapFrame) -> None:
        self.frame = frame
        self._rejected: dict[str, np.ndarray] = {}

    def rejected(self, target: str) -> np.ndarray:
        """``(L, W)`` int32: the pixel count of the largest failed Found per cell (0: none), a fresh array."""
        cells = self._rejected.get(target)
        return np.zeros(self.frame.shape, dtype=np.int32) if cells is None else cells.copy()

    def allows(self, target: str, mask: np.ndarray, depth: np.ndarray, position: tuple[float, float],
               yaw: float, horizon: float, min_pixels: int) -> bool:  # fmt: skip
        """Whether a Found on ``target`` may be issued for its labelled pixels ``mask`` ``(H, W)``.

        :param depth: the view's depth; ``position``, ``yaw``, ``horizon``: the camera's.
        """
        rejected = self._rejected.get(target)
        if rejected is None:
            return True
        cells = pixel_cells(self.frame, depth, mask, position, yaw, horizon)
        counts = rejected[cells[:, 0], cells[:, 1]]
        if int(np.count_nonzero(counts == 0)) >= min_pixels:
            return True
        return len(counts) >= RETRY_GROWTH * int(counts.max(initial=0))

    def reject(self, target: str, mask: np.ndarray, depth: np.ndarray, position: tuple[float, float],
               yaw: float, horizon: float) -> None:  # fmt: skip
        """Record a failed Found on ``target`` made by the labelled pixels ``mask`` (arguments as :meth:`allows`)."""
        cells = pixel_cells(self.frame, depth, mask, position, yaw, horizon)
        count = len(cells)
        rejected = self._rejected.setdefault(target, np.zeros(self.frame.shape, dtype=np.int32))
        L, W = self.frame.shape
        m = REJECT_MARGIN
        for i, j in np.unique(cells, axis=0):
            block = rejected[max(i - m, 0) : min(i + m + 1, L), max(j - m, 0) : min(j + m + 1, W)]
            np.maximum(block, count, out=block)


def pixel_cells(
    frame: MapFrame, depth: np.ndarray, mask: np.ndarray, position: tuple[float, float], yaw: float, horizon: float
) -> np.ndarray:
    """Map cells ``(P, 2)`` of the pixels of boolean ``mask`` ``(H, W)``, in row-major pixel order."""
    H, W = depth.shape
    dirs, _, _ = direction_table(W, H, yaw, horizon)
    flat = np.flatnonzero(mask)
    t = depth.reshape(-1)[flat]
    return frame.cells_of(position[0] + dirs[flat, 0] * t, position[1] + dirs[flat, 2] * t)

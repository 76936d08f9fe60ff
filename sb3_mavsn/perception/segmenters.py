"""Segmenters: per-pixel semantic labels for the semantic mapper.

- :class:`OracleSegmenter` returns the renderer's ground-truth labels.
- :class:`~sb3_mavsn.perception.learned.LearnedSegmenter` (torch; imported only when asked
  for) splits the frame into regions (nearly the object instances) and classifies them with a
  small torch graph network (:mod:`sb3_mavsn.perception.network`) trained from scratch on
  rendered frames; it stands in for the paper's Mask R-CNN fine-tuned on THOR frames. It reads
  RGB *and depth* (the agents are RGB-D), where the paper segments RGB alone. Five trained
  networks ship inside the package (:data:`LEARNED_WEIGHTS`, described by
  ``weights/MODEL_CARD.md``): ``"learned"`` (``weights/segmenter.pt``, trained on the families'
  training scenes; every learned-label result of the README), ``"learned-v2"``
  (``weights/segmenter-v2.pt``, trained on generated scenes with heights above the floor),
  ``"learned-v3"`` (``weights/segmenter-v3.pt``, twice the generated frames), ``"learned-v4"``
  (``weights/segmenter-v4.pt``, a wider embedding with narrow messages, longer training) and
  ``"learned-v5"`` (``weights/segmenter-v5.pt``, v4's network on regions split into level and
  upright faces: the best labels, a quarter more time per frame; not yet behind the README's tables).

Both return ``(H, W)`` int16 label ids (:mod:`sb3_mavsn.world.labels`) for one view, and
``(N, H, W)`` for a batch. This module imports no torch.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from sb3_mavsn.sim.render import View

WEIGHTS_DIR = Path(__file__).resolve().parent / "weights"
LEARNED_WEIGHTS: dict[str, Path] = {
    "learned": WEIGHTS_DIR / "segmenter.pt",
    "learned-v2": WEIGHTS_DIR / "segmenter-v2.pt",
    "learned-v3": WEIGHTS_DIR / "segmenter-v3.pt",
    "learned-v4": WEIGHTS_DIR / "segmenter-v4.pt",
    "learned-v5": WEIGHTS_DIR / "segmenter-v5.pt",
}
"""The shipped weights file of each learned segmenter name."""
SEGMENTERS = ("oracle", *LEARNED_WEIGHTS)


class Segmenter(ABC):
    """Maps rendered views to label maps."""

    needs_rgb: bool = True
    """Whether :meth:`segment` reads ``view.rgb`` (the renderer may skip shading when not)."""

    @abstractmethod
    def segment(self, view: View) -> np.ndarray:
        """Labels ``(H, W)`` int16 of one view."""

    def segment_views(self, views: Sequence[View]) -> np.ndarray:
        """Labels ``(N, H, W)`` int16 of a batch of same-sized views."""
        return np.stack([self.segment(v) for v in views])


class OracleSegmenter(Segmenter):
    """The renderer's own labels: perfect segmentation."""

    needs_rgb = False

    def segment(self, view: View) -> np.ndarray:
        """A copy of ``view.semantic``."""
        return view.semantic.copy()


def make_segmenter(name: str, weights: str | Path | None = None) -> Segmenter:
    """The segmenter called ``name`` (one of :data:`SEGMENTERS`).

    :param weights: weights file of a learned segmenter (default: the one shipped under ``name``).
    :raises ValueError: for an unknown name, or bad weights.
    """
    if name == "oracle":
        return OracleSegmenter()
    if name in LEARNED_WEIGHTS:
        from sb3_mavsn.perception.learned import LearnedSegmenter

        return LearnedSegmenter.from_file(weights) if weights is not None else LearnedSegmenter.shipped(name)
    raise ValueError(f"unknown segmenter {name!r}; expected one of {SEGMENTERS}")

"""Segmenters: per-pixel semantic labels for the semantic mapper.

- :class:`OracleSegmenter` returns the renderer's ground-truth labels.
- :class:`~sb3_mavsn.perception.learned.LearnedSegmenter` (torch; imported only when asked
  for) splits the frame into regions (nearly the object instances) and classifies them with a
  small torch graph network (:mod:`sb3_mavsn.perception.network`) trained from scratch on
  frames rendered in the training scenes of both families; it stands in for the paper's Mask
  R-CNN fine-tuned on THOR frames. It reads RGB *and depth* (the agents are RGB-D), where the
  paper segments RGB alone. The trained weights ship inside the package
  (``weights/segmenter.pt``, described by ``weights/MODEL_CARD.md``).

Both return ``(H, W)`` int16 label ids (:mod:`sb3_mavsn.world.labels`) for one view, and
``(N, H, W)`` for a batch. This module imports no torch.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from sb3_mavsn.sim.render import View

SEGMENTERS = ("oracle", "learned")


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

    :param weights: weights file of the learned segmenter (default: the shipped one).
    :raises ValueError: for an unknown name, or bad weights.
    """
    if name == "oracle":
        return OracleSegmenter()
    if name == "learned":
        from sb3_mavsn.perception.learned import LearnedSegmenter

        return LearnedSegmenter.from_file(weights)
    raise ValueError(f"unknown segmenter {name!r}; expected one of {SEGMENTERS}")

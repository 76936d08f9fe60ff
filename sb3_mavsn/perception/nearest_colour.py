"""The nearest-colour baseline segmenter: each pixel gets the label whose mean colour is closest.

It is the floor any learned segmenter must clear: fitted on training frames (one mean RGB
per label), scored by mIoU on test frames. A low score means RGB alone does not reveal the
label, i.e. the renderer's per-instance colours, textures and shading make segmentation a
real learning problem.
"""

from __future__ import annotations

import numpy as np

from sb3_mavsn.perception.frames import Frames, sample_frames
from sb3_mavsn.perception.scores import confusion, mean_iou
from sb3_mavsn.world.labels import NUM_LABELS


class NearestColourSegmenter:
    """Per-label mean colour, fitted on labelled frames."""

    def __init__(self, means: np.ndarray, seen: np.ndarray) -> None:
        self.means = means
        self.seen = seen

    @classmethod
    def fit(cls, frames: Frames) -> NearestColourSegmenter:
        """Mean RGB of every label over ``frames`` (labels never seen are never predicted)."""
        labels = frames.semantic.astype(np.int64).ravel()
        rgb = frames.rgb.reshape(-1, 3).astype(np.float64)
        counts = np.bincount(labels, minlength=NUM_LABELS)
        sums = np.stack([np.bincount(labels, weights=rgb[:, c], minlength=NUM_LABELS) for c in range(3)], axis=1)
        seen = counts > 0
        means = np.where(seen[:, None], sums / np.maximum(counts, 1)[:, None], np.inf)
        return cls(means, seen)

    def predict(self, rgb: np.ndarray) -> np.ndarray:
        """Label map ``(..., H, W)`` int16 for RGB images ``(..., H, W, 3)``."""
        flat = rgb.reshape(-1, 3).astype(np.float32)
        candidates = np.nonzero(self.seen)[0]
        centres = self.means[candidates].astype(np.float32)
        best = np.full(len(flat), np.inf, dtype=np.float32)
        label = np.zeros(len(flat), dtype=np.int16)
        for k, centre in zip(candidates, centres, strict=False):
            d = ((flat - centre) ** 2).sum(axis=1)
            closer = d < best
            best[closer] = d[closer]
            label[closer] = k
        return label.reshape(rgb.shape[:-1])


def nearest_colour_miou(family: str, train_frames: int = 300, test_frames: int = 150, seed: int = 0) -> float:
    """mIoU on ``family``'s test scenes of the nearest-colour segmenter fitted on its train scenes."""
    model = NearestColourSegmenter.fit(sample_frames(family, "train", train_frames, seed=seed))
    test = sample_frames(family, "test", test_frames, seed=seed + 1)
    return mean_iou(confusion(test.semantic, model.predict(test.rgb), NUM_LABELS))

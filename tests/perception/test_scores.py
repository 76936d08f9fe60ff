"""Segmentation scores and the nearest-colour baseline."""

from __future__ import annotations

import numpy as np
import pytest

from sb3_mavsn.perception.frames import Frames, sample_frames
from sb3_mavsn.perception.nearest_colour import NearestColourSegmenter
from sb3_mavsn.perception.scores import confusion, iou_per_class, mean_iou
from sb3_mavsn.world.labels import NUM_LABELS


def test_iou_on_a_hand_computed_case() -> None:
    truth = np.array([[0, 0, 1, 1], [2, 2, 2, 1]])
    pred = np.array([[0, 1, 1, 1], [2, 2, 0, 1]])
    m = confusion(truth, pred, 3)
    # label 0: tp 1, union 3; label 1: tp 3, union 4; label 2: tp 2, union 3
    assert np.allclose(iou_per_class(m), [1 / 3, 3 / 4, 2 / 3])
    assert mean_iou(m) == pytest.approx((1 / 3 + 3 / 4 + 2 / 3) / 3)


def test_confusion_rejects_bad_shapes_and_labels() -> None:
    with pytest.raises(ValueError, match="shape"):
        confusion(np.zeros((2, 2), int), np.zeros((2, 3), int), 3)
    with pytest.raises(ValueError, match=r"0\.\.2"):
        confusion(np.array([0, 5]), np.array([0, 1]), 3)


def test_nearest_colour_learns_flat_colours_exactly() -> None:
    rgb = np.zeros((1, 2, 2, 3), dtype=np.uint8)
    rgb[0, 0, :] = (200, 10, 10)
    rgb[0, 1, :] = (10, 10, 200)
    semantic = np.array([[[4, 4], [7, 7]]], dtype=np.int16)
    model = NearestColourSegmenter.fit(Frames(rgb, np.ones((1, 2, 2), np.float32), semantic, np.zeros(1), 1.5))
    assert np.array_equal(model.predict(rgb), semantic)


def test_sampled_frames_are_labelled_renderings() -> None:
    frames = sample_frames("rooms", "train", 6, seed=3, resolution=32)
    assert frames.rgb.shape == (6, 32, 32, 3) and frames.semantic.shape == (6, 32, 32)
    assert frames.semantic.min() >= 0 and frames.semantic.max() < NUM_LABELS
    assert np.all(frames.depth > 0)
    again = sample_frames("rooms", "train", 6, seed=3, resolution=32)
    assert np.array_equal(frames.rgb, again.rgb)
    with pytest.raises(ValueError, match="0"):
        sample_frames("rooms", "train", 0)

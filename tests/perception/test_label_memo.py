"""The learned segmenter's memo of frames seen before gives the labels a fresh pass gives."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from sb3_mavsn.perception.frames import Frames, sample_frames
from sb3_mavsn.perception.label_memo import LabelMemo, frame_key
from sb3_mavsn.perception.learned import LearnedSegmenter
from sb3_mavsn.perception.network import MIN_BATCH_ROWS, RegionGraph, region_graph
from sb3_mavsn.perception.segmenters import LEARNED_WEIGHTS
from sb3_mavsn.testing import random_episode


@pytest.fixture(scope="module")
def frames() -> Frames:
    return sample_frames("rooms", "test", 6, seed=5, agents_in_view=0.5)


def _plain_frame(frames: Frames) -> tuple[np.ndarray, np.ndarray]:
    """A frame of one flat colour at one depth: a single region, fewer rows than a batch of four."""
    rgb = np.full_like(frames.rgb[:1], 120)
    depth = np.full_like(frames.depth[:1], 1.5)
    return rgb, depth


@pytest.mark.parametrize("name", ["learned", "learned-v3", "learned-v4"])
def test_memo_labels_equal_fresh_ones_in_any_batch(name: str, frames: Frames) -> None:
    fresh = LearnedSegmenter.from_file(LEARNED_WEIGHTS[name])
    fresh = LearnedSegmenter(fresh.net, fresh.meta, memo=0)
    memo = LearnedSegmenter(fresh.net, fresh.meta)
    rgb, depth, horizon, height = frames.rgb, frames.depth, frames.horizon, np.full(len(frames.rgb), 0.9)
    plain_rgb, plain_depth = _plain_frame(frames)
    assert region_graph(plain_rgb, plain_depth).num_regions < MIN_BATCH_ROWS
    expected = fresh.segment_arrays(rgb, depth, horizon, height)
    plain = fresh.segment_arrays(plain_rgb, plain_depth, horizon[:1], height[:1])
    # batches that mix kept and new frames, repeat a frame inside one batch, and hold a lone small frame
    for order in ([0, 1], [1, 2, 3], [0, 0, 4], [5], [2, 5, 1, 4]):
        np.testing.assert_array_equal(
            memo.segment_arrays(rgb[order], depth[order], horizon[order], height[order]), expected[order]
        )
    mixed_rgb, mixed_depth = np.concatenate([plain_rgb, rgb[:1]]), np.concatenate([plain_depth, depth[:1]])
    # a frame of fewer regions than MIN_BATCH_ROWS gets the labels alone that it gets beside others
    np.testing.assert_array_equal(
        fresh.segment_arrays(mixed_rgb, mixed_depth, horizon[[0, 0]], height[:2])[0], plain[0]
    )
    np.testing.assert_array_equal(memo.segment_arrays(mixed_rgb, mixed_depth, horizon[[0, 0]], height[:2])[0], plain[0])
    np.testing.assert_array_equal(memo.segment_arrays(plain_rgb, plain_depth, horizon[:1], height[:1]), plain)
    assert (memo.memo.hits, len(memo.memo)) == (9, 7)


@pytest.mark.parametrize("name", ["learned", "learned-v4", "learned-v5"])  # wide and narrow messages; faces
def test_a_frames_logits_are_the_same_alone_and_beside_others(name: str, frames: Frames) -> None:
    net = LearnedSegmenter.shipped(name).net
    config = net.config

    def graph(rgb: np.ndarray, depth: np.ndarray) -> RegionGraph:
        n = len(rgb)
        heights = np.full(n, 0.9) if config.floor else None
        return region_graph(rgb, depth, frames.horizon[:n], heights, config.extents, config.faces)

    plain_rgb, plain_depth = _plain_frame(frames)
    for rgb, depth in ((plain_rgb, plain_depth), (frames.rgb[:1], frames.depth[:1])):
        alone = net.graph_logits(graph(rgb, depth))
        beside = np.concatenate([rgb, frames.rgb[1:3]]), np.concatenate([depth, frames.depth[1:3]])
        both = net.graph_logits(graph(*beside))
        assert torch.equal(alone, both[: len(alone)])


def test_labels_handed_out_can_be_changed_without_changing_the_memo(frames: Frames) -> None:
    seg = LearnedSegmenter.from_file()
    seg = LearnedSegmenter(seg.net, seg.meta)
    first = seg.segment_arrays(frames.rgb[:2], frames.depth[:2], frames.horizon[:2])
    kept = first.copy()
    first[:] = -1  # what the teammate relabelling does to the labels it gets
    again = seg.segment_arrays(frames.rgb[:2], frames.depth[:2], frames.horizon[:2])
    np.testing.assert_array_equal(again, kept)
    assert seg.memo.hits == 2


def test_a_frame_that_differs_in_any_input_is_another_key(frames: Frames) -> None:
    rgb, depth = frames.rgb[0], frames.depth[0]
    key = frame_key(rgb, depth, 0.0, None)
    assert frame_key(rgb.copy(), depth.copy(), 0.0, None) == key
    other_rgb, other_depth = rgb.copy(), depth.copy()
    other_rgb[5, 7, 1] ^= 1
    other_depth[9, 3] += 1e-3
    for changed in (
        frame_key(other_rgb, depth, 0.0, None),
        frame_key(rgb, other_depth, 0.0, None),
        frame_key(rgb, depth, 30.0, None),
        frame_key(rgb, depth, 0.0, 0.9),
    ):
        assert changed != key


def test_the_memo_keeps_the_most_recently_used_frames() -> None:
    memo = LabelMemo(2)
    labels = [np.full((2, 2), k, dtype=np.int16) for k in range(3)]
    memo.put(b"a", labels[0])
    memo.put(b"b", labels[1])
    assert memo.get(b"a") is not None  # a is now the most recent
    memo.put(b"c", labels[2])
    assert memo.get(b"b") is None and memo.get(b"a") is not None and memo.get(b"c") is not None
    with pytest.raises(ValueError):
        memo.get(b"a")[0, 0] = 5  # read-only
    none = LabelMemo(0)
    none.put(b"a", labels[0])
    assert len(none) == 0 and none.get(b"a") is None


@pytest.mark.parametrize("capacity", [-1, 2.5, True, "8"])
def test_bad_capacities_are_named(capacity: object) -> None:
    with pytest.raises(ValueError, match=repr(capacity).replace(".", r"\.")):
        LabelMemo(capacity)  # type: ignore[arg-type]


def test_an_episode_with_the_memo_is_the_episode_without_it(monkeypatch: pytest.MonkeyPatch) -> None:
    options = dict(segmentation="learned-v3", codec="autoencoder", teammate_radius=0.4, max_steps=150)
    _, with_memo = random_episode("MAVSN-v0", 3, num_agents=3, **options)
    shipped = LearnedSegmenter.shipped("learned-v3")
    monkeypatch.setattr(shipped, "memo", LabelMemo(0))
    _, without = random_episode("MAVSN-v0", 3, num_agents=3, **options)
    assert with_memo == without

"""Merging only some blocks of a map (what the map channel's receivers do) against a whole merge."""

from __future__ import annotations

import numpy as np
import pytest

from sb3_mavsn.mapping.block_merge import block_peaks
from sb3_mavsn.mapping.semantic_map import MAP_CAP, NUM_CHANNELS, MapFrame, SemanticMap

PATCH = 4


def frame(shape: tuple[int, int]) -> MapFrame:
    return MapFrame.of((0.0, 0.0, 0.05 * shape[0], 0.05 * shape[1]), shape)


def random_map(rng: np.random.Generator, shape: tuple[int, int], density: float = 0.02) -> np.ndarray:
    values = rng.integers(1, MAP_CAP + 1, (NUM_CHANNELS, *shape))
    return np.where(rng.random((NUM_CHANNELS, *shape)) < density, values, 0).astype(np.uint8)


def blocks_with_changes(before: np.ndarray, after: np.ndarray) -> np.ndarray:
    i, j = np.nonzero((before != after).any(axis=0))
    return np.unique((i // PATCH) * -(-before.shape[2] // PATCH) + j // PATCH)


@pytest.mark.parametrize("shape", [(24, 16), (13, 30)])  # whole blocks, and edge blocks cut by the map
def test_merging_the_changed_blocks_gives_the_whole_merge(shape: tuple[int, int]) -> None:
    rng = np.random.default_rng(sum(shape))
    first = random_map(rng, shape)
    second = first.copy()
    hits = rng.random(second.shape) < 0.01
    hits[:, -1, -1] = True  # the far corner: a block the map cuts
    second[hits] = rng.integers(0, MAP_CAP + 1, hits.sum())  # values go up and down
    base = random_map(rng, shape)
    whole, partial = SemanticMap(frame(shape)), SemanticMap(frame(shape))
    for m in (whole, partial):
        m.merge(base)
        m.merge(first)
    whole.merge(second)
    partial.merge_blocks(second, blocks_with_changes(first, second), PATCH)
    np.testing.assert_array_equal(partial.data, whole.data)
    np.testing.assert_array_equal(partial.present, whole.present)


def test_block_peaks_are_per_channel_maxima_inside_the_blocks() -> None:
    m = np.zeros((NUM_CHANNELS, 10, 9), dtype=np.uint8)
    m[3, 9, 8] = 2  # the cut corner block, index 2 * 3 + 2
    m[5, 0, 0] = 4  # block 0
    m[6, 5, 5] = 1  # block 4, not asked for
    peaks = block_peaks(m, np.array([0, 8]), PATCH)
    assert peaks[3] == 2 and peaks[5] == 4 and peaks[6] == 0 and peaks.sum() == 6


def test_merge_blocks_refuses_values_above_cap_blocks_outside_the_grid_and_other_arrays() -> None:
    target = SemanticMap(frame((8, 8)))
    bad = np.zeros((NUM_CHANNELS, 8, 8), dtype=np.uint8)
    bad[2, 7, 7] = MAP_CAP + 1
    with pytest.raises(ValueError, match=f"values up to {MAP_CAP + 1}"):
        target.merge_blocks(bad, np.array([3]), PATCH)
    assert not target.data.any()  # nothing was merged
    target.merge_blocks(bad, np.array([0]), PATCH)  # the bad cell is not in block 0
    with pytest.raises(ValueError, match=r"blocks \[4\]; expected flat indices in 0..3"):
        target.merge_blocks(bad, np.array([4]), PATCH)
    with pytest.raises(ValueError, match="expected a uint8 array of shape"):
        target.merge_blocks(bad[:, :4], np.array([0]), PATCH)

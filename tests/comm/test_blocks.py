"""The block kernels of the map channel (sb3_mavsn.comm.blocks) against plain numpy."""

from __future__ import annotations

import numpy as np
import pytest

from sb3_mavsn.comm.blocks import gather_block_rows, scatter_block_rows, update_changed_blocks

PATCH = 4


def padded(semantic_map: np.ndarray, blocks: tuple[int, int]) -> np.ndarray:
    out = np.zeros((semantic_map.shape[0], blocks[0] * PATCH, blocks[1] * PATCH), dtype=semantic_map.dtype)
    out[:, : semantic_map.shape[1], : semantic_map.shape[2]] = semantic_map
    return out


def numpy_rows(semantic_map: np.ndarray, changed: np.ndarray, blocks: tuple[int, int]) -> np.ndarray:
    """Block rows ``(n, 16 C)`` laid out ``(di, dj, channel)``, the layout of ``block_layout``."""
    bi, bj = np.divmod(changed, blocks[1])
    cells = padded(semantic_map, blocks).reshape(semantic_map.shape[0], blocks[0], PATCH, blocks[1], PATCH)
    return cells[:, bi, :, bj, :].transpose(0, 2, 3, 1).reshape(len(changed), -1)


@pytest.mark.parametrize("shape", [(5, 16, 24), (3, 13, 10), (88, 40, 40), (2, 3, 5)])
def test_changed_blocks_are_the_blocks_with_a_changed_cell(shape: tuple[int, int, int]) -> None:
    rng = np.random.default_rng(sum(shape))
    blocks = (-(-shape[1] // PATCH), -(-shape[2] // PATCH))
    before = np.where(rng.random(shape) < 0.2, rng.integers(1, 256, shape), 0).astype(np.uint8)
    after = before.copy()
    hits = rng.random(shape) < 0.003
    hits.flat[-1] = True  # the last cell (after the last whole 8-byte word when the size is not a multiple of 8)
    after[hits] = after[hits] + 1
    changed_cells = (after != before).any(axis=0)
    i, j = np.nonzero(changed_cells)
    expected = np.unique((i // PATCH) * blocks[1] + j // PATCH)
    previous = before.copy()
    assert np.array_equal(update_changed_blocks(after, previous, PATCH), expected)
    assert np.array_equal(previous, after)  # the sender's copy is brought up to date
    assert len(update_changed_blocks(after, previous, PATCH)) == 0


@pytest.mark.parametrize("shape", [(5, 16, 24), (3, 13, 10), (6, 3, 5), (4, 1, 3)])  # planes of 8k, ragged, < 8 cells
def test_changed_blocks_of_some_channels_compare_only_those(shape: tuple[int, int, int]) -> None:
    rng = np.random.default_rng(sum(shape) + 1)
    blocks = (-(-shape[1] // PATCH), -(-shape[2] // PATCH))
    before = np.where(rng.random(shape) < 0.3, rng.integers(1, 256, shape), 0).astype(np.uint8)
    after = before.copy()
    after[:, -1, -1] += 1  # every channel's last cell
    after[:, 0, 0] += 1  # and first
    channels = np.array([0, shape[0] - 2])
    changed_cells = (after[channels] != before[channels]).any(axis=0)
    i, j = np.nonzero(changed_cells)
    expected = np.unique((i // PATCH) * blocks[1] + j // PATCH)
    previous = before.copy()
    assert np.array_equal(update_changed_blocks(after, previous, PATCH, channels), expected)
    np.testing.assert_array_equal(previous[channels], after[channels])  # those channels brought up to date
    others = np.setdiff1d(np.arange(shape[0]), channels)
    np.testing.assert_array_equal(previous[others], before[others])  # the others not even read


@pytest.mark.parametrize("shape", [(88, 16, 16), (3, 13, 10)])
def test_rows_gathered_and_scattered_match_the_numpy_layout(shape: tuple[int, int, int]) -> None:
    rng = np.random.default_rng(7)
    blocks = (-(-shape[1] // PATCH), -(-shape[2] // PATCH))
    semantic_map = rng.integers(0, 256, shape).astype(np.uint8)
    scale = rng.uniform(1, 255, shape[0]).astype(np.float32)
    changed = np.array(sorted(rng.choice(blocks[0] * blocks[1], 5, replace=False)))
    rows = gather_block_rows(semantic_map, changed, PATCH, scale)
    expected = numpy_rows(semantic_map, changed, blocks) / np.tile(scale, PATCH * PATCH)
    assert rows.dtype == np.float32 and np.array_equal(rows, expected.astype(np.float32))
    target = np.zeros((shape[0], blocks[0] * PATCH, blocks[1] * PATCH), dtype=np.uint8)
    scatter_block_rows(target, numpy_rows(semantic_map, changed, blocks), changed, PATCH)
    mask = np.zeros(blocks[0] * blocks[1], dtype=bool)
    mask[changed] = True
    in_changed = np.kron(mask.reshape(blocks), np.ones((PATCH, PATCH), dtype=bool)).astype(bool)
    assert np.array_equal(target[:, in_changed], padded(semantic_map, blocks)[:, in_changed])
    assert not target[:, ~in_changed].any()


def test_changed_blocks_refuse_maps_they_cannot_compare_or_update() -> None:
    a = np.zeros((2, 8, 8), dtype=np.uint8)
    with pytest.raises(ValueError, match=r"uint8 \(2, 8, 8\) and uint8 \(2, 8, 4\)"):
        update_changed_blocks(a, np.zeros((2, 8, 4), dtype=np.uint8), PATCH)
    with pytest.raises(ValueError, match="expected two uint8"):
        update_changed_blocks(a.astype(np.int16), a.astype(np.int16), PATCH)
    with pytest.raises(ValueError, match="C-contiguous"):
        update_changed_blocks(a, np.zeros((2, 8, 16), dtype=np.uint8)[:, :, ::2], PATCH)
    shifted = np.zeros(2 * 8 * 8 + 1, dtype=np.uint8)[1:].reshape(2, 8, 8)  # a view one byte off alignment
    shifted[1, 5, 6] = 3
    assert list(update_changed_blocks(shifted, a, PATCH)) == [1 * 2 + 1] and a[1, 5, 6] == 3

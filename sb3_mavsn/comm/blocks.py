"""Numba kernels that move a map's blocks in and out of the autoencoder's row layout in place.

:class:`~sb3_mavsn.comm.autoencoder.MapLink` codes only the blocks that changed since its last
message. These kernels find those blocks while updating the sender's copy of its map (one pass,
eight cells per comparison), gather the changed blocks' rows for the encoder, and write decoded
rows back into the receiver's map, so that no whole map is compared, padded or copied per
message (that took most of the channel's time). A block is ``patch x patch`` cells of every
channel; its row is laid out ``(di * patch + dj) * channels + channel``
(:func:`~sb3_mavsn.comm.autoencoder.block_layout`).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _mark_changed(
    current: np.ndarray,
    previous: np.ndarray,
    current_words: np.ndarray,
    previous_words: np.ndarray,
    width: int,
    plane: int,
    patch: int,
    cols: int,
    flags: np.ndarray,
    starts: np.ndarray,
    stops: np.ndarray,
) -> None:
    # ``*_words`` are uint64 views of the first ``8 * len(words)`` bytes of the flat maps; each
    # byte range ``starts[k] .. stops[k]`` is compared eight cells at a time between its ragged ends.
    for k in range(starts.size):
        start, stop = starts[k], stops[k]
        first, last = -(-start // 8), stop // 8  # the whole words inside the range
        if first >= last:
            first = last = stop  # no whole word: cell by cell
        for index in range(start, min(8 * first, stop)):
            _compare_cell(current, previous, index, width, plane, patch, cols, flags)
        for w in range(first, last):
            if current_words[w] != previous_words[w]:
                for index in range(8 * w, 8 * w + 8):
                    _compare_cell(current, previous, index, width, plane, patch, cols, flags)
        for index in range(max(8 * last, start), stop):
            _compare_cell(current, previous, index, width, plane, patch, cols, flags)


@njit(cache=True, inline="always")
def _compare_cell(
    current: np.ndarray, previous: np.ndarray, index: int, width: int, plane: int, patch: int, cols: int, flags
) -> None:
    if current[index] != previous[index]:
        cell = index % plane
        flags[(cell // width) // patch * cols + (cell % width) // patch] = True
        previous[index] = current[index]


def block_grid(shape: tuple[int, int], patch: int) -> tuple[int, int]:
    """Block grid ``(ceil(L / patch), ceil(W / patch))`` of an ``(L, W)``-cell map."""
    return -(-int(shape[0]) // patch), -(-int(shape[1]) // patch)


def update_changed_blocks(
    current: np.ndarray, previous: np.ndarray, patch: int, channels: np.ndarray | None = None
) -> np.ndarray:
    """Flat indices (row-major over the block grid) of the blocks where ``current`` differs from
    ``previous``, sorted; ``previous`` becomes equal to ``current``.

    :param current: uint8 ``(C, L, W)``.
    :param previous: the same shape, uint8, C-contiguous and aligned (it is written in place).
    :param channels: compare only these channels (default all): the caller knows that both maps
        are equal, e.g. both zero, in the others.
    :raises ValueError: for arrays that do not match or a ``previous`` that cannot be written in place.
    """
    if current.shape != previous.shape or current.ndim != 3 or np.uint8 != current.dtype or np.uint8 != previous.dtype:
        raise ValueError(
            f"maps are {current.dtype} {current.shape} and {previous.dtype} {previous.shape}; "
            "expected two uint8 (C, L, W) arrays of one shape"
        )
    if not (previous.flags.c_contiguous and previous.flags.aligned and previous.flags.writeable):
        raise ValueError("previous must be a writeable, C-contiguous, aligned array: it is updated in place")
    blocks = block_grid(current.shape[1:], patch)
    flags = np.zeros(blocks[0] * blocks[1], dtype=np.bool_)
    now, before = np.require(current, requirements="CA").reshape(-1), previous.reshape(-1)
    words = now.size // 8
    width, plane = current.shape[2], current.shape[1] * current.shape[2]
    if channels is None:
        starts, stops = np.zeros(1, dtype=np.int64), np.full(1, now.size, dtype=np.int64)
    else:
        starts = np.asarray(channels, dtype=np.int64) * plane
        stops = starts + plane
    now_words, before_words = now[: 8 * words].view(np.uint64), before[: 8 * words].view(np.uint64)
    _mark_changed(now, before, now_words, before_words, width, plane, patch, blocks[1], flags, starts, stops)
    return np.flatnonzero(flags)


@njit(cache=True)
def _gather(semantic_map: np.ndarray, changed: np.ndarray, cols: int, patch: int, scale: np.ndarray, out: np.ndarray):
    channels, rows, width = semantic_map.shape
    for k in range(changed.size):
        top, left = (changed[k] // cols) * patch, (changed[k] % cols) * patch
        for di in range(patch):
            if top + di >= rows:
                break
            for dj in range(patch):
                if left + dj >= width:
                    break
                base = (di * patch + dj) * channels
                for c in range(channels):
                    out[k, base + c] = np.float32(semantic_map[c, top + di, left + dj]) / scale[c]


def gather_block_rows(semantic_map: np.ndarray, changed: np.ndarray, patch: int, scale: np.ndarray) -> np.ndarray:
    """The encoder's float32 rows ``(len(changed), patch * patch * C)`` of the given blocks:
    ``value / scale[channel]``, cells past the map's edge 0 (the padding of whole blocks).

    :param scale: float32 ``(C,)``, each channel's largest value.
    """
    out = np.zeros((len(changed), patch * patch * semantic_map.shape[0]), dtype=np.float32)
    cols = block_grid(semantic_map.shape[1:], patch)[1]
    _gather(semantic_map, changed.astype(np.int64), cols, patch, scale.astype(np.float32), out)
    return out


@njit(cache=True)
def _scatter(target: np.ndarray, rows: np.ndarray, changed: np.ndarray, cols: int, patch: int) -> None:
    channels = target.shape[0]
    for k in range(changed.size):
        top, left = (changed[k] // cols) * patch, (changed[k] % cols) * patch
        for di in range(patch):
            for dj in range(patch):
                base = (di * patch + dj) * channels
                for c in range(channels):
                    target[c, top + di, left + dj] = rows[k, base + c]


def scatter_block_rows(target: np.ndarray, rows: np.ndarray, changed: np.ndarray, patch: int) -> None:
    """Write uint8 block rows into a map padded to whole blocks, uint8 ``(C, rows * patch, cols * patch)``."""
    _scatter(target, rows, changed.astype(np.int64), target.shape[2] // patch, patch)

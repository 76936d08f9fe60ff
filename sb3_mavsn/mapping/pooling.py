"""Block max-pooling of channel-first uint8 maps (the policy sees 0.5 m cells, not 5 cm)."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _max_pool(src: np.ndarray, block: int, channels: np.ndarray, out: np.ndarray) -> None:
    # Row by row into one output row: every source row is read once, in order, and the inner
    # ``max`` over a block's columns (no branch) lets LLVM vectorise; ~4x the cell-by-cell loop.
    _, rows, cols = out.shape
    for c in channels:
        for i in range(rows):
            acc = out[c, i]
            acc[:] = 0
            for di in range(block):
                row = src[c, i * block + di]
                for j in range(cols):
                    best = acc[j]
                    for dj in range(block):
                        best = max(best, row[j * block + dj])
                    acc[j] = best


def max_pool(maps: np.ndarray, block: int, channels: np.ndarray | None = None) -> np.ndarray:
    """Max over ``block x block`` cells of a uint8 ``(C, L, W)`` map; ``L`` and ``W`` must divide.

    :param channels: the channels to pool (default all); the others are known to be zero and
        come out zero without being read.
    :raises ValueError: for another dtype or rank, or sides that ``block`` does not divide.
    """
    if maps.dtype != np.uint8 or maps.ndim != 3:
        raise ValueError(f"maps is a {maps.dtype} array of shape {maps.shape}; expected uint8 (C, L, W)")
    if block < 1 or maps.shape[1] % block or maps.shape[2] % block:
        raise ValueError(f"block {block!r} does not divide the map sides {maps.shape[1:]}")
    shape = (maps.shape[0], maps.shape[1] // block, maps.shape[2] // block)
    if channels is None:
        out, channels = np.empty(shape, dtype=np.uint8), np.arange(maps.shape[0])
    else:
        out = np.zeros(shape, dtype=np.uint8)
    _max_pool(np.ascontiguousarray(maps), block, np.asarray(channels, dtype=np.int64), out)
    return out

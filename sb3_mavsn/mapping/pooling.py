"""Block max-pooling of channel-first uint8 maps (the policy sees 0.5 m cells, not 5 cm)."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _max_pool(src: np.ndarray, block: int, channels: np.ndarray, out: np.ndarray) -> None:
    # Per output row: first the element-wise max of its ``block`` source rows into one full-width
    # row (long unit-stride loops that LLVM vectorises), then the max of each ``block`` columns of
    # that row; 2-2.5x the row-by-row form that took the max over a block's columns per source row.
    _, rows, cols = out.shape
    width = src.shape[2]
    acc = np.empty(width, dtype=np.uint8)
    for c in channels:
        for i in range(rows):
            first = src[c, i * block]
            for x in range(width):
                acc[x] = first[x]
            for di in range(1, block):
                row = src[c, i * block + di]
                for x in range(width):
                    acc[x] = max(acc[x], row[x])
            dst = out[c, i]
            for j in range(cols):
                best = acc[j * block]
                for dj in range(1, block):
                    best = max(best, acc[j * block + dj])
                dst[j] = best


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

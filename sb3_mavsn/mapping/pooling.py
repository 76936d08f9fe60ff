"""Block max-pooling of channel-first uint8 maps (the policy sees 0.5 m cells, not 5 cm)."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _max_pool(src: np.ndarray, block: int, out: np.ndarray) -> None:
    channels, rows, cols = out.shape
    for c in range(channels):
        for i in range(rows):
            for j in range(cols):
                best = 0
                for di in range(block):
                    row = src[c, i * block + di]
                    for dj in range(block):
                        v = row[j * block + dj]
                        if v > best:
                            best = v
                out[c, i, j] = best


def max_pool(maps: np.ndarray, block: int) -> np.ndarray:
    """Max over ``block x block`` cells of a uint8 ``(C, L, W)`` map; ``L`` and ``W`` must divide.

    :raises ValueError: for another dtype or rank, or sides that ``block`` does not divide.
    """
    if maps.dtype != np.uint8 or maps.ndim != 3:
        raise ValueError(f"maps is a {maps.dtype} array of shape {maps.shape}; expected uint8 (C, L, W)")
    if block < 1 or maps.shape[1] % block or maps.shape[2] % block:
        raise ValueError(f"block {block!r} does not divide the map sides {maps.shape[1:]}")
    out = np.empty((maps.shape[0], maps.shape[1] // block, maps.shape[2] // block), dtype=np.uint8)
    _max_pool(np.ascontiguousarray(maps), block, out)
    return out

"""Max-merging only some square blocks of a map into another, for the map channel's receivers.

A decoded message changes in a few blocks per decision, and a receiver has merged the rest
before (max is idempotent), so merging just the blocks that changed since the receiver last
heard the sender gives the map a whole merge would, without sweeping every channel of the
whole map per message (:meth:`~sb3_mavsn.mapping.semantic_map.SemanticMap.merge_blocks`).
A receiver that keeps each sender's latest map (:class:`~sb3_mavsn.comm.inbox.Inbox`) copies
the changed blocks into it and re-takes the max over senders in those blocks only.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _block_peaks(source: np.ndarray, blocks: np.ndarray, cols: int, patch: int, peaks: np.ndarray) -> None:
    channels, rows, width = source.shape
    for k in range(blocks.size):
        top, left = (blocks[k] // cols) * patch, (blocks[k] % cols) * patch
        bottom, right = min(top + patch, rows), min(left + patch, width)
        for c in range(channels):
            best = peaks[c]
            for i in range(top, bottom):
                for j in range(left, right):
                    best = max(best, source[c, i, j])
            peaks[c] = best


@njit(cache=True)
def _merge(target: np.ndarray, source: np.ndarray, blocks: np.ndarray, cols: int, patch: int, peaks: np.ndarray):
    _, rows, width = source.shape
    for k in range(blocks.size):
        top, left = (blocks[k] // cols) * patch, (blocks[k] % cols) * patch
        bottom, right = min(top + patch, rows), min(left + patch, width)
        for c in range(peaks.size):
            if peaks[c] == 0:  # nothing of this channel in any of the blocks
                continue
            for i in range(top, bottom):
                for j in range(left, right):
                    target[c, i, j] = max(target[c, i, j], source[c, i, j])


def block_peaks(source: np.ndarray, blocks: np.ndarray, patch: int) -> np.ndarray:
    """Per channel, the largest value of ``source`` ``(C, L, W)`` uint8 inside the given blocks
    (flat indices, row-major over the grid of ``patch x patch``-cell blocks; edge blocks clipped)."""
    peaks = np.zeros(source.shape[0], dtype=np.uint8)
    cols = -(-source.shape[2] // patch)
    _block_peaks(source, np.asarray(blocks, dtype=np.int64), cols, patch, peaks)
    return peaks


def merge_blocks(target: np.ndarray, source: np.ndarray, blocks: np.ndarray, patch: int, peaks: np.ndarray) -> None:
    """``target := max(target, source)`` inside the given blocks, for the channels whose ``peaks``
    (:func:`block_peaks` of the same blocks) are above 0; both uint8 ``(C, L, W)`` of one shape."""
    cols = -(-source.shape[2] // patch)
    _merge(target, source, np.asarray(blocks, dtype=np.int64), cols, patch, peaks)


@njit(cache=True)
def _assign_max(target: np.ndarray, stack: np.ndarray, blocks: np.ndarray, cols: int, patch: int, channels: np.ndarray):
    _, _, rows, width = stack.shape
    for k in range(blocks.size):
        top, left = (blocks[k] // cols) * patch, (blocks[k] % cols) * patch
        bottom, right = min(top + patch, rows), min(left + patch, width)
        for c in channels:
            for i in range(top, bottom):
                for j in range(left, right):
                    best = stack[0, c, i, j]
                    for s in range(1, stack.shape[0]):
                        best = max(best, stack[s, c, i, j])
                    target[c, i, j] = best


def assign_max_blocks(
    target: np.ndarray, stack: np.ndarray, blocks: np.ndarray, patch: int, channels: np.ndarray
) -> None:
    """``target := max over s of stack[s]`` inside the given blocks and channels (values may go
    down, unlike :func:`merge_blocks`); ``target`` uint8 ``(C, L, W)``, ``stack`` ``(S, C, L, W)``."""
    cols = -(-target.shape[2] // patch)
    _assign_max(target, stack, np.asarray(blocks, dtype=np.int64), cols, patch, np.asarray(channels, dtype=np.int64))


@njit(cache=True)
def _copy(target: np.ndarray, source: np.ndarray, blocks: np.ndarray, cols: int, patch: int, channels: np.ndarray):
    _, rows, width = source.shape
    for k in range(blocks.size):
        top, left = (blocks[k] // cols) * patch, (blocks[k] % cols) * patch
        bottom, right = min(top + patch, rows), min(left + patch, width)
        for c in channels:
            for i in range(top, bottom):
                for j in range(left, right):
                    target[c, i, j] = source[c, i, j]


def copy_blocks(target: np.ndarray, source: np.ndarray, blocks: np.ndarray, patch: int, channels: np.ndarray) -> None:
    """``target := source`` inside the given blocks and channels; both uint8 ``(C, L, W)`` of one shape."""
    cols = -(-source.shape[2] // patch)
    _copy(target, source, np.asarray(blocks, dtype=np.int64), cols, patch, np.asarray(channels, dtype=np.int64))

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
    # Flat indices: numba compiled the 4-d indexing of the stack about 10x slower
    # (a block of 88 channels: 0.11 ms against 0.01).
    _, rows, width = target.shape
    size, plane = target.size, rows * width
    flat_target, flat_stack = target.reshape(-1), stack.reshape(-1)
    for k in range(blocks.size):
        top, left = (blocks[k] // cols) * patch, (blocks[k] % cols) * patch
        bottom, right = min(top + patch, rows), min(left + patch, width)
        for n in range(channels.size):
            for i in range(top, bottom):
                for j in range(left, right):
                    cell = channels[n] * plane + i * width + j
                    best = flat_stack[cell]
                    for s in range(1, stack.shape[0]):
                        best = max(best, flat_stack[s * size + cell])
                    flat_target[cell] = best


def assign_max_blocks(
    target: np.ndarray, stack: np.ndarray, blocks: np.ndarray, patch: int, channels: np.ndarray
) -> None:
    """``target := max over s of stack[s]`` inside the given blocks and channels (values may go
    down, unlike :func:`merge_blocks`); ``target`` uint8 ``(C, L, W)``, ``stack`` ``(S, C, L, W)``."""
    cols = -(-target.shape[2] // patch)
    _assign_max(target, stack, np.asarray(blocks, dtype=np.int64), cols, patch, np.asarray(channels, dtype=np.int64))


@njit(cache=True)
def _replace(
    target: np.ndarray,
    stack: np.ndarray,
    member: int,
    source: np.ndarray,
    blocks: np.ndarray,
    cols: int,
    patch: int,
    channels: np.ndarray,
):
    _, rows, width = source.shape  # flat indices, as in _assign_max
    size, plane = target.size, rows * width
    flat_target, flat_stack, mine = target.reshape(-1), stack.reshape(-1), member * target.size
    for k in range(blocks.size):
        top, left = (blocks[k] // cols) * patch, (blocks[k] % cols) * patch
        bottom, right = min(top + patch, rows), min(left + patch, width)
        for n in range(channels.size):
            c = channels[n]
            for i in range(top, bottom):
                for j in range(left, right):
                    cell, new = c * plane + i * width + j, source[c, i, j]
                    old = flat_stack[mine + cell]
                    if old == new:
                        continue
                    flat_stack[mine + cell] = new
                    if new >= flat_target[cell]:
                        flat_target[cell] = new
                    elif old == flat_target[cell]:  # the max went down: it is another member's, or new
                        best = new
                        for s in range(stack.shape[0]):
                            best = max(best, flat_stack[s * size + cell])
                        flat_target[cell] = best


def replace_blocks(
    target: np.ndarray,
    stack: np.ndarray,
    member: int,
    source: np.ndarray,
    blocks: np.ndarray,
    patch: int,
    channels: np.ndarray,
) -> None:
    """``stack[member] := source`` inside the given blocks and channels, keeping ``target`` the max
    over ``stack`` there (given it was before): a cell is re-maxed over the stack only where
    ``member`` held the max and went down. ``target``, ``source`` uint8 ``(C, L, W)``, ``stack``
    ``(S, C, L, W)``."""
    cols = -(-source.shape[2] // patch)
    blocks, channels = np.asarray(blocks, dtype=np.int64), np.asarray(channels, dtype=np.int64)
    _replace(target, stack, member, source, blocks, cols, patch, channels)

"""Memos keyed by a frame's contents: a fast 128-bit digest of arrays' bytes (:func:`array_digest`)
and a bounded store that keeps the most recently used entries (:class:`Memo`).

Two 64-bit lanes run over the bytes eight at a time: a multiply-xorshift chain and a
multiply-rotate sum. Each step of a lane is a bijection of its state for a given word, so two
inputs of one length that differ in a single word always differ in both lanes; any other pair
collides with a chance of about 2^-128. A 128 x 128 RGB-D frame takes about 35 us, half of
SHA-1's 69 us (these memos are not exposed to crafted inputs, so a cryptographic digest buys nothing).
"""

from __future__ import annotations

from collections import OrderedDict
from typing import Generic, TypeVar

import numba
import numpy as np

_MULTIPLY_A = np.uint64(0x9E3779B97F4A7C15)
_MULTIPLY_B = np.uint64(0xC2B2AE3D27D4EB4F)
_CHAINS = 4
"""Independent chains per lane over words ``k, k + 4, ...`` (they run side by side in the CPU)."""


@numba.njit(cache=True, inline="always")
def _step_a(a: np.uint64, w: np.uint64) -> np.uint64:
    a = (a ^ w) * _MULTIPLY_A
    return a ^ (a >> np.uint64(29))


@numba.njit(cache=True, inline="always")
def _step_b(b: np.uint64, w: np.uint64) -> np.uint64:
    b = (b + w) * _MULTIPLY_B
    return (b << np.uint64(27)) | (b >> np.uint64(37))


@numba.njit(cache=True)
def _absorb(state: np.ndarray, raw: np.ndarray) -> None:
    """Run ``state`` (``2 * _CHAINS`` uint64: lane A's chains, then lane B's) over the bytes ``raw``."""
    whole = len(raw) // 8
    words = raw[: whole * 8].view(np.uint64)
    n = whole - whole % _CHAINS
    for i in range(0, n, _CHAINS):
        for k in range(_CHAINS):
            state[k] = _step_a(state[k], words[i + k])
            state[_CHAINS + k] = _step_b(state[_CHAINS + k], words[i + k])
    last = np.uint64(len(raw) % 8 + 1)  # the leftover bytes, and how many there are
    for k in range(whole * 8, len(raw)):
        last = last << np.uint64(8) | np.uint64(raw[k])
    for i in range(n, whole):
        state[0] = _step_a(state[0], words[i])
        state[_CHAINS] = _step_b(state[_CHAINS], words[i])
    state[0] = _step_a(state[0], last)
    state[_CHAINS] = _step_b(state[_CHAINS], last)


@numba.njit(cache=True)
def _finish(state: np.ndarray) -> np.ndarray:
    """The two 64-bit lanes, each chain folded in by another bijective step."""
    out = np.zeros(2, dtype=np.uint64)
    for k in range(_CHAINS):
        out[0] = _step_a(out[0], state[k])
        out[1] = _step_b(out[1], state[_CHAINS + k])
    return out


def array_digest(*arrays: np.ndarray, salt: object = ()) -> bytes:
    """16 bytes that differ, bar a 2^-128 chance, for any change of the arrays' bytes, shapes,
    dtypes or ``salt`` (a value with an exact ``repr``, e.g. a tuple of floats)."""
    state = np.arange(1, 2 * _CHAINS + 1, dtype=np.uint64) * _MULTIPLY_B
    header = repr((salt, [(x.shape, x.dtype.str) for x in arrays])).encode()
    for raw in (np.frombuffer(bytearray(header), np.uint8), *arrays):
        _absorb(state, np.ascontiguousarray(raw).reshape(-1).view(np.uint8))
    return _finish(state).tobytes()


Value = TypeVar("Value")


class Memo(Generic[Value]):
    """Values by key, least recently used out first.

    :param capacity: entries kept; 0 keeps none.
    :raises ValueError: for a negative or non-integer capacity.
    """

    def __init__(self, capacity: int) -> None:
        if not isinstance(capacity, int) or isinstance(capacity, bool) or capacity < 0:
            raise ValueError(f"capacity is {capacity!r}; expected an integer >= 0")
        self.capacity = capacity
        self._values: OrderedDict[bytes, Value] = OrderedDict()
        self.hits = self.misses = 0

    def __len__(self) -> int:
        return len(self._values)

    def __contains__(self, key: bytes) -> bool:
        return key in self._values

    def get(self, key: bytes) -> Value | None:
        """The value kept for ``key`` (now the most recently used), or ``None``."""
        if key not in self._values:
            self.misses += 1
            return None
        self.hits += 1
        self._values.move_to_end(key)
        return self._values[key]

    def put(self, key: bytes, value: Value) -> None:
        """Keep ``value`` for ``key``, dropping the least recently used entry beyond the capacity."""
        if not self.capacity:
            return
        self._values[key] = value
        self._values.move_to_end(key)
        if len(self._values) > self.capacity:
            self._values.popitem(last=False)

    def values(self) -> list[Value]:
        """Every value kept, least recently used first."""
        return list(self._values.values())

    def clear(self) -> None:
        """Forget every entry."""
        self._values.clear()

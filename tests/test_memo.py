"""The frame digest tells apart any two inputs that differ."""

from __future__ import annotations

import numpy as np
import pytest

from sb3_mavsn.memo import array_digest


def test_equal_arrays_give_equal_digests_and_any_change_another() -> None:
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 256, (13, 11, 3), dtype=np.uint8)  # 429 bytes: not whole words
    depth = rng.random((13, 11)).astype(np.float32)
    key = array_digest(rgb, depth, salt=(1.0, 0.5))
    assert array_digest(rgb.copy(), np.ascontiguousarray(depth[:, ::-1][:, ::-1]), salt=(1.0, 0.5)) == key
    seen = {key}
    for position in range(rgb.size):  # every single byte, in the words and in the tail
        changed = rgb.copy().reshape(-1)
        changed[position] ^= 1 << position % 8
        seen.add(array_digest(changed.reshape(rgb.shape), depth, salt=(1.0, 0.5)))
    others = [
        array_digest(rgb, depth, salt=(1.0, 0.25)),
        array_digest(rgb.reshape(11, 13, 3), depth, salt=(1.0, 0.5)),
        array_digest(rgb.view(np.int8), depth, salt=(1.0, 0.5)),
        array_digest(depth, rgb, salt=(1.0, 0.5)),
        array_digest(rgb, salt=(1.0, 0.5)),
    ]
    assert len(seen | set(others)) == rgb.size + 1 + len(others)
    assert len(key) == 16


@pytest.mark.parametrize("length", [0, 1, 7, 8, 9, 31, 32, 33])
def test_zeros_of_different_lengths_differ(length: int) -> None:
    assert array_digest(np.zeros(length, np.uint8)) != array_digest(np.zeros(length + 1, np.uint8))

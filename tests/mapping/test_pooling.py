"""Block max-pooling (sb3_mavsn.mapping.pooling) against numpy's reshape-and-max."""

from __future__ import annotations

import numpy as np
import pytest

from sb3_mavsn.mapping.pooling import max_pool


@pytest.mark.parametrize(("shape", "block"), [((5, 20, 30), 10), ((88, 160, 160), 10), ((3, 6, 4), 2), ((2, 7, 7), 1)])
def test_max_pool_equals_the_numpy_reduction(shape: tuple[int, int, int], block: int) -> None:
    rng = np.random.default_rng(sum(shape))
    maps = np.where(rng.random(shape) < 0.1, rng.integers(1, 256, shape), 0).astype(np.uint8)
    c, rows, cols = shape
    expected = maps.reshape(c, rows // block, block, cols // block, block).max(axis=(2, 4))
    assert np.array_equal(max_pool(maps, block), expected)
    some = np.array([c - 1])
    only = max_pool(maps, block, channels=some)
    assert np.array_equal(only[some], expected[some]) and not only[: c - 1].any() and expected[: c - 1].any()


def test_max_pool_names_what_it_cannot_pool() -> None:
    with pytest.raises(ValueError, match="int64 array of shape"):
        max_pool(np.zeros((2, 4, 4), dtype=np.int64), 2)
    with pytest.raises(ValueError, match=r"block 3 does not divide the map sides \(4, 4\)"):
        max_pool(np.zeros((2, 4, 4), dtype=np.uint8), 3)

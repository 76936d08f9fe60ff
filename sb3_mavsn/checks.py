"""Type checks behind the project's one-line input errors. Python's ``bool`` is an ``int``, so every
check of a count, index or size must exclude it explicitly; these helpers say that once."""

from __future__ import annotations

import numpy as np


def is_int(value: object) -> bool:
    """A Python ``int`` that is not a ``bool`` (for values that end up in JSON records)."""
    return isinstance(value, int) and not isinstance(value, bool)


def is_integer(value: object) -> bool:
    """A Python or numpy integer that is not a ``bool`` (for indices and counts from arrays)."""
    return isinstance(value, int | np.integer) and not isinstance(value, bool)


def is_number(value: object) -> bool:
    """A Python ``int`` or ``float`` that is not a ``bool``."""
    return isinstance(value, int | float) and not isinstance(value, bool)


def is_real(value: object) -> bool:
    """A Python or numpy integer or float that is not a ``bool`` (for coordinates and angles)."""
    return isinstance(value, int | float | np.integer | np.floating) and not isinstance(value, bool)

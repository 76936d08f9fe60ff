"""Semantic label ids shared by the renderer, segmenters and maps.

Label ids ``0 .. 3`` are the structural labels (floor, wall, ceiling, another agent); the
catalog categories follow in catalog order, so category ``c`` has label
``NUM_STRUCTURE_LABELS + c``. ``K`` in the paper's ``K + 2`` map channels is
:data:`NUM_CATEGORIES`.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping
from types import MappingProxyType

from sb3_mavsn.world.categories import CATEGORIES

STRUCTURE_LABELS: tuple[str, ...] = ("Floor", "Wall", "Ceiling", "Agent")
FLOOR_LABEL, WALL_LABEL, CEILING_LABEL, AGENT_LABEL = range(len(STRUCTURE_LABELS))
NUM_STRUCTURE_LABELS = len(STRUCTURE_LABELS)

CATEGORY_NAMES: tuple[str, ...] = tuple(c.name for c in CATEGORIES)
NUM_CATEGORIES = len(CATEGORY_NAMES)
CATEGORY_IDS: Mapping[str, int] = MappingProxyType({name: i for i, name in enumerate(CATEGORY_NAMES)})
"""Category name -> category index (0-based, catalog order)."""

LABEL_NAMES: tuple[str, ...] = STRUCTURE_LABELS + CATEGORY_NAMES
NUM_LABELS = len(LABEL_NAMES)

CATALOG_DIGEST: str = hashlib.sha256(
    repr(
        [LABEL_NAMES] + [(c.name, c.color, c.color_jitter, c.texture, c.size_min, c.size_max) for c in CATEGORIES]
    ).encode()
).hexdigest()[:16]
"""Fingerprint of what a segmenter learns: the labels, and every category's looks and sizes.
Stored beside trained weights, so that weights made for another catalog version are refused."""


def category_label(name: str) -> int:
    """Semantic label id of a catalog category.

    :raises ValueError: if ``name`` is not a catalog category.
    """
    try:
        return NUM_STRUCTURE_LABELS + CATEGORY_IDS[name]
    except KeyError:
        raise ValueError(f"unknown category {name!r}; expected one of the {NUM_CATEGORIES} catalog names") from None

"""Schema of the object-category catalog and the lookup helpers over it.

The catalog data itself lives in :mod:`sb3_mavsn.world.categories`; this module only
defines what one entry means, so the generator, the renderer and the tests share one
vocabulary.

Conventions: sizes are metres as ``(width along x, height along y, depth along z)`` for an
object facing +z; furniture placed against a wall is turned so its depth points into the
room. Colours are sRGB 0-255.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Literal

ROOM_TYPES: tuple[str, ...] = ("Kitchen", "LivingRoom", "Bedroom", "Bathroom")
"""The four iTHOR room types; apartments reuse them for their rooms."""

TEXTURES: tuple[str, ...] = ("plain", "stripes", "checker", "noise", "grain", "dots")
"""Procedural surface patterns the renderer knows (index = texture id)."""

Kind = Literal["furniture", "object"]
ReceptacleKind = Literal["none", "surface", "open"]
FLOOR = "Floor"
"""Pseudo-receptacle name: an object whose ``on`` rule names it stands on the floor."""


def _frozen(mapping: Mapping[str, object] | None) -> Mapping[str, object]:
    return MappingProxyType(dict(mapping or {}))


@dataclass(frozen=True)
class Category:
    """One AI2-THOR object type and the rules that place it in procedural scenes.

    :param name: the AI2-THOR object type, e.g. ``"CounterTop"`` or ``"Mug"``.
    :param kind: ``"furniture"`` stands on the floor and blocks walking; ``"object"`` is
        placed on or in a receptacle (or on the floor, see ``on``).
    :param size_min: smallest ``(width, height, depth)`` in metres.
    :param size_max: largest ``(width, height, depth)`` in metres.
    :param color: base colour (sRGB 0-255) of the category.
    :param color_jitter: per-instance random offset of each channel, at most this much.
    :param texture: one of :data:`TEXTURES`.
    :param rooms: room type -> ``(min_count, max_count)`` instances per room of that type.
    :param on: receptacle category (or :data:`FLOOR`) -> weight, for resting on its top.
    :param inside: open receptacle category -> weight, for standing inside it.
    :param receptacle: ``"surface"`` (things go on its top), ``"open"`` (things go inside
        an open top, poking out above the rim) or ``"none"``.
    :param against_wall: furniture that is placed with its back to a wall.
    :param target: whether the category can be a navigation target.
    """

    name: str
    kind: Kind
    size_min: tuple[float, float, float]
    size_max: tuple[float, float, float]
    color: tuple[int, int, int]
    color_jitter: int = 20
    texture: str = "plain"
    rooms: Mapping[str, tuple[int, int]] = field(default_factory=dict)
    on: Mapping[str, float] = field(default_factory=dict)
    inside: Mapping[str, float] = field(default_factory=dict)
    receptacle: ReceptacleKind = "none"
    against_wall: bool = False
    target: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "rooms", _frozen(self.rooms))
        object.__setattr__(self, "on", _frozen(self.on))
        object.__setattr__(self, "inside", _frozen(self.inside))
        if self.kind not in ("furniture", "object"):
            raise ValueError(f"category {self.name!r}: kind {self.kind!r} is not 'furniture' or 'object'")
        if self.texture not in TEXTURES:
            raise ValueError(f"category {self.name!r}: texture {self.texture!r} is not one of {TEXTURES}")
        if self.receptacle not in ("none", "surface", "open"):
            raise ValueError(f"category {self.name!r}: receptacle {self.receptacle!r} is not none/surface/open")
        for room in self.rooms:
            if room not in ROOM_TYPES:
                raise ValueError(f"category {self.name!r}: room type {room!r} is not one of {ROOM_TYPES}")
        for lo, hi in zip(self.size_min, self.size_max, strict=False):
            if not 0 < lo <= hi:
                raise ValueError(
                    f"category {self.name!r}: size range {self.size_min}..{self.size_max} is not positive and ordered"
                )
        if self.kind == "object" and not (self.on or self.inside):
            raise ValueError(f"category {self.name!r}: an object needs an 'on' or 'inside' rule")

    @property
    def texture_id(self) -> int:
        """Index of :attr:`texture` in :data:`TEXTURES` (what the renderer uses)."""
        return TEXTURES.index(self.texture)

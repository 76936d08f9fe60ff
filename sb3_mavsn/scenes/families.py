"""The two scene families and their train/test splits; :func:`load_scene` is the entry point.

- ``rooms`` (iTHOR-style): 120 single rooms, indices 0-29 kitchens, 30-59 living rooms,
  60-89 bedrooms, 90-119 bathrooms (as FloorPlan1-30, 201-230, 301-330, 401-430). Within each
  type the first 20 are training scenes and the last 10 test scenes.
- ``apartments`` (RoboTHOR-style): 75 apartments made of 15 wall layouts with 5 furnishing
  variants each (as Train1_1 .. Train12_5 and Val1_1 .. Val3_5): indices 0-59 (layouts 0-11)
  train, 60-74 (layouts 12-14) test.

A scene is a pure function of (family, index); generated scenes are cached in memory.

Beyond the splits, :func:`generated_scene` draws further scenes from the same generator with
seeds outside those of the family's scenes (split ``"generated"``): never a train or test
scene, they give the learned segmenter many more object instances to learn from than the
train split's 80 rooms and 60 apartments hold.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

from sb3_mavsn.checks import is_integer
from sb3_mavsn.scenes.generate import generate_apartment, generate_room
from sb3_mavsn.world.catalog import ROOM_TYPES
from sb3_mavsn.world.model import Scene

SPLITS = ("train", "test")
GENERATED = "generated"
"""Name of the open-ended pool of :func:`generated_scene` scenes (not a split of the family)."""
_ROOMS_PER_TYPE = 30
_TRAIN_ROOMS_PER_TYPE = 20
_VARIANTS = 5
_FAMILY_SEEDS = {"rooms": 20_211_001, "apartments": 20_211_002}
_GENERATED_SEEDS = {"rooms": 30_211_001, "apartments": 30_211_002}
"""Seed bases of :func:`generated_scene`: ``base * 10**7 + k`` never equals a seed of the family's own scenes."""


@dataclass(frozen=True)
class FamilySpec:
    """Static facts about one scene family."""

    name: str
    num_scenes: int
    camera_height: float
    """Camera height above the floor in metres (iTHOR agent 1.5, LoCoBot 0.9)."""
    train: tuple[int, ...]
    test: tuple[int, ...]

    def split(self, split: str) -> tuple[int, ...]:
        """Scene indices of ``split`` (``"train"`` or ``"test"``)."""
        if split not in SPLITS:
            raise ValueError(f"split {split!r} is not one of {SPLITS}")
        return self.train if split == "train" else self.test


FAMILIES: dict[str, FamilySpec] = {
    "rooms": FamilySpec(
        "rooms",
        _ROOMS_PER_TYPE * len(ROOM_TYPES),
        1.5,
        train=tuple(i for i in range(120) if i % _ROOMS_PER_TYPE < _TRAIN_ROOMS_PER_TYPE),
        test=tuple(i for i in range(120) if i % _ROOMS_PER_TYPE >= _TRAIN_ROOMS_PER_TYPE),
    ),
    "apartments": FamilySpec("apartments", 75, 0.9, train=tuple(range(60)), test=tuple(range(60, 75))),
}


def family_spec(family: str) -> FamilySpec:
    """The :class:`FamilySpec` of ``family``.

    :raises ValueError: for an unknown family name.
    """
    try:
        return FAMILIES[family]
    except KeyError:
        raise ValueError(f"unknown scene family {family!r}; expected one of {sorted(FAMILIES)}") from None


def room_type_of(index: int) -> str:
    """Room type of scene ``index`` of the ``rooms`` family."""
    return ROOM_TYPES[index // _ROOMS_PER_TYPE]


def scene_split(family: str, index: int) -> str:
    """``"train"`` or ``"test"`` for scene ``index`` of ``family``."""
    spec = family_spec(family)
    _check_index(spec, index)
    return "train" if index in spec.train else "test"


def _check_index(spec: FamilySpec, index: int) -> None:
    if not is_integer(index) or not 0 <= index < spec.num_scenes:
        raise ValueError(f"scene index {index!r} is out of range for {spec.name!r}: expected 0..{spec.num_scenes - 1}")


def load_scene(family: str, index: int) -> Scene:
    """Generate (or fetch from the cache) scene ``index`` of ``family``.

    :raises ValueError: for an unknown family or an index out of range.
    """
    _check_index(family_spec(family), index)
    return _generate(family, int(index))


@lru_cache(maxsize=256)
def _generate(family: str, index: int) -> Scene:
    spec = FAMILIES[family]
    seed = _FAMILY_SEEDS[family]
    if family == "rooms":
        return generate_room(family, index, room_type_of(index), seed * 1000 + index, spec.camera_height)
    layout = index // _VARIANTS
    return generate_apartment(family, index, seed * 1000 + layout, seed * 100_000 + index, spec.camera_height)


def generated_scene(family: str, k: int) -> Scene:
    """Scene ``k`` (0, 1, ...) of ``family``'s generator outside its train and test scenes (not cached).

    Rooms cycle over the room types; every generated apartment has a wall layout of its own.
    Its :attr:`~sb3_mavsn.world.model.Scene.index` is ``num_scenes + k``, so it is never
    mistaken for a scene of the family.

    :raises ValueError: for an unknown family or a negative or non-integer ``k``.
    """
    spec = family_spec(family)
    if not is_integer(k) or k < 0:
        raise ValueError(f"generated scene {k!r} is invalid: expected an integer >= 0")
    seed = _GENERATED_SEEDS[family] * 10**7 + int(k)
    index = spec.num_scenes + int(k)
    if family == "rooms":
        return generate_room(family, index, ROOM_TYPES[int(k) % len(ROOM_TYPES)], seed, spec.camera_height)
    return generate_apartment(family, index, seed, seed + 5 * 10**6, spec.camera_height)


def clear_scene_cache() -> None:
    """Forget every generated scene (the next :func:`load_scene` regenerates it)."""
    _generate.cache_clear()

"""Consistency checks of the category catalog the procedural house generator relies on."""

from __future__ import annotations

import math

import pytest

from sb3_mavsn.world.catalog import FLOOR, ROOM_TYPES, TEXTURES, Category
from sb3_mavsn.world.categories import CATEGORIES, CATEGORY_BY_NAME, KNOWN_TARGETS, UNKNOWN_TARGETS

ROBOTHOR_TARGETS = frozenset(
    {
        "AlarmClock",
        "Apple",
        "BaseballBat",
        "BasketBall",
        "Bowl",
        "GarbageCan",
        "HousePlant",
        "Laptop",
        "Mug",
        "SprayBottle",
        "Television",
        "Vase",
    }
)

# AI2-THOR object types (iTHOR and ProcTHOR) that the catalog may draw its names from.
THOR_OBJECT_TYPES = frozenset(
    {
        "AlarmClock",
        "AluminumFoil",
        "Apple",
        "ArmChair",
        "BaseballBat",
        "BasketBall",
        "Bathtub",
        "BathtubBasin",
        "Bed",
        "Blinds",
        "Book",
        "Boots",
        "Bottle",
        "Bowl",
        "Box",
        "Bread",
        "ButterKnife",
        "Cabinet",
        "Candle",
        "CD",
        "CellPhone",
        "Chair",
        "Cloth",
        "CoffeeMachine",
        "CoffeeTable",
        "CounterTop",
        "CreditCard",
        "Cup",
        "Curtains",
        "Desk",
        "DeskLamp",
        "Desktop",
        "DiningTable",
        "DishSponge",
        "DogBed",
        "Drawer",
        "Dresser",
        "Egg",
        "Faucet",
        "FloorLamp",
        "Footstool",
        "Fork",
        "Fridge",
        "GarbageBag",
        "GarbageCan",
        "HandTowel",
        "HandTowelHolder",
        "HousePlant",
        "Kettle",
        "KeyChain",
        "Knife",
        "Ladle",
        "Laptop",
        "LaundryHamper",
        "Lettuce",
        "LightSwitch",
        "Microwave",
        "Mirror",
        "Mug",
        "Newspaper",
        "Ottoman",
        "Painting",
        "Pan",
        "PaperTowelRoll",
        "Pen",
        "Pencil",
        "PepperShaker",
        "Pillow",
        "Plate",
        "Plunger",
        "Poster",
        "Pot",
        "Potato",
        "RemoteControl",
        "RoomDecor",
        "Safe",
        "SaltShaker",
        "ScrubBrush",
        "Shelf",
        "ShelvingUnit",
        "ShowerCurtain",
        "ShowerDoor",
        "ShowerGlass",
        "ShowerHead",
        "SideTable",
        "Sink",
        "SinkBasin",
        "SoapBar",
        "SoapBottle",
        "Sofa",
        "Spatula",
        "Spoon",
        "SprayBottle",
        "Statue",
        "Stool",
        "StoveBurner",
        "StoveKnob",
        "TableTopDecor",
        "TeddyBear",
        "Television",
        "TennisRacket",
        "TissueBox",
        "Toaster",
        "Toilet",
        "ToiletPaper",
        "ToiletPaperHanger",
        "Tomato",
        "Towel",
        "TowelHolder",
        "TVStand",
        "VacuumCleaner",
        "Vase",
        "Watch",
        "WateringCan",
        "Window",
        "WineBottle",
    }
)

# Side lengths (metres) of the rectangular rooms the generator builds, per room type.
ROOM_SIDES = {"Bathroom": (2.5, 4.0), "Bedroom": (3.5, 6.0), "Kitchen": (4.0, 7.0), "LivingRoom": (4.5, 8.0)}

MIN_VISIBLE_SIZE = 0.06
TARGETS = frozenset(c.name for c in CATEGORIES if c.target)
FURNITURE = tuple(c for c in CATEGORIES if c.kind == "furniture")
OBJECTS = tuple(c for c in CATEGORIES if c.kind == "object")


def _receptacles(cat: Category) -> dict[str, str]:
    """Receptacle name -> required receptacle kind, over ``cat``'s ``on`` and ``inside`` rules."""
    return {**{name: "surface" for name in cat.on}, **{name: "open" for name in cat.inside}}


def _can_appear(name: str, room: str) -> bool:
    return name == FLOOR or room in CATEGORY_BY_NAME[name].rooms


def _guaranteed(name: str, room: str) -> bool:
    return name == FLOOR or CATEGORY_BY_NAME[name].rooms.get(room, (0, 0))[0] >= 1


def _targets_in(room: str, split: frozenset[str], *, guaranteed: bool = False) -> set[str]:
    lowest = 1 if guaranteed else 0
    return {c.name for c in CATEGORIES if c.name in split and room in c.rooms and c.rooms[room][0] >= lowest}


def test_catalog_size_and_unique_thor_names() -> None:
    names = [c.name for c in CATEGORIES]
    assert len(names) >= 60
    assert len(set(names)) == len(names)
    assert set(names) <= THOR_OBJECT_TYPES, sorted(set(names) - THOR_OBJECT_TYPES)
    assert dict(CATEGORY_BY_NAME) == {c.name: c for c in CATEGORIES}


def test_furniture_comes_before_objects() -> None:
    kinds = [c.kind for c in CATEGORIES]
    assert FURNITURE and OBJECTS
    assert kinds == ["furniture"] * len(FURNITURE) + ["object"] * len(OBJECTS)


def test_robothor_targets_present() -> None:
    for name in ROBOTHOR_TARGETS:
        assert name in CATEGORY_BY_NAME, name
        assert CATEGORY_BY_NAME[name].target, name


def test_known_unknown_split_partitions_targets() -> None:
    assert len(TARGETS) >= 30
    assert UNKNOWN_TARGETS <= TARGETS
    assert KNOWN_TARGETS | UNKNOWN_TARGETS == TARGETS
    assert not KNOWN_TARGETS & UNKNOWN_TARGETS
    assert 0.25 <= len(UNKNOWN_TARGETS) / len(TARGETS) <= 0.45
    assert ROBOTHOR_TARGETS <= KNOWN_TARGETS


@pytest.mark.parametrize("room", ROOM_TYPES)
def test_each_room_offers_both_splits(room: str) -> None:
    assert len(_targets_in(room, KNOWN_TARGETS)) >= 8
    assert len(_targets_in(room, UNKNOWN_TARGETS)) >= 6
    # Some of each split are always there, so a task rarely runs short of targets.
    assert len(_targets_in(room, KNOWN_TARGETS, guaranteed=True)) >= 3
    assert len(_targets_in(room, UNKNOWN_TARGETS, guaranteed=True)) >= 2


@pytest.mark.parametrize("cat", OBJECTS, ids=lambda c: c.name)
def test_object_receptacles_are_valid(cat: Category) -> None:
    for name, kind in _receptacles(cat).items():
        if name == FLOOR:
            assert kind == "surface", f"{cat.name}: the floor is an 'on' receptacle"
            continue
        assert name in CATEGORY_BY_NAME, f"{cat.name}: unknown receptacle {name!r}"
        receptacle = CATEGORY_BY_NAME[name]
        assert receptacle.kind == "furniture", f"{cat.name}: receptacle {name} is not furniture"
        assert receptacle.receptacle == kind, f"{cat.name}: {name} is not a {kind!r} receptacle"
        assert set(receptacle.rooms) & set(cat.rooms), f"{cat.name}: {name} shares no room type with it"
    assert all(w > 0 for w in (*cat.on.values(), *cat.inside.values())), cat.name


@pytest.mark.parametrize("cat", OBJECTS, ids=lambda c: c.name)
def test_objects_can_be_placed_in_every_room_they_list(cat: Category) -> None:
    receptacles = _receptacles(cat)
    for room, (lo, _) in cat.rooms.items():
        assert any(_can_appear(name, room) for name in receptacles), f"{cat.name}: no receptacle in {room}"
        if lo >= 1:
            assert any(_guaranteed(name, room) for name in receptacles), f"{cat.name}: no sure receptacle in {room}"


@pytest.mark.parametrize("cat", OBJECTS, ids=lambda c: c.name)
def test_objects_fit_their_receptacles(cat: Category) -> None:
    for name in _receptacles(cat):
        if name == FLOOR:
            continue
        receptacle = CATEGORY_BY_NAME[name]
        for obj_size, rec_size in ((cat.size_min, receptacle.size_min), (cat.size_max, receptacle.size_max)):
            obj_foot = sorted((obj_size[0], obj_size[2]))
            rec_foot = sorted((rec_size[0], rec_size[2]))
            assert all(o <= r for o, r in zip(obj_foot, rec_foot, strict=True)), f"{cat.name} does not fit on/in {name}"


def test_targets_are_findable() -> None:
    for name in TARGETS:
        cat = CATEGORY_BY_NAME[name]
        assert cat.rooms, name
        assert cat.kind == "furniture" or cat.on, f"{name} only ever appears inside something"


def test_field_ranges() -> None:
    for cat in CATEGORIES:
        assert cat.rooms, f"{cat.name} appears in no room type"
        for lo, hi in cat.rooms.values():
            assert 0 <= lo <= hi and hi >= 1, cat.name
        assert all(0 <= ch <= 255 for ch in cat.color), cat.name
        assert 0 <= cat.color_jitter <= 60, cat.name
        if cat.kind == "furniture":
            assert not cat.on and not cat.inside, f"{cat.name}: furniture stands on the floor"
        else:
            assert not cat.against_wall, cat.name
            assert min(cat.size_min) >= MIN_VISIBLE_SIZE - 1e-9, f"{cat.name} is too small to see"


@pytest.mark.parametrize("room", ROOM_TYPES)
def test_furniture_leaves_walking_space(room: str) -> None:
    lo_side, hi_side = ROOM_SIDES[room]
    mean_area = ((lo_side + hi_side) / 2) ** 2
    expected = guaranteed = wall = 0.0
    for cat in FURNITURE:
        if room not in cat.rooms:
            continue
        lo, hi = cat.rooms[room]
        mean_foot = (cat.size_min[0] + cat.size_max[0]) / 2 * (cat.size_min[2] + cat.size_max[2]) / 2
        expected += (lo + hi) / 2 * mean_foot
        guaranteed += lo * cat.size_max[0] * cat.size_max[2]
        if cat.against_wall:
            wall += lo * cat.size_max[0]
    assert expected <= 0.25 * mean_area, f"{room}: furniture covers {expected / mean_area:.0%} of an average room"
    assert guaranteed <= 0.4 * lo_side**2, f"{room}: the sure furniture crowds the smallest room"
    assert wall <= 0.6 * 4 * lo_side, f"{room}: the sure wall furniture does not fit along the smallest room's walls"


@pytest.mark.parametrize("room", ROOM_TYPES)
def test_rooms_are_well_stocked(room: str) -> None:
    furniture = [c for c in FURNITURE if room in c.rooms]
    objects = [c for c in OBJECTS if room in c.rooms]
    assert len(furniture) >= (4 if room == "Bathroom" else 6), room
    assert len(objects) >= (10 if room == "Bathroom" else 15), room
    assert any(c.receptacle == "surface" and c.rooms[room][0] >= 1 for c in furniture), room


def test_colours_do_not_identify_targets() -> None:
    for name in TARGETS:
        color = CATEGORY_BY_NAME[name].color
        nearest = min(math.dist(color, other.color) for other in CATEGORIES if other.name != name)
        assert nearest <= 60, f"{name}'s colour is unlike every other category"


@pytest.mark.parametrize(
    ("overrides", "culprit"),
    [
        ({"texture": "marble"}, "marble"),
        ({"rooms": {"Garage": (0, 1)}}, "Garage"),
        ({"kind": "plant"}, "plant"),
        ({"size_min": (0.2, 0.1, 0.1)}, "size"),
        ({"on": {}}, "'on' or 'inside'"),
    ],
)
def test_schema_rejects_bad_entries(overrides: dict[str, object], culprit: str) -> None:
    fields: dict[str, object] = {
        "name": "Bad",
        "kind": "object",
        "size_min": (0.1, 0.1, 0.1),
        "size_max": (0.1, 0.1, 0.1),
        "color": (1, 2, 3),
        "on": {FLOOR: 1.0},
    }
    fields.update(overrides)
    with pytest.raises(ValueError, match=culprit):
        Category(**fields)  # type: ignore[arg-type]


def test_textures_are_in_use() -> None:
    assert {c.texture for c in CATEGORIES} == set(TEXTURES)

"""The object-category catalog: every AI2-THOR object type the procedural houses use.

Each entry is a :class:`~sb3_mavsn.world.catalog.Category` (see there for the meaning of the
fields). Furniture comes first, then objects; the order is part of the interface because
category ids and semantic labels derive from it, so append new categories at the end of
their group only when a version bump of the scene data is acceptable.

Modelling choices
-----------------
* Everything is a box. Thin things (Pen, CreditCard, Plate, Knife...) are thickened to at
  least 0.06 m in every dimension so they still cover a few pixels of a 128x128 image from
  under a metre away.
* ``StoveBurner`` stands for the whole free-standing stove (THOR splits it into burners and
  knobs on a counter); ``ShelvingUnit`` is the floor-standing open shelf (THOR's ``Shelf``
  is one board of it, so it is not used). Wall-mounted types (Painting, Mirror, TowelHolder,
  ToiletPaperHanger...) and closed containers (Cabinet, Drawer) are left out.
* Objects rest only on furniture or the floor, never on other objects, so ``on`` names
  ``"surface"`` furniture or :data:`~sb3_mavsn.world.catalog.FLOOR` and ``inside`` names
  ``"open"`` furniture. Every room type an object lists has at least one of its receptacles,
  and a guaranteed object (``min_count >= 1``) always has a guaranteed receptacle there.
* Colours overlap on purpose: Apple/Tomato/Plunger are red, Mug/Cup/Bowl/Plate and
  ToiletPaper/PaperTowelRoll/TissueBox/Candle are white-ish, the wooden furniture and Box/
  Bread/Potato/TeddyBear are browns, and the electronics are near-black, so colour alone
  does not segment the scene.

Targets and the known/unknown split
-----------------------------------
39 categories are navigation targets. All 12 RoboTHOR ObjectNav targets (AlarmClock,
Apple, BaseballBat, BasketBall, Bowl, GarbageCan, HousePlant, Laptop, Mug, SprayBottle,
Television, Vase) and the four that ProcTHOR ObjectNav adds (Bed, Chair, Sofa, Toilet) are
*known*, so a policy trained here can be evaluated on the standard target lists; Fridge,
Microwave, Plate, Book, CellPhone, RemoteControl, SoapBottle, ToiletPaper and Towel
complete the 25 known targets.

The 14 *unknown* targets (:data:`UNKNOWN_TARGETS`, about a third) never appear as training
targets; they measure generalisation to unseen categories. Every room type has at least six
of them, and they mix sizes and placements. Each is chosen as follows:

* ``Cup`` (small, every room): a near-twin of the known Mug and Bowl, white-ish.
* ``Candle`` (small, every room): ivory decor on tables and shelves everywhere.
* ``TissueBox`` (small, every room): a patterned box on nightstands, tables and toilets.
* ``Tomato`` (small, Kitchen): red and round like the known Apple.
* ``Kettle`` (medium, Kitchen): metal cookware on the stove or the counter.
* ``Toaster`` (medium, Kitchen): a counter appliance like the known Microwave.
* ``PaperTowelRoll`` (medium, Kitchen/Bathroom): a white roll like the known ToiletPaper.
* ``Pillow`` (medium, LivingRoom/Bedroom): soft, lies on the known Sofa and Bed.
* ``TeddyBear`` (medium, LivingRoom/Bedroom): brown like the wooden furniture, often on the floor.
* ``FloorLamp`` (large furniture, LivingRoom/Bedroom): tall and thin, stands in corners.
* ``ArmChair`` (large furniture, LivingRoom/Bedroom): between the known Chair and Sofa.
* ``Bathtub`` (large furniture, Bathroom): the largest open container.
* ``Plunger`` (medium, Bathroom): red, on the floor beside the toilet.
* ``LaundryHamper`` (large furniture, Bedroom/Bathroom): an open container like the known GarbageCan.
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType
from typing import Any

from sb3_mavsn.world.catalog import FLOOR, Category

Size = tuple[float, float, float]
RGB = tuple[int, int, int]

_K, _L, _B, _BA = "Kitchen", "LivingRoom", "Bedroom", "Bathroom"


def _furniture(name: str, size_min: Size, size_max: Size, color: RGB, **rules: Any) -> Category:
    return Category(name, "furniture", size_min, size_max, color, **rules)


def _object(name: str, size_min: Size, size_max: Size, color: RGB, **rules: Any) -> Category:
    return Category(name, "object", size_min, size_max, color, **rules)


_FURNITURE: tuple[Category, ...] = (
    # Kitchen
    _furniture("CounterTop", (0.8, 0.88, 0.6), (1.6, 0.95, 0.65), (200, 195, 185), color_jitter=30, texture="noise",
               rooms={_K: (2, 3), _BA: (0, 1)}, receptacle="surface", against_wall=True),
    _furniture("Fridge", (0.7, 1.7, 0.65), (0.9, 1.9, 0.75), (205, 205, 210), color_jitter=30,
               rooms={_K: (1, 1)}, against_wall=True, target=True),
    _furniture("StoveBurner", (0.6, 0.88, 0.6), (0.76, 0.95, 0.65), (60, 60, 65), color_jitter=25, texture="dots",
               rooms={_K: (1, 1)}, receptacle="surface", against_wall=True),
    _furniture("Sink", (0.5, 0.8, 0.45), (0.9, 0.95, 0.65), (235, 235, 235), color_jitter=20,
               rooms={_K: (1, 1), _BA: (1, 1)}, receptacle="open", against_wall=True),
    _furniture("DiningTable", (1.0, 0.72, 0.8), (1.8, 0.78, 1.0), (140, 95, 60), color_jitter=30, texture="grain",
               rooms={_K: (0, 1), _L: (0, 1)}, receptacle="surface"),
    _furniture("Chair", (0.42, 0.8, 0.42), (0.5, 1.0, 0.52), (135, 95, 60), color_jitter=35, texture="grain",
               rooms={_K: (0, 4), _L: (0, 2), _B: (0, 1)}, target=True),
    _furniture("Stool", (0.32, 0.45, 0.32), (0.42, 0.75, 0.42), (150, 105, 65), color_jitter=30, texture="grain",
               rooms={_K: (0, 2)}),
    _furniture("ShelvingUnit", (0.6, 0.8, 0.3), (1.2, 1.5, 0.45), (150, 110, 70), color_jitter=35, texture="grain",
               rooms={_K: (0, 1), _L: (0, 2), _B: (0, 1), _BA: (0, 1)}, receptacle="surface", against_wall=True),
    _furniture("GarbageCan", (0.25, 0.3, 0.25), (0.4, 0.6, 0.4), (90, 90, 95), color_jitter=40,
               rooms={_K: (1, 1), _L: (0, 1), _B: (0, 1), _BA: (1, 1)}, receptacle="open", against_wall=True,
               target=True),
    # Living room
    _furniture("Sofa", (1.6, 0.75, 0.85), (2.3, 0.9, 1.0), (110, 110, 130), color_jitter=40, texture="noise",
               rooms={_L: (1, 2)}, receptacle="surface", against_wall=True, target=True),
    _furniture("ArmChair", (0.7, 0.8, 0.75), (0.95, 1.0, 0.95), (125, 105, 120), color_jitter=40, texture="noise",
               rooms={_L: (0, 2), _B: (0, 1)}, receptacle="surface", target=True),
    _furniture("CoffeeTable", (0.8, 0.4, 0.5), (1.3, 0.5, 0.8), (130, 90, 55), color_jitter=30, texture="grain",
               rooms={_L: (1, 1)}, receptacle="surface"),
    _furniture("TVStand", (1.0, 0.45, 0.4), (1.8, 0.6, 0.5), (120, 85, 55), color_jitter=30, texture="grain",
               rooms={_L: (1, 1)}, receptacle="surface", against_wall=True),
    _furniture("SideTable", (0.4, 0.5, 0.4), (0.6, 0.7, 0.55), (145, 100, 65), color_jitter=30, texture="grain",
               rooms={_L: (0, 2), _B: (1, 2)}, receptacle="surface", against_wall=True),
    _furniture("FloorLamp", (0.3, 1.4, 0.3), (0.45, 1.8, 0.45), (210, 200, 170), color_jitter=35,
               rooms={_L: (1, 2), _B: (0, 1)}, against_wall=True, target=True),
    _furniture("Ottoman", (0.45, 0.38, 0.45), (0.8, 0.46, 0.8), (115, 100, 120), color_jitter=40, texture="noise",
               rooms={_L: (0, 1)}, receptacle="surface"),
    _furniture("DogBed", (0.5, 0.12, 0.4), (0.9, 0.25, 0.7), (140, 120, 100), color_jitter=40, texture="noise",
               rooms={_L: (0, 1)}),
    _furniture("Desk", (1.0, 0.72, 0.55), (1.5, 0.78, 0.75), (140, 100, 65), color_jitter=30, texture="grain",
               rooms={_L: (0, 1), _B: (0, 1)}, receptacle="surface", against_wall=True),
    # Bedroom
    _furniture("Bed", (0.95, 0.45, 1.95), (1.6, 0.65, 2.1), (220, 220, 215), color_jitter=35, texture="noise",
               rooms={_B: (1, 1)}, receptacle="surface", against_wall=True, target=True),
    _furniture("Dresser", (0.8, 0.75, 0.45), (1.4, 1.0, 0.55), (135, 90, 60), color_jitter=30, texture="grain",
               rooms={_B: (0, 1)}, receptacle="surface", against_wall=True),
    _furniture("LaundryHamper", (0.35, 0.5, 0.35), (0.5, 0.65, 0.45), (190, 175, 145), color_jitter=30,
               texture="stripes", rooms={_B: (0, 1), _BA: (0, 1)}, receptacle="open", against_wall=True, target=True),
    _furniture("Safe", (0.35, 0.35, 0.35), (0.5, 0.5, 0.45), (70, 70, 75), color_jitter=20,
               rooms={_B: (0, 1)}, against_wall=True),
    # Bathroom
    _furniture("Toilet", (0.38, 0.7, 0.6), (0.45, 0.8, 0.75), (240, 240, 240), color_jitter=15,
               rooms={_BA: (1, 1)}, receptacle="surface", against_wall=True, target=True),
    _furniture("Bathtub", (1.4, 0.5, 0.7), (1.7, 0.6, 0.8), (240, 240, 238), color_jitter=15,
               rooms={_BA: (0, 1)}, receptacle="open", against_wall=True, target=True),
)

_OBJECTS: tuple[Category, ...] = (
    # Kitchen appliances and cookware
    _object("Microwave", (0.45, 0.26, 0.33), (0.56, 0.34, 0.42), (70, 70, 75), color_jitter=40,
            rooms={_K: (1, 1)}, on={"CounterTop": 1.0}, target=True),
    _object("Toaster", (0.25, 0.18, 0.15), (0.32, 0.22, 0.2), (190, 190, 195), color_jitter=30,
            rooms={_K: (0, 1)}, on={"CounterTop": 1.0}, target=True),
    _object("CoffeeMachine", (0.2, 0.3, 0.25), (0.3, 0.42, 0.38), (45, 45, 50), color_jitter=25,
            rooms={_K: (0, 1)}, on={"CounterTop": 1.0}),
    _object("Pot", (0.2, 0.12, 0.2), (0.3, 0.2, 0.3), (150, 150, 155), color_jitter=30,
            rooms={_K: (0, 2)}, on={"StoveBurner": 3.0, "CounterTop": 1.0}, inside={"Sink": 0.5}),
    _object("Pan", (0.22, 0.06, 0.35), (0.3, 0.1, 0.5), (40, 40, 45), color_jitter=15,
            rooms={_K: (0, 2)}, on={"StoveBurner": 3.0, "CounterTop": 1.0}, inside={"Sink": 0.5}),
    _object("Kettle", (0.15, 0.18, 0.15), (0.24, 0.28, 0.22), (175, 175, 180), color_jitter=40,
            rooms={_K: (0, 1)}, on={"StoveBurner": 2.0, "CounterTop": 2.0}, target=True),
    # Tableware
    _object("Plate", (0.18, 0.06, 0.18), (0.28, 0.06, 0.28), (240, 240, 235), color_jitter=15,
            rooms={_K: (1, 3), _L: (0, 1)},
            on={"CounterTop": 2.0, "DiningTable": 3.0, "ShelvingUnit": 0.5, "CoffeeTable": 1.0},
            inside={"Sink": 1.0}, target=True),
    _object("Bowl", (0.12, 0.06, 0.12), (0.22, 0.1, 0.22), (230, 230, 225), color_jitter=30,
            rooms={_K: (1, 2), _L: (0, 1), _B: (0, 1)},
            on={"CounterTop": 2.0, "DiningTable": 2.0, "CoffeeTable": 1.0, "ShelvingUnit": 0.5, "SideTable": 0.3,
                "Desk": 0.3},
            inside={"Sink": 0.5}, target=True),
    _object("Mug", (0.08, 0.09, 0.08), (0.12, 0.12, 0.12), (225, 220, 215), color_jitter=40,
            rooms={_K: (1, 2), _L: (0, 1), _B: (0, 1)},
            on={"CounterTop": 2.0, "DiningTable": 2.0, "CoffeeTable": 1.0, "Desk": 1.0, "SideTable": 1.0,
                "ShelvingUnit": 0.3},
            inside={"Sink": 0.5}, target=True),
    _object("Cup", (0.06, 0.09, 0.06), (0.09, 0.14, 0.09), (230, 230, 235), color_jitter=35,
            rooms={_K: (1, 2), _L: (0, 1), _B: (0, 1), _BA: (1, 1)},
            on={"CounterTop": 2.0, "DiningTable": 2.0, "CoffeeTable": 1.0, "SideTable": 1.0, "Desk": 0.5,
                "Toilet": 1.0, "ShelvingUnit": 0.5},
            inside={"Sink": 1.0}, target=True),
    # Food
    _object("Apple", (0.07, 0.07, 0.07), (0.1, 0.1, 0.1), (185, 30, 35), color_jitter=35,
            rooms={_K: (1, 3), _L: (0, 1)}, on={"CounterTop": 3.0, "DiningTable": 2.0, "CoffeeTable": 1.0},
            inside={"GarbageCan": 0.3}, target=True),
    _object("Tomato", (0.07, 0.06, 0.07), (0.1, 0.09, 0.1), (210, 45, 30), color_jitter=30,
            rooms={_K: (1, 2)}, on={"CounterTop": 3.0, "DiningTable": 1.0}, inside={"Sink": 0.3, "GarbageCan": 0.2},
            target=True),
    _object("Potato", (0.07, 0.06, 0.1), (0.1, 0.08, 0.14), (165, 125, 80), color_jitter=25, texture="noise",
            rooms={_K: (0, 2)}, on={"CounterTop": 2.0, "DiningTable": 1.0}, inside={"Sink": 0.3, "GarbageCan": 0.2}),
    _object("Egg", (0.06, 0.06, 0.06), (0.06, 0.08, 0.06), (235, 220, 195), color_jitter=20,
            rooms={_K: (0, 2)}, on={"CounterTop": 2.0, "DiningTable": 1.0}),
    _object("Lettuce", (0.14, 0.12, 0.14), (0.2, 0.18, 0.2), (110, 170, 70), color_jitter=30, texture="noise",
            rooms={_K: (0, 1)}, on={"CounterTop": 2.0, "DiningTable": 1.0}, inside={"Sink": 0.5}),
    _object("Bread", (0.12, 0.1, 0.22), (0.16, 0.14, 0.32), (195, 140, 80), color_jitter=25, texture="noise",
            rooms={_K: (0, 1)}, on={"CounterTop": 2.0, "DiningTable": 1.0}),
    # Utensils and condiments
    _object("Knife", (0.2, 0.06, 0.06), (0.32, 0.06, 0.06), (170, 170, 175), color_jitter=20,
            rooms={_K: (0, 2)}, on={"CounterTop": 3.0, "DiningTable": 1.0}, inside={"Sink": 0.5}),
    _object("Fork", (0.16, 0.06, 0.06), (0.2, 0.06, 0.06), (180, 180, 185), color_jitter=15,
            rooms={_K: (0, 2)}, on={"CounterTop": 2.0, "DiningTable": 2.0}, inside={"Sink": 0.5}),
    _object("Spoon", (0.14, 0.06, 0.06), (0.19, 0.06, 0.06), (185, 185, 190), color_jitter=15,
            rooms={_K: (0, 2)}, on={"CounterTop": 2.0, "DiningTable": 2.0}, inside={"Sink": 0.5}),
    _object("Spatula", (0.25, 0.06, 0.07), (0.33, 0.06, 0.09), (40, 40, 45), color_jitter=20,
            rooms={_K: (0, 1)}, on={"CounterTop": 2.0, "StoveBurner": 1.0}, inside={"Sink": 0.5}),
    _object("Ladle", (0.25, 0.06, 0.08), (0.33, 0.08, 0.1), (170, 170, 175), color_jitter=20,
            rooms={_K: (0, 1)}, on={"CounterTop": 2.0, "StoveBurner": 1.0}, inside={"Sink": 0.5}),
    _object("SaltShaker", (0.06, 0.08, 0.06), (0.07, 0.11, 0.07), (235, 235, 235), color_jitter=10,
            rooms={_K: (0, 1)}, on={"CounterTop": 2.0, "DiningTable": 2.0}),
    _object("PepperShaker", (0.06, 0.08, 0.06), (0.07, 0.11, 0.07), (40, 40, 40), color_jitter=10,
            rooms={_K: (0, 1)}, on={"CounterTop": 2.0, "DiningTable": 2.0}),
    _object("WineBottle", (0.07, 0.28, 0.07), (0.09, 0.34, 0.09), (40, 80, 45), color_jitter=25,
            rooms={_K: (0, 1), _L: (0, 1)},
            on={"CounterTop": 2.0, "DiningTable": 2.0, "CoffeeTable": 1.0, "ShelvingUnit": 1.0}),
    _object("DishSponge", (0.07, 0.06, 0.1), (0.08, 0.06, 0.14), (220, 200, 60), color_jitter=30, texture="noise",
            rooms={_K: (0, 1)}, on={"CounterTop": 1.0}, inside={"Sink": 1.0}),
    # Cleaning
    _object("PaperTowelRoll", (0.1, 0.2, 0.1), (0.13, 0.28, 0.13), (240, 240, 235), color_jitter=10,
            rooms={_K: (1, 1), _BA: (0, 1)},
            on={"CounterTop": 3.0, "DiningTable": 1.0, "ShelvingUnit": 1.0, "Toilet": 1.0}, target=True),
    _object("SoapBottle", (0.06, 0.15, 0.06), (0.1, 0.24, 0.1), (100, 170, 200), color_jitter=50,
            rooms={_K: (0, 1), _BA: (1, 2)},
            on={"CounterTop": 2.0, "Toilet": 2.0, "ShelvingUnit": 1.0}, inside={"Sink": 1.0, "Bathtub": 0.5},
            target=True),
    _object("SprayBottle", (0.08, 0.2, 0.06), (0.12, 0.3, 0.1), (70, 130, 200), color_jitter=50,
            rooms={_K: (0, 1), _L: (0, 1), _BA: (0, 1)},
            on={"CounterTop": 2.0, "ShelvingUnit": 2.0, "Toilet": 1.0, "Desk": 0.5, "SideTable": 0.5}, target=True),
    # Electronics
    _object("Television", (0.6, 0.4, 0.08), (1.3, 0.8, 0.25), (25, 25, 30), color_jitter=10,
            rooms={_L: (1, 1), _B: (0, 1)}, on={"TVStand": 4.0, "Dresser": 2.0, "Desk": 0.5}, target=True),
    _object("Laptop", (0.3, 0.06, 0.2), (0.4, 0.25, 0.28), (55, 55, 60), color_jitter=25,
            rooms={_K: (0, 1), _L: (0, 1), _B: (0, 1)},
            on={"Desk": 4.0, "DiningTable": 2.0, "CoffeeTable": 2.0, "Bed": 2.0, "Sofa": 1.0, "SideTable": 0.5,
                "CounterTop": 0.5},
            target=True),
    _object("RemoteControl", (0.15, 0.06, 0.06), (0.22, 0.06, 0.07), (35, 35, 40), color_jitter=15,
            rooms={_L: (1, 2), _B: (0, 1)},
            on={"Sofa": 2.0, "CoffeeTable": 3.0, "TVStand": 2.0, "SideTable": 1.0, "ArmChair": 1.0, "Bed": 1.0},
            target=True),
    _object("CellPhone", (0.07, 0.06, 0.14), (0.08, 0.06, 0.17), (30, 30, 35), color_jitter=15,
            rooms={_K: (0, 1), _L: (0, 1), _B: (0, 1), _BA: (0, 1)},
            on={"CounterTop": 1.0, "DiningTable": 1.0, "CoffeeTable": 1.0, "Sofa": 1.0, "SideTable": 2.0,
                "Desk": 2.0, "Bed": 1.0, "Dresser": 1.0, "Toilet": 0.5},
            target=True),
    _object("AlarmClock", (0.1, 0.08, 0.06), (0.18, 0.14, 0.1), (60, 60, 70), color_jitter=40,
            rooms={_L: (0, 1), _B: (1, 1)},
            on={"SideTable": 4.0, "Dresser": 2.0, "Desk": 1.0, "ShelvingUnit": 1.0, "TVStand": 0.5}, target=True),
    _object("DeskLamp", (0.15, 0.3, 0.15), (0.3, 0.55, 0.3), (200, 195, 180), color_jitter=40,
            rooms={_L: (0, 1), _B: (0, 2)}, on={"SideTable": 3.0, "Desk": 3.0, "Dresser": 1.0}),
    # Paper and small personal items
    _object("Book", (0.13, 0.06, 0.19), (0.24, 0.08, 0.3), (130, 60, 50), color_jitter=60, texture="stripes",
            rooms={_K: (0, 1), _L: (1, 3), _B: (1, 2)},
            on={"CoffeeTable": 2.0, "ShelvingUnit": 3.0, "SideTable": 2.0, "Desk": 2.0, "Sofa": 1.0, "Bed": 1.0,
                "Dresser": 1.0, "DiningTable": 1.0, "CounterTop": 0.5},
            target=True),
    _object("Newspaper", (0.25, 0.06, 0.18), (0.35, 0.06, 0.3), (200, 200, 195), color_jitter=15, texture="stripes",
            rooms={_K: (0, 1), _L: (0, 1)},
            on={"CoffeeTable": 2.0, "DiningTable": 1.0, "Sofa": 1.0, "ArmChair": 1.0}, inside={"GarbageCan": 0.5}),
    _object("Pen", (0.13, 0.06, 0.06), (0.15, 0.06, 0.06), (30, 60, 150), color_jitter=40,
            rooms={_L: (0, 1), _B: (0, 2)}, on={"Desk": 3.0, "SideTable": 1.0, "CoffeeTable": 1.0, "Dresser": 1.0}),
    _object("Pencil", (0.15, 0.06, 0.06), (0.19, 0.06, 0.06), (220, 180, 40), color_jitter=20,
            rooms={_L: (0, 1), _B: (0, 2)}, on={"Desk": 3.0, "SideTable": 1.0}),
    _object("CreditCard", (0.09, 0.06, 0.06), (0.09, 0.06, 0.06), (40, 90, 160), color_jitter=50,
            rooms={_K: (0, 1), _L: (0, 1), _B: (0, 1)},
            on={"CounterTop": 1.0, "DiningTable": 1.0, "CoffeeTable": 1.0, "SideTable": 1.0, "Desk": 1.0,
                "Dresser": 1.0}),
    _object("KeyChain", (0.06, 0.06, 0.06), (0.09, 0.06, 0.07), (175, 165, 120), color_jitter=30,
            rooms={_K: (0, 1), _L: (0, 1), _B: (0, 1)},
            on={"CounterTop": 1.0, "DiningTable": 1.0, "CoffeeTable": 1.0, "SideTable": 1.0, "Dresser": 1.0,
                "TVStand": 0.5}),
    _object("Watch", (0.06, 0.06, 0.06), (0.08, 0.06, 0.08), (60, 60, 70), color_jitter=40,
            rooms={_L: (0, 1), _B: (0, 1)}, on={"SideTable": 2.0, "Dresser": 2.0, "Desk": 1.0, "CoffeeTable": 1.0}),
    _object("CD", (0.12, 0.06, 0.12), (0.14, 0.06, 0.14), (200, 200, 210), color_jitter=20,
            rooms={_L: (0, 1), _B: (0, 1)}, on={"TVStand": 2.0, "ShelvingUnit": 2.0, "Desk": 1.0, "SideTable": 1.0}),
    # Decor
    _object("Vase", (0.1, 0.15, 0.1), (0.25, 0.45, 0.25), (70, 110, 160), color_jitter=60,
            rooms={_K: (0, 1), _L: (0, 2), _B: (0, 1), _BA: (0, 1)},
            on={"DiningTable": 2.0, "CounterTop": 1.0, "CoffeeTable": 2.0, "SideTable": 2.0, "ShelvingUnit": 2.0,
                "TVStand": 1.0, "Dresser": 2.0, "Toilet": 1.0, FLOOR: 0.3},
            target=True),
    _object("Statue", (0.1, 0.15, 0.08), (0.22, 0.4, 0.2), (190, 185, 175), color_jitter=40,
            rooms={_L: (0, 2), _B: (0, 1)},
            on={"CoffeeTable": 1.0, "SideTable": 1.0, "ShelvingUnit": 2.0, "TVStand": 1.0, "Dresser": 1.0,
                "Desk": 0.5}),
    _object("HousePlant", (0.15, 0.2, 0.15), (0.45, 1.1, 0.45), (60, 130, 50), color_jitter=30, texture="noise",
            rooms={_K: (0, 1), _L: (1, 2), _B: (0, 1), _BA: (0, 1)},
            on={FLOOR: 2.0, "CounterTop": 1.0, "DiningTable": 1.0, "SideTable": 1.0, "ShelvingUnit": 1.0,
                "CoffeeTable": 1.0, "Dresser": 1.0, "Desk": 0.5, "Toilet": 0.5},
            target=True),
    _object("Candle", (0.06, 0.08, 0.06), (0.12, 0.2, 0.12), (235, 225, 200), color_jitter=30,
            rooms={_K: (0, 1), _L: (1, 2), _B: (0, 2), _BA: (0, 2)},
            on={"DiningTable": 2.0, "CounterTop": 0.5, "CoffeeTable": 2.0, "SideTable": 2.0, "ShelvingUnit": 1.0,
                "TVStand": 1.0, "Dresser": 1.0, "Toilet": 1.0},
            target=True),
    _object("TissueBox", (0.12, 0.08, 0.12), (0.25, 0.15, 0.13), (220, 215, 225), color_jitter=40, texture="dots",
            rooms={_K: (0, 1), _L: (0, 1), _B: (1, 1), _BA: (0, 1)},
            on={"SideTable": 3.0, "Dresser": 1.0, "Desk": 1.0, "CoffeeTable": 2.0, "DiningTable": 1.0,
                "CounterTop": 1.0, "Toilet": 2.0, "ShelvingUnit": 1.0},
            target=True),
    # Soft things, toys and sports gear
    _object("Pillow", (0.35, 0.12, 0.35), (0.6, 0.2, 0.45), (215, 205, 190), color_jitter=50, texture="noise",
            rooms={_L: (1, 3), _B: (1, 3)}, on={"Sofa": 4.0, "ArmChair": 2.0, "Bed": 4.0}, target=True),
    _object("TeddyBear", (0.2, 0.25, 0.15), (0.4, 0.45, 0.3), (150, 105, 65), color_jitter=35, texture="noise",
            rooms={_L: (0, 1), _B: (0, 2)},
            on={"Bed": 3.0, "Sofa": 1.0, "ArmChair": 1.0, FLOOR: 1.0, "Dresser": 0.5, "ShelvingUnit": 0.5},
            target=True),
    _object("Box", (0.25, 0.15, 0.2), (0.6, 0.45, 0.45), (175, 135, 90), color_jitter=25,
            rooms={_K: (0, 1), _L: (0, 1), _B: (0, 1)}, on={FLOOR: 3.0, "ShelvingUnit": 1.0, "Desk": 0.5},
            receptacle="open"),
    _object("BaseballBat", (0.07, 0.07, 0.8), (0.08, 0.08, 0.9), (185, 140, 90), color_jitter=30, texture="grain",
            rooms={_L: (0, 1), _B: (0, 1)}, on={FLOOR: 3.0, "Bed": 1.0}, target=True),
    _object("BasketBall", (0.23, 0.23, 0.23), (0.25, 0.25, 0.25), (205, 95, 40), color_jitter=20, texture="noise",
            rooms={_L: (0, 1), _B: (0, 1)}, on={FLOOR: 3.0, "Bed": 1.0, "Sofa": 0.5, "ArmChair": 0.5}, target=True),
    _object("TennisRacket", (0.27, 0.06, 0.65), (0.29, 0.06, 0.7), (60, 140, 90), color_jitter=50,
            texture="checker", rooms={_L: (0, 1), _B: (0, 1)}, on={FLOOR: 2.0, "Bed": 1.0}),
    _object("Boots", (0.2, 0.25, 0.28), (0.28, 0.45, 0.32), (90, 60, 40), color_jitter=25,
            rooms={_L: (0, 1), _B: (0, 1)}, on={FLOOR: 1.0}),
    _object("WateringCan", (0.15, 0.2, 0.3), (0.2, 0.3, 0.45), (70, 130, 90), color_jitter=40,
            rooms={_L: (0, 1)}, on={FLOOR: 2.0, "ShelvingUnit": 1.0}),
    # Textiles and bathroom supplies
    _object("Cloth", (0.2, 0.06, 0.2), (0.35, 0.06, 0.3), (180, 190, 210), color_jitter=50, texture="noise",
            rooms={_K: (0, 1), _B: (0, 1), _BA: (0, 1)},
            on={"CounterTop": 1.0, "Bed": 1.0, "Dresser": 1.0, "Toilet": 0.5},
            inside={"LaundryHamper": 2.0, "Sink": 0.5, "Bathtub": 0.5}),
    _object("Towel", (0.25, 0.06, 0.15), (0.4, 0.12, 0.3), (215, 215, 225), color_jitter=45, texture="stripes",
            rooms={_B: (0, 1), _BA: (1, 2)},
            on={"Toilet": 1.0, "ShelvingUnit": 2.0, "CounterTop": 1.0, "Bed": 1.0},
            inside={"LaundryHamper": 1.0, "Bathtub": 1.0}, target=True),
    _object("HandTowel", (0.2, 0.06, 0.12), (0.3, 0.1, 0.2), (205, 210, 220), color_jitter=45, texture="noise",
            rooms={_BA: (0, 2)}, on={"Toilet": 1.0, "ShelvingUnit": 1.0, "CounterTop": 1.0},
            inside={"Sink": 0.3, "LaundryHamper": 1.0}),
    _object("SoapBar", (0.08, 0.06, 0.06), (0.1, 0.06, 0.07), (240, 235, 220), color_jitter=25,
            rooms={_BA: (0, 2)}, on={"Toilet": 1.0, "CounterTop": 1.0, "ShelvingUnit": 0.5},
            inside={"Sink": 2.0, "Bathtub": 1.0}),
    _object("ToiletPaper", (0.1, 0.1, 0.1), (0.12, 0.12, 0.12), (245, 245, 240), color_jitter=10,
            rooms={_BA: (1, 2)}, on={"Toilet": 3.0, "ShelvingUnit": 2.0, "CounterTop": 1.0, FLOOR: 0.5}, target=True),
    _object("ScrubBrush", (0.1, 0.3, 0.1), (0.13, 0.4, 0.13), (230, 230, 230), color_jitter=50,
            rooms={_BA: (0, 1)}, on={FLOOR: 1.0}),
    _object("Plunger", (0.12, 0.4, 0.12), (0.15, 0.5, 0.15), (130, 45, 40), color_jitter=25,
            rooms={_BA: (1, 1)}, on={FLOOR: 1.0}, target=True),
)

CATEGORIES: tuple[Category, ...] = _FURNITURE + _OBJECTS
"""All catalog categories: furniture first, then objects; ids follow this order."""

CATEGORY_BY_NAME: Mapping[str, Category] = MappingProxyType({c.name: c for c in CATEGORIES})
"""Category name -> its catalog entry."""

UNKNOWN_TARGETS: frozenset[str] = frozenset({
    "Cup", "Candle", "TissueBox", "Tomato", "Kettle", "Toaster", "PaperTowelRoll",
    "Pillow", "TeddyBear", "FloorLamp", "ArmChair", "Bathtub", "Plunger", "LaundryHamper",
})
"""Targets held out of training (see the module docstring for the reasons)."""

KNOWN_TARGETS: frozenset[str] = frozenset(c.name for c in CATEGORIES if c.target) - UNKNOWN_TARGETS
"""Targets that training tasks may use: every target category not in :data:`UNKNOWN_TARGETS`."""

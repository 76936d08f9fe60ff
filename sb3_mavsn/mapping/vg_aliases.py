"""Name data for the external scene priors: Visual Genome names and THOR v1 type names.

Everything here is plain data that :mod:`sb3_mavsn.mapping.prior` validates against the
category catalog when it is used, so a typo in a category name fails loudly there.

* :data:`DEFAULT_VG_ALIASES` maps normalised Visual Genome object names (lowercase, single
  spaces, singular) to catalog categories. A name may stand for several categories: VG's
  generic ``"table"`` is our DiningTable, CoffeeTable and SideTable (as THOR v1's
  ``TableTop`` was), and ``"lamp"`` is DeskLamp and FloorLamp. Ambiguous VG words are left
  out on purpose: ``"clock"`` (mostly wall and tower clocks), ``"computer"`` (mostly
  desktops), ``"glass"`` (windows as often as drinking glasses), ``"bin"``, ``"dish"``,
  ``"paper"``, ``"card"``, ``"brush"``, ``"bottle"``, ``"pepper"``.
* :data:`DEFAULT_VG_PREDICATES` maps normalised VG predicates to the three relation kinds
  the scene statistics also count (``on``, ``in``, ``near``); other predicates
  (``"has"``, ``"wearing"``, ``"of"``...) are not spatial priors and are skipped by default.
* :data:`THOR_V1_NAMES` and :data:`THOR_V1_DROPPED` translate the THOR v1 type names of the
  SAVN adjacency file: sliced, filled and cooked states become their object
  (``AppleSlice`` -> Apple, ``MugFilled`` -> Mug), renamed types get today's name
  (``ButterKnife`` -> Knife, ``StoveKnob`` -> StoveBurner, which stands for the whole stove
  here), split types get all their successors (``TableTop`` -> DiningTable, CoffeeTable,
  SideTable; ``Lamp`` -> DeskLamp, FloorLamp; ``SportsEquipment`` -> BaseballBat,
  BasketBall, TennisRacket), and the types the catalog leaves out (wall-mounted things,
  closed containers, dirt, dishes without a counterpart) are dropped explicitly.
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType

_TABLES = ("DiningTable", "CoffeeTable", "SideTable")
_LAMPS = ("DeskLamp", "FloorLamp")

_VG_NAMES: dict[str, tuple[str, ...]] = {
    "CounterTop": ("counter", "countertop", "counter top", "kitchen counter", "bathroom counter"),
    "Fridge": ("fridge", "refrigerator", "refridgerator", "frig"),
    "StoveBurner": ("stove", "stove top", "stovetop", "burner", "oven", "cooktop"),
    "Sink": ("sink", "kitchen sink", "bathroom sink", "basin"),
    "DiningTable": ("dining table", "kitchen table", "dinner table"),
    "Chair": ("chair", "dining chair", "kitchen chair", "desk chair", "office chair"),
    "Stool": ("stool", "bar stool", "barstool", "step stool"),
    "ShelvingUnit": ("shelf", "shelves", "shelving", "shelving unit", "bookshelf", "book shelf", "bookcase"),
    "GarbageCan": (
        "trash can",
        "garbage can",
        "trashcan",
        "garbage bin",
        "trash bin",
        "wastebasket",
        "waste basket",
        "waste bin",
        "dustbin",
    ),
    "Sofa": ("sofa", "couch", "loveseat", "love seat", "sectional"),
    "ArmChair": ("armchair", "arm chair", "recliner", "easy chair"),
    "CoffeeTable": ("coffee table", "cocktail table"),
    "TVStand": ("tv stand", "television stand", "entertainment center", "tv table"),
    "SideTable": ("side table", "end table", "nightstand", "night stand", "bedside table", "night table"),
    "FloorLamp": ("floor lamp", "standing lamp"),
    "Ottoman": ("ottoman", "footstool", "foot stool", "footrest", "pouf"),
    "DogBed": ("dog bed", "pet bed"),
    "Desk": ("desk", "computer desk", "office desk", "writing desk"),
    "Bed": ("bed", "double bed", "twin bed"),
    "Dresser": ("dresser", "chest of drawers", "bureau"),
    "LaundryHamper": ("hamper", "laundry hamper", "laundry basket", "clothes hamper"),
    "Safe": ("safe",),
    "Toilet": ("toilet", "toilet bowl", "commode"),
    "Bathtub": ("bathtub", "bath tub", "tub", "bath"),
    "Microwave": ("microwave", "microwave oven"),
    "Toaster": ("toaster",),
    "CoffeeMachine": ("coffee maker", "coffeemaker", "coffee machine", "espresso machine"),
    "Pot": ("pot", "cooking pot", "stock pot", "saucepan"),
    "Pan": ("pan", "frying pan", "fry pan", "skillet"),
    "Kettle": ("kettle", "tea kettle", "teakettle"),
    "Plate": ("plate", "dinner plate"),
    "Bowl": ("bowl", "cereal bowl", "soup bowl", "mixing bowl"),
    "Mug": ("mug", "coffee mug"),
    "Cup": ("cup", "coffee cup", "tea cup", "teacup", "paper cup", "plastic cup"),
    "Apple": ("apple", "red apple", "green apple"),
    "Tomato": ("tomato", "tomatoes", "cherry tomato"),
    "Potato": ("potato", "potatoes"),
    "Egg": ("egg",),
    "Lettuce": ("lettuce", "head of lettuce", "lettuce leaf"),
    "Bread": ("bread", "loaf", "loaf of bread", "bread loaf"),
    "Knife": ("knife", "knives", "butter knife", "kitchen knife", "steak knife"),
    "Fork": ("fork",),
    "Spoon": ("spoon", "teaspoon", "tablespoon", "wooden spoon"),
    "Spatula": ("spatula",),
    "Ladle": ("ladle",),
    "SaltShaker": ("salt shaker", "salt"),
    "PepperShaker": ("pepper shaker", "pepper mill", "pepper grinder"),
    "WineBottle": ("wine bottle", "bottle of wine"),
    "DishSponge": ("sponge", "dish sponge"),
    "PaperTowelRoll": ("paper towel", "paper towel roll", "roll of paper towel"),
    "SoapBottle": ("soap bottle", "soap dispenser", "hand soap", "dish soap", "liquid soap"),
    "SprayBottle": ("spray bottle",),
    "Television": ("tv", "television", "tv screen", "television set", "tv set", "flat screen tv", "flatscreen tv"),
    "Laptop": ("laptop", "laptop computer", "macbook"),
    "RemoteControl": ("remote", "remote control", "tv remote", "controller"),
    "CellPhone": ("cell phone", "cellphone", "phone", "mobile phone", "smartphone", "smart phone", "iphone"),
    "AlarmClock": ("alarm clock", "digital clock", "clock radio"),
    "DeskLamp": ("desk lamp", "table lamp", "reading lamp", "bedside lamp"),
    "Book": ("book", "novel", "textbook", "paperback"),
    "Newspaper": ("newspaper", "news paper"),
    "Pen": ("pen", "ballpoint pen"),
    "Pencil": ("pencil",),
    "CreditCard": ("credit card", "debit card"),
    "KeyChain": ("keychain", "key chain", "key", "key ring", "keyring"),
    "Watch": ("watch", "wristwatch", "wrist watch"),
    "CD": ("cd", "compact disc", "cd case", "dvd", "disc"),
    "Vase": ("vase", "flower vase"),
    "Statue": ("statue", "statuette", "figurine", "sculpture"),
    "HousePlant": ("plant", "house plant", "houseplant", "potted plant", "flower pot", "flowerpot", "planter"),
    "Candle": ("candle", "tea light"),
    "TissueBox": ("tissue box", "box of tissue", "tissue", "kleenex"),
    "Pillow": ("pillow", "throw pillow", "cushion"),
    "TeddyBear": ("teddy bear", "teddybear", "teddy", "stuffed animal", "stuffed bear", "stuffed toy"),
    "Box": ("box", "cardboard box"),
    "BaseballBat": ("baseball bat", "bat"),
    "BasketBall": ("basketball", "basket ball"),
    "TennisRacket": ("tennis racket", "tennis racquet", "racket", "racquet"),
    "Boots": ("boot",),
    "WateringCan": ("watering can",),
    "Cloth": ("cloth", "rag", "dish cloth", "dishcloth", "washcloth", "wash cloth"),
    "Towel": ("towel", "bath towel", "beach towel"),
    "HandTowel": ("hand towel",),
    "SoapBar": ("soap", "bar of soap", "soap bar"),
    "ToiletPaper": ("toilet paper", "toilet paper roll", "roll of toilet paper", "toilet roll", "toilet tissue"),
    "ScrubBrush": ("scrub brush", "toilet brush"),
    "Plunger": ("plunger", "toilet plunger"),
}


def _aliases() -> dict[str, tuple[str, ...]]:
    aliases: dict[str, tuple[str, ...]] = {"table": _TABLES, "lamp": _LAMPS}
    for category, names in _VG_NAMES.items():
        for name in names:
            if name in aliases:
                raise ValueError(f"VG name {name!r} is listed twice in the alias data")
            aliases[name] = (category,)
    return aliases


DEFAULT_VG_ALIASES: Mapping[str, tuple[str, ...]] = MappingProxyType(_aliases())
"""Normalised Visual Genome object name -> the catalog categories it stands for."""

_PREDICATES: dict[str, tuple[str, ...]] = {
    "on": (
        "on",
        "on top of",
        "sitting on",
        "sitting on top of",
        "sitting atop",
        "atop",
        "lying on",
        "laying on",
        "resting on",
        "standing on",
        "placed on",
        "set on",
        "sitting on a",
        "on a",
    ),
    "in": (
        "in",
        "inside",
        "inside of",
        "sitting in",
        "lying in",
        "laying in",
        "stored in",
        "in a",
        "contains",
        "containing",
        "filled with",
        "full of",
    ),
    "near": (
        "near",
        "next to",
        "beside",
        "by",
        "close to",
        "behind",
        "in front of",
        "under",
        "underneath",
        "below",
        "beneath",
        "above",
        "over",
        "against",
        "leaning against",
        "along",
        "on side of",
        "on the side of",
        "near a",
        "next to a",
        "by a",
    ),
}

DEFAULT_VG_PREDICATES: Mapping[str, str] = MappingProxyType(
    {predicate: relation for relation, predicates in _PREDICATES.items() for predicate in predicates}
)
"""Normalised Visual Genome predicate -> relation kind (``"on"``, ``"in"`` or ``"near"``)."""

THOR_V1_NAMES: Mapping[str, tuple[str, ...]] = MappingProxyType(
    {
        "AppleSlice": ("Apple",),
        "BowlDirty": ("Bowl",),
        "BowlFilled": ("Bowl",),
        "BreadSliced": ("Bread",),
        "ButterKnife": ("Knife",),
        "EggFried": ("Egg",),
        "EggShell": ("Egg",),
        "Lamp": _LAMPS,
        "LettuceSliced": ("Lettuce",),
        "MugFilled": ("Mug",),
        "PotatoSliced": ("Potato",),
        "SportsEquipment": ("BaseballBat", "BasketBall", "TennisRacket"),
        "StoveKnob": ("StoveBurner",),
        "TableTop": _TABLES,
        "TomatoSliced": ("Tomato",),
    }
)
"""THOR v1 type name (SAVN's ``objects.txt``) -> the catalog categories it became."""

THOR_V1_DROPPED: frozenset[str] = frozenset(
    {
        "Blinds",
        "Cabinet",
        "Container",
        "ContainerFull",
        "Dirt",
        "LightSwitch",
        "Mirror",
        "Omelette",
        "Painting",
        "PaintingHanger",
        "Sandwich",
        "ShowerDoor",
        "TowelHolder",
        "VacuumCleaner",
    }
)
"""THOR v1 type names with no catalog counterpart: dropped (with their edges) on purpose."""

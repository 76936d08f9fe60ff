"""The scene data model: rooms, walls and object instances, and its JSON form.

A scene is plain data: everything the simulator and renderer need is derived from it, so a
scene written to JSON and read back renders and behaves identically.

Coordinates follow AI2-THOR: ``y`` is up, the floor is the ``x``-``z`` plane at ``y = 0``,
yaw 0 faces ``+z`` and yaw 90 faces ``+x``. Boxes are axis-aligned,
``(x0, y0, z0, x1, y1, z1)`` with ``x0 < x1`` and so on, in metres.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from typing import Any

from sb3_mavsn.checks import is_number
from sb3_mavsn.world.catalog import ROOM_TYPES, TEXTURES

SCENE_FORMAT_VERSION = 1
"""Bump when the JSON layout changes; :func:`scene_from_json` rejects other versions."""

Box = tuple[float, float, float, float, float, float]
Rect = tuple[float, float, float, float]
RELATIONS = ("floor", "on", "in")


@dataclass(frozen=True)
class Room:
    """A rectangular room of one type, ``(x0, z0, x1, z1)`` on the floor."""

    room_type: str
    rect: Rect


@dataclass(frozen=True)
class Surface:
    """Appearance of a structural surface (floor, walls, ceiling)."""

    color: tuple[int, int, int]
    texture: str


@dataclass(frozen=True)
class ObjectInstance:
    """One placed object.

    :param object_id: THOR-style id, ``"<Category>|<n>"``, unique in the scene.
    :param category: the catalog category name.
    :param box: axis-aligned bounds in metres.
    :param color: this instance's colour (the category colour plus jitter).
    :param texture: the category's texture.
    :param relation: ``"floor"`` (stands on the floor), ``"on"`` (on top of ``parent``) or
        ``"in"`` (inside the open receptacle ``parent``).
    :param parent: index (into :attr:`Scene.objects`) of the supporting receptacle, if any.
    :param room: index into :attr:`Scene.rooms` of the room holding the object.
    """

    object_id: str
    category: str
    box: Box
    color: tuple[int, int, int]
    texture: str
    relation: str
    parent: int | None
    room: int

    @property
    def footprint(self) -> Rect:
        """The box's ``(x0, z0, x1, z1)`` projection on the floor."""
        x0, _, z0, x1, _, z1 = self.box
        return (x0, z0, x1, z1)


@dataclass(frozen=True)
class Scene:
    """A complete procedural scene.

    :param family: scene family name (``"rooms"`` or ``"apartments"``).
    :param index: index of the scene inside its family.
    :param bounds: outer shell ``(x0, z0, x1, z1)``; the shell's walls are implicit.
    :param wall_height: height of the walls and of the flat ceiling.
    :param camera_height: the agents' camera height above the floor.
    :param rooms: the rooms; single-room scenes have one.
    :param walls: interior wall boxes (partitions and wall blocks).
    :param objects: every object instance, furniture first.
    :param floor: appearance of the floor; ``wall`` and ``ceiling`` likewise.
    """

    family: str
    index: int
    bounds: Rect
    wall_height: float
    camera_height: float
    rooms: tuple[Room, ...]
    walls: tuple[Box, ...]
    objects: tuple[ObjectInstance, ...]
    floor: Surface
    wall: Surface
    ceiling: Surface
    meta: dict[str, Any] = field(default_factory=dict, compare=False)

    @property
    def name(self) -> str:
        """Human-readable id, e.g. ``rooms/17``."""
        return f"{self.family}/{self.index}"

    def categories(self) -> set[str]:
        """Names of the categories with at least one instance in the scene."""
        return {obj.category for obj in self.objects}

    def to_json(self) -> str:
        """Serialise to a JSON string (see :func:`scene_from_json`)."""
        data = asdict(self)
        data.pop("meta")
        data["format_version"] = SCENE_FORMAT_VERSION
        return json.dumps(data, sort_keys=True, separators=(",", ":"))


def _require(data: dict[str, Any], key: str, where: str) -> Any:
    if not isinstance(data, dict) or key not in data:
        raise ValueError(f"malformed scene JSON: {where} has no field {key!r}")
    return data[key]


def _floats(value: Any, n: int, where: str) -> tuple[float, ...]:
    if not isinstance(value, list | tuple) or len(value) != n:
        raise ValueError(f"malformed scene JSON: {where} is {value!r}, expected a list of {n} numbers")
    try:
        return tuple(float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"malformed scene JSON: {where} is {value!r}, expected a list of {n} numbers") from None


def _colour(value: Any, where: str) -> tuple[int, int, int]:
    rgb = _floats(value, 3, where)
    if not all(0 <= c <= 255 for c in rgb):
        raise ValueError(f"malformed scene JSON: {where} is {value!r}, expected three values in 0..255")
    return (int(rgb[0]), int(rgb[1]), int(rgb[2]))


def _ordered_box(value: Any, where: str) -> Box:
    box = _floats(value, 6, where)
    if not (box[0] < box[3] and box[1] < box[4] and box[2] < box[5]):
        raise ValueError(f"malformed scene JSON: {where} is {value!r}, expected x0<x1, y0<y1, z0<z1")
    return box  # type: ignore[return-value]


def _ordered_rect(value: Any, where: str) -> Rect:
    rect = _floats(value, 4, where)
    if not (rect[0] < rect[2] and rect[1] < rect[3]):
        raise ValueError(f"malformed scene JSON: {where} is {value!r}, expected x0<x1 and z0<z1")
    return rect  # type: ignore[return-value]


def _positive(value: Any, where: str) -> float:
    if not is_number(value) or not value > 0:
        raise ValueError(f"malformed scene JSON: {where} is {value!r}, expected a positive number")
    return float(value)


def _list(data: dict[str, Any], key: str, where: str) -> list[Any]:
    value = _require(data, key, where)
    if not isinstance(value, list):
        raise ValueError(f"malformed scene JSON: {key} is {value!r}, expected a list")
    return value


def _string(data: dict[str, Any], key: str, where: str) -> str:
    value = _require(data, key, where)
    if not isinstance(value, str) or not value:
        raise ValueError(f"malformed scene JSON: {where}.{key} is {value!r}, expected a non-empty string")
    return value


def _surface(data: Any, where: str) -> Surface:
    texture = _require(data, "texture", where)
    if texture not in TEXTURES:
        raise ValueError(f"malformed scene JSON: {where}.texture is {texture!r}, expected one of {TEXTURES}")
    return Surface(color=_colour(_require(data, "color", where), f"{where}.color"), texture=texture)


def scene_from_json(text: str) -> Scene:
    """Parse a scene written by :meth:`Scene.to_json`.

    :raises ValueError: on invalid JSON or any missing or ill-typed field, naming it.
    """
    from sb3_mavsn.world.labels import CATEGORY_IDS

    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(f"malformed scene JSON: {exc}") from None
    version = _require(data, "format_version", "scene")
    if version != SCENE_FORMAT_VERSION:
        raise ValueError(f"malformed scene JSON: format_version {version!r}, expected {SCENE_FORMAT_VERSION}")
    rooms = []
    for i, room in enumerate(_list(data, "rooms", "scene")):
        room_type = _require(room, "room_type", f"rooms[{i}]")
        if room_type not in ROOM_TYPES:
            raise ValueError(
                f"malformed scene JSON: rooms[{i}].room_type is {room_type!r}, expected one of {ROOM_TYPES}"
            )
        rooms.append(Room(room_type, _ordered_rect(_require(room, "rect", f"rooms[{i}]"), f"rooms[{i}].rect")))
    objects = []
    ids: set[str] = set()
    for i, obj in enumerate(_list(data, "objects", "scene")):
        where = f"objects[{i}]"
        category = _require(obj, "category", where)
        if category not in CATEGORY_IDS:
            raise ValueError(f"malformed scene JSON: {where}.category is {category!r}, not a known category")
        relation = _require(obj, "relation", where)
        if relation not in RELATIONS:
            raise ValueError(f"malformed scene JSON: {where}.relation is {relation!r}, expected one of {RELATIONS}")
        parent = _require(obj, "parent", where)
        if parent is not None and not (isinstance(parent, int) and 0 <= parent < i):
            raise ValueError(f"malformed scene JSON: {where}.parent is {parent!r}, expected an earlier object index")
        room_index = _require(obj, "room", where)
        if not (isinstance(room_index, int) and 0 <= room_index < len(rooms)):
            raise ValueError(f"malformed scene JSON: {where}.room is {room_index!r}, expected 0..{len(rooms) - 1}")
        object_id = _string(obj, "object_id", where)
        if object_id in ids:
            raise ValueError(f"malformed scene JSON: {where}.object_id {object_id!r} is used twice")
        ids.add(object_id)
        texture = _require(obj, "texture", where)
        if texture not in TEXTURES:
            raise ValueError(f"malformed scene JSON: {where}.texture is {texture!r}, expected one of {TEXTURES}")
        objects.append(
            ObjectInstance(
                object_id=object_id,
                category=category,
                box=_ordered_box(_require(obj, "box", where), f"{where}.box"),
                color=_colour(_require(obj, "color", where), f"{where}.color"),
                texture=texture,
                relation=relation,
                parent=parent,
                room=room_index,
            )
        )
    index = _require(data, "index", "scene")
    if not isinstance(index, int):
        raise ValueError(f"malformed scene JSON: index is {index!r}, expected an integer")
    return Scene(
        family=_string(data, "family", "scene"),
        index=index,
        bounds=_ordered_rect(_require(data, "bounds", "scene"), "bounds"),
        wall_height=_positive(_require(data, "wall_height", "scene"), "wall_height"),
        camera_height=_positive(_require(data, "camera_height", "scene"), "camera_height"),
        rooms=tuple(rooms),
        walls=tuple(_ordered_box(w, f"walls[{i}]") for i, w in enumerate(_list(data, "walls", "scene"))),
        objects=tuple(objects),
        floor=_surface(_require(data, "floor", "scene"), "floor"),
        wall=_surface(_require(data, "wall", "scene"), "wall"),
        ceiling=_surface(_require(data, "ceiling", "scene"), "ceiling"),
    )

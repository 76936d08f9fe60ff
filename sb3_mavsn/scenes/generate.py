"""Procedural THOR-style scene generators: single rooms and multi-room apartments.

Both families share one furnishing procedure (:class:`SceneBuilder`): furniture first
(largest footprints first, against walls where the catalog says so, never cutting the free
floor in two, never in front of a doorway), then small objects on or in receptacles or on
the floor, then a top-up so that every scene holds at least
:data:`MIN_TARGETS_PER_SPLIT` known and as many unknown target categories (so tasks with
M = 5 exist in both test sets), and finally a findability pass that drops any object no
reachable pose can find (with whatever stood on it). A scene whose top-up fails after
that is redrawn with the next attempt number, so generation is a pure function of
(family, index).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from sb3_mavsn.scenes.validity import FindabilityChecker
from sb3_mavsn.sim.navgrid import GRID_SIZE, free_mask, num_components
from sb3_mavsn.world.catalog import FLOOR, ROOM_TYPES, Category
from sb3_mavsn.world.categories import CATEGORIES, CATEGORY_BY_NAME, KNOWN_TARGETS, UNKNOWN_TARGETS
from sb3_mavsn.world.model import Box, ObjectInstance, Rect, Room, Scene, Surface

MIN_TARGETS_PER_SPLIT = 5
"""Each scene holds at least this many known and this many unknown target categories."""
WALL_THICKNESS = 0.1
DOOR_WIDTH = 1.0
DOOR_CLEARANCE = 0.6
"""Furniture keeps this far from a doorway on both sides of the wall."""
FURNITURE_GAP = 0.05
MAX_ATTEMPTS = 12
ROOM_SIDES: dict[str, tuple[float, float]] = {
    "Kitchen": (4.0, 7.0),
    "LivingRoom": (4.5, 8.0),
    "Bedroom": (3.5, 6.0),
    "Bathroom": (2.5, 4.0),
}
"""Side-length range (metres) of a single room of each type (iTHOR-like sizes)."""

_FLOORS = (
    ((150, 111, 80), "grain"),
    ((196, 190, 178), "checker"),
    ((120, 118, 128), "noise"),
    ((172, 140, 96), "grain"),
)
_WALLS = (
    ((222, 216, 200), "plain"),
    ((196, 208, 214), "noise"),
    ((214, 196, 180), "stripes"),
    ((236, 236, 230), "plain"),
)
_CEILINGS = (((240, 240, 236), "plain"), ((226, 222, 214), "noise"))


def _furniture_order() -> list[Category]:
    furniture = [c for c in CATEGORIES if c.kind == "furniture"]
    return sorted(furniture, key=lambda c: -c.size_max[0] * c.size_max[2])


_FURNITURE = _furniture_order()
_OBJECTS = [c for c in CATEGORIES if c.kind == "object"]


def _overlaps(a: Rect, b: Rect, gap: float = 0.0) -> bool:
    return a[0] < b[2] + gap and b[0] < a[2] + gap and a[1] < b[3] + gap and b[1] < a[3] + gap


@dataclass
class SceneBuilder:
    """Mutable scene under construction; :meth:`build` freezes it into a :class:`Scene`."""

    rng: np.random.Generator
    family: str
    index: int
    bounds: Rect
    wall_height: float
    camera_height: float
    rooms: list[Room]
    walls: list[Box]
    keepouts: list[Rect] = field(default_factory=list)
    objects: list[ObjectInstance] = field(default_factory=list)
    surfaces: tuple[Surface, Surface, Surface] | None = None
    """Floor, wall and ceiling appearance, drawn by :meth:`choose_surfaces`."""

    # ------------------------------------------------------------- helpers
    def _floor_rects(self) -> list[Rect]:
        rects: list[Rect] = [(w[0], w[2], w[3], w[5]) for w in self.walls]
        return rects + [o.footprint for o in self.objects if o.relation == "floor"]

    def floor_connected(self, extra: tuple[Rect, ...] = ()) -> bool:
        """Whether the free floor (with ``extra`` obstacles added) is one non-empty component."""
        free = free_mask(self.bounds, [*self._floor_rects(), *extra])
        return num_components(free) == 1

    def _colour(self, cat: Category) -> tuple[int, int, int]:
        jitter = self.rng.integers(-cat.color_jitter, cat.color_jitter + 1, size=3)
        rgb = np.clip(np.array(cat.color) + jitter, 0, 255)
        return (int(rgb[0]), int(rgb[1]), int(rgb[2]))

    def _size(self, cat: Category) -> tuple[float, float, float]:
        lo, hi = np.array(cat.size_min), np.array(cat.size_max)
        size = lo + self.rng.random(3) * (hi - lo)
        return (float(size[0]), float(size[1]), float(size[2]))

    def _add(self, cat: Category, box: Box, relation: str, parent: int | None, room: int) -> None:
        n = sum(1 for o in self.objects if o.category == cat.name)
        rounded = tuple(round(v, 4) for v in box)
        self.objects.append(
            ObjectInstance(f"{cat.name}|{n}", cat.name, rounded, self._colour(cat), cat.texture, relation, parent, room)  # type: ignore[arg-type]
        )

    # ----------------------------------------------------------- placement
    def place_furniture(self, cat: Category, room: int) -> bool:
        """Try to put one piece of ``cat`` in ``room``; ``False`` when no spot was found."""
        x0, z0, x1, z1 = self.rooms[room].rect
        for _ in range(MAX_ATTEMPTS):
            w, h, d = self._size(cat)
            if cat.against_wall:
                side = int(self.rng.integers(4))
                along, depth = (w, d)
                if side in (0, 2):
                    if along > x1 - x0:
                        continue
                    px = x0 + self.rng.random() * (x1 - x0 - along)
                    pz = z0 if side == 0 else z1 - depth
                    rect = (px, pz, px + along, pz + depth)
                else:
                    if along > z1 - z0:
                        continue
                    pz = z0 + self.rng.random() * (z1 - z0 - along)
                    px = x0 if side == 3 else x1 - depth
                    rect = (px, pz, px + depth, pz + along)
            else:
                if self.rng.random() < 0.5:
                    w, d = d, w
                margin = 0.3
                if w + 2 * margin > x1 - x0 or d + 2 * margin > z1 - z0:
                    continue
                px = x0 + margin + self.rng.random() * (x1 - x0 - w - 2 * margin)
                pz = z0 + margin + self.rng.random() * (z1 - z0 - d - 2 * margin)
                rect = (px, pz, px + w, pz + d)
            if any(_overlaps(rect, r, FURNITURE_GAP) for r in self._floor_rects()[len(self.walls) :]):
                continue
            if any(_overlaps(rect, k) for k in self.keepouts) or any(
                _overlaps(rect, (wl[0], wl[2], wl[3], wl[5])) for wl in self.walls
            ):
                continue
            if not self.floor_connected((rect,)):
                continue
            self._add(cat, (rect[0], 0.0, rect[1], rect[2], h, rect[3]), "floor", None, room)
            return True
        return False

    def _supports(self, cat: Category, room: int) -> list[tuple[float, str, int | None]]:
        """Weighted ``(weight, relation, parent)`` options for an object of ``cat`` in ``room``."""
        options: list[tuple[float, str, int | None]] = []
        for relation, rules in (("on", cat.on), ("in", cat.inside)):
            for name, weight in rules.items():
                if name == FLOOR:
                    options.append((weight, "floor", None))
                    continue
                hosts = [
                    k for k, o in enumerate(self.objects) if o.category == name and o.room == room and o.parent is None
                ]
                options += [(weight / len(hosts), relation, k) for k in hosts]
        return options

    def place_object(self, cat: Category, room: int) -> bool:
        """Try to put one ``cat`` object in ``room`` on a host its rules allow."""
        options = self._supports(cat, room)
        if not options:
            return False
        weights = np.array([o[0] for o in options], dtype=np.float64)
        x0, z0, x1, z1 = self.rooms[room].rect
        for _ in range(MAX_ATTEMPTS):
            _, relation, parent = options[int(self.rng.choice(len(options), p=weights / weights.sum()))]
            w, h, d = self._size(cat)
            if self.rng.random() < 0.5:
                w, d = d, w
            if relation == "floor":
                area: Rect = (x0 + 0.05, z0 + 0.05, x1 - 0.05, z1 - 0.05)
                base = 0.0
            else:
                host = self.objects[parent]  # type: ignore[index]
                inset = 0.02 if relation == "on" else 0.04
                hx0, _, hz0, hx1, top, hz1 = host.box
                area = (hx0 + inset, hz0 + inset, hx1 - inset, hz1 - inset)
                base = top if relation == "on" else max(host.box[1], top - 0.4 * h)
                if base + h > self.wall_height - 0.05:
                    continue
            if w > area[2] - area[0] or d > area[3] - area[1]:
                continue
            px = area[0] + self.rng.random() * (area[2] - area[0] - w)
            pz = area[1] + self.rng.random() * (area[3] - area[1] - d)
            rect = (px, pz, px + w, pz + d)
            if relation == "floor":
                if any(_overlaps(rect, r, FURNITURE_GAP) for r in self._floor_rects()) or any(
                    _overlaps(rect, k) for k in self.keepouts
                ):
                    continue
                if not self.floor_connected((rect,)):
                    continue
            elif any(o.parent == parent and _overlaps(rect, o.footprint, 0.02) for o in self.objects):
                continue
            self._add(cat, (rect[0], base, rect[1], rect[2], base + h, rect[3]), relation, parent, room)
            return True
        return False

    def place(self, cat: Category, room: int) -> bool:
        """Place one instance of ``cat`` (furniture or object) in ``room``."""
        return self.place_furniture(cat, room) if cat.kind == "furniture" else self.place_object(cat, room)

    def furnish(self) -> None:
        """Fill every room by the catalog's per-room-type counts."""
        for room_index, room in enumerate(self.rooms):
            for group in (_FURNITURE, _OBJECTS):
                for cat in group:
                    lo, hi = cat.rooms.get(room.room_type, (0, 0))
                    for _ in range(int(self.rng.integers(lo, hi + 1))):
                        self.place(cat, room_index)

    def top_up_targets(self) -> bool:
        """Add absent target categories until each split has enough; ``False`` if impossible."""
        for split in (KNOWN_TARGETS, UNKNOWN_TARGETS):
            present = {o.category for o in self.objects} & split
            candidates = sorted(split - present)
            self.rng.shuffle(candidates)
            for name in candidates:
                if len(present) >= MIN_TARGETS_PER_SPLIT:
                    break
                cat = CATEGORY_BY_NAME[name]
                rooms = [i for i, r in enumerate(self.rooms) if r.room_type in cat.rooms]
                for room_index in rooms:
                    if self.place(cat, room_index):
                        present.add(name)
                        break
            if len(present) < MIN_TARGETS_PER_SPLIT:
                return False
        return True

    def choose_surfaces(self) -> None:
        """Draw the floor, wall and ceiling appearance."""
        self.surfaces = tuple(  # type: ignore[assignment]
            Surface(*options[int(self.rng.integers(len(options)))]) for options in (_FLOORS, _WALLS, _CEILINGS)
        )

    def build(self) -> Scene:
        """Freeze the current state into a :class:`Scene`."""
        if self.surfaces is None:
            self.choose_surfaces()
        floor, wall, ceiling = self.surfaces  # type: ignore[misc]
        return Scene(
            family=self.family,
            index=self.index,
            bounds=self.bounds,
            wall_height=self.wall_height,
            camera_height=self.camera_height,
            rooms=tuple(self.rooms),
            walls=tuple(self.walls),
            objects=tuple(self.objects),
            floor=floor,
            wall=wall,
            ceiling=ceiling,
        )

    def drop_unfindable(self, scene: Scene) -> int:
        """Remove objects of ``scene`` that cannot be found, and what stood on them; return the count."""
        checker = FindabilityChecker(scene)
        bad = {k for k in range(len(scene.objects)) if checker.find_pose(k) is None}
        bad |= {k for k, o in enumerate(self.objects) if o.parent in bad}
        if not bad:
            return 0
        remap: dict[int, int] = {}
        kept: list[ObjectInstance] = []
        for k, o in enumerate(self.objects):
            if k in bad:
                continue
            remap[k] = len(kept)
            parent = None if o.parent is None else remap[o.parent]
            kept.append(ObjectInstance(o.object_id, o.category, o.box, o.color, o.texture, o.relation, parent, o.room))
        self.objects = kept
        return len(bad)


def _finish(builder: SceneBuilder) -> Scene | None:
    """Furnish, top up and make findable; ``None`` when the attempt must be redrawn."""
    builder.choose_surfaces()
    builder.furnish()
    if not builder.top_up_targets():
        return None
    # One findability pass suffices: dropping objects only clears views and floor, so what
    # was findable stays findable. It can free an enclosed pocket of floor, hence the check.
    builder.drop_unfindable(builder.build())
    scene = builder.build()
    present = scene.categories()
    if not builder.floor_connected():
        return None
    if min(len(present & KNOWN_TARGETS), len(present & UNKNOWN_TARGETS)) < MIN_TARGETS_PER_SPLIT:
        return None
    return scene


def _grid_length(rng: np.random.Generator, lo: float, hi: float) -> float:
    """A random length in ``[lo, hi]`` that is a whole number of grid cells."""
    cells = rng.integers(round(lo / GRID_SIZE), round(hi / GRID_SIZE) + 1)
    return float(cells * GRID_SIZE)


def generate_room(family: str, index: int, room_type: str, seed: int, camera_height: float) -> Scene:
    """A single iTHOR-style room of ``room_type``, drawn from ``seed``."""
    if room_type not in ROOM_TYPES:
        raise ValueError(f"room type {room_type!r} is not one of {ROOM_TYPES}")
    for attempt in range(MAX_ATTEMPTS):
        rng = np.random.default_rng([seed, attempt])
        lo, hi = ROOM_SIDES[room_type]
        width, depth = _grid_length(rng, lo, hi), _grid_length(rng, lo, hi)
        bounds: Rect = (0.0, 0.0, width, depth)
        builder = SceneBuilder(
            rng, family, index, bounds, float(rng.uniform(2.5, 3.0)), camera_height, [Room(room_type, bounds)], []
        )
        scene = _finish(builder)
        if scene is not None:
            return scene
    raise RuntimeError(f"could not generate {family}/{index} in {MAX_ATTEMPTS} attempts")


@dataclass(frozen=True)
class _Door:
    vertical: bool  # wall along z at x = line (True) or along x at z = line (False)
    line: float
    lo: float
    hi: float


def _split_layout(
    rng: np.random.Generator, bounds: Rect, n_rooms: int
) -> tuple[list[Rect], list[Box], list[_Door]] | None:
    """Binary space partition of ``bounds`` into rooms joined by doorways."""
    min_side = 2.5
    leaves: list[Rect] = [bounds]
    walls: list[Box] = []
    doors: list[_Door] = []
    height = 3.0
    t = WALL_THICKNESS / 2
    while len(leaves) < n_rooms:
        leaves.sort(key=lambda r: -(r[2] - r[0]) * (r[3] - r[1]))
        for li, (x0, z0, x1, z1) in enumerate(leaves):
            vertical = (x1 - x0) >= (z1 - z0)
            lo, hi = (x0, x1) if vertical else (z0, z1)
            a, b = (z0, z1) if vertical else (x0, x1)
            if hi - lo < 2 * min_side:
                continue
            choices = np.arange(lo + min_side, hi - min_side + 1e-9, GRID_SIZE)
            rng.shuffle(choices)
            # The new wall must not end inside a doorway of the walls it meets.
            for s in choices:
                if not any(
                    d.vertical != vertical and d.line in (a, b) and d.lo - DOOR_CLEARANCE < s < d.hi + DOOR_CLEARANCE
                    for d in doors
                ):
                    break
            else:
                continue
            s = float(s)
            door_lo = a + 0.25 + float(rng.integers(round((b - a - DOOR_WIDTH - 0.5) / GRID_SIZE) + 1)) * GRID_SIZE
            doors.append(_Door(vertical, s, door_lo, door_lo + DOOR_WIDTH))
            for seg_lo, seg_hi in ((a, door_lo), (door_lo + DOOR_WIDTH, b)):
                if seg_hi - seg_lo > 1e-6:
                    walls.append(
                        (s - t, 0.0, seg_lo, s + t, height, seg_hi)
                        if vertical
                        else (seg_lo, 0.0, s - t, seg_hi, height, s + t)
                    )
            del leaves[li]
            if vertical:
                leaves += [(x0, z0, s, z1), (s, z0, x1, z1)]
            else:
                leaves += [(x0, z0, x1, s), (x0, s, x1, z1)]
            break
        else:
            return None
    return leaves, walls, doors


def generate_apartment(family: str, index: int, layout_seed: int, content_seed: int, camera_height: float) -> Scene:
    """A RoboTHOR-style apartment: the wall layout comes from ``layout_seed`` (shared by the
    variants of one layout), furniture and objects from ``content_seed``."""
    for attempt in range(MAX_ATTEMPTS):
        lrng = np.random.default_rng([layout_seed, attempt])
        width, depth = _grid_length(lrng, 9.0, 12.0), _grid_length(lrng, 7.0, 9.5)
        bounds: Rect = (0.0, 0.0, width, depth)
        split = _split_layout(lrng, bounds, int(lrng.integers(4, 6)))
        if split is None:
            continue
        leaves, walls, doors = split
        t = WALL_THICKNESS / 2
        rects = [
            (
                x0 + (t if x0 > 0 else 0),
                z0 + (t if z0 > 0 else 0),
                x1 - (t if x1 < width else 0),
                z1 - (t if z1 < depth else 0),
            )
            for x0, z0, x1, z1 in leaves
        ]
        by_area = sorted(range(len(rects)), key=lambda i: -(rects[i][2] - rects[i][0]) * (rects[i][3] - rects[i][1]))
        types = [*["LivingRoom", "Kitchen", "Bedroom", "Bedroom"][: len(rects) - 1], "Bathroom"]
        rooms = [Room("LivingRoom", r) for r in rects]
        for rank, i in enumerate(by_area):
            rooms[i] = Room(types[rank], rects[i])
        keepouts = [
            (d.line - DOOR_CLEARANCE, d.lo, d.line + DOOR_CLEARANCE, d.hi)
            if d.vertical
            else (d.lo, d.line - DOOR_CLEARANCE, d.hi, d.line + DOOR_CLEARANCE)
            for d in doors
        ]
        crng = np.random.default_rng([content_seed, attempt])
        builder = SceneBuilder(crng, family, index, bounds, 3.0, camera_height, rooms, list(walls), keepouts)
        _add_wall_blocks(builder)
        scene = _finish(builder)
        if scene is not None:
            return scene
    raise RuntimeError(f"could not generate {family}/{index} in {MAX_ATTEMPTS} attempts")


def _add_wall_blocks(builder: SceneBuilder) -> None:
    """RoboTHOR's free-standing wall blocks: up to two full-height pillars per apartment."""
    for _ in range(int(builder.rng.integers(0, 3))):
        room = builder.rooms[int(builder.rng.integers(len(builder.rooms)))]
        x0, z0, x1, z1 = room.rect
        sx, sz = builder.rng.uniform(0.25, 0.6, size=2)
        if x1 - x0 < sx + 2.0 or z1 - z0 < sz + 2.0:
            continue
        px = float(builder.rng.uniform(x0 + 1.0, x1 - 1.0 - sx))
        pz = float(builder.rng.uniform(z0 + 1.0, z1 - 1.0 - sz))
        rect = (px, pz, px + float(sx), pz + float(sz))
        if any(_overlaps(rect, k) for k in builder.keepouts) or not builder.floor_connected((rect,)):
            continue
        builder.walls.append(
            (round(rect[0], 4), 0.0, round(rect[1], 4), round(rect[2], 4), builder.wall_height, round(rect[3], 4))
        )

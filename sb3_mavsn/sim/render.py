"""Egocentric RGB, depth, semantic and instance rendering of a scene.

The renderer owns the scene's static geometry as flat arrays and draws pinhole views, one
per :meth:`Renderer.render` or all agents' of a step per :meth:`Renderer.render_agents`, each
in one kernel call (:mod:`sb3_mavsn.sim.raycast`), optionally reusing the body-less views of
camera poses drawn before (``view_cache``). Instance ids index :attr:`Renderer.instance_labels`:

- 0 floor, 1 ceiling, 2 outer walls, then one id per interior wall,
- then one id per object (``Renderer.object_instance(k)`` for ``scene.objects[k]``),
- then one id per agent body (``Renderer.agent_instance(a)``).

Depth is the z-buffer depth in metres (distance along the optical axis to the first surface
hit), exact up to float32 rounding.
"""

from __future__ import annotations

import weakref
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from sb3_mavsn.checks import is_integer
from sb3_mavsn.sim import raycast
from sb3_mavsn.world.camera import direction_table, pixel_directions
from sb3_mavsn.world.catalog import TEXTURES
from sb3_mavsn.world.labels import AGENT_LABEL, CEILING_LABEL, FLOOR_LABEL, WALL_LABEL, category_label
from sb3_mavsn.world.model import Scene

AGENT_BODY_HALF_WIDTH = 0.18
"""Half the side of the box that draws another agent's body (metres)."""
AGENT_COLOURS: tuple[tuple[int, int, int], ...] = (
    (230, 60, 60),
    (60, 120, 230),
    (60, 190, 90),
    (230, 170, 40),
    (170, 80, 210),
)
MAX_AGENTS = len(AGENT_COLOURS)


@dataclass(frozen=True)
class View:
    """One rendered egocentric frame (fresh arrays, owned by the caller)."""

    rgb: np.ndarray | None
    """``(H, W, 3)`` uint8, or ``None`` when colour was not requested."""
    depth: np.ndarray
    """``(H, W)`` float32 metres."""
    semantic: np.ndarray
    """``(H, W)`` int16 label ids (:mod:`sb3_mavsn.world.labels`)."""
    instance: np.ndarray
    """``(H, W)`` int32 instance ids (see module docstring)."""
    horizon: float | None = None
    """The camera's horizon in degrees (positive looks down), which the camera's owner knows
    (the renderer always sets it; ``None`` for a view built without one)."""
    camera_height: float | None = None
    """The camera's height above the floor in metres, which the camera's owner knows too (the
    renderer always sets it; ``None`` for a view built without one)."""


class _RayTables:
    """Ray tables of every orientation drawn so far at one image size, stacked for the kernel.

    ``tables[k]`` is ``(2, 3, H*W)``: orientation ``k``'s ray directions and their inverses
    from :func:`direction_table`, one component per row (the layout the kernels vectorise).
    """

    MAX_SLOTS = 64
    """Orientations kept before the stack starts over (agents use 16)."""

    def __init__(self, width: int, height: int) -> None:
        self.width, self.height = width, height
        self.slots: dict[tuple[float, float], int] = {}
        self.tables = np.empty((0, 2, 3, width * height))
        self.rotations = np.empty((0, 3, 3))

    def slots_of(self, orientations: Sequence[tuple[float, float]]) -> np.ndarray:
        """Indices of orientations ``(yaw, horizon)`` in :attr:`tables`, adding new ones.

        A full stack starts over *before* any of them is looked up, so all indices of one
        call refer to the same stack.
        """
        keys = [(float(yaw), float(horizon)) for yaw, horizon in orientations]
        new = {key for key in keys if key not in self.slots}
        if len(self.slots) + len(new) > self.MAX_SLOTS:
            self.__init__(self.width, self.height)
        for key in keys:
            if key not in self.slots:
                dirs, inv, rotation = direction_table(self.width, self.height, *key)
                self.tables = np.concatenate([self.tables, np.stack([dirs.T, inv.T])[None]])
                self.rotations = np.concatenate([self.rotations, rotation[None]])
                self.slots[key] = len(self.slots)
        return np.array([self.slots[key] for key in keys], dtype=np.int64)


@lru_cache(maxsize=8)
def _ray_tables(width: int, height: int) -> _RayTables:
    """The shared :class:`_RayTables` of one image size."""
    return _RayTables(width, height)


_NO_BODIES = np.empty((0, 6), dtype=np.float64)
_SPARE_BASES: dict[tuple[int, int], list[tuple[np.ndarray, ...]]] = {}
"""Base arrays of renderers that are gone, by (slots, pixels). A simulator lives one episode:
the next one takes these, whose pages are mapped already (first touch of 14 MB cost 4-19 ms)."""
MAX_SPARE_BASES = 2
"""Spare base arrays kept per (slots, pixels); more are freed."""


def _keep_spare_bases(key: tuple[int, int], bases: tuple[np.ndarray, ...]) -> None:
    """Keep the base arrays of a renderer that is gone for the next one (up to :data:`MAX_SPARE_BASES`)."""
    spare = _SPARE_BASES.setdefault(key, [])
    if len(spare) < MAX_SPARE_BASES:
        spare.append(bases)


def _take_bases(slots: int, pixels: int) -> tuple[np.ndarray, ...]:
    """Arrays for ``slots`` bases of ``pixels`` pixels: has-colour flags, depth, instance, face, semantic, colour."""
    spare = _SPARE_BASES.get((slots, pixels))
    if spare:
        return spare.pop()
    return (
        np.zeros(slots, dtype=np.bool_),
        np.empty((slots, pixels), dtype=np.float32),
        np.empty((slots, pixels), dtype=np.int32),
        np.empty((slots, pixels), dtype=np.int8),
        np.empty((slots, pixels), dtype=np.int16),
        np.empty((slots, pixels, 3), dtype=np.uint8),
    )


class Renderer:
    """Draws egocentric views of one scene for up to :data:`MAX_AGENTS` agents.

    :param scene: the scene to draw.
    :param width: image width in pixels.
    :param height: image height in pixels.
    :param view_cache: how many *bases* to keep: the shell and scene boxes of one camera
        pose (everything but the agents' bodies), shaded once colour was asked for. A pose
        drawn again (an agent that turned back, or stayed while another moved) then costs
        a copy and the bodies. About 14 bytes a pixel each (224 KB at 128x128); 0 keeps none.
    """

    def __init__(self, scene: Scene, width: int = 128, height: int = 128, view_cache: int = 0) -> None:
        for name, value in (("width", width), ("height", height)):
            if not isinstance(value, int | np.integer) or not 8 <= value <= 2048:
                raise ValueError(f"{name} is {value!r}; expected an integer number of pixels in 8..2048")
        if not is_integer(view_cache) or view_cache < 0:
            raise ValueError(f"view_cache is {view_cache!r}; expected a non-negative integer")
        self.scene = scene
        self.width, self.height = int(width), int(height)
        self.view_cache = int(view_cache)
        self._base_slots: OrderedDict[tuple[float, float, float, float], int] = OrderedDict()
        self._bases: tuple[np.ndarray, ...] = ()
        _, self.focal = pixel_directions(self.width, self.height)
        self._rays = _ray_tables(self.width, self.height)
        self._bounds = np.array(scene.bounds, dtype=np.float64)
        n_walls = len(scene.walls)
        self._first_object = 3 + n_walls
        self._first_agent = self._first_object + len(scene.objects)
        boxes = [*scene.walls, *(obj.box for obj in scene.objects)]
        self._boxes = np.array(boxes, dtype=np.float64).reshape(-1, 6)
        self._box_inst = np.arange(3, self._first_agent, dtype=np.int32)

        labels = [FLOOR_LABEL, CEILING_LABEL, WALL_LABEL] + [WALL_LABEL] * n_walls
        labels += [category_label(obj.category) for obj in scene.objects] + [AGENT_LABEL] * MAX_AGENTS
        colours = [scene.floor.color, scene.ceiling.color] + [scene.wall.color] * (1 + n_walls)
        colours += [obj.color for obj in scene.objects] + list(AGENT_COLOURS)
        textures = [scene.floor.texture, scene.ceiling.texture] + [scene.wall.texture] * (1 + n_walls)
        textures += [obj.texture for obj in scene.objects] + ["plain"] * MAX_AGENTS
        self.instance_labels = np.array(labels, dtype=np.int16)
        self._colours = np.array(colours, dtype=np.float64)
        self._texels = np.array([TEXTURES.index(t) for t in textures], dtype=np.int64) * raycast.TEXTURE_TILE**2

    @property
    def num_instances(self) -> int:
        """Number of instance ids (structure, objects and agent bodies)."""
        return len(self.instance_labels)

    def object_instance(self, k: int) -> int:
        """Instance id of ``scene.objects[k]``."""
        return self._first_object + k

    def agent_instance(self, a: int) -> int:
        """Instance id of agent ``a``'s body."""
        return self._first_agent + a

    def agent_boxes(self, positions: np.ndarray, skip: int) -> tuple[np.ndarray, np.ndarray]:
        """Body boxes and instance ids of the agents at ``positions`` ``(N, 2)``, without agent ``skip``."""
        keep = [a for a in range(len(positions)) if a != skip]
        r = AGENT_BODY_HALF_WIDTH
        top = self.scene.camera_height + 0.05
        xz = np.asarray(positions, dtype=np.float64).tolist()  # Python floats: a few times faster here
        boxes = np.array(
            [(xz[a][0] - r, 0.0, xz[a][1] - r, xz[a][0] + r, top, xz[a][1] + r) for a in keep], dtype=np.float64
        ).reshape(-1, 6)
        return boxes, np.array([self.agent_instance(a) for a in keep], dtype=np.int32)

    def render(
        self,
        x: float,
        z: float,
        yaw_deg: float,
        horizon_deg: float,
        others: tuple[np.ndarray, np.ndarray] | None = None,
        rgb: bool = True,
    ) -> View:
        """Render the view of a camera at floor position ``(x, z)``.

        :param others: other agents' bodies from :meth:`agent_boxes`, drawn as boxes.
        :param rgb: also shade the colour image (skip it for visibility checks).
        """
        bodies, ids = (_NO_BODIES, self._box_inst[:0]) if others is None else others
        return self._draw([(x, z, yaw_deg, horizon_deg)], bodies, ids, [-1], rgb)[0]

    def instance_pixels(self, x: float, z: float, yaw_deg: float, horizon_deg: float, idents: np.ndarray) -> np.ndarray:
        """Pixels of each object instance ``idents`` in the view :meth:`render` draws without bodies.

        The counts of ``render(...).instance``, found by casting only the rays that can see the
        objects (visibility checks: Found poses, scene validity), so many times cheaper.

        :param idents: object instance ids (:meth:`object_instance`).
        :raises ValueError: for an id that is not an object instance.
        """
        idents = np.asarray(idents, dtype=np.int64).reshape(-1)
        bad = idents[(idents < self._first_object) | (idents >= self._first_agent)]
        if bad.size:
            raise ValueError(
                f"instance ids {bad.tolist()} are not objects; expected {self._first_object}..{self._first_agent - 1}"
            )
        slot = int(self._rays.slots_of([(yaw_deg, horizon_deg)])[0])
        counts = np.zeros(len(idents), dtype=np.int64)
        raycast.count_instance_pixels(
            np.array([x, self.scene.camera_height, z], dtype=np.float64),
            self._rays.rotations[slot],
            self.focal,
            self.width,
            self._rays.tables[slot, 0],
            self._rays.tables[slot, 1],
            self._bounds,
            self.scene.wall_height,
            self._boxes,
            self._box_inst,
            idents - self._box_inst[0],  # box k (walls, then objects) is instance _box_inst[k]
            counts,
        )
        return counts

    def render_agents(
        self,
        positions: np.ndarray,
        agents: Sequence[int],
        orientations: Sequence[tuple[float, float]],
        rgb: bool = True,
        read_only: bool = False,
    ) -> list[View]:
        """Views of ``agents`` in one kernel call, each with every other agent's body drawn.

        :param positions: floor ``(x, z)`` of every agent ``(N, 2)``; agent ``a`` has body
            instance :meth:`agent_instance` ``(a)``.
        :param agents: the agents whose views to draw.
        :param orientations: ``(yaw, horizon)`` in degrees of each of ``agents``.
        :param rgb: also shade the colour images.
        :param read_only: hand out read-only arrays (cheaper than making each one so after).
        """
        bodies, ids = self.agent_boxes(positions, skip=-1)
        cameras = [(positions[a][0], positions[a][1], *o) for a, o in zip(agents, orientations, strict=True)]
        return self._draw(cameras, bodies, ids, agents, rgb, read_only)

    def _draw(
        self,
        cameras: Sequence[tuple[float, float, float, float]],
        bodies: np.ndarray,
        body_ids: np.ndarray,
        skip: Sequence[int],
        rgb: bool,
        read_only: bool = False,
    ) -> list[View]:
        """Views of cameras ``(x, z, yaw, horizon)``; view ``v`` draws every body but ``bodies[skip[v]]``."""
        V, H, W = len(cameras), self.height, self.width
        cams = np.array([(x, self.scene.camera_height, z) for x, z, _, _ in cameras], dtype=np.float64).reshape(-1, 3)
        slots = self._rays.slots_of([(yaw, horizon) for _, _, yaw, horizon in cameras])
        # Images (V, H, W[, 3]) handed out per view; the kernel sees them flat (V, H*W[, 3]).
        images = (
            np.empty((V, H, W), dtype=np.float32),
            np.empty((V, H, W), dtype=np.int32),
            np.empty((V, H, W), dtype=np.int16),
            np.empty((V if rgb else 0, H, W, 3), dtype=np.uint8),
        )
        depth, instance, semantic = (image.reshape(V, H * W) for image in images[:3])
        colour = images[3].reshape(-1, H * W, 3)
        face = np.empty((V, H * W), dtype=np.int8)
        if self.view_cache:
            bases, fresh = self._find_bases(cameras)
            pool = self._bases
        else:
            bases, fresh = np.arange(V), np.ones(V, dtype=np.bool_)
            pool = (np.zeros(V, dtype=np.bool_), depth, instance, face, semantic, colour)
        raycast.render_views(
            cams,
            slots,
            self._rays.tables,
            self._rays.rotations,
            self.focal,
            W,
            self._bounds,
            self.scene.wall_height,
            self._boxes,
            self._box_inst,
            bodies,
            body_ids,
            np.asarray(skip, dtype=np.int64),
            self._colours,
            self._texels,
            self.instance_labels,
            raycast.TILES,
            raycast.FACE_LIGHT,
            bases,
            fresh,
            *pool,
            not self.view_cache,
            rgb,
            depth,
            instance,
            face,
            semantic,
            colour,
        )
        if read_only:  # the per-view arrays below are views of these, so read-only too
            for image in images:
                image.setflags(write=False)
        return [
            View(
                rgb=images[3][v] if rgb else None,
                depth=images[0][v],
                semantic=images[2][v],
                instance=images[1][v],
                horizon=float(cameras[v][3]),
                camera_height=self.scene.camera_height,
            )
            for v in range(V)
        ]

    def _find_bases(self, cameras: Sequence[tuple[float, float, float, float]]) -> tuple[np.ndarray, np.ndarray]:
        """Base slot of each camera and whether it must be drawn (least recently used slots are reused)."""
        if not self._bases:
            key = (self.view_cache, self.height * self.width)
            self._bases = _take_bases(*key)
            weakref.finalize(self, _keep_spare_bases, key, self._bases)
        bases = np.empty(len(cameras), dtype=np.int64)
        fresh = np.zeros(len(cameras), dtype=np.bool_)
        for v, (x, z, yaw, horizon) in enumerate(cameras):
            key = (float(x), float(z), float(yaw), float(horizon))
            slot = self._base_slots.get(key)
            if slot is None:
                fresh[v] = True
                if len(self._base_slots) < self.view_cache:
                    slot = len(self._base_slots)
                else:
                    _, slot = self._base_slots.popitem(last=False)
                self._base_slots[key] = slot
            else:
                self._base_slots.move_to_end(key)
            bases[v] = slot
        return bases, fresh

"""Egocentric RGB, depth, semantic and instance rendering of a scene.

The renderer owns the scene's static geometry as flat arrays and draws one pinhole view per
call (kernels in :mod:`sb3_mavsn.sim.raycast`). Instance ids index :attr:`Renderer.instance_labels`:

- 0 floor, 1 ceiling, 2 outer walls, then one id per interior wall,
- then one id per object (``Renderer.object_instance(k)`` for ``scene.objects[k]``),
- then one id per agent body (``Renderer.agent_instance(a)``).

Depth is the z-buffer depth in metres (distance along the optical axis to the first surface
hit), exact up to float32 rounding.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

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


class Renderer:
    """Draws egocentric views of one scene for up to :data:`MAX_AGENTS` agents.

    :param scene: the scene to draw.
    :param width: image width in pixels.
    :param height: image height in pixels.
    """

    def __init__(self, scene: Scene, width: int = 128, height: int = 128) -> None:
        for name, value in (("width", width), ("height", height)):
            if not isinstance(value, int | np.integer) or not 8 <= value <= 2048:
                raise ValueError(f"{name} is {value!r}; expected an integer number of pixels in 8..2048")
        self.scene = scene
        self.width, self.height = int(width), int(height)
        _, self.focal = pixel_directions(self.width, self.height)
        self._face = np.empty(self.height * self.width, dtype=np.int8)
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
        self._textures = np.array([TEXTURES.index(t) for t in textures], dtype=np.int64)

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
        boxes = np.array(
            [
                (positions[a, 0] - r, 0.0, positions[a, 1] - r, positions[a, 0] + r, top, positions[a, 1] + r)
                for a in keep
            ],
            dtype=np.float64,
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
        cam = np.array([x, self.scene.camera_height, z], dtype=np.float64)
        dirs, inv, rotation = direction_table(self.width, self.height, float(yaw_deg), float(horizon_deg))
        H, W = self.height, self.width
        depth = np.empty(H * W, dtype=np.float32)
        instance = np.empty(H * W, dtype=np.int32)
        face = self._face
        raycast.cast_shell(cam, dirs, self._bounds, self.scene.wall_height, depth, instance, face)
        raycast.cast_boxes(cam, rotation, self.focal, W, inv, self._boxes, self._box_inst, depth, instance, face)
        if others is not None and len(others[0]):
            raycast.cast_boxes(cam, rotation, self.focal, W, inv, others[0], others[1], depth, instance, face)
        semantic = np.empty(H * W, dtype=np.int16)
        colour = np.empty((H * W, 3), dtype=np.uint8) if rgb else None
        if colour is not None:
            raycast.shade(
                cam, dirs, depth, instance, face, self._colours, self._textures, self.instance_labels, colour, semantic
            )
        else:
            np.take(self.instance_labels, instance, out=semantic)
        return View(
            rgb=None if colour is None else colour.reshape(H, W, 3),
            depth=depth.reshape(H, W),
            semantic=semantic.reshape(H, W),
            instance=instance.reshape(H, W),
        )

"""Top-down pictures of a scene: floor plan, objects, targets, agents and their paths."""

from __future__ import annotations

import itertools
import os
from collections.abc import Sequence

import cv2
import numpy as np

from sb3_mavsn.atomic import atomic_write_bytes
from sb3_mavsn.sim.navgrid import grid_to_world, reachable_mask
from sb3_mavsn.sim.render import AGENT_COLOURS
from sb3_mavsn.world.model import Scene
from sb3_mavsn.world.pose import Pose

_ROOM_TINTS = {
    "Kitchen": (236, 226, 206),
    "LivingRoom": (214, 228, 236),
    "Bedroom": (226, 214, 236),
    "Bathroom": (206, 236, 226),
}
_TARGET_COLOUR = (255, 64, 200)


def draw_topdown(
    scene: Scene,
    pixels_per_metre: int = 60,
    targets: Sequence[str] = (),
    paths: Sequence[Sequence[Pose]] = (),
    show_grid: bool = True,
) -> np.ndarray:
    """Render a top-down RGB picture (uint8 ``(H, W, 3)``, ``+z`` up, ``+x`` right).

    :param targets: categories whose instances get a pink outline, as in the paper's Fig. 1.
    :param paths: one pose sequence per agent; drawn as a line from a circle (start) to a
        triangle (the last pose, pointing along its yaw), in the agent's colour.
    :param show_grid: dot the reachable grid points.
    """
    x0, z0, x1, z1 = scene.bounds
    ppm = pixels_per_metre
    width, height = round((x1 - x0) * ppm), round((z1 - z0) * ppm)
    img = np.full((height, width, 3), 60, dtype=np.uint8)

    def px(x: float, z: float) -> tuple[int, int]:
        return round((x - x0) * ppm), round((z1 - z) * ppm)

    for room in scene.rooms:
        rx0, rz0, rx1, rz1 = room.rect
        cv2.rectangle(img, px(rx0, rz1), px(rx1, rz0), _ROOM_TINTS[room.room_type], thickness=-1)
    if show_grid:
        free = reachable_mask(scene)
        gx, gz = np.nonzero(free)
        wx, wz = grid_to_world(scene.bounds, gx, gz)
        for x, z in zip(wx, wz, strict=False):
            cv2.circle(img, px(float(x), float(z)), 1, (170, 170, 170), -1)
    for w in scene.walls:
        cv2.rectangle(img, px(w[0], w[5]), px(w[3], w[2]), (50, 50, 50), thickness=-1)
    # Tall things first so small objects on top stay visible.
    for obj in sorted(scene.objects, key=lambda o: (o.relation != "floor", o.box[4])):
        ox0, _, oz0, ox1, _, oz1 = obj.box
        colour = tuple(int(c) for c in obj.color)
        cv2.rectangle(img, px(ox0, oz1), px(ox1, oz0), colour, thickness=-1)
        cv2.rectangle(img, px(ox0, oz1), px(ox1, oz0), (30, 30, 30), thickness=1)
        if obj.category in targets:
            cv2.rectangle(img, px(ox0 - 0.06, oz1 + 0.06), px(ox1 + 0.06, oz0 - 0.06), _TARGET_COLOUR, thickness=2)
    for room in scene.rooms:
        cv2.putText(
            img,
            room.room_type,
            px(room.rect[0] + 0.1, room.rect[3] - 0.25),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.45,
            (20, 20, 20),
            1,
        )
    for a, path in enumerate(paths):
        colour = AGENT_COLOURS[a % len(AGENT_COLOURS)]
        points = [px(*(float(v) for v in grid_to_world(scene.bounds, p.gx, p.gz))) for p in path]
        if not points:
            continue
        for p, q in itertools.pairwise(points):
            cv2.line(img, p, q, colour, 2)
        cv2.circle(img, points[0], max(3, ppm // 10), colour, -1)
        last = path[-1]
        heading = np.deg2rad(last.yaw)
        tip = np.array([np.sin(heading), -np.cos(heading)]) * ppm * 0.2
        side = np.array([tip[1], -tip[0]]) * 0.6
        centre = np.array(points[-1], dtype=np.float64)
        triangle = np.array([centre + tip, centre - tip * 0.5 + side, centre - tip * 0.5 - side], dtype=np.int32)
        cv2.fillPoly(img, [triangle], colour)
    return img


def write_png(path: str | os.PathLike[str], image: np.ndarray) -> None:
    """Write an RGB image as PNG atomically."""
    ok, data = cv2.imencode(".png", cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
    if not ok:
        raise RuntimeError(f"could not encode a PNG for {os.fspath(path)!r}")
    atomic_write_bytes(path, data.tobytes())

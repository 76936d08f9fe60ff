"""Scene validity: connected reachable floor, and every object findable from some pose.

"Findable" uses exactly the simulator's Found rule at the default 128x128 resolution: from
some free grid point closer than 1.0 m, with some yaw and horizon, the object covers at
least the Found pixel threshold of an unobstructed view (no other agents in the scene).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sb3_mavsn.sim.navgrid import HORIZONS, YAWS, grid_to_world, num_components, reachable_mask
from sb3_mavsn.sim.render import Renderer
from sb3_mavsn.sim.simulator import FOUND_DISTANCE, found_min_pixels
from sb3_mavsn.world.model import Scene
from sb3_mavsn.world.pose import Pose

VALIDATION_RESOLUTION = 128


@dataclass(frozen=True)
class ValidityReport:
    """Outcome of :func:`check_scene`."""

    connected: bool
    """Whether the free grid points form one 4-connected component."""
    free_points: int
    unfindable: tuple[str, ...]
    """Object ids that no reachable pose can find."""

    @property
    def valid(self) -> bool:
        return self.connected and self.free_points > 0 and not self.unfindable


class FindabilityChecker:
    """Searches, per object, for a reachable pose from which Found would succeed."""

    def __init__(self, scene: Scene, free: np.ndarray | None = None) -> None:
        self.scene = scene
        self.free = reachable_mask(scene) if free is None else free
        self.renderer = Renderer(scene, VALIDATION_RESOLUTION, VALIDATION_RESOLUTION)
        self.min_pixels = found_min_pixels(VALIDATION_RESOLUTION, VALIDATION_RESOLUTION)
        gx, gz = np.nonzero(self.free)
        self._points = list(zip(gx.tolist(), gz.tolist(), strict=False))
        wx, wz = grid_to_world(scene.bounds, gx, gz)
        self._world = np.stack([wx, wz], axis=1) if len(gx) else np.zeros((0, 2))

    def find_pose(self, k: int) -> Pose | None:
        """A pose from which ``scene.objects[k]`` counts as found, or ``None``.

        Candidates are tried nearest first, facing the object first, with the horizon that
        points the camera closest to the object's centre first, so most objects succeed on
        the first render.
        """
        obj = self.scene.objects[k]
        ident = self.renderer.object_instance(k)
        cx = 0.5 * (obj.box[0] + obj.box[3])
        cy = 0.5 * (obj.box[1] + obj.box[4])
        cz = 0.5 * (obj.box[2] + obj.box[5])
        x0, z0, x1, z1 = obj.footprint
        wx, wz = self._world[:, 0], self._world[:, 1]
        dist = np.hypot(np.maximum(np.maximum(x0 - wx, 0.0), wx - x1), np.maximum(np.maximum(z0 - wz, 0.0), wz - z1))
        near = np.nonzero(dist < FOUND_DISTANCE)[0]
        for i in near[np.argsort(dist[near], kind="stable")]:
            (gx, gz), x, z = self._points[i], float(wx[i]), float(wz[i])
            bearing = math.degrees(math.atan2(cx - x, cz - z)) % 360
            yaws = sorted(YAWS, key=lambda y: min(abs(y - bearing), 360 - abs(y - bearing)))
            elevation = math.degrees(math.atan2(self.scene.camera_height - cy, math.hypot(cx - x, cz - z)))
            horizons = sorted(HORIZONS, key=lambda h: abs(h - elevation))
            for yaw in yaws[:3]:
                for horizon in horizons:
                    if self.renderer.instance_pixels(x, z, yaw, horizon, np.array([ident]))[0] >= self.min_pixels:
                        return Pose(gx, gz, yaw, horizon)
        return None


def check_scene(scene: Scene) -> ValidityReport:
    """Check that the reachable floor is connected and every object can be found."""
    free = reachable_mask(scene)
    checker = FindabilityChecker(scene, free)
    unfindable = tuple(obj.object_id for k, obj in enumerate(scene.objects) if checker.find_pose(k) is None)
    return ValidityReport(connected=num_components(free) == 1, free_points=int(free.sum()), unfindable=unfindable)

"""The paper's sub-goal reward R_u = alpha * d(dis_to) + beta * d(dis_ko), on the true map.

``dis_to(p)`` is the geodesic distance (metres, on the free navigation grid of the real
scene) from grid point ``p`` to the nearest point from which a not-yet-found target counts
as near (closer than the Found distance to one of its instances); ``dis_ko`` is the same for
the other key objects (the targets' neighbours in the scene prior). A sub-goal off the free
floor is snapped to the nearest free point first. When nothing of a kind is left (all
targets found, or no related category in the scene) that term is 0.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from sb3_mavsn.sim.navgrid import GRID_SIZE, geodesic_steps, grid_to_world
from sb3_mavsn.sim.simulator import FOUND_DISTANCE
from sb3_mavsn.world.model import Scene


def _gap_squared(footprint: np.ndarray, px: np.ndarray | float, pz: np.ndarray | float) -> np.ndarray:
    """Squared horizontal distance from points ``(px, pz)`` to axis-aligned footprints ``(x0, z0, x1, z1)``
    (stacked on the first axis; broadcasts); 0 inside."""
    x0, z0, x1, z1 = footprint
    dx = np.maximum(np.maximum(x0 - px, 0.0), px - x1)
    dz = np.maximum(np.maximum(z0 - pz, 0.0), pz - z1)
    return dx * dx + dz * dz


class DistanceFields:
    """Geodesic distance fields to a task's unfound targets and to its other key objects.

    :param scene: the real scene.
    :param free: its free navigation grid (``Simulator.free``).
    :param targets: the task's target categories.
    :param related: the other key categories (empty without the prior).
    """

    def __init__(self, scene: Scene, free: np.ndarray, targets: Iterable[str], related: Iterable[str]) -> None:
        targets, related = tuple(targets), tuple(related)
        self.free = free
        nx, nz = free.shape
        px, pz = grid_to_world(scene.bounds, np.arange(nx)[:, None], np.arange(nz)[None, :])
        self._near: dict[str, np.ndarray] = {}
        self._footprints: dict[str, list[tuple[float, float, float, float]]] = {}
        for name in {*targets, *related}:
            self._footprints[name] = [o.footprint for o in scene.objects if o.category == name]
            near = np.zeros(free.shape, dtype=bool)
            for footprint in self._footprints[name]:
                near |= _gap_squared(np.asarray(footprint), px, pz) < FOUND_DISTANCE**2
            self._near[name] = near & free
        self._bounds = scene.bounds
        self._targets = targets
        self._remaining = self._targets
        self._related = tuple(r for r in related if r not in self._targets)
        free_x, free_z = np.nonzero(free)
        self._free_points = np.stack([free_x, free_z], axis=1)
        self.ko_field = self._field(self._related)
        self.to_field = self._field(self._targets)

    def _sources(self, names: Iterable[str]) -> np.ndarray:
        """The free grid points from which one of ``names`` is near."""
        sources = np.zeros(self.free.shape, dtype=bool)
        for name in names:
            sources |= self._near[name]
        return sources

    def _field(self, names: Iterable[str]) -> np.ndarray | None:
        sources = self._sources(names)
        if not sources.any():
            return None
        steps = geodesic_steps(self.free, sources)
        metres = steps.astype(np.float64) * GRID_SIZE
        metres[steps < 0] = np.nan
        return metres

    def update_found(self, found: Iterable[str]) -> None:
        """Recompute the target field without the targets found so far."""
        done = set(found)
        self._remaining = tuple(t for t in self._targets if t not in done)
        self.to_field = self._field(self._remaining)

    def snap(self, gx: int, gz: int) -> tuple[int, int]:
        """The free grid point nearest (Euclidean) to ``(gx, gz)``."""
        d2 = (self._free_points[:, 0] - gx) ** 2 + (self._free_points[:, 1] - gz) ** 2
        k = int(np.argmin(d2))
        return int(self._free_points[k, 0]), int(self._free_points[k, 1])

    @staticmethod
    def _value(field: np.ndarray | None, point: tuple[int, int]) -> float:
        if field is None:
            return 0.0
        value = field[point]
        return float(np.nanmax(field)) if np.isnan(value) else float(value)

    def distances(self, gx: int, gz: int) -> tuple[float, float]:
        """``(dis_to, dis_ko)`` in metres of the (snapped) grid point."""
        point = self.snap(gx, gz)
        return self._value(self.to_field, point), self._value(self.ko_field, point)

    def nearest_target_point(self, gx: int, gz: int) -> tuple[int, int] | None:
        """The free grid point nearest (geodesically) to ``(gx, gz)`` from which an unfound target is near.

        Privileged (it reads the real scene): the teacher of :mod:`sb3_mavsn.training.imitation`.
        ``None`` when every target is found or none can be reached.
        """
        sources = self._sources(self._remaining)
        if not sources.any():
            return None
        start = np.zeros(self.free.shape, dtype=bool)
        start[self.snap(gx, gz)] = True
        steps = geodesic_steps(self.free, start)
        reachable = sources & (steps >= 0)
        if not reachable.any():
            return None
        point = np.unravel_index(int(np.argmin(np.where(reachable, steps, np.iinfo(steps.dtype).max))), steps.shape)
        return int(point[0]), int(point[1])

    def nearest_target_centre(self, gx: int, gz: int) -> tuple[float, float] | None:
        """World ``(x, z)`` of the footprint centre of the unfound target instance the agent at ``(gx, gz)``
        reaches first: the instance nearest to :meth:`nearest_target_point`.

        Privileged, like that point; ``None`` when it is ``None``.
        """
        point = self.nearest_target_point(gx, gz)
        if point is None:
            return None
        px, pz = grid_to_world(self._bounds, *point)
        footprints = np.array([f for name in self._remaining for f in self._footprints[name]], dtype=np.float64)
        x0, z0, x1, z1 = footprints[int(np.argmin(_gap_squared(footprints.T, px, pz)))]
        return float((x0 + x1) / 2), float((z0 + z1) / 2)


def subgoal_reward(
    fields: DistanceFields, previous: tuple[int, int], current: tuple[int, int], alpha: float, beta: float
) -> float:
    """The paper's ``R_u = alpha * (dis_to(sg_{u-1}) - dis_to(sg_u)) + beta * (dis_ko(sg_{u-1}) - dis_ko(sg_u))``
    for sub-goal grid points ``previous`` (``sg_{u-1}``) and ``current`` (``sg_u``)."""
    old_to, old_ko = fields.distances(*previous)
    new_to, new_ko = fields.distances(*current)
    return alpha * (old_to - new_to) + beta * (old_ko - new_ko)

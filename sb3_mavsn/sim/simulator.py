"""Multi-agent primitive-action simulator with ground-truth Found judging.

Action semantics (one :meth:`Simulator.step` moves every agent once, in lock-step):

- ``MoveAhead`` moves 0.25 m along the yaw to the next grid point. It fails (pose unchanged)
  when that point is not free floor, or when another agent stands there at the start of
  the step (even one that moves away in the same step), or when a lower-indexed agent moves
  onto the same point in the same step. Two agents swapping places therefore both fail, and
  the outcome never depends on anything but the state and the actions.
- ``RotateRight`` / ``RotateLeft`` turn 90 degrees (yaw grows to the right, AI2-THOR);
  always succeed.
- ``LookUp`` / ``LookDown`` tilt the camera 30 degrees within -30 (up) .. 60 (down); a tilt
  past the limit fails and leaves the horizon unchanged.
- ``Found`` is judged on the agent's current view (the state before the step's moves): it
  succeeds when at least one task target not found yet has an instance with at least
  :func:`found_min_pixels` pixels in the instance segmentation and a horizontal distance
  below :data:`FOUND_DISTANCE` from the agent's position to the instance's footprint; every
  such target becomes found, credited to this agent.
- ``Done`` succeeds and freezes the agent: later actions of a Done agent fail and change
  nothing, but its body stays in the scene.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from sb3_mavsn.checks import is_integer
from sb3_mavsn.sim.navgrid import HORIZONS, YAW_STEP, YAWS, grid_shape, grid_to_world, reachable_mask
from sb3_mavsn.sim.render import MAX_AGENTS, Renderer, View
from sb3_mavsn.world.model import Scene
from sb3_mavsn.world.pose import Pose

FOUND_DISTANCE = 1.0
"""Found succeeds only for targets closer than this (metres, horizontal, to the footprint)."""
FOUND_MIN_PIXELS_AT_128 = 10
"""Visible pixels a target needs at 128x128 for Found; scaled by image area at other sizes."""
HORIZON_STEP = 30
VIEW_CACHE = 64
"""Camera poses whose body-less view a simulator keeps (:class:`Renderer`'s ``view_cache``,
14 MB at 128x128): agents turn and look in place, and a view drawn again then costs a copy
and the bodies. In ``bench sim`` 64 poses draw 6% fewer views whole than 32."""


class Action(IntEnum):
    """The paper's primitive actions, in the paper's order."""

    MOVE_AHEAD = 0
    ROTATE_RIGHT = 1
    ROTATE_LEFT = 2
    LOOK_UP = 3
    LOOK_DOWN = 4
    FOUND = 5
    DONE = 6


NUM_ACTIONS = len(Action)


def found_min_pixels(width: int, height: int) -> int:
    """Pixels a target must cover for Found: 10 at 128x128, proportional to image area."""
    return max(1, math.ceil(FOUND_MIN_PIXELS_AT_128 * width * height / (128 * 128)))


@dataclass(frozen=True)
class StepResult:
    """Per-agent outcome of one step."""

    success: tuple[bool, ...]
    """Whether each agent's action succeeded."""
    found: tuple[tuple[str, ...], ...]
    """Target categories each agent's Found action found in this step."""


def footprint_distance(x: float, z: float, rect: tuple[float, float, float, float]) -> float:
    """Horizontal distance from ``(x, z)`` to the nearest point of ``rect`` (0 inside)."""
    dx = max(rect[0] - x, 0.0, x - rect[2])
    dz = max(rect[1] - z, 0.0, z - rect[3])
    return math.hypot(dx, dz)


class Simulator:
    """``num_agents`` agents acting in one scene.

    :param scene: the scene.
    :param num_agents: number of agents, 1 .. 5.
    :param width: image width of every view.
    :param height: image height of every view.
    :param view_cache: camera poses whose body-less views to keep (see :data:`VIEW_CACHE`).
    """

    def __init__(
        self, scene: Scene, num_agents: int, width: int = 128, height: int = 128, view_cache: int = VIEW_CACHE
    ) -> None:
        if not is_integer(num_agents) or not 1 <= num_agents <= MAX_AGENTS:
            raise ValueError(f"num_agents is {num_agents!r}; expected an integer in 1..{MAX_AGENTS}")
        self.scene = scene
        self.num_agents = int(num_agents)
        self.renderer = Renderer(scene, width, height, view_cache)
        self.free = reachable_mask(scene)
        self.min_pixels = found_min_pixels(width, height)
        self._poses: list[Pose] = []
        self._targets: tuple[str, ...] = ()
        self._target_instances: dict[str, list[tuple[int, tuple[float, float, float, float]]]] = {}
        self.found_by: dict[str, int] = {}
        self.done = [False] * self.num_agents
        self.steps = [0] * self.num_agents
        self._views: list[View | None] = [None] * self.num_agents
        self._xz = np.empty((0, 2))
        nx, nz = grid_shape(scene.bounds)
        world_x, world_z = grid_to_world(scene.bounds, np.arange(nx), np.arange(nz))
        self._world_x: list[float] = world_x.tolist()
        self._world_z: list[float] = world_z.tolist()

    # ----------------------------------------------------------------- state
    def reset(self, poses: Sequence[Pose], targets: Sequence[str]) -> None:
        """Place the agents at ``poses`` (the first ``num_agents`` are used) and set the targets.

        :raises ValueError: for too few poses, a pose off the free floor, repeated positions,
            an invalid yaw or horizon, or a target category absent from the scene.
        """
        if len(poses) < self.num_agents:
            raise ValueError(f"got {len(poses)} start poses for {self.num_agents} agents")
        chosen = list(poses[: self.num_agents])
        nx, nz = grid_shape(self.scene.bounds)
        for a, p in enumerate(chosen):
            for name in ("gx", "gz", "yaw", "horizon"):
                value = getattr(p, name)
                if not is_integer(value):
                    raise ValueError(f"agent {a}: {name} {value!r} is not an integer")
            if p.yaw not in YAWS:
                raise ValueError(f"agent {a}: yaw {p.yaw!r} is not one of {YAWS}")
            if p.horizon not in HORIZONS:
                raise ValueError(f"agent {a}: horizon {p.horizon!r} is not one of {HORIZONS}")
            if not (0 <= p.gx < nx and 0 <= p.gz < nz and self.free[p.gx, p.gz]):
                raise ValueError(f"agent {a}: grid point ({p.gx}, {p.gz}) is not free floor of {self.scene.name}")
        if len({(p.gx, p.gz) for p in chosen}) < len(chosen):
            raise ValueError(f"start poses {chosen} put two agents on one grid point")
        if len(set(targets)) != len(targets):
            raise ValueError(f"targets {list(targets)!r} repeat a category; each target must be distinct")
        present = self.scene.categories()
        missing = [t for t in targets if t not in present]
        if missing or not targets:
            raise ValueError(f"targets {list(targets)!r}: {missing or 'none given'} not present in {self.scene.name}")
        self._set_poses(chosen)
        self._targets = tuple(targets)
        self._target_instances = {
            t: [
                (self.renderer.object_instance(k), obj.footprint)
                for k, obj in enumerate(self.scene.objects)
                if obj.category == t
            ]
            for t in self._targets
        }
        self.found_by = {}
        self.done = [False] * self.num_agents
        self.steps = [0] * self.num_agents
        self._views = [None] * self.num_agents

    @property
    def poses(self) -> tuple[Pose, ...]:
        """Current pose of every agent."""
        return tuple(self._poses)

    @property
    def targets(self) -> tuple[str, ...]:
        """The task's target categories."""
        return self._targets

    @property
    def all_found(self) -> bool:
        """Whether every target has been found."""
        return len(self.found_by) == len(self._targets)

    @property
    def success(self) -> bool:
        """The paper's success: all targets found and all agents Done."""
        return self.all_found and all(self.done)

    def position(self, a: int) -> tuple[float, float]:
        """World ``(x, z)`` of agent ``a``."""
        self._pose(a)
        return float(self._xz[a, 0]), float(self._xz[a, 1])

    def _set_poses(self, poses: list[Pose]) -> None:
        """Set the poses and the world ``(x, z)`` of every agent that the renderer reads."""
        self._poses = poses
        self._xz = np.array([(self._world_x[p.gx], self._world_z[p.gz]) for p in poses], dtype=np.float64)

    def _pose(self, a: int) -> Pose:
        if not isinstance(a, int | np.integer) or not 0 <= a < self.num_agents:
            raise ValueError(f"agent index {a!r} is out of range 0..{self.num_agents - 1}")
        if not self._poses:
            raise RuntimeError("call reset() before using the simulator")
        return self._poses[a]

    # --------------------------------------------------------------- sensing
    def view(self, a: int, rgb: bool = True) -> View:
        """Agent ``a``'s egocentric view of the current state.

        The arrays are read-only: the simulator keeps the view (Found is judged on it) until
        this agent turns, looks or moves, or another agent moves, so callers that want to
        modify them copy first.
        """
        self._pose(a)
        self._render([a], rgb)
        return self._views[a]

    def observe(self, rgb: bool = True) -> list[View]:
        """Views of all agents (read-only, see :meth:`view`), the missing ones drawn in one renderer call."""
        return self.views(range(self.num_agents), rgb)

    def views(self, agents: Sequence[int], rgb: bool = True) -> list[View]:
        """Views of ``agents`` (read-only, see :meth:`view`), the missing ones drawn in one renderer call."""
        for a in agents:
            self._pose(a)
        self._render(agents, rgb)
        return [self._views[a] for a in agents]  # type: ignore[misc]

    def _render(self, agents: Sequence[int], rgb: bool) -> None:
        """Draw and keep the views of ``agents`` that are not kept yet (or lack colour that ``rgb`` asks for)."""
        if not self._poses:
            raise RuntimeError("call reset() before using the simulator")
        stale = [a for a in agents if self._views[a] is None or (rgb and self._views[a].rgb is None)]
        if not stale:
            return
        orientations = [(self._poses[a].yaw, self._poses[a].horizon) for a in stale]
        views = self.renderer.render_agents(self._xz, stale, orientations, rgb, read_only=True)
        for a, view in zip(stale, views, strict=True):
            self._views[a] = view

    def visible_targets(self, a: int) -> tuple[str, ...]:
        """Targets not found yet that a Found by agent ``a`` would find now (ground truth).

        Pixels are counted only for instances near enough (cheap first), one instance at a time.
        """
        instance = self.view(a, rgb=False).instance
        x, z = self.position(a)
        hits = []
        for target in self._targets:
            if target in self.found_by:
                continue
            for ident, rect in self._target_instances[target]:
                near = footprint_distance(x, z, rect) < FOUND_DISTANCE
                if near and np.count_nonzero(instance == ident) >= self.min_pixels:
                    hits.append(target)
                    break
        return tuple(hits)

    # ---------------------------------------------------------------- acting
    def step(self, actions: Sequence[int]) -> StepResult:
        """Apply one primitive action per agent (see the module docstring for the rules).

        :raises ValueError: for a wrong number of actions or an action outside 0..6.
        """
        if not self._poses:
            raise RuntimeError("call reset() before step()")
        if len(actions) != self.num_agents:
            raise ValueError(f"got {len(actions)} actions for {self.num_agents} agents")
        acts = []
        for a, act in enumerate(actions):
            if not is_integer(act) or not 0 <= act < NUM_ACTIONS:
                raise ValueError(
                    f"agent {a}: action {act!r} is not an integer in 0..{NUM_ACTIONS - 1} ({[x.name for x in Action]})"
                )
            acts.append(Action(int(act)))
        success = [False] * self.num_agents
        found: list[tuple[str, ...]] = [()] * self.num_agents
        active = [not d for d in self.done]
        # Found and Done are judged on the state the agents observed.
        for a, act in enumerate(acts):
            if not active[a]:
                continue
            self.steps[a] += 1
            if act == Action.FOUND:
                hits = self.visible_targets(a)
                for target in hits:
                    self.found_by[target] = a
                found[a] = hits
                success[a] = bool(hits)
            elif act == Action.DONE:
                self.done[a] = True
                success[a] = True
        new_poses = list(self._poses)
        occupied = {(p.gx, p.gz) for p in self._poses}
        claimed: set[tuple[int, int]] = set()
        nx, nz = self.free.shape
        for a, act in enumerate(acts):
            if not active[a]:
                continue
            p = self._poses[a]
            if act in (Action.ROTATE_RIGHT, Action.ROTATE_LEFT):
                turn = 90 if act == Action.ROTATE_RIGHT else -90
                new_poses[a] = Pose(p.gx, p.gz, (p.yaw + turn) % 360, p.horizon)
                success[a] = True
            elif act in (Action.LOOK_UP, Action.LOOK_DOWN):
                horizon = p.horizon + (-HORIZON_STEP if act == Action.LOOK_UP else HORIZON_STEP)
                if HORIZONS[0] <= horizon <= HORIZONS[-1]:
                    new_poses[a] = Pose(p.gx, p.gz, p.yaw, horizon)
                    success[a] = True
            elif act == Action.MOVE_AHEAD:
                dx, dz = YAW_STEP[p.yaw]
                cell = (p.gx + dx, p.gz + dz)
                inside = 0 <= cell[0] < nx and 0 <= cell[1] < nz
                if inside and self.free[cell] and cell not in occupied and cell not in claimed:
                    claimed.add(cell)
                    new_poses[a] = Pose(cell[0], cell[1], p.yaw, p.horizon)
                    success[a] = True
        if claimed:  # someone moved: every view may show that body elsewhere
            self._views = [None] * self.num_agents
            self._set_poses(new_poses)
        elif new_poses != self._poses:  # turns and looks: bodies stay, only those agents' views change
            self._views = [v if p == q else None for v, p, q in zip(self._views, self._poses, new_poses, strict=True)]
            self._poses = new_poses
        return StepResult(success=tuple(success), found=tuple(found))

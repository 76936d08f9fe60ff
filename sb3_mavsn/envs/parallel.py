"""The multi-agent MAVSN environment as a PettingZoo ``ParallelEnv``.

Description
    N agents (1..5) in one THOR-style scene must find every target category of a task and
    then all perform Done. Each agent perceives egocentric RGB-D, segments it (oracle or
    learned), builds a 5 cm semantic map and a key-object map, and shares maps as the
    options say (:class:`~sb3_mavsn.envs.config.EnvConfig`).

Action Space
    ``subgoal`` (default): ``Discrete(G * G)``; action ``a`` is the sub-goal cell
    ``(a // G, a % G)`` of a ``G x G`` grid of 0.5 m cells over the family's map extent
    (G = 16 for rooms, 24 for apartments). Inside ``step()`` every agent's BFS low level
    walks towards its sub-goal in lock-step for up to ``macro_steps`` (d = 10) primitive
    steps; the macro-step ends early when any agent reaches its sub-goal or a target is
    found. The low level emits Found when its own perception shows an unfound target within
    1.0 m, and Done once the agent knows every target is found.
    ``primitive``: ``Discrete(7)``, the paper's actions, one primitive step per ``step()``.

Observation Space
    ``map``: ``Dict(map=Box(0, 4, (K + 4, G, G), uint8), pose=Box(-1, 1, (5,)),
    last_action=Box(0, 1, (7,)), targets=Box(0, 1, (K,)))``: the fused semantic map (K class
    channels, occupied, explored) and the key-object map (targets, related objects),
    max-pooled to 0.5 m cells; the pose ``(x / extent, z / extent, sin yaw, cos yaw,
    horizon / 60)``; the last primitive action one-hot; the targets still unfound as far as
    the agent knows. ``rgb``: ``Dict(rgb=Box(0, 255, (3, H, W), uint8), last_action, targets)``.

Rewards
    Per agent and decision, the paper's ``R_u = alpha * (dis_to(sg_{u-1}) - dis_to(sg_u)) +
    beta * (dis_ko(sg_{u-1}) - dis_ko(sg_u))`` in metres (:mod:`sb3_mavsn.envs.rewards`); in
    primitive mode ``sg`` is the agent's position after the step. Optional extras
    (``found_reward``, ``success_reward``, ``step_penalty``) default to 0. A Done agent gets 0.

Termination
    Terminated when every agent has performed Done; truncated when ``max_steps`` (500)
    primitive steps or ``max_cycles`` decisions (default: no limit) have passed. A Done agent
    stays in ``agents``, frozen, until the end.

Communication
    ``comm``: at every decision each agent encodes its own map and sends it to the agents
    inside its communication area (:mod:`sb3_mavsn.comm.area`); receivers decode and merge.
    Found events (2 bytes: category id, finder) are broadcast to all agents in every
    sharing mode, so every agent knows when the task is complete. ``info`` counts the bytes.

Arguments
    See :class:`~sb3_mavsn.envs.config.EnvConfig`; ``render_mode="rgb_array"`` draws the top
    view with the agents' paths above their egocentric views.

Version History
    v0: initial release.
"""

from __future__ import annotations

import functools
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from sb3_mavsn.envs.actions import validate_actions
from sb3_mavsn.envs.config import MAP_EXTENT, SUBGOAL_CELL, EnvConfig
from sb3_mavsn.envs.knowledge import AgentKnowledge, visible_near_targets
from sb3_mavsn.envs.rewards import DistanceFields
from sb3_mavsn.mapping.pooling import max_pool
from sb3_mavsn.mapping.prior import load_graph, related_categories
from sb3_mavsn.mapping.semantic_map import CELL_SIZE, MAP_CAP, MapFrame, SemanticMap
from sb3_mavsn.planning.bfs import next_action
from sb3_mavsn.scenes.families import load_scene
from sb3_mavsn.scenes.labels import CATEGORY_IDS, NUM_CATEGORIES
from sb3_mavsn.scenes.tasks import Task, load_task_set
from sb3_mavsn.sim.navgrid import GRID_SIZE, YAW_STEP, grid_shape
from sb3_mavsn.sim.simulator import NUM_ACTIONS, Action, Simulator

RENDER_PIXELS_PER_METRE = 60
FOUND_EVENT_BYTES = 2
"""Bytes of a found event: the category id and the finder's index."""
POSE_FEATURES = 5


@functools.lru_cache(maxsize=1)
def default_prior() -> Any:
    """The shipped scene-prior graph (counted over the training scenes, see docs/scene_prior.md)."""
    import importlib.resources

    return load_graph(str(importlib.resources.files("sb3_mavsn.suite").joinpath("scene_prior.json")))


class MAVSNParallelEnv(ParallelEnv):
    """Multi-agent embodied visual semantic navigation (see the module docstring)."""

    metadata: ClassVar[dict[str, Any]] = {"name": "mavsn_v0", "render_modes": ["rgb_array"], "is_parallelizable": True}

    def __init__(self, render_mode: str | None = None, **options: Any) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode is {render_mode!r}; expected None or 'rgb_array'")
        self.config = EnvConfig.from_kwargs(**options)
        self.render_mode = render_mode
        self.possible_agents = [f"agent_{i}" for i in range(self.config.num_agents)]
        n_actions = self.config.grid**2 if self.config.action_mode == "subgoal" else NUM_ACTIONS
        self._observation_spaces = {agent: self._make_observation_space() for agent in self.possible_agents}
        self._action_spaces = {agent: spaces.Discrete(n_actions) for agent in self.possible_agents}
        self.agents: list[str] = []
        tasks = load_task_set(self.config.family, self.config.split, self.config.objects)
        start, stop = self.config.task_range or (0, len(tasks))
        self._tasks: tuple[Task, ...] = tasks[start:stop]
        self._rng = np.random.default_rng()
        # Load the shipped networks now, so a missing or broken file fails here, not mid-episode.
        self._segmenter = None
        if self.config.segmentation == "learned":
            from sb3_mavsn.perception.segmenters import make_segmenter

            self._segmenter = make_segmenter("learned")
        self._codec = None
        self._links: list[Any] = []
        if self.config.sharing == "comm" and self.config.codec == "autoencoder" and self.config.num_agents > 1:
            from sb3_mavsn.comm.autoencoder import MapCodec

            self._codec = MapCodec.load()
        self._sim: Simulator | None = None
        self._know: list[AgentKnowledge] = []
        self.task: Task | None = None
        self.task_index: int | None = None

    @property
    def tasks(self) -> tuple[Task, ...]:
        """The environment's task set (``reset(options={"task_index": i})`` picks ``tasks[i]``)."""
        return self._tasks

    @property
    def num_tasks(self) -> int:
        """Number of tasks in the environment's task set."""
        return len(self._tasks)

    # ------------------------------------------------------------------ spaces
    def _make_observation_space(self) -> spaces.Dict:
        cfg = self.config
        common = {
            "last_action": spaces.Box(0.0, 1.0, (NUM_ACTIONS,), np.float32),
            "targets": spaces.Box(0.0, 1.0, (NUM_CATEGORIES,), np.float32),
        }
        if cfg.observation == "rgb":
            rgb = spaces.Box(0, 255, (3, cfg.resolution, cfg.resolution), np.uint8)
            return spaces.Dict({"rgb": rgb, **common})
        grid = cfg.grid
        return spaces.Dict(
            {
                "map": spaces.Box(0, MAP_CAP, (NUM_CATEGORIES + 4, grid, grid), np.uint8),
                "pose": spaces.Box(-1.0, 1.0, (POSE_FEATURES,), np.float32),
                **common,
            }
        )

    def observation_space(self, agent: str) -> spaces.Dict:
        """The (per-agent, identical) observation space; the same object on every call."""
        return self._observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Discrete:
        """``Discrete(G * G)`` sub-goals or ``Discrete(7)`` primitive actions."""
        return self._action_spaces[agent]

    # ------------------------------------------------------------------- reset
    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        """Start an episode on a task drawn from the task set (or ``options={"task_index": i}``).

        Other option keys are ignored (PettingZoo's API test passes arbitrary ones).
        """
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        index = (options or {}).get("task_index")
        if index is None:
            index = int(self._rng.integers(len(self._tasks)))
        elif isinstance(index, bool) or not isinstance(index, int | np.integer) or not 0 <= index < len(self._tasks):
            raise ValueError(f"task_index is {index!r}; expected 0..{len(self._tasks) - 1}")
        self.task_index = int(index)
        cfg = self.config
        self.task = task = self._tasks[int(index)]
        scene = load_scene(cfg.family, task.scene)
        self._sim = sim = Simulator(scene, cfg.num_agents, cfg.resolution, cfg.resolution)
        sim.reset(task.starts, task.targets)
        related = tuple(sorted(related_categories(default_prior(), task.targets))) if cfg.prior else ()
        related = tuple(r for r in related if r in scene.categories())
        self._fields = DistanceFields(scene, sim.free, task.targets, related)
        cells = round(MAP_EXTENT[cfg.family] / CELL_SIZE)
        frame = MapFrame.of(scene, shape=(cells, cells))
        self._know = [AgentKnowledge.new(frame, task.targets, related) for _ in range(cfg.num_agents)]
        if self._codec is not None:
            from sb3_mavsn.comm.autoencoder import MapLink

            self._links = [MapLink(self._codec) for _ in range(cfg.num_agents)]
        for a, know in enumerate(self._know):
            pose = sim.poses[a]
            know.last_point = (pose.gx, pose.gz)
            know.path = [pose]
        self._step_count = 0
        self._decisions = 0
        self._perceive()
        self._communicate()
        self.agents = list(self.possible_agents)
        return self._observations(), self._infos()

    # ------------------------------------------------------------- perception
    def _needs_rgb(self) -> bool:
        return self.config.observation == "rgb" or self.config.segmentation == "learned"

    def _segment(self, view: Any) -> np.ndarray:
        if self._segmenter is None:
            return view.semantic
        return self._segmenter.segment(view)

    def _perceive(self) -> None:
        """Every active agent looks and maps what it sees."""
        sim = self._sim
        assert sim is not None
        cam_h = sim.scene.camera_height
        for a, know in enumerate(self._know):
            if sim.done[a]:
                continue
            view = sim.view(a, rgb=self._needs_rgb())
            know.semantic = self._segment(view)
            know.depth = view.depth
            pose = sim.poses[a]
            x, z = sim.position(a)
            know.own.update(know.semantic, know.depth, x, z, pose.yaw, pose.horizon, cam_h)

    def _communicate(self) -> None:
        """One round of map sharing under ``sharing="comm"``."""
        if self.config.sharing != "comm" or self.config.num_agents == 1:
            return
        from sb3_mavsn.comm.area import receivers

        sim = self._sim
        assert sim is not None
        positions = np.array([sim.position(a) for a in range(sim.num_agents)])
        yaws = np.array([p.yaw for p in sim.poses], dtype=np.float64)
        for a, know in enumerate(self._know):
            targets = receivers(positions, yaws, a)
            if not targets:
                continue
            own = know.own.data
            if self._codec is None:
                decoded, size = own, own.nbytes
            else:  # the link codes only what changed since the sender's last message
                message = self._links[a].send(own)
                decoded, size = self._links[a].receive(message, own.shape), message.nbytes
            know.bytes_sent += size * len(targets)
            for r in targets:
                self._know[r].fused.merge(decoded)
                self._know[r].bytes_received += size

    def _broadcast_found(self, finder: int, targets: tuple[str, ...]) -> None:
        for target in targets:
            for r, know in enumerate(self._know):
                know.found.add(target)
                if r != finder:
                    know.bytes_received += FOUND_EVENT_BYTES
            self._know[finder].bytes_sent += FOUND_EVENT_BYTES * (len(self._know) - 1)

    # -------------------------------------------------------------- low level
    def _low_level_action(self, a: int, first: bool) -> int | None:
        """The BFS controller's primitive action for agent ``a`` (``None``: sub-goal reached)."""
        sim, know = self._sim, self._know[a]
        assert sim is not None and know.semantic is not None and know.depth is not None
        remaining = tuple(t for t in sim.targets if t not in know.found)
        if not remaining:
            return int(Action.DONE)
        pose = sim.poses[a]
        if visible_near_targets(know.semantic, know.depth, pose, remaining, sim.min_pixels):
            return int(Action.FOUND)
        occupied = know.own.marked([NUM_CATEGORIES])
        goal = know.subgoal if know.subgoal is not None else (pose.gx, pose.gz)
        action = next_action(pose, goal, occupied, sim.scene.bounds, know.blocked, horizon=self.config.horizon)
        if action is None:
            return int(Action.ROTATE_RIGHT) if first else None
        return int(action)

    def _primitive_step(self, actions: list[int]) -> tuple[list[float], bool]:
        """Apply one primitive step for all agents; returns extra rewards and whether a target was found."""
        sim = self._sim
        assert sim is not None
        before = [sim.poses[a] for a in range(sim.num_agents)]
        result = sim.step(actions)
        self._step_count += 1
        extra = [0.0] * sim.num_agents
        any_found = False
        for a, act in enumerate(actions):
            know = self._know[a]
            if sim.done[a] and act != Action.DONE:
                continue
            know.last_action = act
            extra[a] -= self.config.step_penalty
            if act == Action.MOVE_AHEAD and not result.success[a]:
                dx, dz = YAW_STEP[before[a].yaw]
                know.blocked.add((before[a].gx + dx, before[a].gz + dz))
            if result.found[a]:
                any_found = True
                extra[a] += self.config.found_reward * len(result.found[a])
                self._broadcast_found(a, result.found[a])
            if sim.poses[a] != before[a]:
                know.path.append(sim.poses[a])
        if any_found:
            self._fields.update_found(sim.found_by)
        self._perceive()
        return extra, any_found

    def _subgoal_point(self, action: int) -> tuple[int, int]:
        g = self.config.grid
        u, v = divmod(int(action), g)
        nx, nz = grid_shape(self._sim.scene.bounds)  # type: ignore[union-attr]
        cells_per_subgoal = SUBGOAL_CELL / GRID_SIZE
        gx = int((u + 0.5) * cells_per_subgoal)
        gz = int((v + 0.5) * cells_per_subgoal)
        return min(gx, nx - 1), min(gz, nz - 1)

    def teacher_subgoal(self, agent: str) -> int:
        """Privileged sub-goal: the cell holding the centre of the unfound target instance the agent reaches
        first (geodesically, in the real scene; :meth:`DistanceFields.nearest_target_centre`); the agent's
        own cell when there is none. Not an observation: the teacher of :mod:`sb3_mavsn.policies.imitation`.

        Why the object's cell and not the cell of the nearest point from which it is near: the low
        level walks towards the object and so ends up facing it, where at the near point it may face
        away and never see it. On 60 rooms test tasks (N = 3, known objects) the object teacher reaches
        SR 98.3 / SPL 70.4, the near-point teacher SR 70 / SPL 48.6 (40 tasks).
        """
        sim = self._sim
        if sim is None or agent not in self.possible_agents:
            raise ValueError(f"teacher_subgoal({agent!r}): expected one of {self.possible_agents} after reset()")
        a = self.possible_agents.index(agent)
        pose = sim.poses[a]
        x, z = self._fields.nearest_target_centre(pose.gx, pose.gz) or sim.position(a)
        x0, z0 = sim.scene.bounds[:2]
        g = self.config.grid
        u, v = (min(max(int(c // SUBGOAL_CELL), 0), g - 1) for c in (x - x0, z - z0))
        return u * g + v

    # ------------------------------------------------------------------- step
    def step(self, actions: dict[str, int]) -> tuple[dict, dict, dict, dict, dict]:
        """One decision per agent (see the module docstring)."""
        sim = self._sim
        if sim is None:
            raise RuntimeError("call reset() before step()")
        if not self.agents:
            raise RuntimeError("the episode has ended; call reset() before step()")
        chosen = validate_actions(actions, self.agents, self.possible_agents, self._action_spaces)
        self._decisions += 1
        was_done = list(sim.done)
        rewards = [0.0] * sim.num_agents
        if self.config.action_mode == "primitive":
            extra, _ = self._primitive_step(chosen)
            points = [(p.gx, p.gz) for p in sim.poses]
        else:
            points = []
            for a, know in enumerate(self._know):
                know.subgoal = self._subgoal_point(chosen[a])
                know.blocked = set()
                points.append(know.subgoal)
            extra = [0.0] * sim.num_agents
            for k in range(self.config.macro_steps):
                if self._step_count >= self.config.max_steps or all(sim.done):
                    break
                planned = [
                    int(Action.DONE) if sim.done[a] else self._low_level_action(a, first=k == 0)
                    for a in range(sim.num_agents)
                ]
                if any(p is None for p in planned):
                    break
                step_extra, found = self._primitive_step([int(p) for p in planned])  # type: ignore[arg-type]
                extra = [e + s for e, s in zip(extra, step_extra, strict=True)]
                if found:
                    break
        cfg = self.config
        for a, know in enumerate(self._know):
            if was_done[a]:
                continue
            old_to, old_ko = self._fields.distances(*know.last_point)
            new_to, new_ko = self._fields.distances(*points[a])
            rewards[a] = cfg.alpha * (old_to - new_to) + cfg.beta * (old_ko - new_ko) + extra[a]
            know.last_point = points[a]
        terminated = all(sim.done)
        out_of_cycles = cfg.max_cycles is not None and self._decisions >= cfg.max_cycles
        truncated = not terminated and (self._step_count >= cfg.max_steps or out_of_cycles)
        if terminated and sim.success:
            rewards = [r + cfg.success_reward if not was_done[a] else r for a, r in enumerate(rewards)]
        self._communicate()
        observations, infos = self._observations(), self._infos()
        names = self.possible_agents
        reward_d = {n: float(rewards[a]) for a, n in enumerate(names)}
        term_d = {n: terminated for n in names}
        trunc_d = {n: truncated for n in names}
        if terminated or truncated:
            self.agents = []
        return observations, reward_d, term_d, trunc_d, infos

    # ------------------------------------------------------------ observations
    def _observations(self) -> dict[str, dict[str, np.ndarray]]:
        sim = self._sim
        assert sim is not None
        cfg = self.config
        central = None
        if cfg.sharing == "central" and cfg.observation == "map":
            central = SemanticMap(self._know[0].own.frame)
            for know in self._know:
                central.merge(know.own)
        out = {}
        for a, name in enumerate(self.possible_agents):
            know = self._know[a]
            last = np.zeros(NUM_ACTIONS, dtype=np.float32)
            if know.last_action >= 0:
                last[know.last_action] = 1.0
            targets = np.zeros(NUM_CATEGORIES, dtype=np.float32)
            for t in sim.targets:
                if t not in know.found:
                    targets[CATEGORY_IDS[t]] = 1.0
            if cfg.observation == "rgb":
                rgb = sim.view(a, rgb=True).rgb
                out[name] = {
                    "rgb": np.ascontiguousarray(rgb.transpose(2, 0, 1)),
                    "last_action": last,
                    "targets": targets,
                }
                continue
            if central is not None:
                fused = central
            elif cfg.sharing == "comm":
                know.fused.merge(know.own)
                fused = know.fused
            else:
                fused = know.own
            pose = sim.poses[a]
            x, z = sim.position(a)
            cam_h = sim.scene.camera_height
            keys = know.keys.compute(fused, know.semantic, know.depth, x, z, pose.yaw, pose.horizon, cam_h)
            block = round(SUBGOAL_CELL / CELL_SIZE)
            pooled = np.concatenate([max_pool(fused.data, block), max_pool(keys, block)], axis=0)
            extent = MAP_EXTENT[cfg.family]
            yaw = np.deg2rad(pose.yaw)
            pose_vec = np.array(
                [2 * x / extent - 1, 2 * z / extent - 1, np.sin(yaw), np.cos(yaw), pose.horizon / 60.0],
                dtype=np.float32,
            )
            out[name] = {"map": pooled, "pose": pose_vec, "last_action": last, "targets": targets}
        return out

    def _infos(self) -> dict[str, dict[str, Any]]:
        sim = self._sim
        assert sim is not None
        return {
            name: {
                "pose": sim.poses[a],
                "steps": sim.steps[a],
                "episode_steps": self._step_count,
                "done": sim.done[a],
                "found_by": dict(sim.found_by),
                "success": sim.success,
                "bytes_sent": self._know[a].bytes_sent,
                "bytes_received": self._know[a].bytes_received,
                "task_index": self.task_index,
                "scene": None if self.task is None else self.task.scene,
            }
            for a, name in enumerate(self.possible_agents)
        }

    # ------------------------------------------------------------------ render
    def render(self) -> np.ndarray | None:
        """Top view (targets, agents, paths) above the agents' egocentric RGB views."""
        if self.render_mode is None or self._sim is None:
            return None
        import cv2

        from sb3_mavsn.sim.topdown import draw_topdown

        sim = self._sim
        # One frame size per family (video encoders need it): the top view scaled to fill a
        # fixed square canvas along the scene's longer side, centred.
        side = int(MAP_EXTENT[self.config.family] * RENDER_PIXELS_PER_METRE)
        x0, z0, x1, z1 = sim.scene.bounds
        ppm = int(side // max(x1 - x0, z1 - z0))
        drawn = draw_topdown(sim.scene, ppm, sim.targets, [k.path for k in self._know], False)
        top = np.full((side, side, 3), 30, dtype=np.uint8)
        dz, dx = (side - drawn.shape[0]) // 2, (side - drawn.shape[1]) // 2
        top[dz : dz + drawn.shape[0], dx : dx + drawn.shape[1]] = drawn
        views = np.concatenate([sim.view(a, rgb=True).rgb for a in range(sim.num_agents)], axis=1)
        scale = top.shape[1] / views.shape[1]
        views = cv2.resize(
            views, (top.shape[1], max(1, round(views.shape[0] * scale))), interpolation=cv2.INTER_NEAREST
        )
        return np.concatenate([top, views], axis=0)

    def close(self) -> None:
        self._sim = None

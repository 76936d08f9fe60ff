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
    the agent knows. ``rgb``: ``Dict(rgb=Box(0, 255, (3, H, W), uint8), last_action, targets)``,
    and ``pose`` with sub-goal actions (a sub-goal is a grid cell).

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

Structure
    The class orchestrates one decision: perception (:mod:`sb3_mavsn.perception.segmenters`),
    mapping (:class:`~sb3_mavsn.envs.knowledge.AgentKnowledge`), communication
    (:class:`~sb3_mavsn.comm.protocol.CommProtocol`), the low level
    (:mod:`sb3_mavsn.planning.lowlevel`), rewards (:mod:`sb3_mavsn.envs.rewards`), observations
    (:class:`~sb3_mavsn.envs.observations.ObservationBuilder`) and the teacher
    (:mod:`sb3_mavsn.envs.teacher`); spaces and codings are named in :mod:`sb3_mavsn.envs.spaces`
    (docs/architecture.md). :meth:`MAVSNParallelEnv.enable_trace` records episodes for failure
    diagnosis (:mod:`sb3_mavsn.envs.trace`, docs/perception.md).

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

from sb3_mavsn.checks import is_integer
from sb3_mavsn.comm.protocol import CommProtocol
from sb3_mavsn.envs.actions import validate_actions
from sb3_mavsn.envs.config import MAP_EXTENT, EnvConfig
from sb3_mavsn.envs.knowledge import AgentKnowledge
from sb3_mavsn.envs.observations import ObservationBuilder
from sb3_mavsn.envs.rewards import DistanceFields, subgoal_reward
from sb3_mavsn.envs.spaces import OCCUPIED_CHANNEL, action_space
from sb3_mavsn.envs.teacher import teacher_subgoal
from sb3_mavsn.envs.trace import EpisodeTrace
from sb3_mavsn.mapping.prior import load_graph, related_categories
from sb3_mavsn.mapping.semantic_map import CELL_SIZE, MapFrame
from sb3_mavsn.perception.segmenters import make_segmenter
from sb3_mavsn.perception.teammates import label_teammates
from sb3_mavsn.planning.lowlevel import found_claims, low_level_action, macro_step, remember_failed_found
from sb3_mavsn.scenes.families import load_scene
from sb3_mavsn.scenes.tasks import Task, load_task_set
from sb3_mavsn.sim.navgrid import YAW_STEP
from sb3_mavsn.sim.simulator import Action, Simulator

RENDER_PIXELS_PER_METRE = 60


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
        self.config = cfg = EnvConfig.from_kwargs(**options)
        self.render_mode = render_mode
        self.possible_agents = [f"agent_{i}" for i in range(cfg.num_agents)]
        self._observer = ObservationBuilder(cfg)
        self._observation_spaces = {agent: self._observer.space for agent in self.possible_agents}
        self._action_spaces = {agent: action_space(cfg.action_mode, cfg.grid) for agent in self.possible_agents}
        self.agents: list[str] = []
        tasks = load_task_set(cfg.family, cfg.split, cfg.objects)
        start, stop = cfg.task_range or (0, len(tasks))
        self._tasks: tuple[Task, ...] = tasks[start:stop]
        self._rng = np.random.default_rng()
        # Load the shipped networks now, so a missing or broken file fails here, not mid-episode.
        self._segmenter = make_segmenter(cfg.segmentation)
        self._needs_rgb = cfg.observation == "rgb" or self._segmenter.needs_rgb
        self._shares_maps = cfg.sharing == "comm" and cfg.num_agents > 1
        self._codec = None
        if self._shares_maps and cfg.codec == "autoencoder":
            from sb3_mavsn.comm.autoencoder import MapCodec

            self._codec = MapCodec.load()
        self._sim: Simulator | None = None
        self._know: list[AgentKnowledge] = []
        self._comm: CommProtocol | None = None
        self.task: Task | None = None
        self.task_index: int | None = None
        self._tracing = False
        self.trace: EpisodeTrace | None = None
        """The episode's :class:`~sb3_mavsn.envs.trace.EpisodeTrace` after :meth:`enable_trace`, else ``None``."""

    def enable_trace(self) -> None:
        """Record every later episode in :attr:`trace` (for failure diagnosis; observations, rewards
        and infos stay the same, and an env that never calls this records nothing)."""
        self._tracing = True

    @property
    def tasks(self) -> tuple[Task, ...]:
        """The environment's task set (``reset(options={"task_index": i})`` picks ``tasks[i]``)."""
        return self._tasks

    @property
    def num_tasks(self) -> int:
        """Number of tasks in the environment's task set."""
        return len(self._tasks)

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
        elif not is_integer(index) or not 0 <= index < len(self._tasks):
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
        self._know = [
            AgentKnowledge.new(frame, task.targets, related, cfg.evidence, cfg.received_maps)
            for _ in range(cfg.num_agents)
        ]
        self._comm = CommProtocol(cfg.num_agents, frame.shape, self._codec, cfg.received_maps)
        for a, know in enumerate(self._know):
            pose = sim.poses[a]
            know.last_point = (pose.gx, pose.gz)
            know.path = [pose]
        self._step_count = 0
        self._decisions = 0
        self.trace = EpisodeTrace.start(sim, cfg.objects, self.task_index, task.scene) if self._tracing else None
        self._perceive()
        self._share()
        self.agents = list(self.possible_agents)
        return self._observations(), self._infos()

    # ---------------------------------------------------- perceive and share
    def _perceive(self) -> None:
        """Every active agent looks, segments and maps what it sees (all agents' views segmented in one batch)."""
        sim = self._sim
        assert sim is not None
        cam_h = sim.scene.camera_height
        active = [a for a in range(sim.num_agents) if not sim.done[a]]
        if not active:
            return
        views = sim.views(active, rgb=self._needs_rgb)  # one renderer call for all agents
        labels = self._segmenter.segment_views(views)  # one network pass for all agents
        radius = self.config.teammate_radius if sim.num_agents > 1 else 0.0
        positions = [sim.position(a) for a in range(sim.num_agents)]
        if radius:  # every moving agent tells the others where it stands (a done one told them before)
            assert self._comm is not None
            for a in active:
                self._comm.pose_event(a)
        for a, view, semantic in zip(active, views, labels, strict=True):
            know = self._know[a]
            know.semantic = semantic
            know.depth = view.depth
            pose = sim.poses[a]
            x, z = positions[a]
            if radius:
                teammates = positions[:a] + positions[a + 1 :]
                label_teammates(semantic, view.depth, (x, z), pose.yaw, pose.horizon, teammates, radius)
            know.own.update(know.semantic, know.depth, x, z, pose.yaw, pose.horizon, cam_h)

    def _share(self) -> None:
        """One round of map sharing under ``sharing="comm"``, then every fused map (:meth:`AgentKnowledge.fuse`)."""
        if self.config.sharing != "comm":
            return
        sim, comm = self._sim, self._comm
        assert sim is not None and comm is not None
        if self._shares_maps:
            positions = np.array([sim.position(a) for a in range(sim.num_agents)])
            yaws = np.array([p.yaw for p in sim.poses], dtype=np.float64)
            comm.map_round(positions, yaws, [k.own for k in self._know], [k.received for k in self._know])
        for know in self._know:
            know.fuse()

    # -------------------------------------------------------------- low level
    def _low_level_action(self, a: int, first: bool, goal: tuple[int, int] | None = None) -> int | None:
        """Agent ``a``'s primitive action from :func:`~sb3_mavsn.planning.lowlevel.low_level_action`
        towards ``goal`` (``None``: its sub-goal, else where it stands)."""
        sim, know = self._sim, self._know[a]
        assert sim is not None
        if sim.done[a]:
            return int(Action.DONE)
        assert know.semantic is not None and know.depth is not None
        pose = sim.poses[a]
        if goal is None:
            goal = know.subgoal if know.subgoal is not None else (pose.gx, pose.gz)
        return low_level_action(
            pose,
            know.semantic,
            know.depth,
            remaining=tuple(t for t in sim.targets if t not in know.found),
            occupied=know.own.marked([OCCUPIED_CHANNEL]),
            goal=goal,
            bounds=sim.scene.bounds,
            blocked=know.blocked,
            min_pixels=sim.min_pixels,
            horizon=self.config.horizon,
            first=first,
            memory=know.memory,
            position=sim.position(a),
            obstacles=self.config.planner_obstacles,
        )

    def _found_claims(self, a: int) -> dict[str, np.ndarray]:
        """What agent ``a``'s Found claims: unfound targets its own perception shows within reach
        (:func:`~sb3_mavsn.planning.lowlevel.found_claims`)."""
        sim, know = self._sim, self._know[a]
        assert sim is not None and know.semantic is not None and know.depth is not None
        remaining = tuple(t for t in sim.targets if t not in know.found)
        pose = sim.poses[a]
        return found_claims(know.semantic, know.depth, pose, remaining, sim.min_pixels, know.memory, sim.position(a))

    def _primitive_step(self, actions: list[int]) -> tuple[list[float], bool]:
        """Apply one primitive step for all agents; returns extra rewards and whether a target was found."""
        sim, comm = self._sim, self._comm
        assert sim is not None and comm is not None
        before = [sim.poses[a] for a in range(sim.num_agents)]
        claims = {a: self._found_claims(a) for a, act in enumerate(actions) if act == Action.FOUND}
        if self.trace is not None:
            self.trace.observe(sim, self._know, actions, self._step_count, claims)
        result = sim.step(actions)
        if self.trace is not None:
            self.trace.record(result)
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
                ahead = (before[a].gx + dx, before[a].gz + dz)
                know.blocked.add(ahead)
                if all((p.gx, p.gz) != ahead for p in (*before, *sim.poses)):  # no agent there: the scene
                    know.walls.add(ahead)
            if a in claims:
                remember_failed_found(know.memory, claims[a], result.found[a], know.depth, before[a], sim.position(a))
            if result.found[a]:
                any_found = True
                extra[a] += self.config.found_reward * len(result.found[a])
                for other in self._know:
                    other.found.update(result.found[a])
                comm.found_events(a, len(result.found[a]))
            if sim.poses[a] != before[a]:
                know.path.append(sim.poses[a])
        if any_found:
            self._fields.update_found(sim.found_by)
        self._perceive()
        return extra, any_found

    def teacher_subgoal(self, agent: str) -> int:
        """Privileged sub-goal of :mod:`sb3_mavsn.envs.teacher` for ``agent`` (not an observation)."""
        return self._teacher_subgoal(self._agent_index(agent, "teacher_subgoal"))

    def teacher_action(self, agent: str) -> int:
        """The privileged teacher's action for ``agent`` in this env's action space: the sub-goal of
        :meth:`teacher_subgoal`, or with ``action_mode="primitive"`` the primitive action the low
        level takes towards it (the hierarchical teacher played one step at a time: Found, Done
        and BFS moves on the agent's own map, as in a sub-goal's first step)."""
        a = self._agent_index(agent, "teacher_action")
        subgoal = self._teacher_subgoal(a)
        if self.config.action_mode == "subgoal":
            return subgoal
        assert self._sim is not None
        goal = self.config.subgoals.point(subgoal, self._sim.scene.bounds)
        action = self._low_level_action(a, first=True, goal=goal)
        assert action is not None  # a first step always acts
        return action

    def _agent_index(self, agent: str, caller: str) -> int:
        if self._sim is None or agent not in self.possible_agents:
            raise ValueError(f"{caller}({agent!r}): expected one of {self.possible_agents} after reset()")
        return self.possible_agents.index(agent)

    def _teacher_subgoal(self, a: int) -> int:
        sim = self._sim
        assert sim is not None
        return teacher_subgoal(self._fields, sim.poses[a], sim.position(a), self.config.subgoals, sim.scene.bounds)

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
        cfg = self.config
        if cfg.action_mode == "primitive":
            extra, _ = self._primitive_step(chosen)
            points = [(p.gx, p.gz) for p in sim.poses]
        else:
            points = []
            for a, know in enumerate(self._know):
                know.subgoal = cfg.subgoals.point(chosen[a], sim.scene.bounds)
                know.blocked = set(know.walls) if cfg.planner_obstacles == "centres" else set()
                points.append(know.subgoal)
            extra = [0.0] * sim.num_agents

            def apply(planned: list[int]) -> bool:
                step_extra, found = self._primitive_step(planned)
                extra[:] = [e + s for e, s in zip(extra, step_extra, strict=True)]
                return found

            macro_step(
                cfg.macro_steps,
                can_continue=lambda: self._step_count < cfg.max_steps and not all(sim.done),
                plan=lambda first: [self._low_level_action(a, first) for a in range(sim.num_agents)],
                apply=apply,
            )
        rewards = [0.0] * sim.num_agents
        for a, know in enumerate(self._know):
            if was_done[a]:
                continue
            rewards[a] = subgoal_reward(self._fields, know.last_point, points[a], cfg.alpha, cfg.beta) + extra[a]
            know.last_point = points[a]
        terminated = all(sim.done)
        out_of_cycles = cfg.max_cycles is not None and self._decisions >= cfg.max_cycles
        truncated = not terminated and (self._step_count >= cfg.max_steps or out_of_cycles)
        if terminated and sim.success:
            rewards = [r + cfg.success_reward if not was_done[a] else r for a, r in enumerate(rewards)]
        self._share()
        observations, infos = self._observations(), self._infos()
        names = self.possible_agents
        reward_d = {n: float(rewards[a]) for a, n in enumerate(names)}
        term_d = {n: terminated for n in names}
        trunc_d = {n: truncated for n in names}
        if terminated or truncated:
            self.agents = []
            if self.trace is not None:
                self.trace.finish(sim, self._know, truncated, self._step_count)
        return observations, reward_d, term_d, trunc_d, infos

    # ------------------------------------------------------------ observations
    def _observations(self) -> dict[str, dict[str, np.ndarray]]:
        assert self._sim is not None
        return self._observer.build(self._sim, self._know, self.possible_agents)

    def _infos(self) -> dict[str, dict[str, Any]]:
        sim, comm = self._sim, self._comm
        assert sim is not None and comm is not None
        return {
            name: {
                "pose": sim.poses[a],
                "steps": sim.steps[a],
                "episode_steps": self._step_count,
                "done": sim.done[a],
                "found_by": dict(sim.found_by),
                "success": sim.success,
                "bytes_sent": comm.bytes_sent(a),
                "bytes_received": comm.bytes_received(a),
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

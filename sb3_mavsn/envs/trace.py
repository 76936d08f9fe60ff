"""An opt-in record of one episode for failure diagnosis (``MAVSNParallelEnv.enable_trace``).

Before every primitive step, :meth:`EpisodeTrace.observe` notes per active agent what the
simulator's ground truth and the agent's own labels show in the view the agent acts on: the
targets a Found would find now (``Simulator.visible_targets``), those with an instance of at
least ``min_pixels`` ground-truth pixels in view, those with an instance of which the agent
labelled at least ``min_pixels`` pixels as the target, and, for a Found, what it claimed
(:class:`FoundClaim`). :meth:`EpisodeTrace.record` adds the step's Found results and
:meth:`EpisodeTrace.finish` the outcome, the map corruption, how much of the ground the
agents walked twice (:func:`walked_cells`) and how often an agent walked back onto its own
track (:func:`moves_back`). The trace only reads the environment's state, so observations,
rewards and infos are the same with it on or off; the classification of a trace lives above
the environments (:mod:`sb3_mavsn.diagnosis`).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from sb3_mavsn.envs.knowledge import AgentKnowledge
from sb3_mavsn.mapping.groundtruth import ground_truth_map
from sb3_mavsn.sim.simulator import Action, Simulator, StepResult, footprint_distance
from sb3_mavsn.world.labels import CATEGORY_IDS, category_label
from sb3_mavsn.world.pose import Pose


@dataclass(frozen=True)
class FoundClaim:
    """One target a Found claimed by the agent's own labels (near and at least ``min_pixels``)."""

    target: str
    labelled: int
    """Pixels the agent labelled as the target."""
    true: int
    """Of those, pixels whose ground-truth label is the target category."""
    distance: float
    """Nearest footprint distance (m) of the target instances under the truly labelled pixels (inf: none)."""


@dataclass(frozen=True)
class AgentStep:
    """What one active agent saw and did in one primitive step (its view before the step)."""

    step: int
    agent: int
    action: int
    found: tuple[str, ...]
    """Targets the simulator credited to this agent's Found in this step."""
    findable: tuple[str, ...]
    """Unfound targets a Found would find before the step (``Simulator.visible_targets``)."""
    in_view: tuple[str, ...]
    """Targets with an instance of at least ``min_pixels`` ground-truth pixels in view."""
    labelled: tuple[str, ...]
    """Targets with an instance of which the agent labelled at least ``min_pixels`` pixels as the target."""
    claims: tuple[FoundClaim, ...] = ()
    """For a Found: what the agent's labels claimed (empty for other actions)."""


@dataclass
class EpisodeTrace:
    """The record of one episode: identity, every agent step, and the outcome."""

    objects: str
    num_agents: int
    task_index: int
    scene: int
    targets: tuple[str, ...]
    min_pixels: int
    steps: list[AgentStep] = field(default_factory=list)
    success: bool = False
    truncated: bool = False
    episode_steps: int = 0
    found_by: dict[str, int] = field(default_factory=dict)
    map_corrupted: int = 0
    """Cells of the agents' own maps (summed) marked with a target's class where no instance of it lies."""
    cells_walked: int = 0
    """Grid cells at least one agent stood on (:func:`walked_cells`)."""
    cells_walked_by_several: int = 0
    """Of those, the cells that two or more agents stood on."""
    moves: int = 0
    """Moves of all agents from one grid cell to another (:func:`moves_back`)."""
    moves_back: int = 0
    """Of those, the moves into a cell the same agent had stood on before."""
    finished: bool = False
    """Whether :meth:`finish` recorded the outcome (the episode has ended)."""
    _instances: dict[str, tuple[int, ...]] = field(default_factory=dict, repr=False)
    _footprints: dict[int, tuple[float, float, float, float]] = field(default_factory=dict, repr=False)
    _pending: list[AgentStep] = field(default_factory=list, repr=False)

    @classmethod
    def start(cls, sim: Simulator, objects: str, task_index: int, scene: int) -> EpisodeTrace:
        """An empty trace of the episode ``sim`` was just reset for."""
        trace = cls(objects, sim.num_agents, task_index, scene, sim.targets, sim.min_pixels)
        for k, obj in enumerate(sim.scene.objects):
            if obj.category in sim.targets:
                ident = sim.renderer.object_instance(k)
                trace._instances[obj.category] = (*trace._instances.get(obj.category, ()), ident)
                trace._footprints[ident] = obj.footprint
        return trace

    def observe(
        self,
        sim: Simulator,
        know: Sequence[AgentKnowledge],
        actions: Sequence[int],
        step: int,
        claims: Mapping[int, Mapping[str, np.ndarray]],
    ) -> None:
        """Note every active agent's view before ``sim.step(actions)``, the episode's primitive step
        ``step``; ``claims`` holds each Found's claimed targets (:func:`~sb3_mavsn.planning.lowlevel.found_claims`)."""
        self._pending = []
        for a, act in enumerate(actions):
            if sim.done[a]:
                continue
            view = sim.view(a, rgb=False)  # kept by the simulator since the agent perceived it
            labels = know[a].semantic
            assert labels is not None
            counts = np.bincount(view.instance.ravel())
            in_view, labelled = [], []
            for target in self.targets:
                ids = [i for i in self._instances[target] if i < len(counts) and counts[i] >= self.min_pixels]
                if not ids:
                    continue
                in_view.append(target)
                agreed = np.bincount(view.instance[labels == category_label(target)], minlength=max(ids) + 1)
                if any(agreed[i] >= self.min_pixels for i in ids):
                    labelled.append(target)
            checked = ()
            if act == Action.FOUND:
                checked = self._claims(sim, a, know[a], claims[a], view.semantic, view.instance)
            self._pending.append(
                AgentStep(step, a, int(act), (), sim.visible_targets(a), tuple(in_view), tuple(labelled), checked)
            )

    def _claims(
        self,
        sim: Simulator,
        a: int,
        know: AgentKnowledge,
        claimed: Iterable[str],
        semantic: np.ndarray,
        instance: np.ndarray,
    ) -> tuple[FoundClaim, ...]:
        """Agent ``a``'s Found on the ``claimed`` targets (the low level's Found rule on its own labels),
        checked on ground truth."""
        assert know.semantic is not None
        x, z = sim.position(a)
        claims = []
        for target in claimed:
            label = category_label(target)
            mine = know.semantic == label
            true = mine & (semantic == label)
            distance = min(
                (footprint_distance(x, z, self._footprints[int(i)]) for i in np.unique(instance[true])),
                default=math.inf,
            )
            claims.append(FoundClaim(target, int(np.count_nonzero(mine)), int(np.count_nonzero(true)), distance))
        return tuple(claims)

    def record(self, result: StepResult) -> None:
        """Complete the steps noted by :meth:`observe` with the simulator's Found results."""
        for noted in self._pending:
            found = result.found[noted.agent]
            self.steps.append(replace(noted, found=found) if found else noted)
        self._pending = []

    def finish(self, sim: Simulator, know: Sequence[AgentKnowledge], truncated: bool, episode_steps: int) -> None:
        """The episode's outcome and the corruption of the agents' own maps against the ground truth."""
        self.finished = True
        self.success = sim.success
        self.truncated = truncated
        self.episode_steps = episode_steps
        self.found_by = dict(sim.found_by)
        truth = ground_truth_map(sim.scene, know[0].own.frame)
        self.map_corrupted = sum(
            int(np.count_nonzero(k.own.marked([CATEGORY_IDS[t]]) & (truth[CATEGORY_IDS[t]] == 0)))
            for k in know
            for t in self.targets
        )
        paths = [k.path for k in know]
        self.cells_walked, self.cells_walked_by_several = walked_cells(paths)
        self.moves, self.moves_back = moves_back(paths)


def walked_cells(paths: Sequence[Sequence[Pose]]) -> tuple[int, int]:
    """``(walked, by_several)``: the grid cells at least one of ``paths`` (one per agent) stands on,
    and how many of them two or more agents stand on (a team that splits the ground has few)."""
    visits: dict[tuple[int, int], int] = {}
    for path in paths:
        for cell in {(pose.gx, pose.gz) for pose in path}:
            visits[cell] = visits.get(cell, 0) + 1
    return len(visits), sum(count > 1 for count in visits.values())


def moves_back(paths: Sequence[Sequence[Pose]]) -> tuple[int, int]:
    """``(moves, back)``: the moves from one grid cell to another along ``paths`` (one per agent),
    and how many of them enter a cell the same agent had stood on before (an agent that keeps
    no record of where it has been walks back often)."""
    moves = back = 0
    for path in paths:
        seen: set[tuple[int, int]] = set()
        last = None
        for pose in path:
            cell = (pose.gx, pose.gz)
            if last is not None and cell != last:
                moves += 1
                back += cell in seen
            seen.add(cell)
            last = cell
    return moves, back

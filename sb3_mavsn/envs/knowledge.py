"""What one agent knows: its own map, the maps it received, the targets it knows are found.

The agent plans on its *own* map only (what it saw itself), so a decoded message that is
slightly wrong can never trap it; the policy sees the *fused* map: the element-wise max of
its current own map and the received map (under central sharing the merged map of all
agents instead). Messages collect in the *received* map: a max over every message, or over
each sender's latest (``received_maps="latest"``, :class:`~sb3_mavsn.comm.inbox.Inbox`). An own
map with votes evidence can lose a class cell when a voxel changes hands, and a received map of
latest messages can lose one too, so then the fused map is rebuilt from the received map and
the current own map each decision; when both only grow (an own max map, every message
max-merged) the fused map *is* the received map and the own map is merged into it in place
(no copy).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from sb3_mavsn.mapping.keyobjects import KeyObjectMapper
from sb3_mavsn.mapping.semantic_map import MapFrame, SemanticMap
from sb3_mavsn.planning.found_memory import FoundMemory
from sb3_mavsn.world.pose import Pose


@dataclass
class AgentKnowledge:
    """Per-agent state of a MAVSN episode."""

    own: SemanticMap
    received: SemanticMap
    """Max map of every message received this episode, or of each sender's latest."""
    fused: SemanticMap
    """What the policy sees (:meth:`fuse`); the ``received`` object itself when ``own`` is a max map."""
    keys: KeyObjectMapper
    memory: FoundMemory
    """Where this agent's Founds failed (so that it does not repeat them)."""
    found: set[str] = field(default_factory=set)
    blocked: set[tuple[int, int]] = field(default_factory=set)
    """Grid points where a MoveAhead of the current sub-goal failed."""
    walls: set[tuple[int, int]] = field(default_factory=set)
    """Grid points where a MoveAhead failed with no agent there before or after: the scene blocks
    them for the whole episode (``planner_obstacles="centres"`` keeps them blocked)."""
    subgoal: tuple[int, int] | None = None
    last_point: tuple[int, int] = (0, 0)
    """Grid point of the previous sub-goal (the start point before the first): R_u's sg_{u-1}."""
    last_action: int = -1
    semantic: np.ndarray | None = None
    depth: np.ndarray | None = None
    path: list[Pose] = field(default_factory=list)

    @classmethod
    def new(
        cls,
        frame: MapFrame,
        targets: tuple[str, ...],
        related: tuple[str, ...],
        evidence: str = "max",
        received_maps: str = "max",
    ) -> AgentKnowledge:
        """Fresh knowledge with an own map of ``evidence`` (:data:`~sb3_mavsn.mapping.semantic_map.EVIDENCE_MODES`)
        and a received map of ``received_maps`` (:data:`~sb3_mavsn.comm.inbox.RECEIVED_MAPS`)."""
        received = SemanticMap(frame)
        both_grow = evidence == "max" and received_maps == "max"
        fused = received if both_grow else SemanticMap(frame)
        own = SemanticMap(frame, evidence=evidence)
        return cls(
            own=own,
            received=received,
            fused=fused,
            keys=KeyObjectMapper(targets, related),
            memory=FoundMemory(frame),
        )

    def fuse(self) -> None:
        """Make ``fused`` the max of the received messages and the current own map."""
        if self.fused is self.received:
            self.fused.merge(self.own)
        else:
            self.fused.assign_max(self.received, self.own)

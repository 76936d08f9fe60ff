"""What one agent knows: its own map, the maps it received, the targets it knows are found.

The agent plans on its *own* map only (what it saw itself), so a decoded message that is
slightly wrong can never trap it; the policy sees the *fused* map (own merged with every
message received; under central sharing the merged map of all agents instead).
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
    fused: SemanticMap
    keys: KeyObjectMapper
    memory: FoundMemory
    """Where this agent's Founds failed (so that it does not repeat them)."""
    found: set[str] = field(default_factory=set)
    blocked: set[tuple[int, int]] = field(default_factory=set)
    """Grid points where a MoveAhead of the current sub-goal failed."""
    subgoal: tuple[int, int] | None = None
    last_point: tuple[int, int] = (0, 0)
    """Grid point of the previous sub-goal (the start point before the first): R_u's sg_{u-1}."""
    last_action: int = -1
    semantic: np.ndarray | None = None
    depth: np.ndarray | None = None
    path: list[Pose] = field(default_factory=list)

    @classmethod
    def new(cls, frame: MapFrame, targets: tuple[str, ...], related: tuple[str, ...]) -> AgentKnowledge:
        return cls(
            own=SemanticMap(frame),
            fused=SemanticMap(frame),
            keys=KeyObjectMapper(targets, related),
            memory=FoundMemory(frame),
        )

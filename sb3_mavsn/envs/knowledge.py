"""What one agent knows: its own map, the maps it received, the targets it knows are found.

The agent plans on its *own* map only (what it saw itself), so a decoded message that is
slightly wrong can never trap it; the policy sees the *fused* map (own merged with every
message received; under central sharing the merged map of all agents instead).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from sb3_mavsn.mapping.keyobjects import KeyObjectMapper
from sb3_mavsn.mapping.semantic_map import MapFrame, SemanticMap
from sb3_mavsn.sim.simulator import FOUND_DISTANCE
from sb3_mavsn.world.camera import direction_table
from sb3_mavsn.world.labels import category_label
from sb3_mavsn.world.pose import Pose


@dataclass
class AgentKnowledge:
    """Per-agent state of a MAVSN episode."""

    own: SemanticMap
    fused: SemanticMap
    keys: KeyObjectMapper
    found: set[str] = field(default_factory=set)
    blocked: set[tuple[int, int]] = field(default_factory=set)
    """Grid points where a MoveAhead of the current sub-goal failed."""
    subgoal: tuple[int, int] | None = None
    last_point: tuple[int, int] = (0, 0)
    """Grid point of the previous sub-goal (the start point before the first): R_u's sg_{u-1}."""
    last_action: int = -1
    semantic: np.ndarray | None = None
    depth: np.ndarray | None = None
    bytes_sent: int = 0
    bytes_received: int = 0
    path: list[Pose] = field(default_factory=list)

    @classmethod
    def new(cls, frame: MapFrame, targets: tuple[str, ...], related: tuple[str, ...]) -> AgentKnowledge:
        return cls(own=SemanticMap(frame), fused=SemanticMap(frame), keys=KeyObjectMapper(targets, related))


@lru_cache(maxsize=64)
def _horizontal_scale(width: int, height: int, yaw: float, horizon: float) -> np.ndarray:
    """Horizontal distance per metre of z-depth of every pixel's ray."""
    dirs, _, _ = direction_table(width, height, yaw, horizon)
    scale = np.hypot(dirs[:, 0], dirs[:, 2]).reshape(height, width)
    scale.setflags(write=False)
    return scale


def visible_near_targets(
    semantic: np.ndarray,
    depth: np.ndarray,
    pose: Pose,
    targets: tuple[str, ...],
    min_pixels: int,
) -> tuple[str, ...]:
    """Targets the agent's *own perception* shows in view closer than the Found distance.

    A target counts when its label covers at least ``min_pixels`` pixels and the nearest of
    them lies less than :data:`FOUND_DISTANCE` away horizontally (from depth and ray
    direction). The simulator then judges the Found on ground truth.
    """
    H, W = semantic.shape
    horizontal = _horizontal_scale(W, H, float(pose.yaw), float(pose.horizon)) * depth
    hits = []
    for target in targets:
        mask = semantic == category_label(target)
        if np.count_nonzero(mask) >= min_pixels and float(horizontal[mask].min()) < FOUND_DISTANCE:
            hits.append(target)
    return tuple(hits)

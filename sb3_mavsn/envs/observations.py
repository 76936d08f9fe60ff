"""The observation builder: what each agent's policy sees after a decision.

``map``: the fused semantic map (own map merged with every message received; under central
sharing the merged map of all agents instead) and the key-object map, max-pooled to the
sub-goal cells, the pose vector, the last primitive action one-hot and the targets still unfound
as far as the agent knows (layout in :mod:`sb3_mavsn.envs.spaces`). ``rgb``: the egocentric
colour image instead of the maps and the pose.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from sb3_mavsn.envs.config import SUBGOAL_CELL, EnvConfig
from sb3_mavsn.envs.knowledge import AgentKnowledge
from sb3_mavsn.envs.spaces import NUM_ACTIONS, observation_space
from sb3_mavsn.mapping.pooling import max_pool
from sb3_mavsn.mapping.semantic_map import CELL_SIZE, SemanticMap
from sb3_mavsn.sim.simulator import Simulator
from sb3_mavsn.world.labels import CATEGORY_IDS, NUM_CATEGORIES

_POOL_BLOCK = round(SUBGOAL_CELL / CELL_SIZE)
"""Map cells per side of one sub-goal cell."""


class ObservationBuilder:
    """Builds every agent's observation from the simulator and the agents' knowledge.

    :param config: the environment's options.
    """

    def __init__(self, config: EnvConfig) -> None:
        self.config = config
        self.space = observation_space(config.observation, config.grid, config.resolution, config.action_mode)
        self._poses = config.poses

    def build(self, sim: Simulator, knowledge: Sequence[AgentKnowledge], names: Sequence[str]) -> dict[str, dict]:
        """Fresh observation arrays per agent name (``names[a]`` is agent ``a``)."""
        cfg = self.config
        central = None
        if cfg.sharing == "central" and cfg.observation == "map":
            central = SemanticMap(knowledge[0].own.frame)
            for know in knowledge:
                central.merge(know.own)
        out = {}
        for a, name in enumerate(names):
            know = knowledge[a]
            common = {"last_action": _one_hot_action(know.last_action), "targets": _remaining_targets(sim, know)}
            pose = sim.poses[a]
            x, z = sim.position(a)
            pose_vec = self._poses.encode(x, z, pose.yaw, pose.horizon)
            if cfg.observation == "rgb":
                rgb = sim.view(a, rgb=True).rgb
                out[name] = {"rgb": np.ascontiguousarray(rgb.transpose(2, 0, 1)), **common}
                if "pose" in self.space.spaces:
                    out[name]["pose"] = pose_vec
                continue
            fused = central if central is not None else know.fused if cfg.sharing == "comm" else know.own
            cam_h = sim.scene.camera_height
            keys = know.keys.compute(fused, know.semantic, know.depth, x, z, pose.yaw, pose.horizon, cam_h)
            pooled = np.concatenate([fused.pooled(_POOL_BLOCK), max_pool(keys, _POOL_BLOCK)], axis=0)
            out[name] = {"map": pooled, "pose": pose_vec, **common}
        return out


def _one_hot_action(action: int) -> np.ndarray:
    """The last primitive action one-hot (all zeros before the first)."""
    last = np.zeros(NUM_ACTIONS, dtype=np.float32)
    if action >= 0:
        last[action] = 1.0
    return last


def _remaining_targets(sim: Simulator, know: AgentKnowledge) -> np.ndarray:
    """The task's targets the agent does not know to be found, multi-hot over the categories."""
    targets = np.zeros(NUM_CATEGORIES, dtype=np.float32)
    for t in sim.targets:
        if t not in know.found:
            targets[CATEGORY_IDS[t]] = 1.0
    return targets

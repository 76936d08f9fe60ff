"""Named spaces of the MAVSN environments: the one source of the observation layout, the pose
coding, the sub-goal grid and the action count.

The environment, the reference controllers, the policies, the teacher and the tests all read
these names instead of writing channel indices, pose formulas or cell arithmetic themselves, so a
change of layout is a change here (docs/architecture.md).

Map observation ``(K + 4, G, G)`` uint8, channel by channel:

==========================  =======================================================
channels                    content
==========================  =======================================================
:data:`CLASS_CHANNELS`      K class channels of the fused semantic map (height counts)
:data:`OCCUPIED_CHANNEL`    obstacle counts
:data:`EXPLORED_CHANNEL`    explored floor (0/1)
:data:`TARGET_CHANNEL`      key-object map layer 0: the task's targets
:data:`RELATED_CHANNEL`     key-object map layer 1: categories related in the scene prior
==========================  =======================================================
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from gymnasium import spaces

from sb3_mavsn.mapping.semantic_map import EXPLORED, MAP_CAP, NUM_CHANNELS, OCCUPIED
from sb3_mavsn.sim.navgrid import GRID_SIZE, grid_shape
from sb3_mavsn.sim.simulator import NUM_ACTIONS
from sb3_mavsn.world.labels import NUM_CATEGORIES
from sb3_mavsn.world.model import Rect

__all__ = [
    "CLASS_CHANNELS",
    "EXPLORED_CHANNEL",
    "NUM_ACTIONS",
    "NUM_MAP_CHANNELS",
    "OCCUPIED_CHANNEL",
    "POSE_FEATURES",
    "RELATED_CHANNEL",
    "TARGET_CHANNEL",
    "PoseCodec",
    "SubgoalGrid",
    "action_space",
    "observation_space",
]

CLASS_CHANNELS = slice(0, NUM_CATEGORIES)
"""The K class channels (category id order, :mod:`sb3_mavsn.world.labels`)."""
OCCUPIED_CHANNEL = OCCUPIED
EXPLORED_CHANNEL = EXPLORED
TARGET_CHANNEL = NUM_CHANNELS
"""The key-object map's target layer."""
RELATED_CHANNEL = NUM_CHANNELS + 1
"""The key-object map's layer of the targets' neighbours in the scene prior."""
NUM_MAP_CHANNELS = NUM_CHANNELS + 2
POSE_FEATURES = 5
"""Length of the pose vector ``(x, z, sin yaw, cos yaw, horizon)`` (see :class:`PoseCodec`)."""


@dataclass(frozen=True)
class PoseCodec:
    """The pose observation ``(2 x / extent - 1, 2 z / extent - 1, sin yaw, cos yaw, horizon / 60)``.

    :param extent: side of the family's map square (metres).
    """

    extent: float

    def encode(self, x: float, z: float, yaw_deg: float, horizon_deg: float) -> np.ndarray:
        """The float32 pose vector of an agent at ``(x, z)`` facing ``yaw_deg``, looking ``horizon_deg``."""
        yaw = np.deg2rad(yaw_deg)
        return np.array(
            [2 * x / self.extent - 1, 2 * z / self.extent - 1, np.sin(yaw), np.cos(yaw), horizon_deg / 60.0],
            dtype=np.float32,
        )


@dataclass(frozen=True)
class SubgoalGrid:
    """The ``G x G`` grid of sub-goal cells over the family's map square: action ``a`` is cell
    ``(a // G, a % G)``, the same cells the map observation is pooled to.

    :param size: G, cells per side.
    :param cell: side of one cell (metres).
    """

    size: int
    cell: float

    @property
    def num_actions(self) -> int:
        """``G * G``."""
        return self.size * self.size

    def action(self, u: int | np.ndarray, v: int | np.ndarray) -> int | np.ndarray:
        """The action naming cell ``(u, v)`` (elementwise for arrays)."""
        return u * self.size + v

    def point(self, action: int, bounds: Rect) -> tuple[int, int]:
        """The navigation-grid point at the centre of ``action``'s cell, clipped to the scene's grid."""
        u, v = divmod(int(action), self.size)
        nx, nz = grid_shape(bounds)
        points_per_cell = self.cell / GRID_SIZE
        gx = int((u + 0.5) * points_per_cell)
        gz = int((v + 0.5) * points_per_cell)
        return min(gx, nx - 1), min(gz, nz - 1)

    def action_at(self, x: float, z: float, bounds: Rect) -> int:
        """The action whose cell holds world point ``(x, z)`` (clipped to the grid)."""
        x0, z0 = bounds[:2]
        u, v = (min(max(int(c // self.cell), 0), self.size - 1) for c in (x - x0, z - z0))
        return self.action(u, v)

    def cell_of_pose(self, pose: np.ndarray) -> tuple[int, int]:
        """The cell ``(u, v)`` of the agent whose pose vector (:class:`PoseCodec`) is ``pose``."""
        g = self.size
        return min(int((pose[0] + 1) / 2 * g), g - 1), min(int((pose[1] + 1) / 2 * g), g - 1)


def observation_space(observation: str, grid: int, resolution: int, action_mode: str = "subgoal") -> spaces.Dict:
    """The per-agent observation space of ``observation="map"`` or ``"rgb"``.

    ``rgb`` observations carry the pose too when the actions are sub-goals: a sub-goal is a cell
    of the scene's grid, which an agent cannot choose without knowing where it is (the paper's
    "w/o SemMap." ablation). With primitive actions they are the RGB baselines' image, last
    action and targets only.
    """
    common = {
        "last_action": spaces.Box(0.0, 1.0, (NUM_ACTIONS,), np.float32),
        "targets": spaces.Box(0.0, 1.0, (NUM_CATEGORIES,), np.float32),
    }
    pose = {"pose": spaces.Box(-1.0, 1.0, (POSE_FEATURES,), np.float32)}
    if observation == "rgb":
        image = {"rgb": spaces.Box(0, 255, (3, resolution, resolution), np.uint8)}
        return spaces.Dict({**image, **(pose if action_mode == "subgoal" else {}), **common})
    return spaces.Dict({"map": spaces.Box(0, MAP_CAP, (NUM_MAP_CHANNELS, grid, grid), np.uint8), **pose, **common})


def action_space(action_mode: str, grid: int) -> spaces.Discrete:
    """``Discrete(G * G)`` sub-goals or ``Discrete(NUM_ACTIONS)`` primitive actions."""
    return spaces.Discrete(grid * grid if action_mode == "subgoal" else NUM_ACTIONS)

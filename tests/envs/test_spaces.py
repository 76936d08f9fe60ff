"""Every consumer of the named spaces (env, observation builder, frontier controller, teacher,
spatial policy) agrees on the map layout, the pose coding and the sub-goal grid, on a hand-built
room whose one target lies straight ahead of the agent."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from sb3_mavsn.controllers import FrontierController
from sb3_mavsn.envs.config import EnvConfig
from sb3_mavsn.envs.knowledge import AgentKnowledge
from sb3_mavsn.envs.observations import ObservationBuilder
from sb3_mavsn.envs.parallel import MAVSNParallelEnv
from sb3_mavsn.envs.rewards import DistanceFields
from sb3_mavsn.envs.spaces import (
    CLASS_CHANNELS,
    EXPLORED_CHANNEL,
    NUM_MAP_CHANNELS,
    OCCUPIED_CHANNEL,
    RELATED_CHANNEL,
    TARGET_CHANNEL,
    action_space,
)
from sb3_mavsn.envs.teacher import teacher_subgoal
from sb3_mavsn.mapping.semantic_map import MapFrame
from sb3_mavsn.policies.spatial import SpatialMapFeaturesExtractor
from sb3_mavsn.sim.navgrid import grid_to_world
from sb3_mavsn.sim.simulator import Simulator
from sb3_mavsn.testing import box_room
from sb3_mavsn.world.labels import CATEGORY_IDS, NUM_CATEGORIES
from sb3_mavsn.world.pose import Pose

TARGET = "GarbageCan"
CAN = (1.3, 0.0, 3.0, 1.7, 0.6, 3.4)
CENTRE = (1.5, 3.2)


@pytest.fixture(scope="module")
def setting() -> tuple[EnvConfig, Simulator, AgentKnowledge, dict[str, np.ndarray]]:
    scene = box_room(objects=[(TARGET, CAN)])
    sim = Simulator(scene, num_agents=1)
    sim.reset([Pose(6, 6, 0, 30)], targets=[TARGET])
    config = EnvConfig(num_agents=1, sharing="none")
    know = AgentKnowledge.new(MapFrame.of(scene, shape=(160, 160)), (TARGET,), ())
    view = sim.view(0, rgb=False)
    know.semantic, know.depth = view.semantic, view.depth
    (x, z), pose = sim.position(0), sim.poses[0]
    know.own.update(view.semantic, view.depth, x, z, pose.yaw, pose.horizon, scene.camera_height)
    observation = ObservationBuilder(config).build(sim, [know], ["agent_0"])["agent_0"]
    return config, sim, know, observation


def _target_cells(observation: dict[str, np.ndarray]) -> set[tuple[int, int]]:
    return {(int(u), int(v)) for u, v in np.argwhere(observation["map"][TARGET_CHANNEL] > 0)}


def test_the_layout_names_every_channel_once() -> None:
    named = [*range(NUM_CATEGORIES)[CLASS_CHANNELS], OCCUPIED_CHANNEL, EXPLORED_CHANNEL]
    named += [TARGET_CHANNEL, RELATED_CHANNEL]
    assert sorted(named) == list(range(NUM_MAP_CHANNELS))


def test_the_env_spaces_are_the_named_spaces() -> None:
    env = MAVSNParallelEnv(num_agents=1)
    config = env.config
    assert env.observation_space("agent_0")["map"].shape == (NUM_MAP_CHANNELS, config.grid, config.grid)
    assert env.action_space("agent_0") == action_space("subgoal", config.grid)
    assert env.action_space("agent_0").n == config.subgoals.num_actions


def test_the_target_layer_and_the_targets_class_channel_mark_the_cells_of_the_target(setting) -> None:
    config, _, _, observation = setting
    cells = _target_cells(observation)
    assert cells, "the target straight ahead is on the map"
    class_cells = {(int(u), int(v)) for u, v in np.argwhere(observation["map"][CATEGORY_IDS[TARGET]] > 0)}
    assert cells == class_cells
    u, v = divmod(config.subgoals.action_at(*CENTRE, (0.0, 0.0, 4.0, 4.0)), config.grid)
    assert (u, v) in cells
    assert observation["targets"][CATEGORY_IDS[TARGET]] == 1.0


def test_the_frontier_controller_heads_for_a_target_cell(setting) -> None:
    config, _, _, observation = setting
    action = FrontierController(config).act(0, observation)
    assert divmod(action, config.grid) in _target_cells(observation)


def test_the_teacher_names_the_cell_of_the_target_centre(setting) -> None:
    config, sim, _, _ = setting
    fields = DistanceFields(sim.scene, sim.free, (TARGET,), ())
    action = teacher_subgoal(fields, sim.poses[0], sim.position(0), config.subgoals, sim.scene.bounds)
    assert action == config.subgoals.action_at(*CENTRE, sim.scene.bounds)


def test_the_pose_vector_decodes_to_the_agents_own_cell(setting) -> None:
    config, sim, _, observation = setting
    own = config.subgoals.action_at(*sim.position(0), sim.scene.bounds)
    assert config.subgoals.cell_of_pose(observation["pose"]) == divmod(own, config.grid)
    extractor = SpatialMapFeaturesExtractor(MAVSNParallelEnv(num_agents=1).observation_space("agent_0"))
    planes = extractor.position_planes(torch.as_tensor(observation["pose"])[None])
    assert tuple(int(i) for i in np.argwhere(planes[0, 0].numpy() == 1.0)[0]) == divmod(own, config.grid)


@pytest.mark.parametrize("action", [0, 17, 100, 255])
def test_a_subgoal_point_lies_inside_its_own_cell(setting, action: int) -> None:
    config = setting[0]
    bounds = (0.0, 0.0, 8.0, 8.0)
    gx, gz = config.subgoals.point(action, bounds)
    x, z = grid_to_world(bounds, gx, gz)
    assert config.subgoals.action_at(x, z, bounds) == action

"""The spatial policy: one logit per map cell, near-uniform start, locality, save/load, bad spaces."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
import torch
from stable_baselines3 import PPO

import sb3_mavsn
from sb3_mavsn.policies import SpatialMapFeaturesExtractor, SpatialMAVSNPolicy


def _batch(observation: dict[str, np.ndarray]) -> dict[str, torch.Tensor]:
    return {k: torch.as_tensor(v)[None] for k, v in observation.items()}


@pytest.fixture(scope="module")
def model() -> PPO:
    vec = sb3_mavsn.make_vec_env("MAVSN-v0", num_agents=2, n_envs=1, seed=0, max_steps=20)
    return PPO(SpatialMAVSNPolicy, vec, n_steps=8, batch_size=8, n_epochs=1, seed=0)


def test_one_logit_per_subgoal_cell_and_a_near_uniform_start(model: PPO) -> None:
    env = sb3_mavsn.parallel_env("MAVSN-v0", num_agents=2)
    obs, _ = env.reset(seed=1)
    probs = model.policy.get_distribution(_batch(obs["agent_0"])).distribution.probs.detach()
    assert probs.shape == (1, env.config.grid**2)
    assert float(probs.max() / probs.min()) < 1.5
    value = model.policy.predict_values(_batch(obs["agent_0"]))
    assert value.shape == (1, 1)


def test_apartments_grid_gives_its_own_action_count() -> None:
    vec = sb3_mavsn.make_vec_env("MAVSN-Apartments-v0", num_agents=1, n_envs=1, seed=0, max_steps=10)
    policy = PPO(SpatialMAVSNPolicy, vec, n_steps=8, batch_size=8).policy
    obs = vec.reset()
    logits = policy.get_distribution({k: torch.as_tensor(v) for k, v in obs.items()}).distribution.logits
    assert logits.shape == (1, 24 * 24)


def test_own_cell_plane_marks_the_pose_cell() -> None:
    space = sb3_mavsn.parallel_env("MAVSN-v0", num_agents=1).observation_space("agent_0")
    extractor = SpatialMapFeaturesExtractor(space)
    pose = torch.tensor([[-1.0, -1.0, 0, 1, 0], [0.0, 0.2, 0, 1, 0], [0.999, 0.999, 0, 1, 0]])
    own = extractor.position_planes(pose)[:, 0]
    cells = [tuple(int(i) for i in torch.nonzero(plane)[0]) for plane in own]
    assert cells == [(0, 0), (8, 9), (15, 15)]
    assert torch.all(own.flatten(1).sum(1) == 1)


def test_distance_and_coordinate_planes_are_those_of_the_cell_centres() -> None:
    space = sb3_mavsn.parallel_env("MAVSN-v0", num_agents=1).observation_space("agent_0")
    extractor = SpatialMapFeaturesExtractor(space)
    planes = extractor.position_planes(torch.tensor([[0.0, 0.2, 0, 1, 0], [-1.0, 0.999, 0, 1, 0]]))
    centre = (torch.arange(16) + 0.5) / 8 - 1
    assert torch.equal(planes[0, 2], centre[:, None].expand(16, 16))
    assert torch.equal(planes[1, 3], centre[None, :].expand(16, 16))
    for plane, (u, v) in zip(planes[:, 1], [(8, 9), (0, 15)], strict=True):
        expected = ((centre[:, None] - centre[u]) ** 2 + (centre[None, :] - centre[v]) ** 2).sqrt() / 2
        assert torch.allclose(plane, expected) and plane[u, v] == 0


def test_logits_are_local_a_map_change_moves_nearby_logits_most() -> None:
    """A change in one corner cell of the map moves the logits near that corner more than far away."""
    env = sb3_mavsn.parallel_env("MAVSN-v0", num_agents=1)
    obs, _ = env.reset(seed=2)
    policy = SpatialMAVSNPolicy(env.observation_space("agent_0"), env.action_space("agent_0"), lambda _: 1e-4)
    with torch.no_grad():
        policy.mlp_extractor.logits.weight.normal_()  # a larger last layer, so the change is far above noise
        base = policy.get_distribution(_batch(obs["agent_0"])).distribution.logits
        changed = {k: v.copy() for k, v in obs["agent_0"].items()}
        changed["map"][-2, 0, 0] = 4  # a target seen in the corner cell
        moved = (policy.get_distribution(_batch(changed)).distribution.logits - base).abs().view(16, 16)
    assert moved[:3, :3].mean() > moved[10:, 10:].mean()


def test_save_and_load_give_the_same_actions(model: PPO, tmp_path) -> None:
    path = tmp_path / "spatial.zip"
    model.save(path)
    loaded = PPO.load(path, device="cpu")
    obs = model.get_env().reset()
    assert np.array_equal(model.predict(obs, deterministic=True)[0], loaded.predict(obs, deterministic=True)[0])
    assert isinstance(loaded.policy, SpatialMAVSNPolicy)


def test_rejects_primitive_actions_and_rgb_observations() -> None:
    env = sb3_mavsn.parallel_env("MAVSN-v0", num_agents=1, action_mode="primitive")
    with pytest.raises(ValueError, match="action_mode='subgoal'"):
        SpatialMAVSNPolicy(env.observation_space("agent_0"), env.action_space("agent_0"), lambda _: 1e-4)
    rgb = gymnasium.spaces.Dict({"rgb": gymnasium.spaces.Box(0, 255, (3, 8, 8), np.uint8)})
    with pytest.raises(ValueError, match="observation='map'"):
        SpatialMAVSNPolicy(rgb, gymnasium.spaces.Discrete(256), lambda _: 1e-4)

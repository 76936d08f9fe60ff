"""Feature extractors for every observation mode, and the policy class by dotted path."""

from __future__ import annotations

import importlib

import pytest
import torch

import sb3_mavsn
from sb3_mavsn.policies import MapFeaturesExtractor, MAVSNPolicy, RGBFeaturesExtractor, make_extractor_class


@pytest.mark.parametrize(
    ("options", "extractor", "features"),
    [
        ({"observation": "map"}, MapFeaturesExtractor, 256 + 3 * 64),
        ({"observation": "map", "family": "apartments"}, MapFeaturesExtractor, 256 + 3 * 64),
        ({"observation": "rgb", "action_mode": "primitive"}, RGBFeaturesExtractor, 256 + 2 * 64),
    ],
)
def test_extractor_output_shape_for_every_observation_mode(options: dict, extractor: type, features: int) -> None:
    env = sb3_mavsn.parallel_env("MAVSN-v0", num_agents=2, codec="raw", **options)
    space = env.observation_space("agent_0")
    assert make_extractor_class(space) is extractor
    net = extractor(space)
    obs, _ = env.reset(seed=0)
    batch = {k: torch.as_tensor(v)[None].repeat(3, *([1] * v.ndim)) for k, v in obs["agent_0"].items()}
    out = net(batch)
    assert out.shape == (3, features) and net.features_dim == features
    assert torch.isfinite(out).all()


def test_extractor_rejects_a_foreign_space() -> None:
    import gymnasium

    space = gymnasium.spaces.Dict({"image": gymnasium.spaces.Box(0, 1, (3, 8, 8))})
    with pytest.raises(ValueError, match="neither 'map' nor 'rgb'"):
        make_extractor_class(space)
    with pytest.raises(ValueError, match="observation='map'"):
        MapFeaturesExtractor(space)


def test_policy_is_nameable_by_dotted_path() -> None:
    module, name = ["sb3_mavsn.policies", "MAVSNPolicy"]
    assert getattr(importlib.import_module(module), name) is MAVSNPolicy

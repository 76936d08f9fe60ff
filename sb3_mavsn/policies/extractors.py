"""Feature extractors: the paper's feature fusion for the map observation, and an RGB variant.

Map (the paper's IV-D): the semantic map and the key-object map, concatenated to ``K + 4``
channels, go through a CNN of two convolutions that keeps the spatial layout (no pooling;
the flattened feature map is projected once); a fully connected layer embeds the pose,
another the last action, and a third the remaining targets (the task). The four features are
concatenated. Map cells are voxel counts 0..4 and are scaled to 0..1.

RGB (the RGB+RL baselines): a three-convolution CNN over the egocentric image (scaled to
0..1) with the last action and the targets embedded alike.
"""

from __future__ import annotations

import gymnasium
import torch
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

from sb3_mavsn.mapping.semantic_map import MAP_CAP


def linear_relu(inputs: int, outputs: int) -> nn.Sequential:
    """A fully connected layer and its ReLU: every embedding of the pose, last action and targets."""
    return nn.Sequential(nn.Linear(inputs, outputs), nn.ReLU())


class MapFeaturesExtractor(BaseFeaturesExtractor):
    """Feature fusion over ``map``, ``pose``, ``last_action`` and ``targets``.

    :param observation_space: the env's Dict observation space (``observation="map"``).
    :param conv_channels: output channels of the two convolutions.
    :param map_features: size of the projected map feature.
    :param embed: size of each of the pose, action and target embeddings.
    """

    def __init__(
        self,
        observation_space: gymnasium.spaces.Dict,
        conv_channels: tuple[int, int] = (32, 16),
        map_features: int = 256,
        embed: int = 64,
    ) -> None:
        spaces = observation_space.spaces
        missing = {"map", "pose", "last_action", "targets"} - set(spaces)
        if missing:
            raise ValueError(f"observation space lacks {sorted(missing)}; MapFeaturesExtractor needs observation='map'")
        channels, rows, cols = spaces["map"].shape
        super().__init__(observation_space, features_dim=map_features + 3 * embed)
        self.cnn = nn.Sequential(
            nn.Conv2d(channels, conv_channels[0], 3, padding=1),
            nn.ReLU(),
            nn.Conv2d(conv_channels[0], conv_channels[1], 3, padding=1),
            nn.ReLU(),
            nn.Flatten(),
            nn.Linear(conv_channels[1] * rows * cols, map_features),
            nn.ReLU(),
        )
        self.pose = linear_relu(spaces["pose"].shape[0], embed)
        self.action = linear_relu(spaces["last_action"].shape[0], embed)
        self.targets = linear_relu(spaces["targets"].shape[0], embed)

    def forward(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:
        maps = observations["map"].float() / MAP_CAP
        return torch.cat(
            [
                self.cnn(maps),
                self.pose(observations["pose"]),
                self.action(observations["last_action"]),
                self.targets(observations["targets"]),
            ],
            dim=1,
        )


class RGBFeaturesExtractor(BaseFeaturesExtractor):
    """CNN over ``rgb`` with ``last_action`` and ``targets`` embeddings (and ``pose``, when the
    observations carry it: sub-goal actions)."""

    def __init__(self, observation_space: gymnasium.spaces.Dict, image_features: int = 256, embed: int = 64) -> None:
        spaces = observation_space.spaces
        missing = {"rgb", "last_action", "targets"} - set(spaces)
        if missing:
            raise ValueError(f"observation space lacks {sorted(missing)}; RGBFeaturesExtractor needs observation='rgb'")
        has_pose = "pose" in spaces
        super().__init__(observation_space, features_dim=image_features + (3 if has_pose else 2) * embed)
        channels = spaces["rgb"].shape[0]
        self.cnn = nn.Sequential(
            nn.Conv2d(channels, 32, 8, stride=4),
            nn.ReLU(),
            nn.Conv2d(32, 64, 4, stride=2),
            nn.ReLU(),
            nn.Conv2d(64, 32, 3, stride=1),
            nn.ReLU(),
            nn.Flatten(),
        )
        with torch.no_grad():
            flat = self.cnn(torch.zeros(1, *spaces["rgb"].shape)).shape[1]
        self.project = linear_relu(flat, image_features)
        self.action = linear_relu(spaces["last_action"].shape[0], embed)
        self.targets = linear_relu(spaces["targets"].shape[0], embed)
        self.pose = linear_relu(spaces["pose"].shape[0], embed) if has_pose else None

    def forward(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:
        image = observations["rgb"].float() / 255.0
        parts = [
            self.project(self.cnn(image)),
            self.action(observations["last_action"]),
            self.targets(observations["targets"]),
        ]
        if self.pose is not None:
            parts.append(self.pose(observations["pose"]))
        return torch.cat(parts, dim=1)


def make_extractor_class(observation_space: gymnasium.spaces.Dict) -> type[BaseFeaturesExtractor]:
    """The extractor that fits an observation space (``map`` or ``rgb`` observations).

    :raises ValueError: for a space that is neither.
    """
    keys = set(getattr(observation_space, "spaces", {}))
    if "map" in keys:
        return MapFeaturesExtractor
    if "rgb" in keys:
        return RGBFeaturesExtractor
    raise ValueError(f"observation space {observation_space} has neither 'map' nor 'rgb'; not a MAVSN observation")

"""``SpatialMAVSNPolicy``: sub-goal logits one per map cell, from a fully convolutional head.

Why: the sub-goal action ``a = u * G + v`` names a cell of the same ``G x G`` grid the map
observation is pooled to, so "go where the key-object map shows the target" or "go to the
edge of the explored area" is a local rule on the map. The dense policy
(:class:`~sb3_mavsn.policies.MAVSNPolicy`, the paper's feature fusion followed by fully
connected heads) has to learn the map-to-action correspondence cell by cell from reward
alone; measured, 260k decisions of PPO left it near the random-sub-goal controller. Here
the actor scores every cell with shared weights instead.

Layout:

* :class:`SpatialMapFeaturesExtractor` keeps the paper's fusion inputs (maps, pose, last
  action, targets). The map, plus five planes (the remaining targets: the key-object map's
  target layer keeps found targets, the class channels of the still-unfound categories do not;
  the agent's own cell, every cell's distance from it, and the two cell coordinates), goes
  through three 3x3 convolutions dilated 1, 2, 4 (receptive field 15
  cells, the whole room grid), no pooling. Its output is the flattened feature map followed by
  a global vector: the feature map's mean and max over cells and the pose, last-action and
  target embeddings.
* :class:`SpatialHeads` (the policy's ``mlp_extractor``): the actor adds a projection of the
  global vector to a 1x1 convolution of every cell's features (a 1x1 convolution over the
  cell features concatenated with the broadcast global vector, computed without the broadcast),
  then a second 1x1 convolution gives one logit per cell; the critic is a fully connected layer
  on the global vector.
* The action net is the identity (the actor's output already is the ``G * G`` logits); the
  last 1x1 convolution starts with small weights (gain 0.01), as SB3 does for its action net,
  so the first policy is near uniform.
"""

from __future__ import annotations

from functools import partial
from typing import Any

import gymnasium
import torch
from stable_baselines3.common.policies import MultiInputActorCriticPolicy
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.common.type_aliases import Schedule
from torch import nn

from sb3_mavsn.envs.spaces import CLASS_CHANNELS
from sb3_mavsn.mapping.semantic_map import MAP_CAP
from sb3_mavsn.policies.extractors import linear_relu

EXTRA_PLANES = 5
"""Planes added to the map: the remaining targets (the class channels of the categories still in
``targets``, max over them), the agent's cell (one-hot), every cell's distance from it (in map
sides) and the row and column coordinates of the cell centres in -1..1."""


class SpatialMapFeaturesExtractor(BaseFeaturesExtractor):
    """Per-cell map features (flattened) followed by a global feature vector.

    :param observation_space: the env's Dict observation space (``observation="map"``).
    :param channels: channels of the three convolutions.
    :param embed: size of each of the pose, last-action and target embeddings.
    """

    def __init__(self, observation_space: gymnasium.spaces.Dict, channels: int = 32, embed: int = 64) -> None:
        spaces = observation_space.spaces
        missing = {"map", "pose", "last_action", "targets"} - set(spaces)
        if missing:
            raise ValueError(
                f"observation space lacks {sorted(missing)}; SpatialMapFeaturesExtractor needs observation='map'"
            )
        map_channels, rows, cols = spaces["map"].shape
        if rows != cols:
            raise ValueError(f"map is {rows}x{cols}; SpatialMapFeaturesExtractor needs a square G x G map")
        self.grid, self.channels = rows, channels
        self.global_dim = 2 * channels + 3 * embed
        super().__init__(observation_space, features_dim=channels * rows * cols + self.global_dim)
        layers: list[nn.Module] = []
        inputs = map_channels + EXTRA_PLANES
        for dilation in (1, 2, 4):
            layers += [nn.Conv2d(inputs, channels, 3, padding=dilation, dilation=dilation), nn.ReLU()]
            inputs = channels
        self.cnn = nn.Sequential(*layers)
        self.pose = linear_relu(spaces["pose"].shape[0], embed)
        self.action = linear_relu(spaces["last_action"].shape[0], embed)
        self.targets = linear_relu(spaces["targets"].shape[0], embed)
        self.register_buffer("planes", _position_planes_of_every_cell(rows), persistent=False)

    def position_planes(self, pose: torch.Tensor) -> torch.Tensor:
        """``(B, 4, G, G)``: the agent's cell one-hot (from pose x, z in -1..1), distance, coordinates.

        Looked up in a table of every cell's planes: they depend on the cell only, and building
        them per forward cost a tenth of a batch-1 forward."""
        cell = ((pose[:, :2] + 1.0) * 0.5 * self.grid).floor().long().clamp(0, self.grid - 1)
        return self.planes[cell[:, 0] * self.grid + cell[:, 1]]

    def forward(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:
        maps = observations["map"].float() / MAP_CAP
        targets = observations["targets"]
        remaining = (maps[:, CLASS_CHANNELS] * targets[:, :, None, None]).amax(dim=1, keepdim=True)
        planes = [maps, remaining, self.position_planes(observations["pose"])]
        cells = self.cnn(torch.cat(planes, dim=1))
        pooled = torch.cat([cells.mean(dim=(2, 3)), cells.amax(dim=(2, 3))], dim=1)
        embeds = [
            self.pose(observations["pose"]),
            self.action(observations["last_action"]),
            self.targets(observations["targets"]),
        ]
        return torch.cat([cells.flatten(1), pooled, *embeds], dim=1)


def _position_planes_of_every_cell(grid: int) -> torch.Tensor:
    """``(G * G, 4, G, G)``: for the agent in cell ``u * G + v``, its cell one-hot, every cell's
    distance from it (in map sides) and the row and column coordinates of the cell centres in -1..1."""
    centres = (torch.arange(grid) + 0.5) * (2.0 / grid) - 1.0  # cell centres, as the pose scales x and z
    coords = torch.stack(torch.meshgrid(centres, centres, indexing="ij"))
    own = torch.eye(grid * grid).view(-1, 1, grid, grid)
    agent = coords.flatten(1).T  # (G * G, 2): the centre of the agent's cell
    distance = (coords - agent[:, :, None, None]).square().sum(dim=1, keepdim=True).sqrt() * 0.5
    return torch.cat([own, distance, coords.expand(grid * grid, -1, -1, -1)], dim=1)


class SpatialHeads(nn.Module):
    """The policy's ``mlp_extractor``: per-cell actor logits and a fully connected critic.

    :param channels: per-cell feature channels of the extractor.
    :param grid: G.
    :param global_dim: size of the extractor's global vector.
    :param hidden: channels of the actor's 1x1 convolution and width of the critic layer.
    """

    def __init__(self, channels: int, grid: int, global_dim: int, hidden: int = 64) -> None:
        super().__init__()
        self.channels, self.grid = channels, grid
        self.latent_dim_pi = grid * grid
        self.latent_dim_vf = hidden
        self.actor_cells = nn.Conv2d(channels, hidden, 1)
        self.actor_global = nn.Linear(global_dim, hidden)
        self.logits = nn.Conv2d(hidden, 1, 1)
        self.critic = nn.Sequential(nn.Linear(global_dim, hidden), nn.ReLU())

    def _split(self, features: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        size = self.channels * self.grid * self.grid
        cells = features[:, :size].view(-1, self.channels, self.grid, self.grid)
        return cells, features[:, size:]

    def forward(self, features: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self.forward_actor(features), self.forward_critic(features)

    def forward_actor(self, features: torch.Tensor) -> torch.Tensor:
        cells, global_vec = self._split(features)
        hidden = torch.relu(self.actor_cells(cells) + self.actor_global(global_vec)[:, :, None, None])
        return self.logits(hidden).flatten(1)

    def forward_critic(self, features: torch.Tensor) -> torch.Tensor:
        return self.critic(self._split(features)[1])


class SpatialMAVSNPolicy(MultiInputActorCriticPolicy):
    """Actor-critic with one sub-goal logit per map cell (``action_mode="subgoal"``, ``observation="map"``).

    Name it by dotted path (``policy: sb3_mavsn.policies.SpatialMAVSNPolicy``) in a train or
    RL Zoo YAML. ``features_extractor_kwargs`` go to :class:`SpatialMapFeaturesExtractor`
    and ``net_arch`` (an int, default 64) sets the heads' width.
    """

    def __init__(
        self, observation_space: gymnasium.spaces.Dict, action_space: gymnasium.Space, *args: Any, **kwargs: Any
    ) -> None:
        grid = observation_space["map"].shape[-1] if "map" in getattr(observation_space, "spaces", {}) else None
        if grid is None or not isinstance(action_space, gymnasium.spaces.Discrete) or action_space.n != grid * grid:
            raise ValueError(
                f"SpatialMAVSNPolicy needs observation='map' and action_mode='subgoal' (Discrete(G * G)); "
                f"got {action_space} for {observation_space}"
            )
        kwargs.setdefault("features_extractor_class", SpatialMapFeaturesExtractor)
        kwargs.setdefault("net_arch", 64)
        super().__init__(observation_space, action_space, *args, **kwargs)

    def _build_mlp_extractor(self) -> None:
        extractor = self.features_extractor
        assert isinstance(extractor, SpatialMapFeaturesExtractor)
        if not isinstance(self.net_arch, int) or self.net_arch < 1:
            raise ValueError(f"net_arch is {self.net_arch!r}; SpatialMAVSNPolicy expects a positive int width")
        self.mlp_extractor = SpatialHeads(extractor.channels, extractor.grid, extractor.global_dim, self.net_arch)

    def _build(self, lr_schedule: Schedule) -> None:
        super()._build(lr_schedule)
        self.action_net = nn.Identity()
        if self.ortho_init:
            assert isinstance(self.mlp_extractor, SpatialHeads)
            self.mlp_extractor.logits.apply(partial(self.init_weights, gain=0.01))
        self.optimizer = self.optimizer_class(self.parameters(), lr=lr_schedule(1), **self.optimizer_kwargs)  # type: ignore[call-arg]

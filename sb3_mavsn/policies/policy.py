"""``MAVSNPolicy``: SB3's actor-critic over Dict observations with the fitting MAVSN extractor.

Name it by dotted path in RL Zoo YAMLs (``policy: sb3_mavsn.policies.MAVSNPolicy``) or pass
the class to ``PPO``/``A2C``; the extractor (map or RGB) is chosen from the observation
space unless ``features_extractor_class`` is given.
"""

from __future__ import annotations

from typing import Any

import gymnasium
from stable_baselines3.common.policies import MultiInputActorCriticPolicy

from sb3_mavsn.policies.extractors import make_extractor_class


class MAVSNPolicy(MultiInputActorCriticPolicy):
    """Actor-critic (fully connected heads) over the MAVSN feature fusion."""

    def __init__(
        self, observation_space: gymnasium.spaces.Dict, action_space: gymnasium.Space, *args: Any, **kwargs: Any
    ) -> None:
        kwargs.setdefault("features_extractor_class", make_extractor_class(observation_space))
        kwargs.setdefault("net_arch", {"pi": [256], "vf": [256]})
        super().__init__(observation_space, action_space, *args, **kwargs)

"""PPO and A2C whose rollouts run the policy on one torch thread.

Between two env steps the training process only runs one forward pass of a few observations.
On more torch threads, their OpenMP threads go on spinning after it while the env copies step
in their worker processes, and take cores from them: in ``bench train`` (2 cores, 2 env
workers) the training process burnt 2.3 s of CPU in the 4.7 s it waited for the workers. One
thread during the rollouts frees those cores; the updates keep the process's threads. It also
makes a rollout's action probabilities those that evaluation computes
(:meth:`~sb3_mavsn.controllers.PolicyController.act` runs on one thread too), in the training
process and in any other.
"""

from __future__ import annotations

from typing import Any

from stable_baselines3 import A2C, PPO
from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm

from sb3_mavsn.processes import torch_threads


class OneThreadRollouts(OnPolicyAlgorithm):
    """Mixin for an SB3 on-policy algorithm: :meth:`collect_rollouts` on one torch thread."""

    def collect_rollouts(self, *args: Any, **kwargs: Any) -> bool:
        with torch_threads(1):
            return super().collect_rollouts(*args, **kwargs)


class MAVSNPPO(OneThreadRollouts, PPO):
    """SB3's ``PPO`` with its rollouts on one torch thread (what ``python -m sb3_mavsn.train --algo ppo`` runs)."""


class MAVSNA2C(OneThreadRollouts, A2C):
    """SB3's ``A2C`` with its rollouts on one torch thread (``--algo a2c``)."""

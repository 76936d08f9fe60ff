"""PPO fine-tuning of a trained policy (``train --finetune-from``), with remedies against drift.

Why: PPO with the paper's reward, started from a DAgger clone, lowered the clone's entropy and
its held-out SR in an earlier pilot (docs/methods.md). The standard remedies are here, each off
by default, so that a run can try one at a time:

- **a KL penalty towards the start** (``kl_to_start``): after every PPO update, one pass over
  the rollout's minibatches that minimises ``kl_to_start * KL(start || policy)`` on the rollout's
  observations (the forward KL: it punishes dropping actions the start policy gave mass to,
  which is how the clone's entropy collapsed);
- **an entropy floor** (``entropy_floor``, nats): in the same pass, ``relu(floor - H)`` for
  every observation whose action entropy ``H`` is below the floor;
- **value pre-training** (``value_warmup`` decisions): the first updates train only the
  parameters that reach the value and not the action logits (the critic head), so PPO's first
  advantages come from a critic fitted to the reward before the actor moves;
- a lower learning rate or another entropy coefficient: ``train --hyper learning_rate=1e-5``.

The anchor pass is a separate step after PPO's own, not a term of PPO's loss (SB3's loss has no
hook), so with both the clipped PPO step and the pull back towards the start alternate.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import asdict, dataclass
from typing import Any

import torch
from stable_baselines3.common.policies import ActorCriticPolicy

from sb3_mavsn.checks import is_int, is_number
from sb3_mavsn.safe_load import load_policy_file
from sb3_mavsn.training.algorithms import MAVSNPPO


@dataclass(frozen=True, kw_only=True)
class FinetuneConfig:
    """Where fine-tuning starts and which remedies it uses (``python -m sb3_mavsn.train`` flag in brackets).

    :param start: a policy file (``.pt``, as shipped) whose weights the run starts from (``--finetune-from``).
    :param kl_to_start: weight of ``KL(start || policy)`` in the anchor pass, 0: none (``--kl-to-start``).
    :param entropy_floor: nats below which the anchor pass raises the entropy, 0: none (``--entropy-floor``).
    :param value_warmup: decisions at the start during which only the critic learns (``--value-warmup``).
    :raises ValueError: naming the flag of a bad value.
    """

    start: str
    kl_to_start: float = 0.0
    entropy_floor: float = 0.0
    value_warmup: int = 0

    def __post_init__(self) -> None:
        if not os.path.isfile(self.start):
            raise ValueError(f"--finetune-from {self.start!r} does not exist; expected a policy file (.pt)")
        for flag, value in (("--kl-to-start", self.kl_to_start), ("--entropy-floor", self.entropy_floor)):
            if not is_number(value) or value < 0:
                raise ValueError(f"{flag} is {value!r}; expected a number >= 0 (0: off)")
        if not is_int(self.value_warmup) or self.value_warmup < 0:
            raise ValueError(f"--value-warmup is {self.value_warmup!r}; expected decisions >= 0 (0: off)")

    def record(self) -> dict[str, Any]:
        """What ``run.json`` keeps of it: the settings and the start file's SHA-256."""
        with open(self.start, "rb") as handle:
            digest = hashlib.sha256(handle.read()).hexdigest()
        return {**asdict(self), "start_sha256": digest}


def load_start(policy: ActorCriticPolicy, path: str) -> ActorCriticPolicy:
    """Copy the weights of the policy file ``path`` into ``policy``; returns the file's policy (frozen).

    :raises ValueError: naming the file when its class or spaces differ from ``policy``'s.
    """
    start = load_policy_file(path).policy
    if type(start) is not type(policy):
        raise ValueError(
            f"--finetune-from {path!r} holds a {type(start).__name__}; this run trains a {type(policy).__name__}"
        )
    for what in ("observation_space", "action_space"):
        if getattr(start, what) != getattr(policy, what):
            raise ValueError(
                f"--finetune-from {path!r} was trained for another {what.replace('_', ' ')} "
                f"({getattr(start, what)}; this run's is {getattr(policy, what)}): another suite or env options"
            )
    policy.load_state_dict(start.state_dict())
    start.set_training_mode(False)
    for parameter in start.parameters():
        parameter.requires_grad_(False)
    return start


def critic_only_parameters(policy: ActorCriticPolicy, observation: dict[str, torch.Tensor]) -> list[torch.nn.Parameter]:
    """The parameters that reach the value but not the action logits (the critic head), found by autograd."""
    parameters = [p for p in policy.parameters() if p.requires_grad]
    features = policy.extract_features(observation)
    latent_pi, latent_vf = policy.mlp_extractor(features)
    logits = policy.action_net(latent_pi)
    values = policy.value_net(latent_vf)
    to_value = torch.autograd.grad(values.sum(), parameters, allow_unused=True, retain_graph=True)
    to_logits = torch.autograd.grad(logits.sum(), parameters, allow_unused=True)
    return [p for p, gv, gp in zip(parameters, to_value, to_logits, strict=True) if gv is not None and gp is None]


class FinetunePPO(MAVSNPPO):
    """PPO started from the weights of ``finetune.start`` (kept frozen as the KL anchor) with the
    remedies of :class:`FinetuneConfig` (see the module's docstring)."""

    def __init__(self, *args: Any, finetune: FinetuneConfig, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.finetune = finetune
        self.start_policy = load_start(self.policy, finetune.start)
        self._critic: set[int] | None = None

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "start_policy", "finetune", "_critic"]

    def train(self) -> None:
        if self.num_timesteps <= self.finetune.value_warmup:
            self._train_critic_only()
        else:
            super().train()
        if self.finetune.kl_to_start or self.finetune.entropy_floor:
            self._anchor_pass()

    def _train_critic_only(self) -> None:
        """One PPO update in which only the critic head moves (the actor's gradients are dropped)."""
        if self._critic is None:
            sample = next(self.rollout_buffer.get(1)).observations
            self._critic = {id(p) for p in critic_only_parameters(self.policy, sample)}
        frozen = [p for p in self.policy.parameters() if p.requires_grad and id(p) not in self._critic]
        for parameter in frozen:
            parameter.requires_grad_(False)
        try:
            super().train()
        finally:
            for parameter in frozen:
                parameter.requires_grad_(True)

    def _anchor_pass(self) -> None:
        """One pass over the rollout: the KL towards the start policy and the entropy floor."""
        self.policy.set_training_mode(True)
        kls, entropies = [], []
        for batch in self.rollout_buffer.get(self.batch_size):
            distribution = self.policy.get_distribution(batch.observations).distribution
            with torch.no_grad():
                start = self.start_policy.get_distribution(batch.observations).distribution
            kl = torch.distributions.kl_divergence(start, distribution)
            entropy = distribution.entropy()
            loss = self.finetune.kl_to_start * kl.mean()
            loss = loss + torch.relu(self.finetune.entropy_floor - entropy).mean()
            self.policy.optimizer.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(self.policy.parameters(), self.max_grad_norm)
            self.policy.optimizer.step()
            kls.append(kl.mean().item())
            entropies.append(entropy.mean().item())
        self.logger.record("finetune/kl_to_start", sum(kls) / len(kls))
        self.logger.record("finetune/entropy", sum(entropies) / len(entropies))

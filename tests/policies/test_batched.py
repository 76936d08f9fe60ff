"""One forward pass for all agents of a step gives each agent its batch-1 probabilities, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torch import nn

import sb3_mavsn
from sb3_mavsn.controllers import PolicyController, action_probabilities, batch_action_probabilities, step_actions
from sb3_mavsn.methods import SUITES, method
from sb3_mavsn.policies.batched import SameAsBatchOne
from sb3_mavsn.processes import torch_threads


def _episode_observations(env_id: str, options: dict[str, object], steps: int) -> list[list[dict[str, np.ndarray]]]:
    """The observations of every step of a seeded random episode of 3 agents."""
    env = sb3_mavsn.parallel_env(env_id, num_agents=3, split="test", **options)
    observations, _ = env.reset(seed=1)
    rng = np.random.default_rng(1)
    seen = []
    for _ in range(steps):
        if not env.agents:
            break
        seen.append([observations[name] for name in env.possible_agents])
        observations, *_ = env.step({a: int(rng.integers(env.action_space(a).n)) for a in env.agents})
    return seen


@pytest.mark.parametrize(
    ("slug", "suite"),
    [("ours", "rooms"), ("ours", "apartments"), ("central-no-sp", "rooms"), ("ours-no-hiedec", "rooms")],
)  # the spatial policy on both map sizes, another spatial one, the dense policy of primitive actions
def test_shipped_policies_get_their_batch_one_probabilities(slug: str, suite: str) -> None:
    row = method(slug)
    policy = PolicyController(row.weights_for(suite), env_id=SUITES[suite], **row.options).model.policy
    with torch_threads(1):
        for observations in _episode_observations(SUITES[suite], row.options, 8):
            expected = np.stack([action_probabilities(policy, o) for o in observations])
            assert np.array_equal(batch_action_probabilities(policy, observations), expected)


def test_act_all_draws_what_act_draws_agent_by_agent() -> None:
    row = method("ours")
    observations = _episode_observations("MAVSN-v0", row.options, 6)
    sampled = PolicyController(row.weights_for("rooms"), **row.options)
    argmax = PolicyController(sampled.model, deterministic=True)
    names = [f"agent_{a}" for a in range(3)]
    for controller in (sampled, argmax):
        controller.reset(3)
        one_by_one = [[controller.act(a, o) for a, o in enumerate(step)] for step in observations]
        controller.reset(3)
        together = [
            list(step_actions(controller, names, dict(zip(names, step, strict=True))).values()) for step in observations
        ]
        assert together == one_by_one
    assert len({a for step in one_by_one for a in step}) > 1


class _Layers(nn.Module):
    """Convolutions that batch 1 runs on either path (small and large inputs), and linear layers."""

    def __init__(self) -> None:
        super().__init__()
        self.wide = nn.Conv2d(92, 8, 3, padding=1)  # 92 x 16 x 16 inputs: oneDNN at batch 1
        self.dilated = nn.Conv2d(8, 8, 3, padding=2, dilation=2)  # 8 x 16 x 16: torch's own path
        self.point = nn.Conv2d(8, 4, 1)
        self.head = nn.Linear(4 * 16 * 16, 5)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = self.point(torch.relu(self.dilated(torch.relu(self.wide(x)))))
        return self.head(x.flatten(1))


def test_the_mode_gives_every_sample_of_a_batch_its_batch_one_values() -> None:
    torch.manual_seed(0)
    layers, x = _Layers(), torch.rand(3, 92, 16, 16)
    with torch.no_grad(), torch_threads(1):
        alone = torch.cat([layers(sample[None]) for sample in x])
        assert not torch.equal(layers(x), alone)  # a plain batch rounds differently
        with SameAsBatchOne():
            assert torch.equal(layers(x), alone)


def test_a_policy_outside_the_lean_forward_pass_is_refused_in_one_line() -> None:
    row = method("ours-no-semmap")  # RGB observations: SB3's own path
    policy = PolicyController(row.weights_for("rooms"), **row.options).model.policy
    with pytest.raises(ValueError, match="does not fit the batched forward pass"):
        batch_action_probabilities(policy, [{}, {}])

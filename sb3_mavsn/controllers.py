"""High-level controllers, usable on every registered id: two reference ones (no learning) and trained policies.

- :class:`RandomController`: a uniformly random action (a random sub-goal in ``subgoal``
  mode, a random primitive action in ``primitive`` mode: the paper's Random baseline).
- :class:`FrontierController`: classical frontier exploration on the agent's own map
  observation. Once a remaining target is on the map (key-object layer 0) it heads for the
  nearest such cell; otherwise for the nearest frontier cell (explored, not occupied, next
  to an unexplored cell). A sub-goal the agent made no progress towards is not chosen again.
  Needs ``observation="map"`` and ``action_mode="subgoal"``.
- :class:`PolicyController`: a trained policy (SB3 model or a shipped policy file) as a controller.

A controller maps one agent's observation to an action (``act``); ``reset`` starts a new
episode. :class:`PolicyController` also maps the observations of all agents of a step to their
actions in one batched forward pass (``act_all``, the actions ``act`` gives agent by agent), which
:func:`step_actions` uses.
"""

from __future__ import annotations

import os
import weakref
from collections.abc import Sequence
from typing import Any, Protocol

import numpy as np

from sb3_mavsn.envs.config import EnvConfig
from sb3_mavsn.envs.spaces import EXPLORED_CHANNEL, OCCUPIED_CHANNEL, TARGET_CHANNEL, action_space
from sb3_mavsn.processes import torch_threads


class Controller(Protocol):
    """Chooses an action per agent from its observation."""

    def reset(self, seed: int | None = None) -> None: ...

    def act(self, agent: int, observation: dict[str, np.ndarray]) -> int: ...


def step_actions(controller: Controller, names: Sequence[str], observations: dict[str, Any]) -> dict[str, int]:
    """Every agent's action for one decision of a ``MAVSNParallelEnv`` (agent ``a`` is ``names[a]``):
    the controller's ``act_all`` of all observations when it has one, else ``act`` agent by agent."""
    act_all = getattr(controller, "act_all", None)
    if act_all is None:
        return {name: controller.act(a, observations[name]) for a, name in enumerate(names)}
    return dict(zip(names, act_all([observations[name] for name in names]), strict=True))


class RandomController:
    """Uniformly random actions from the env's action space."""

    def __init__(self, config: EnvConfig) -> None:
        self.n = action_space(config.action_mode, config.grid).n
        self.rng = np.random.default_rng()

    def reset(self, seed: int | None = None) -> None:
        self.rng = np.random.default_rng(seed)

    def act(self, agent: int, observation: dict[str, np.ndarray]) -> int:
        return int(self.rng.integers(self.n))


class FrontierController:
    """Nearest-frontier exploration that turns to targets once they are on the map."""

    def __init__(self, config: EnvConfig) -> None:
        if config.observation != "map" or config.action_mode != "subgoal":
            raise ValueError(
                f"the frontier controller needs observation='map' and action_mode='subgoal', "
                f"got observation={config.observation!r}, action_mode={config.action_mode!r}"
            )
        self.subgoals = config.subgoals
        self.rng = np.random.default_rng()
        self._last: dict[int, tuple[int, tuple[int, int]]] = {}
        self._given_up: dict[int, set[int]] = {}

    def reset(self, seed: int | None = None) -> None:
        self.rng = np.random.default_rng(seed)
        self._last, self._given_up = {}, {}

    def act(self, agent: int, observation: dict[str, np.ndarray]) -> int:
        maps = observation["map"]
        here = self.subgoals.cell_of_pose(observation["pose"])
        given_up = self._given_up.setdefault(agent, set())
        if agent in self._last:
            goal, cell = self._last[agent]
            if cell == here:
                given_up.add(goal)
        explored = maps[EXPLORED_CHANNEL] > 0
        free = explored & (maps[OCCUPIED_CHANNEL] == 0)
        unexplored = np.pad(~explored, 1, constant_values=True)
        beside_unknown = unexplored[:-2, 1:-1] | unexplored[2:, 1:-1] | unexplored[1:-1, :-2] | unexplored[1:-1, 2:]
        for candidates in (maps[TARGET_CHANNEL] > 0, free & beside_unknown):
            goal = self._nearest(candidates, here, given_up)
            if goal is not None:
                break
        else:
            goal = int(self.rng.integers(self.subgoals.num_actions))
        self._last[agent] = (goal, here)
        return goal

    def _nearest(self, candidates: np.ndarray, here: tuple[int, int], given_up: set[int]) -> int | None:
        cells = np.argwhere(candidates)
        if not len(cells):
            return None
        flat = self.subgoals.action(cells[:, 0], cells[:, 1])
        keep = ~np.isin(flat, list(given_up))
        cells, flat = cells[keep], flat[keep]
        if not len(cells):
            return None
        d2 = (cells[:, 0] - here[0]) ** 2 + (cells[:, 1] - here[1]) ** 2
        return int(flat[np.lexsort((flat, d2))[0]])


class PolicyController:
    """A trained SB3 model as a controller: each agent's action drawn from the policy.

    Actions are sampled, from a generator seeded by :meth:`reset`, so an episode is the same
    for the same seed. Sampling is the default because the policy has no memory: its argmax
    sub-goal changes little between decisions, so deterministic agents keep walking to the
    same cell (the shipped policy: SR 80.0 / SPL 50.2 deterministic, 93.3 / 51.2 sampled, on 60
    known-object rooms test tasks with N = 3).

    :param model: the model, or what :func:`~sb3_mavsn.models.load_model` takes (a ``.pt`` or
        ``.zip`` path or ``"pretrained"``).
    :param deterministic: take the most probable action instead.
    :param env_id: with a ``.zip`` path: the id (and ``options``) whose spaces the file is read for.
    """

    def __init__(self, model: object, deterministic: bool = False, env_id: str = "MAVSN-v0", **options: object) -> None:
        if isinstance(model, str | os.PathLike):
            from sb3_mavsn.models import load_model

            model = load_model(model, False, env_id, **options)
        self.model = model
        self.deterministic = deterministic
        self._rng = np.random.default_rng()

    def reset(self, seed: int | None = None) -> None:
        """Seed the action sampling for the next episode."""
        self._rng = np.random.default_rng(seed)

    def act(self, agent: int, observation: dict[str, np.ndarray]) -> int:
        """The agent's action, from a forward pass on one torch thread (the same in every process)."""
        with torch_threads(1):
            if self.deterministic:
                action, _ = self.model.predict(observation, deterministic=True)  # type: ignore[attr-defined]
                return int(action)
            probs = action_probabilities(self.model.policy, observation)  # type: ignore[attr-defined]
        return self._draw(probs)

    def act_all(self, observations: Sequence[dict[str, np.ndarray]]) -> list[int]:
        """Every agent's action from one forward pass (:func:`batch_action_probabilities`): the
        actions of :meth:`act` called agent by agent, draws included."""
        policy = self.model.policy  # type: ignore[attr-defined]
        if len(observations) < 2 or not _fits_lean_forward(policy):
            return [self.act(a, observation) for a, observation in enumerate(observations)]
        with torch_threads(1):
            probs = batch_action_probabilities(policy, observations)
        if self.deterministic:  # what SB3's predict takes: the first most probable action
            return [int(np.argmax(p)) for p in probs]
        return [self._draw(p) for p in probs]

    def _draw(self, probs: np.ndarray) -> int:
        return int(self._rng.choice(len(probs), p=probs / probs.sum()))


def action_probabilities(policy: Any, observation: dict[str, np.ndarray]) -> np.ndarray:
    """A policy's action probabilities (float64) for one Dict observation: the values of
    ``policy.get_distribution(policy.obs_to_tensor(observation)[0]).distribution.probs[0]``.

    For an actor-critic policy with a categorical action distribution and no image sub-space
    (every shipped policy) the same operations run without SB3's per-call observation checks
    and distribution object, about a fifth of a batch-1 forward; any other policy takes SB3's path.
    """
    import torch

    spaces = getattr(policy.observation_space, "spaces", None)
    if not (_fits_lean_forward(policy) and set(observation) == set(spaces)):
        with torch.no_grad():
            tensor, _ = policy.obs_to_tensor(observation)
            return policy.get_distribution(tensor).distribution.probs[0].double().numpy()
    return _lean_probabilities(policy, [observation])[0]


def batch_action_probabilities(policy: Any, observations: Sequence[dict[str, np.ndarray]]) -> np.ndarray:
    """``(len(observations), actions)``: :func:`action_probabilities` of every observation, bit for
    bit, from one forward pass (:class:`~sb3_mavsn.policies.batched.SameAsBatchOne`), for a policy
    that fits the lean forward pass (every shipped one).

    :raises ValueError: for another policy, or an observation without the policy's keys.
    """
    from sb3_mavsn.policies.batched import SameAsBatchOne

    spaces = getattr(policy.observation_space, "spaces", None)
    if not _fits_lean_forward(policy):
        raise ValueError(f"{type(policy).__name__} does not fit the batched forward pass; use action_probabilities")
    for observation in observations:
        if set(observation) != set(spaces):
            raise ValueError(f"an observation has keys {sorted(observation)}; expected {sorted(spaces)}")
    with SameAsBatchOne():
        return _lean_probabilities(policy, observations)


def _lean_probabilities(policy: Any, observations: Sequence[dict[str, np.ndarray]]) -> np.ndarray:
    """The extractor, the actor head and the softmax torch's ``Categorical`` takes, on a batch."""
    import torch
    from stable_baselines3.common.preprocessing import preprocess_obs

    spaces = policy.observation_space.spaces
    with torch.no_grad():
        tensors = {
            key: torch.as_tensor(np.stack([np.asarray(o[key]) for o in observations])).reshape(-1, *space.shape)
            for key, space in spaces.items()
        }
        inputs = preprocess_obs(tensors, policy.observation_space, policy.normalize_images)
        features = policy.pi_features_extractor(inputs)
        logits = policy.action_net(policy.mlp_extractor.forward_actor(features))
        logits = logits - logits.logsumexp(dim=-1, keepdim=True)  # what torch's Categorical(logits=...) keeps
        return torch.softmax(logits, dim=-1).double().numpy()


_LEAN_FORWARD: weakref.WeakKeyDictionary[Any, bool] = weakref.WeakKeyDictionary()
"""Per policy, whether :func:`action_probabilities` may skip SB3's path (decided once, not per act)."""


def _fits_lean_forward(policy: Any) -> bool:
    """Whether ``policy`` is an actor-critic policy with a categorical distribution and a Dict
    observation space without image sub-spaces."""
    if policy not in _LEAN_FORWARD:
        from stable_baselines3.common.distributions import CategoricalDistribution
        from stable_baselines3.common.policies import ActorCriticPolicy
        from stable_baselines3.common.preprocessing import is_image_space

        spaces = getattr(policy.observation_space, "spaces", None)
        _LEAN_FORWARD[policy] = (
            isinstance(policy, ActorCriticPolicy)
            and isinstance(policy.action_dist, CategoricalDistribution)
            and spaces is not None
            and not any(is_image_space(space) for space in spaces.values())
        )
    return _LEAN_FORWARD[policy]


CONTROLLERS: dict[str, Any] = {"random": RandomController, "frontier": FrontierController}


def make_controller(name: str, config: EnvConfig) -> Controller:
    """A reference controller by name.

    :raises ValueError: for an unknown name, or a controller that does not fit the options.
    """
    if name not in CONTROLLERS:
        raise ValueError(f"unknown controller {name!r}; expected one of {sorted(CONTROLLERS)}")
    return CONTROLLERS[name](config)

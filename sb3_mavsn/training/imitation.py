"""Imitation of a privileged teacher: a warm start for PPO (``train --imitate-decisions``).

Why: from a uniform start, PPO with the paper's reward learned little in 260k decisions on
two CPU cores (the policy stayed near the random-sub-goal controller, see the README). The
env knows the real scene, so it can name, for every agent, the sub-goal that a perfectly
informed agent would take (:meth:`MAVSNParallelEnv.teacher_subgoal`: the map cell of the unfound
target instance it reaches first). The policy sees only its own observation, so cloning the
teacher teaches it to read the maps: head for a target on the semantic map, and
otherwise for where the prior and the explored area say targets are likely. With primitive
actions (the paper's "w/o HieDec." ablation) the label is the primitive action the low level
takes towards that sub-goal, Found and Done included (:meth:`MAVSNParallelEnv.teacher_action`),
so both decision structures imitate the same behaviour.

The data follow DAgger (Ross et al., 2011): the first round is played by the teacher with a
fraction ``noise`` of uniformly random actions (sub-goals; primitive actions other than Done,
which would end the agent's episode), so that recovering from off-path states is in the data;
later rounds are played by the policy itself (actions sampled), always labelled by the teacher.
The policy is fitted to that noisy teacher's action distribution (cross-entropy with label
smoothing ``noise``: the label with ``1 - noise``, the rest uniform over the actions the noise
draws from, so never on Done), not to the bare label.
Why the noise: a policy cloned on bare labels is nearly deterministic, and a memoryless
deterministic policy that guessed wrong keeps walking to the same cell (with the first,
near-point teacher: held-out SR 50 %). The noise costs the teacher itself little: on 60 rooms
test tasks (N = 3, known objects) it reaches SR 98.3 / SPL 70.4 noise-free, 98.3 / 65.3 with
10 % noise and 98.3 / 62.0 with 20 %.
:func:`collect_demonstrations` keeps, per agent decision, the observation, the teacher's
action and the discounted return of the paper's reward from there. Decisions whose action does
not matter are left out: with sub-goals those of agents that know every target is found (their
low level says Done by itself), with primitive actions those of agents that have said Done
(their teacher's Done, once every target is found, is kept: the policy must learn to say it). :func:`clone` fits
the policy's action log-likelihood to the labels and its value to the returns, so that PPO's
first advantages are not noise. DAgger's rounds append to one :class:`DemonstrationBuffer`, so the
data are held once (stacking each round and concatenating it to the earlier ones held about
two copies at the peak: 10.7 GB for 83k apartments decisions, 4.3 GB of data).
"""

from __future__ import annotations

import contextlib
import itertools
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import gymnasium
import numpy as np
import torch
from stable_baselines3.common.policies import ActorCriticPolicy
from torch.nn import functional

import sb3_mavsn
from sb3_mavsn.checks import is_int
from sb3_mavsn.controllers import PolicyController, step_actions
from sb3_mavsn.sim.simulator import Action


@dataclass(frozen=True)
class Demonstrations:
    """Stacked agent decisions: observations by key, the teacher's actions, discounted returns, and
    ``noisy``: the actions the teacher's random fraction draws from (``None``: all of them)."""

    observations: dict[str, np.ndarray]
    actions: np.ndarray
    returns: np.ndarray
    noisy: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.actions)


class DemonstrationBuffer:
    """Agent decisions written in place into arrays of a given capacity (grown by half when full).

    Rows are never copied after they are written, except by a growth; ``np.empty`` pages are
    committed only when written, so a generous capacity costs memory only as it fills.

    :param space: one agent's Dict observation space (the arrays' shapes and dtypes).
    :param capacity: rows to allocate.
    :param noisy: :attr:`Demonstrations.noisy`.
    :raises ValueError: for a capacity below 1.
    """

    def __init__(self, space: gymnasium.spaces.Dict, capacity: int, noisy: np.ndarray | None = None) -> None:
        if not is_int(capacity) or capacity < 1:
            raise ValueError(f"capacity is {capacity!r}; expected a positive integer")
        self.space = space
        self._observations = {k: np.empty((capacity, *v.shape), dtype=v.dtype) for k, v in space.spaces.items()}
        self._actions = np.empty(capacity, dtype=np.int64)
        self._returns = np.empty(capacity, dtype=np.float32)
        self.noisy = noisy
        self.size = 0

    @property
    def capacity(self) -> int:
        """Rows allocated."""
        return len(self._actions)

    def append(self, observation: dict[str, np.ndarray], action: int, value: float) -> None:
        """Write one decision.

        :raises ValueError: for an observation whose keys are not the space's.
        """
        if observation.keys() != self._observations.keys():
            raise ValueError(f"observation has keys {sorted(observation)}; expected {sorted(self._observations)}")
        if self.size == self.capacity:
            self._grow(self.capacity + self.capacity // 2 + 1)
        for key, array in observation.items():
            self._observations[key][self.size] = array
        self._actions[self.size] = action
        self._returns[self.size] = value
        self.size += 1

    def _grow(self, capacity: int) -> None:
        def grown(array: np.ndarray) -> np.ndarray:
            out = np.empty((capacity, *array.shape[1:]), dtype=array.dtype)
            out[: self.size] = array[: self.size]
            return out

        self._observations = {k: grown(v) for k, v in self._observations.items()}
        self._actions, self._returns = grown(self._actions), grown(self._returns)

    def demonstrations(self) -> Demonstrations:
        """The decisions written so far, as views (no copy) of the buffer's arrays."""
        n = self.size
        return Demonstrations(
            {k: v[:n] for k, v in self._observations.items()}, self._actions[:n], self._returns[:n], self.noisy
        )


def _discounted(rewards: list[float], gamma: float) -> list[float]:
    out, running = [], 0.0
    for reward in reversed(rewards):
        running = reward + gamma * running
        out.append(running)
    return out[::-1]


Trajectories = list[list[tuple[dict[str, np.ndarray], int, float]]]
"""Per agent, the ``(observation, teacher's action, reward)`` of each of its decisions that matter."""


def collect_demonstrations(
    env_id: str,
    num_agents: int,
    decisions: int,
    seed: int = 0,
    gamma: float = 0.99,
    student: Any = None,
    noise: float = 0.1,
    buffer: DemonstrationBuffer | None = None,
    workers: int = 1,
    **options: Any,
) -> Demonstrations:
    """At least ``decisions`` agent decisions on random tasks of the env's task set, labelled by the teacher.

    :param student: an SB3 model that acts (sampled actions); ``None``: the teacher acts.
    :param noise: with ``student=None``, the fraction of uniformly random actions (sub-goals, or
        primitive actions other than Done, which would end the agent's episode).
    :param buffer: where the decisions are appended (``None``: a new one); the result is every
        decision the buffer holds, these and those written before.
    :param workers: with a ``student``, processes that play its episodes
        (:func:`~sb3_mavsn.training.demonstration_workers.student_episodes`); the same decisions
        as one process. The teacher always plays in this process: its noise draws from the
        generator that also draws the tasks, so its episodes cannot be split.

    Task ``k`` of the run is drawn from a generator seeded with ``seed`` and played with seed
    ``seed + k``, so the same arguments give the same demonstrations.

    :raises ValueError: for an unknown env or option, ``decisions < 1``, a noise outside 0..1 or
        ``workers < 1``.
    """
    if not is_int(decisions) or decisions < 1:
        raise ValueError(f"decisions is {decisions!r}; expected a positive integer")
    if not 0.0 <= noise <= 1.0:
        raise ValueError(f"noise is {noise!r}; expected a fraction in 0..1")
    if not is_int(workers) or workers < 1:
        raise ValueError(f"workers is {workers!r}; expected a positive integer")
    env = sb3_mavsn.parallel_env(env_id, num_agents=num_agents, **options)
    if buffer is None:
        buffer = _empty_buffer(env, decisions)
    else:
        _check_buffer_fits(buffer, env, env_id)
    rng = np.random.default_rng(seed)
    if student is not None and workers > 1:
        from sb3_mavsn.training.demonstration_workers import student_episodes

        episodes = student_episodes(env_id, num_agents, options, student, seed, rng, env.num_tasks, workers)
    else:
        episodes = _episodes_here(env, student, seed, rng, noise)
    start = buffer.size
    with contextlib.closing(episodes):  # stops a worker pool as soon as enough decisions are in
        for trajectories in episodes:
            for steps in trajectories:
                values = _discounted([s[2] for s in steps], gamma)
                for (observation, label, _), value in zip(steps, values, strict=True):
                    buffer.append(observation, label, value)
            if buffer.size - start >= decisions:
                break
    env.close()
    return buffer.demonstrations()


def _episodes_here(env: Any, student: Any, seed: int, rng: np.random.Generator, noise: float) -> Iterator[Trajectories]:
    """Episode ``k`` on task ``rng``'s next draw with seed ``seed + k``, for ``k = 0, 1, ...``, played
    in this process by the student (sampling from a generator seeded ``seed + k``) or by the noisy teacher."""
    names, choices = list(env.possible_agents), _noise_choices(env)
    actor = PolicyController(student) if student is not None else None

    def teacher(observations: dict[str, dict[str, np.ndarray]], labels: dict[str, int]) -> dict[str, int]:
        return {name: _noisy_choice(rng, noise, choices, labels[name]) for name in names}

    def students(observations: dict[str, dict[str, np.ndarray]], labels: dict[str, int]) -> dict[str, int]:
        return step_actions(actor, names, observations)  # type: ignore[arg-type]

    for episode in itertools.count():
        if actor is not None:
            actor.reset(seed + episode)
        task_index = int(rng.integers(env.num_tasks))
        yield play_episode(env, seed + episode, task_index, teacher if actor is None else students)


def _noisy_choice(rng: np.random.Generator, noise: float, choices: np.ndarray, label: int) -> int:
    """The noisy teacher's action: with probability ``noise`` a uniform one of ``choices``, else ``label``."""
    return int(choices[rng.integers(len(choices))]) if rng.random() < noise else label


def play_episode(
    env: Any,
    seed: int,
    task_index: int,
    act: Callable[[dict[str, dict[str, np.ndarray]], dict[str, int]], dict[str, int]],
) -> Trajectories:
    """One episode of a ``MAVSNParallelEnv`` on ``task_index``: ``act(observations, teacher's actions)``
    chooses every agent's action. Decisions whose action does not matter are left out: with
    sub-goals those of an agent that knows every target is found (its low level says Done by
    itself); with primitive actions those after it said Done (its teacher's Done, once every
    target is found, is kept: the policy must learn to say it)."""
    primitive = env.config.action_mode == "primitive"
    names = list(env.possible_agents)
    observations, infos = env.reset(seed=seed, options={"task_index": task_index})
    trajectories: Trajectories = [[] for _ in names]
    while env.agents:
        labels = {name: env.teacher_action(name) for name in names}
        following, rewards, _, _, following_infos = env.step(act(observations, labels))
        for a, name in enumerate(names):
            matters = not infos[name]["done"] if primitive else bool(observations[name]["targets"].any())
            if matters:
                trajectories[a].append((observations[name], labels[name], rewards[name]))
        observations, infos = following, following_infos
    return trajectories


def _noise_choices(env: Any) -> np.ndarray:
    """The actions the teacher's noise draws from: all, or with primitive actions all but Done."""
    choices = np.arange(env.action_space(env.possible_agents[0]).n)
    return choices[choices != Action.DONE] if env.config.action_mode == "primitive" else choices


def _noisy(env: Any) -> np.ndarray | None:
    """:attr:`Demonstrations.noisy` of ``env``'s decisions: the noise's actions if primitive, else ``None``."""
    return _noise_choices(env) if env.config.action_mode == "primitive" else None


def _empty_buffer(env: Any, decisions: int, rounds: int = 1) -> DemonstrationBuffer:
    """A buffer for ``rounds`` collections of ``decisions`` decisions of ``env``: each may run one
    episode past ``decisions`` (up to ``num_agents x max_steps`` more), so the capacity allows that
    and the buffer does not grow (a growth copies the data)."""
    capacity = rounds * (decisions + env.config.num_agents * env.config.max_steps)
    return DemonstrationBuffer(env.observation_space(env.possible_agents[0]), capacity, _noisy(env))


def _check_buffer_fits(buffer: DemonstrationBuffer, env: Any, env_id: str) -> None:
    """Refuse a buffer of another observation space or action mode than ``env``'s."""
    space, noisy = env.observation_space(env.possible_agents[0]), _noisy(env)
    if buffer.space != space:
        raise ValueError(f"buffer holds observations of {buffer.space}; expected {space} for {env_id}")
    if (buffer.noisy is None) != (noisy is None) or (noisy is not None and not np.array_equal(buffer.noisy, noisy)):
        raise ValueError(
            f"buffer holds decisions whose noise draws from {buffer.noisy}; expected {noisy} for {env_id} "
            f"(action_mode={env.config.action_mode!r})"
        )


def demonstration_buffer(
    env_id: str, num_agents: int, decisions: int, rounds: int = 1, **options: Any
) -> DemonstrationBuffer:
    """An empty :class:`DemonstrationBuffer` for ``rounds`` collections of ``decisions`` decisions of
    ``env_id`` with these options (see :func:`_empty_buffer`)."""
    env = sb3_mavsn.parallel_env(env_id, num_agents=num_agents, **options)
    buffer = _empty_buffer(env, decisions, rounds)
    env.close()
    return buffer


def clone(
    policy: ActorCriticPolicy,
    demonstrations: Demonstrations,
    epochs: int = 4,
    batch_size: int = 256,
    learning_rate: float = 3e-3,
    value_weight: float = 0.5,
    seed: int = 0,
    noise: float = 0.1,
) -> dict[str, float]:
    """Fit ``policy`` to the demonstrations (cross-entropy on the labels smoothed by ``noise`` over
    the actions the teacher's noise draws from, i.e. the noisy teacher's distribution, plus
    ``value_weight`` x value MSE).

    Returns the last epoch's mean ``action_loss``, ``value_loss`` and the ``accuracy`` of the
    policy's most probable action on the demonstrations.

    :raises ValueError: for ``epochs`` or ``batch_size`` below 1 or empty demonstrations.
    """
    for name, value in (("epochs", epochs), ("batch_size", batch_size), ("demonstrations", len(demonstrations))):
        if value < 1:
            raise ValueError(f"{name} is {value!r}; expected at least 1")
    rng = np.random.default_rng(seed)
    smoothing = None  # the noisy teacher's distribution: label smoothing over the actions its noise draws from
    if demonstrations.noisy is not None:
        smoothing = torch.zeros(policy.action_space.n, device=policy.device)  # type: ignore[attr-defined]
        smoothing[torch.as_tensor(demonstrations.noisy)] = noise / len(demonstrations.noisy)
    optimizer = torch.optim.Adam(policy.parameters(), lr=learning_rate)
    policy.set_training_mode(True)
    stats: dict[str, float] = {}
    for _ in range(epochs):
        order = rng.permutation(len(demonstrations))
        totals = np.zeros(3)
        for start in range(0, len(order), batch_size):
            index = order[start : start + batch_size]
            batch = {k: torch.as_tensor(v[index], device=policy.device) for k, v in demonstrations.observations.items()}
            actions = torch.as_tensor(demonstrations.actions[index], device=policy.device)
            returns = torch.as_tensor(demonstrations.returns[index], device=policy.device)
            latent_pi, latent_vf = policy.mlp_extractor(policy.extract_features(batch))
            logits = policy.action_net(latent_pi)
            if smoothing is None:
                action_loss = functional.cross_entropy(logits, actions, label_smoothing=noise)
            else:
                targets = (1.0 - noise) * functional.one_hot(actions, logits.shape[1]).float() + smoothing
                action_loss = functional.cross_entropy(logits, targets)
            value_loss = functional.mse_loss(policy.value_net(latent_vf).flatten(), returns)
            optimizer.zero_grad()
            (action_loss + value_weight * value_loss).backward()
            optimizer.step()
            accuracy = (logits.argmax(dim=1) == actions).float().mean()
            totals += len(index) * np.array([action_loss.item(), value_loss.item(), accuracy.item()])
        stats = dict(zip(("action_loss", "value_loss", "accuracy"), (totals / len(order)).tolist(), strict=True))
    policy.set_training_mode(False)
    return stats


def imitate(
    model: Any,
    env_id: str,
    num_agents: int,
    decisions: int,
    rounds: int = 4,
    epochs: int = 4,
    seed: int = 0,
    log: Any = None,
    noise: float = 0.1,
    after_round: Callable[[list[dict[str, float]]], None] | None = None,
    workers: int = 1,
    **options: Any,
) -> list[dict[str, float]]:
    """DAgger: ``rounds`` rounds of ``decisions`` labelled decisions each (the teacher plays the first,
    ``model`` the others), the policy cloned on all data so far after each; returns each round's stats.
    ``noise`` is the teacher's random fraction and the cloning's label smoothing.

    :param log: ``print``-like callable for one line per round (``None``: silent).
    :param after_round: called with the stats of the rounds so far once a round's policy is fitted
        (``train`` saves the clone there as ``imitation.zip`` and writes ``run.json``, so that a run
        stopped midway keeps its finished rounds as a model that ``evaluate --model`` and
        ``shipping`` take; ``--resume`` does not continue imitation).
    :param workers: processes for the student's rounds (see :func:`collect_demonstrations`).
    :raises ValueError: for ``rounds`` or ``epochs`` below 1 and what :func:`collect_demonstrations` rejects.
    """
    if not is_int(rounds) or rounds < 1:
        raise ValueError(f"rounds is {rounds!r}; expected a positive integer")
    if epochs < 1:  # checked before the first round's collection, not after it (clone checks it too)
        raise ValueError(f"epochs is {epochs!r}; expected at least 1")
    buffer = demonstration_buffer(env_id, num_agents, decisions, rounds, **options)
    history = []
    for round_index in range(rounds):
        student = model if round_index else None
        data = collect_demonstrations(
            env_id, num_agents, decisions, seed + 1000 * round_index, model.gamma, student, noise, buffer, workers,
            **options,
        )  # fmt: skip
        fit = clone(model.policy, data, epochs, seed=seed, noise=noise)
        stats = {"round": round_index, "decisions": len(data), **fit}
        history.append(stats)
        if log is not None:
            log(f"imitation round {round_index}: " + ", ".join(f"{k} {v:.4g}" for k, v in stats.items()))
        if after_round is not None:
            after_round(list(history))
    return history

"""``python -m sb3_mavsn.train --method NAME``: one recipe for every learned method, the primitive
teacher of the "w/o HieDec." ablation, and one-line errors for what cannot be trained."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml
from stable_baselines3 import PPO

import sb3_mavsn
from sb3_mavsn.cli import run_cli
from sb3_mavsn.methods import METHODS, PAPER_SETTING, RECIPE_HYPERPARAMETERS, method
from sb3_mavsn.sim.simulator import NUM_ACTIONS, Action
from sb3_mavsn.training.imitation import collect_demonstrations
from sb3_mavsn.training.train import main

ROOT = Path(__file__).resolve().parents[1]
TINY = ["--n-envs", "1", "--workers", "0", "--eval-every", "0", "--imitate-decisions", "12", "--imitate-rounds", "1",
        "--imitate-epochs", "1", "--set", "max_steps=12"]  # fmt: skip
"""A recipe run cut to a few decisions: the user's flags after ``--method`` override the recipe's."""


def _weights(path: Path) -> dict[str, torch.Tensor]:
    return PPO.load(path, device="cpu").policy.state_dict()


def test_the_recipe_hyperparameters_are_those_of_the_spatial_zoo_config() -> None:
    entry = yaml.safe_load((ROOT / "zoo_configs" / "ppo_spatial.yml").read_text())["MAVSN-v0"]
    zoo = {k: v for k, v in entry.items() if k not in ("n_timesteps", "n_envs")}
    assert zoo == method("ours").hyperparameters()
    assert set(RECIPE_HYPERPARAMETERS) == set(zoo) - {"policy"}


@pytest.mark.parametrize("slug", [m.slug for m in METHODS.values() if m.trainable])
def test_every_trainable_method_trains_and_evaluates_through_the_command(slug: str, tmp_path: Path) -> None:
    entry = method(slug)
    out = tmp_path / slug
    assert run_cli(main, ["--method", slug, "--out", str(out), "--final-eval-episodes", "2", *TINY]) == 0
    record = json.loads((out / "run.json").read_text())
    assert record["method"] == slug and record["timesteps"] == 0 and len(record["imitation"]) == 1
    assert record["options"] == {**entry.options, "max_steps": 12}
    assert record["hyperparameters"]["policy"].endswith("." + entry.policy)
    model = PPO.load(out / "model.zip", device="cpu")
    assert type(model.policy).__name__ == entry.policy
    env = sb3_mavsn.parallel_env("MAVSN-v0", 1, **entry.options)
    assert model.action_space == env.action_space("agent_0")  # primitive methods: Discrete(7)
    results = json.loads((out / "results.json").read_text())
    assert sum(e["num_agents"] == 3 for e in results["episodes"]) == 2 and results["meta"]["method"] == slug


def test_method_ours_is_its_expanded_command(tmp_path: Path) -> None:
    """``--method ours`` trains the same weights as the flags, YAML and options it stands for."""
    by_method, by_hand = tmp_path / "method", tmp_path / "hand"
    assert run_cli(main, ["--method", "ours", "--out", str(by_method), "--final-eval-episodes", "0", *TINY]) == 0
    paper = [f"{key}={value}" for key, value in PAPER_SETTING.items()]
    argv = ["--agents", "3", "--n-envs", "1", "--workers", "0", "--timesteps", "0", "--config",
            str(ROOT / "zoo_configs" / "ppo_spatial.yml"), "--out", str(by_hand), "--final-eval-episodes", "0",
            "--eval-every", "0", "--imitate-decisions", "12", "--imitate-rounds", "1", "--imitate-epochs", "1",
            "--set", "max_steps=12", *paper]  # fmt: skip
    assert run_cli(main, argv) == 0
    first, second = _weights(by_method / "model.zip"), _weights(by_hand / "model.zip")
    assert all(torch.equal(first[k], second[k]) for k in first)


@pytest.mark.parametrize(
    ("argv", "named"),
    [
        (["--method", "oursx"], "unknown method 'oursx'; expected one of"),
        (["--method", "frontier"], "'frontier' controller and learns nothing"),
        (["--method", "rgb-rl"], "'rgb-rl' cannot be trained yet: no ResNet-18"),
        (["--method", "ours", "--env", "MAVSN-OneRoom-v0"], "expected one of ['MAVSN-Apartments-v0', 'MAVSN-v0']"),
        (["--method", "ours", "--config", "zoo_configs/ppo.yml"], "the hyperparameters are given already"),
    ],
)
def test_what_cannot_be_trained_is_one_line(
    argv: list[str], named: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert run_cli(main, [*argv, "--out", str(tmp_path / "run")]) == 2
    error = capsys.readouterr().err
    assert named in error and error.count("\n") == 1
    assert not (tmp_path / "run" / "model.zip").exists()


def test_the_primitive_teacher_plays_the_low_level_towards_the_teachers_subgoal() -> None:
    """Played step by step, the primitive teacher finds the targets (it is the hierarchical teacher)."""
    env = sb3_mavsn.parallel_env("MAVSN-v0", 1, action_mode="primitive", split="test", max_steps=200)
    successes = 0
    for task in range(6):
        env.reset(seed=task, options={"task_index": task})
        while env.agents:
            action = env.teacher_action("agent_0")
            assert 0 <= action < NUM_ACTIONS
            *_, infos = env.step({"agent_0": action})
        successes += infos["agent_0"]["success"]
    assert successes >= 5


def test_primitive_demonstrations_label_with_primitive_actions_and_noise_never_says_done(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    played: list[int] = []
    build = sb3_mavsn.parallel_env

    def recording_env(*args: object, **kwargs: object) -> object:
        env = build(*args, **kwargs)
        step = env.step
        env.step = lambda actions: (played.extend(actions.values()), step(actions))[1]  # type: ignore[method-assign]
        return env

    monkeypatch.setattr(sb3_mavsn, "parallel_env", recording_env)
    data = collect_demonstrations("MAVSN-v0", 2, 80, seed=2, noise=1.0, action_mode="primitive", max_steps=40)
    assert data.actions.min() >= 0 and data.actions.max() < NUM_ACTIONS
    assert set(played) == set(range(NUM_ACTIONS)) - {Action.DONE}  # a random Done would end the agent's episode
    env = build("MAVSN-v0", 2, action_mode="primitive", max_steps=40)
    env.reset(seed=2, options={"task_index": int(np.random.default_rng(2).integers(env.num_tasks))})
    assert data.actions[0] == env.teacher_action("agent_0")


def test_teacher_action_needs_a_reset_and_a_known_agent() -> None:
    env = sb3_mavsn.parallel_env("MAVSN-v0", 1, action_mode="primitive")
    with pytest.raises(ValueError, match=r"teacher_action\('agent_0'\): expected one of \['agent_0'\] after reset"):
        env.teacher_action("agent_0")


def test_primitive_demonstrations_keep_the_teachers_done_and_the_clone_never_learns_a_random_one() -> None:
    """Done ends the episode only when every agent says it: the primitive clone must learn it
    where the teacher says it (every target found), and nowhere else (the noise never draws it)."""
    from sb3_mavsn.policies import MAVSNPolicy
    from sb3_mavsn.training.imitation import clone

    options = {"action_mode": "primitive", "max_steps": 300}
    data = collect_demonstrations("MAVSN-v0", 1, 300, seed=4, noise=0.1, **options)
    done = data.actions == Action.DONE
    assert done.any() and Action.DONE not in data.noisy  # type: ignore[operator]
    assert (~data.observations["targets"].any(axis=1) == done).all()  # Done exactly when nothing is left
    vec = sb3_mavsn.make_vec_env("MAVSN-v0", num_agents=1, n_envs=1, seed=0, **options)
    policy = PPO(MAVSNPolicy, vec, n_steps=8, batch_size=8, seed=0).policy
    clone(policy, data, epochs=30, batch_size=64, noise=0.1)
    with torch.no_grad():
        batch = {k: torch.as_tensor(v) for k, v in data.observations.items()}
        p_done = policy.get_distribution(batch).distribution.probs[:, Action.DONE].numpy()
    # smoothing over every action would fit Done to 0.1 / 7 = 0.014 everywhere; over the noise's choices, to 0
    assert np.median(p_done[~done]) < 0.1 / NUM_ACTIONS / 3 and np.median(p_done[done]) > 0.5

"""Imitation of the privileged teacher: demonstrations, cloning, DAgger rounds, the train flag, bad input."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from stable_baselines3 import PPO

import sb3_mavsn
from sb3_mavsn.cli import run_cli
from sb3_mavsn.policies import SpatialMAVSNPolicy
from sb3_mavsn.training.imitation import (
    DemonstrationBuffer,
    _discounted,
    clone,
    collect_demonstrations,
    demonstration_buffer,
    imitate,
)
from sb3_mavsn.training.train import main

SHORT = {"max_steps": 30, "task_range": (0, 50)}


@pytest.fixture(scope="module")
def model() -> PPO:
    vec = sb3_mavsn.make_vec_env("MAVSN-v0", num_agents=2, n_envs=1, seed=0, **SHORT)
    return PPO(SpatialMAVSNPolicy, vec, n_steps=8, batch_size=8, n_epochs=1, seed=0)


def test_discounted_returns() -> None:
    assert _discounted([1.0, 1.0, 1.0], 0.5) == [1.75, 1.5, 1.0]


def test_demonstrations_are_reproducible_and_only_of_agents_with_targets_left() -> None:
    first = collect_demonstrations("MAVSN-v0", 2, 40, seed=3, **SHORT)
    second = collect_demonstrations("MAVSN-v0", 2, 40, seed=3, **SHORT)
    assert len(first) >= 40
    assert np.array_equal(first.actions, second.actions) and np.array_equal(first.returns, second.returns)
    assert all(np.array_equal(v, second.observations[k]) for k, v in first.observations.items())
    assert first.observations["targets"].any(axis=1).all()
    space = sb3_mavsn.parallel_env("MAVSN-v0").observation_space("agent_0")
    assert first.observations["map"].shape[1:] == space["map"].shape
    assert first.actions.min() >= 0 and first.actions.max() < 16 * 16


def test_rounds_appended_to_one_buffer_equal_separate_collections() -> None:
    """DAgger's rounds share a buffer (grown past its capacity here); its rows are each round's, in order."""
    buffer = DemonstrationBuffer(demonstration_buffer("MAVSN-v0", 2, 10, **SHORT).space, 10)
    rounds = [collect_demonstrations("MAVSN-v0", 2, 25, seed=seed, **SHORT) for seed in (3, 4)]
    for seed in (3, 4):
        shared = collect_demonstrations("MAVSN-v0", 2, 25, seed=seed, buffer=buffer, **SHORT)
    assert buffer.capacity > 10 and len(shared) == buffer.size == sum(len(r) for r in rounds)
    assert np.array_equal(shared.actions, np.concatenate([r.actions for r in rounds]))
    assert np.array_equal(shared.returns, np.concatenate([r.returns for r in rounds]))
    for key, array in shared.observations.items():
        assert array.dtype == rounds[0].observations[key].dtype
        assert np.array_equal(array, np.concatenate([r.observations[key] for r in rounds]))
    assert demonstration_buffer("MAVSN-v0", 2, 25, rounds=2, **SHORT).capacity == 2 * (25 + 2 * SHORT["max_steps"])
    assert demonstration_buffer("MAVSN-v0", 1, 5, action_mode="primitive", **SHORT).noisy is not None


def test_a_buffer_refuses_what_does_not_fit_it() -> None:
    rooms = demonstration_buffer("MAVSN-v0", 1, 5, **SHORT)
    with pytest.raises(ValueError, match=r"buffer holds observations of .* for MAVSN-Apartments-v0"):
        collect_demonstrations("MAVSN-Apartments-v0", 1, 5, buffer=rooms, max_steps=30)
    with pytest.raises(ValueError, match=r"noise draws from None; expected \[0 1 2 3 4 5\].*action_mode='primitive'"):
        collect_demonstrations("MAVSN-v0", 1, 5, buffer=rooms, action_mode="primitive", **SHORT)
    with pytest.raises(ValueError, match="capacity is 0"):
        DemonstrationBuffer(rooms.space, 0)
    with pytest.raises(ValueError, match=r"observation has keys \['map'\]"):
        rooms.append({"map": np.zeros(rooms.space["map"].shape, dtype=np.uint8)}, 0, 0.0)


def test_labels_are_the_teachers_whoever_acts(model: PPO) -> None:
    """The student plays differently from the noisy teacher, yet every label is a teacher sub-goal."""
    taught = collect_demonstrations("MAVSN-v0", 2, 30, seed=5, **SHORT)
    played = collect_demonstrations("MAVSN-v0", 2, 30, seed=5, student=model, **SHORT)
    assert len(played) >= 30
    assert not np.array_equal(taught.observations["pose"][:30], played.observations["pose"][:30])
    env = sb3_mavsn.parallel_env("MAVSN-v0", num_agents=2, **SHORT)
    env.reset(seed=5, options={"task_index": int(np.random.default_rng(5).integers(env.num_tasks))})
    assert played.actions[0] == env.teacher_subgoal("agent_0")


def test_student_rounds_on_workers_give_the_decisions_of_one_process(
    model: PPO, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Episodes played by two workers, one episode per job, come back in the one-process order."""
    from sb3_mavsn.training import demonstration_workers

    monkeypatch.setattr(demonstration_workers, "EPISODES_PER_JOB", 1)
    here = collect_demonstrations("MAVSN-v0", 2, 60, seed=3, student=model, **SHORT)
    spread = collect_demonstrations("MAVSN-v0", 2, 60, seed=3, student=model, workers=2, **SHORT)
    assert len(spread) == len(here) >= 60
    assert np.array_equal(spread.actions, here.actions) and np.array_equal(spread.returns, here.returns)
    assert all(np.array_equal(v, here.observations[k]) for k, v in spread.observations.items())
    with pytest.raises(ValueError, match="workers is 0; expected a positive integer"):
        collect_demonstrations("MAVSN-v0", 2, 5, student=model, workers=0, **SHORT)


def test_cloning_fits_the_labels() -> None:
    data = collect_demonstrations("MAVSN-v0", 1, 60, seed=1, **SHORT)
    vec = sb3_mavsn.make_vec_env("MAVSN-v0", num_agents=1, n_envs=1, seed=0, **SHORT)
    policy = PPO(SpatialMAVSNPolicy, vec, n_steps=8, batch_size=8, seed=0).policy
    before = clone(policy, data, epochs=1, batch_size=32, noise=0.2)
    after = clone(policy, data, epochs=40, batch_size=32, noise=0.2)
    assert after["action_loss"] < before["action_loss"] and after["value_loss"] < before["value_loss"]
    assert after["accuracy"] > 0.8
    with torch.no_grad():  # label smoothing 0.2: the noisy teacher's distribution, not a one-hot
        batch = {k: torch.as_tensor(v) for k, v in data.observations.items()}
        top = policy.get_distribution(batch).distribution.probs.max(dim=1).values
    assert 0.6 < float(top.mean()) < 0.9


def test_dagger_rounds_add_data_and_imitation_only_training_records_them(tmp_path: Path) -> None:
    vec = sb3_mavsn.make_vec_env("MAVSN-v0", num_agents=1, n_envs=1, seed=0, **SHORT)
    fresh = PPO(SpatialMAVSNPolicy, vec, n_steps=8, batch_size=8, seed=0)
    lines: list[str] = []
    finished: list[int] = []
    history = imitate(
        fresh,
        "MAVSN-v0",
        1,
        20,
        rounds=2,
        epochs=1,
        log=lines.append,
        after_round=lambda h: finished.append(len(h)),
        **SHORT,
    )
    assert [h["round"] for h in history] == [0, 1] and history[1]["decisions"] > history[0]["decisions"] >= 20
    assert len(lines) == 2 and lines[0].startswith("imitation round 0:") and finished == [1, 2]
    config = tmp_path / "spatial.yml"
    config.write_text("MAVSN-v0:\n  policy: sb3_mavsn.policies.SpatialMAVSNPolicy\n  n_steps: 8\n  batch_size: 8\n")
    out = tmp_path / "run"
    argv = ["--agents", "1", "--n-envs", "1", "--timesteps", "0", "--config", str(config), "--out", str(out),
            "--eval-every", "0", "--final-eval-episodes", "0", "--imitate-decisions", "16", "--imitate-rounds", "2",
            "--imitate-epochs", "1", "--set", "max_steps=20"]  # fmt: skip
    assert run_cli(main, argv) == 0
    record = json.loads((out / "run.json").read_text())
    assert [r["round"] for r in record["imitation"]] == [0, 1] and record["timesteps"] == 0
    assert (out / "imitation.zip").is_file() and PPO.load(out / "model.zip").num_timesteps == 0


@pytest.mark.parametrize(
    ("kwargs", "named"),
    [
        ({"decisions": 0}, "decisions is 0"),
        ({"decisions": 5, "noise": 1.5}, "noise is 1.5"),
    ],
)
def test_bad_input_names_the_value(kwargs: dict, named: str) -> None:
    with pytest.raises(ValueError, match=named):
        collect_demonstrations("MAVSN-v0", 1, **kwargs)


def test_imitate_rejects_zero_rounds(model: PPO) -> None:
    with pytest.raises(ValueError, match="rounds is 0"):
        imitate(model, "MAVSN-v0", 2, 5, rounds=0)


def test_imitate_rejects_zero_epochs_before_collecting(model: PPO, monkeypatch: pytest.MonkeyPatch) -> None:
    import sb3_mavsn.training.imitation as imitation

    monkeypatch.setattr(imitation, "collect_demonstrations", lambda *a, **k: pytest.fail("collected first"))
    with pytest.raises(ValueError, match="epochs is 0"):
        imitate(model, "MAVSN-v0", 2, 5, epochs=0)

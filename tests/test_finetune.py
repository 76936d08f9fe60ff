"""``train --finetune-from``: PPO from a shipped policy's weights, and each remedy doing what it says."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch
from stable_baselines3 import PPO

import sb3_mavsn
from sb3_mavsn.cli import run_cli
from sb3_mavsn.methods import shipped_weights
from sb3_mavsn.training.finetune import critic_only_parameters
from sb3_mavsn.training.shipping import ship
from sb3_mavsn.training.train import main

PACKAGE = Path(sb3_mavsn.__file__).parent
START = PACKAGE / shipped_weights("ours", "rooms")
TINY = ["--n-envs", "1", "--workers", "0", "--timesteps", "48", "--checkpoint-every", "1000", "--eval-every", "0",
        "--final-eval-episodes", "0", "--hyper", "n_steps=8", "batch_size=24", "n_epochs=1",
        "--set", "max_steps=12"]  # fmt: skip
"""A fine-tuning run of two PPO updates of 8 steps x 3 agents."""


def _finetune(out: Path, *extra: str) -> dict[str, torch.Tensor]:
    argv = ["--method", "ours", "--out", str(out), "--finetune-from", str(START), *TINY, *extra]
    assert run_cli(main, argv) == 0
    return PPO.load(out / "model.zip", device="cpu").policy.state_dict()


def _start() -> dict[str, torch.Tensor]:
    from sb3_mavsn.safe_load import load_policy_file

    return load_policy_file(START).policy.state_dict()


def _changed(a: dict[str, torch.Tensor], b: dict[str, torch.Tensor]) -> set[str]:
    return {name for name in a if not torch.equal(a[name], b[name])}


def test_finetuning_starts_from_the_file_records_it_and_is_reproducible(tmp_path: Path) -> None:
    remedies = ("--kl-to-start", "0.5", "--entropy-floor", "2", "--hyper", "learning_rate=1e-5")
    weights = _finetune(tmp_path / "run", *remedies)
    assert not _changed(weights, _finetune(tmp_path / "again", *remedies))
    record = json.loads((tmp_path / "run" / "run.json").read_text())
    assert record["finetune"]["start"] == str(START) and len(record["finetune"]["start_sha256"]) == 64
    assert record["finetune"]["kl_to_start"] == 0.5 and record["hyperparameters"]["learning_rate"] == 1e-5
    assert record["imitation"] == [] and record["timesteps"] == 48
    start = _start()
    changed = _changed(start, weights)
    assert changed and changed != set(start)  # a small step from the start, not a new model
    assert max((weights[n] - start[n]).abs().max().item() for n in changed) < 0.05
    card = Path(ship(str(tmp_path / "run" / "model.zip"), str(tmp_path / "shipped"))["card"]).read_text()
    assert "## Fine-tuning" in card and record["finetune"]["start_sha256"][:16] in card


def test_value_warmup_moves_only_the_critic_and_a_resumed_run_keeps_it(tmp_path: Path) -> None:
    out = tmp_path / "run"
    _finetune(out, "--value-warmup", "1000", "--checkpoint-every", "24")
    resumed = ["--method", "ours", "--out", str(out), "--resume", *TINY]
    assert run_cli(main, resumed) == 0
    record = json.loads((out / "run.json").read_text())
    assert record["timesteps"] == 96 and record["finetune"]["value_warmup"] == 1000
    changed = _changed(_start(), PPO.load(out / "model.zip", device="cpu").policy.state_dict())
    assert changed and all(name.startswith(("mlp_extractor.critic", "value_net")) for name in changed), changed


def test_critic_only_parameters_are_the_critic_head() -> None:
    from sb3_mavsn.safe_load import load_policy_file

    policy = load_policy_file(START).policy
    observation = {k: torch.as_tensor(v[None]) for k, v in policy.observation_space.sample().items()}
    names = {id(p): n for n, p in policy.named_parameters()}
    found = {names[id(p)] for p in critic_only_parameters(policy, observation)}
    assert found == {n for n in names.values() if n.startswith(("mlp_extractor.critic", "value_net"))}


@pytest.mark.parametrize(
    ("extra", "named"),
    [
        (["--kl-to-start", "0.5"], "--kl-to-start"),
        (["--finetune-from", "nowhere.pt"], "nowhere.pt"),
        (["--finetune-from", str(START), "--kl-to-start", "-1"], "--kl-to-start"),
        (["--finetune-from", str(START), "--hyper", "learning_rat=1e-5"], "learning_rat"),
        (["--finetune-from", str(START), "--hyper", "learning_rate=abc"], "abc"),
        (["--finetune-from", str(PACKAGE / shipped_weights("ours", "apartments"))], "observation space"),
    ],
)
def test_bad_finetuning_is_a_one_line_error(
    extra: list[str], named: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["--method", "ours", "--out", str(tmp_path / "run"), "--timesteps", "16", "--final-eval-episodes", "0"]
    assert run_cli(main, [*argv, *extra]) != 0
    error = capsys.readouterr().err.strip()
    assert named in error and len(error.splitlines()) == 1, error

"""Shipping a trained policy: a smaller pickle-free file that acts the same, its model card, bad input."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
import torch
from stable_baselines3 import PPO

from sb3_mavsn.cli import run_cli
from sb3_mavsn.models import PRETRAINED_MODEL, load_model
from sb3_mavsn.testing import sample_observations
from sb3_mavsn.training.config import TrainConfig
from sb3_mavsn.training.shipping import CARD, main, model_card, ship
from sb3_mavsn.training.train import train

OPTIONS = {"codec": "raw", "max_steps": 12}
COMMAND = "OMP_NUM_THREADS=1 python -m sb3_mavsn.train --agents 1 --timesteps 128 --seed 3"


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A run folder of a tiny PPO trained by ``sb3_mavsn.train.train`` (model.zip and run.json)."""
    folder = tmp_path_factory.mktemp("run")
    config = folder / "tiny.yml"
    config.write_text("MAVSN-v0:\n  n_steps: 32\n  batch_size: 32\n  n_epochs: 1\n  learning_rate: 0.0001\n")
    train(
        TrainConfig(
            algo="ppo", env_id="MAVSN-v0", num_agents=1, timesteps=128, seed=3, n_envs=1, config=str(config),
            out=str(folder), checkpoint_every=10**6, eval_every=0, progress=False, options=OPTIONS, command=COMMAND,
        )
    )  # fmt: skip
    return folder


def test_shipped_model_is_smaller_loads_without_pickle_and_acts_the_same(run: Path, tmp_path: Path) -> None:
    shipped = ship(str(run / "model.zip"), str(tmp_path))
    assert shipped["model"].endswith(".pt") and shipped["size_after"] < shipped["size_before"] / 2
    assert Path(shipped["model"]).stat().st_size == shipped["size_after"]
    payload = torch.load(shipped["model"], weights_only=True)  # plain tensors and text: nothing to unpickle
    assert json.loads(payload["metadata"])["policy_class"] == "sb3_mavsn.policies.policy.MAVSNPolicy"
    original, policy = PPO.load(run / "model.zip", device="cpu"), load_model(shipped["model"])
    assert json.loads(payload["metadata"])["num_timesteps"] == original.num_timesteps
    for observation in sample_observations(12, **OPTIONS):
        expected, _ = original.predict(observation, deterministic=True)
        assert policy.predict(observation, deterministic=True)[0] == expected


def test_model_card_lists_command_budget_seed_and_wall_time(run: Path, tmp_path: Path) -> None:
    notes = tmp_path / "notes.md"
    notes.write_text("SR 12.34 on 20 test tasks.\n")
    assert run_cli(main, ["--model", str(run / "model.zip"), "--out", str(tmp_path), "--notes", str(notes)]) == 0
    card = (tmp_path / CARD).read_text()
    record = json.loads((run / "run.json").read_text())
    assert COMMAND in card and "| seed | 3 |" in card and "`MAVSN-v0`" in card and '`codec="raw"`' in card
    assert f"| timesteps | {record['timesteps']:,} agent decisions |" in card and "| `n_steps` | `32` |" in card
    assert f"| wall time | {record['wall_time_s']:,.0f} s" in card and "## Results\n\nSR 12.34" in card
    override = "python -m sb3_mavsn.train --agents 2 --n-envs 4 --seed 7"
    argv = ["--model", str(run / "model.zip"), "--out", str(tmp_path), "--command", override, "--wall-time", "4321"]
    assert run_cli(main, argv) == 0
    card = (tmp_path / CARD).read_text()
    assert override in card and "| seed | 7 |" in card and "| wall time | 4,321 s" in card and "Results" not in card


@pytest.mark.parametrize(
    ("extra", "named"),
    [
        ([], "run.json"),
        (["--command", "python -m sb3_mavsn.evaluate --model x"], "sb3_mavsn.train"),
        (["--command", "python -m sb3_mavsn.train --agents three", "--wall-time", "1"], "'three'"),
        (["--command", "python -m sb3_mavsn.train"], "--wall-time"),
        (["--command", "python -m sb3_mavsn.train", "--wall-time", "-5"], "-5"),
        (["--notes", "/no/such/notes.md"], "/no/such/notes.md"),
    ],
)
def test_bad_input_is_a_one_line_error(
    run: Path, tmp_path: Path, extra: list[str], named: str, capsys: pytest.CaptureFixture[str]
) -> None:
    lone = tmp_path / "model_000000128.zip"  # a checkpoint: no run.json beside it
    shutil.copy(run / "model.zip", lone)
    assert run_cli(main, ["--model", str(lone), "--out", str(tmp_path / "out"), *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert named in err and "\n" not in err
    assert not (tmp_path / "out").exists()


def test_model_card_names_the_policy_class_and_lists_imitation_rounds(run: Path) -> None:
    model = PPO.load(run / "model.zip", device="cpu")
    record = json.loads((run / "run.json").read_text())
    assert "Imitation" not in model_card(model, record, "x.zip", 2, 1, None)
    record["imitation"] = [
        {"round": 0, "decisions": 24180, "action_loss": 0.117, "value_loss": 1.2, "accuracy": 0.9635},
        {"round": 1, "decisions": 48300, "action_loss": 0.5, "value_loss": 1.1, "accuracy": 0.8},
    ]
    card = model_card(model, record, "x.zip", 2, 1, None)
    assert "one `MAVSNPolicy` shared\nby every agent" in card
    assert "| 0 | 24,180 | 0.117 | 1.200 | 0.964 |" in card and "| 1 | 48,300 | 0.500 | 1.100 | 0.800 |" in card


def test_a_card_beside_other_weights_loads_them_by_path_and_names_the_method(run: Path) -> None:
    model = PPO.load(run / "model.zip", device="cpu")
    record = {**json.loads((run / "run.json").read_text()), "method": "central"}
    inside = PRETRAINED_MODEL.parent / "central-rooms" / PRETRAINED_MODEL.name
    card = model_card(model, record, "x.zip", 2, 1, None, str(inside))
    assert "--model sb3_mavsn/policies/weights/central-rooms/pretrained_ppo.pt" in card
    assert "--model pretrained" not in card and "| method | `central` (`sb3_mavsn.methods`) |" in card
    assert "--model pretrained" in model_card(model, record, "x.zip", 2, 1, None)

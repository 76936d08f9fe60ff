"""The train command: model, checkpoints, TensorBoard files, run record and final table; resume; bad input."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.policies import ActorCriticPolicy

from sb3_mavsn.cli import run_cli
from sb3_mavsn.policies import MAVSNPolicy, SpatialMAVSNPolicy
from sb3_mavsn.training.checkpoints import latest_good
from sb3_mavsn.training.config import TrainConfig
from sb3_mavsn.training.train import load_hyperparameters, main, resolve_policy

TINY = ["--agents", "2", "--n-envs", "1", "--set", "codec=raw", "max_steps=12", "--config", "{config}"]


@pytest.fixture()
def tiny_config(tmp_path: Path) -> str:
    path = tmp_path / "tiny.yml"
    path.write_text("MAVSN-v0:\n  n_steps: 8\n  batch_size: 8\n  n_epochs: 1\n  learning_rate: 0.0001\n")
    return str(path)


def _argv(out: Path, config: str, *extra: str) -> list[str]:
    tiny = [a.replace("{config}", config) for a in TINY]
    return ["--timesteps", "16", "--out", str(out), "--checkpoint-every", "16", "--eval-every", "16",
            "--eval-episodes", "1", "--final-eval-episodes", "0", *tiny, *extra]  # fmt: skip


def test_train_writes_model_checkpoint_tensorboard_and_evaluation(tmp_path: Path, tiny_config: str) -> None:
    out = tmp_path / "run"
    assert run_cli(main, _argv(out, tiny_config)) == 0
    assert (out / "model.zip").is_file()
    assert latest_good(str(out), print) is not None
    assert any(p.name.startswith("events.out.tfevents") for p in (out / "tb").rglob("*"))
    history = json.loads((out / "evaluations.json").read_text())
    assert history and {"SR", "SPL", "timesteps"} <= set(history[0])
    first = PPO.load(out / "model.zip").num_timesteps
    record = json.loads((out / "run.json").read_text())
    assert run_cli(main, [*_argv(out, tiny_config), "--resume"]) == 0
    assert PPO.load(out / "model.zip").num_timesteps > first
    resumed = json.loads((out / "run.json").read_text())
    assert resumed["timesteps"] == PPO.load(out / "model.zip").num_timesteps
    assert len(resumed["commands"]) == 2 and resumed["commands"][1].endswith("--resume")
    assert resumed["wall_time_s"] > record["wall_time_s"] > 0


def test_final_table_on_test_tasks_and_run_record(
    tmp_path: Path, tiny_config: str, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    assert run_cli(main, _argv(out, tiny_config, "--eval-every", "0", "--final-eval-episodes", "1")) == 0
    printed = capsys.readouterr().out
    assert "| Testing setting | Method | N=2 SR | N=2 SPL | N=2 EI |" in printed
    assert "| Known objects | ppo |" in printed
    results = json.loads((out / "results.json").read_text())
    assert {r["num_agents"] for r in results["episodes"]} == {1, 2} and (out / "results.csv").is_file()
    record = json.loads((out / "run.json").read_text())
    assert record["commands"][0].startswith("python -m sb3_mavsn.train --timesteps 16 --out ")
    assert record["timesteps"] == PPO.load(out / "model.zip").num_timesteps
    assert (record["algo"], record["env"], record["agents"], record["seed"], record["n_envs"]) == (
        "ppo", "MAVSN-v0", 2, 0, 1
    )  # fmt: skip
    assert record["options"] == {"codec": "raw", "max_steps": 12} and record["hyperparameters"]["n_steps"] == 8


@pytest.mark.parametrize(
    ("argv", "named"),
    [
        (["--algo", "dqn"], "'dqn'"),
        (["--env", "CartPole-v1"], "'CartPole-v1'"),
        (["--set", "sharing=telepathy"], "'telepathy'"),
        (["--config", "/no/such.yml"], "/no/such.yml"),
        (["--resume", "--out", "/tmp/sb3-mavsn-no-run-here"], "no checkpoint"),
        (["--final-eval-episodes", "-1"], "-1"),
        (["--timesteps", "0"], "timesteps is 0"),
        (["--imitate-decisions", "-8"], "--imitate-decisions is -8"),
        (["--imitate-decisions", "8", "--imitate-rounds", "0"], "--imitate-rounds is 0"),
        (["--imitate-decisions", "8", "--imitate-epochs", "0"], "--imitate-epochs is 0"),
        (["--imitate-decisions", "8", "--imitate-noise", "1.5"], "--imitate-noise is 1.5"),
        (["--imitate-decisions", "8", "--resume"], "new model"),
    ],
)
def test_bad_input_is_a_one_line_error(argv: list[str], named: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert run_cli(main, ["--timesteps", "8", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert named in err and "\n" not in err


def test_zoo_configs_load_for_every_id() -> None:
    for algo, name in (("ppo", "ppo"), ("a2c", "a2c"), ("ppo", "ppo_spatial")):
        for env_id in ("MAVSN-v0", "MAVSN-Apartments-v0"):
            hyper = load_hyperparameters(f"zoo_configs/{name}.yml", algo, env_id)
            assert hyper["gamma"] == 0.99 and issubclass(resolve_policy(hyper["policy"]), ActorCriticPolicy)


def test_config_policy_by_dotted_path(tmp_path: Path) -> None:
    config = tmp_path / "spatial.yml"
    config.write_text("MAVSN-v0:\n  policy: sb3_mavsn.policies.SpatialMAVSNPolicy\n  n_steps: 8\n  batch_size: 8\n")
    out = tmp_path / "run"
    argv = _argv(out, str(config), "--eval-every", "0")
    assert run_cli(main, argv) == 0
    model = PPO.load(out / "model.zip")
    assert isinstance(model.policy, SpatialMAVSNPolicy)
    assert json.loads((out / "run.json").read_text())["hyperparameters"]["policy"].endswith("SpatialMAVSNPolicy")
    assert resolve_policy(None) is MAVSNPolicy


@pytest.mark.parametrize("name", ["sb3_mavsn.policies.NoSuchPolicy", "json.dumps", "nodots"])
def test_bad_policy_name_is_a_one_line_error(name: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    config = tmp_path / "bad.yml"
    config.write_text(f"MAVSN-v0:\n  policy: {name}\n")
    assert run_cli(main, ["--timesteps", "8", "--config", str(config), "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err.strip()
    assert repr(name) in err and "\n" not in err


def _weights(folder: Path) -> dict:
    return PPO.load(folder / "model.zip", device="cpu").policy.state_dict()


def test_training_in_worker_processes_is_reproducible_and_equals_one_process(tmp_path: Path, tiny_config: str) -> None:
    runs = {}
    for name, workers in (("a", "2"), ("b", "2"), ("local", "0")):
        argv = _argv(tmp_path / name, tiny_config, "--workers", workers, "--eval-every", "0")
        argv[argv.index("--n-envs") + 1] = "2"
        assert run_cli(main, argv) == 0
        runs[name] = _weights(tmp_path / name)
        assert json.loads((tmp_path / name / "run.json").read_text())["workers"] == int(workers)
    for other in ("b", "local"):
        assert all(torch.equal(runs["a"][k], runs[other][k]) for k in runs["a"]), other


def test_train_config_is_built_by_keyword_and_names_bad_flags() -> None:
    with pytest.raises(TypeError):
        TrainConfig("ppo")  # type: ignore[misc]
    with pytest.raises(ValueError, match="--workers is 3"):
        TrainConfig(n_envs=2, workers=3)
    assert TrainConfig(n_envs=4, workers=None).worker_processes(2) == 2
    assert TrainConfig(n_envs=1, workers=None).worker_processes(2) == 0
    assert TrainConfig(n_envs=4).worker_processes(2) == 0
    assert TrainConfig(n_envs=3, workers=0).worker_processes(2) == 0

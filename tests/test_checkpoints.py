"""Crash-safe training: checksummed checkpoints, the fallback past damaged ones, and real SIGKILLs of `train`."""

from __future__ import annotations

import json
import os
import random
import re
import signal
import subprocess
import sys
import time
import zipfile
from collections.abc import Callable
from pathlib import Path

import gymnasium
import pytest
import torch
from stable_baselines3 import PPO

from sb3_mavsn.cli import run_cli
from sb3_mavsn.policies import MAVSNPolicy
from sb3_mavsn.training.checkpoints import FOLDER, MANIFEST, latest_good, read_manifest, restore, save_checkpoint
from sb3_mavsn.training.train import main

OPTIONS = {"codec": "raw", "max_steps": 12}
CONFIG = "MAVSN-v0:\n  n_steps: 8\n  batch_size: 8\n  n_epochs: 1\n  learning_rate: 0.0001\n"
_RESUMED = re.compile(r"resuming from (\S+) \((\d+) decisions\)")


def _model(**kwargs: object) -> PPO:
    return PPO(MAVSNPolicy, gymnasium.make("MAVSN-v0", **OPTIONS), n_steps=8, batch_size=8, seed=0, **kwargs)


def _train_argv(out: Path, timesteps: int, *extra: str) -> list[str]:
    config = out.parent / "tiny.yml"
    config.write_text(CONFIG)
    return ["--timesteps", str(timesteps), "--out", str(out), "--agents", "1", "--n-envs", "1",
            "--checkpoint-every", "8", "--eval-every", "0", "--final-eval-episodes", "0", "--config", str(config),
            "--set", "codec=raw", "max_steps=12", *extra]  # fmt: skip


def _start(out: Path, *extra: str) -> tuple[subprocess.Popen[bytes], Path]:
    """``python -m sb3_mavsn.train`` (long) in a subprocess; its stderr goes to the returned file."""
    err = out.parent / f"stderr-{time.monotonic_ns()}.txt"
    with err.open("wb") as sink:
        process = subprocess.Popen(
            [sys.executable, "-m", "sb3_mavsn.train", *_train_argv(out, 10**6, *extra)],
            stdout=subprocess.DEVNULL, stderr=sink, env={**os.environ, "OMP_NUM_THREADS": "1"},
        )  # fmt: skip
    return process, err


def _wait_for(condition: Callable[[], object], process: subprocess.Popen[bytes], timeout: float = 120.0) -> object:
    deadline = time.monotonic() + timeout
    while not (found := condition()):
        assert process.poll() is None, f"train exited with {process.returncode}"
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.05)
    return found


def _resumed(err: str) -> tuple[str, int] | None:
    """The checkpoint and timesteps that train's stderr says it resumed from."""
    match = _RESUMED.search(err)
    return (match.group(1), int(match.group(2))) if match else None


def _kill(process: subprocess.Popen[bytes]) -> None:
    process.send_signal(signal.SIGKILL)
    process.wait()


def _newest_on_disk(out: Path) -> int:
    """The timesteps of the newest checkpoint file in the folder, checking that every one there is complete."""
    names = list((out / FOLDER).glob("model_*.zip"))
    for path in names:
        with zipfile.ZipFile(path) as archive:
            assert archive.testzip() is None and "data" in archive.namelist(), f"{path} is torn"
    json.loads((out / FOLDER / MANIFEST).read_text())
    if (out / "run.json").exists():
        json.loads((out / "run.json").read_text())
    return max(int(p.name[6:15]) for p in names)


def test_checkpoints_verify_and_resume_falls_back_past_damaged_ones(tmp_path: Path) -> None:
    model = _model()
    for timesteps in (8, 16, 24, 32):
        model.num_timesteps = timesteps
        save_checkpoint(model, str(tmp_path))
    assert [entry.timesteps for entry in read_manifest(str(tmp_path))] == [8, 16, 24, 32]
    folder = tmp_path / FOLDER
    data = bytearray((folder / "model_000000032.zip").read_bytes())
    data[len(data) // 2] ^= 0xFF
    (folder / "model_000000032.zip").write_bytes(bytes(data))
    (folder / "model_000000024.zip").write_bytes((folder / "model_000000024.zip").read_bytes()[:-100])
    (folder / "model_000000016.zip").unlink()
    lines: list[str] = []
    path, entry = latest_good(str(tmp_path), lines.append) or ("", None)
    assert path.endswith("model_000000008.zip") and entry is not None and entry.timesteps == 8
    assert [line.split("model_")[1][:9] for line in lines] == ["000000032", "000000024", "000000016"]
    assert "is corrupted" in lines[0] and "falling back to model_000000024.zip" in lines[0]
    assert "is truncated or damaged" in lines[1] and "is missing" in lines[2]
    (folder / "model_000000008.zip").unlink()
    assert latest_good(str(tmp_path), lines.append) is None and lines[-1].endswith("no earlier checkpoint")
    (folder / MANIFEST).write_text('{"format": "sb3_mavsn.checkpoints/1", "checkpoints": [{"file": "../x"}]}')
    with pytest.raises(ValueError, match="malformed"):
        latest_good(str(tmp_path), lines.append)


def test_a_run_from_before_manifests_resumes_from_its_newest_intact_zip(tmp_path: Path) -> None:
    model = _model()
    for timesteps in (8, 16):
        model.num_timesteps = timesteps
        save_checkpoint(model, str(tmp_path))
    folder = tmp_path / FOLDER
    (folder / MANIFEST).unlink()
    (folder / "model_000000016.zip").write_bytes((folder / "model_000000016.zip").read_bytes()[:-100])
    lines: list[str] = []
    path, entry = latest_good(str(tmp_path), lines.append) or ("", None)
    assert path.endswith("model_000000008.zip") and entry is not None and entry.timesteps == 8
    assert "000000016.zip' is truncated or corrupted" in lines[0] and "checked by its zip CRCs only" in lines[1]


def test_restore_gives_the_saved_weights_optimizer_state_and_counters(tmp_path: Path) -> None:
    trained = _model(n_epochs=1)
    trained.learn(16)
    path = save_checkpoint(trained, str(tmp_path))
    fresh = _model(n_epochs=1)
    restore(fresh, path)
    assert (fresh.num_timesteps, fresh._n_updates) == (trained.num_timesteps, trained._n_updates) == (16, 2)
    ours, theirs = fresh.policy.state_dict(), trained.policy.state_dict()
    assert all(torch.equal(ours[key], theirs[key]) for key in theirs)
    moments = [m.policy.optimizer.state_dict()["state"][0]["exp_avg"] for m in (fresh, trained)]
    assert torch.equal(*moments) and moments[0].abs().sum() > 0
    with pytest.raises(ValueError, match="this run builds MultiInputActorCriticPolicy"):
        restore(PPO("MultiInputPolicy", gymnasium.make("MAVSN-v0", **OPTIONS), n_steps=8, batch_size=8), path)


def test_a_train_process_killed_with_sigkill_resumes_from_its_last_checkpoint(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    process, _ = _start(out)
    _wait_for(lambda: len(list((out / FOLDER).glob("model_*.zip"))) >= 3, process)
    time.sleep(random.Random(0).uniform(0.0, 0.5))
    _kill(process)
    newest = _newest_on_disk(out)
    assert run_cli(main, [*_train_argv(out, 8), "--resume"]) == 0
    path, timesteps = _resumed(capsys.readouterr().err) or ("", -1)
    assert timesteps == newest and path.endswith(f"model_{newest:09d}.zip")
    record = json.loads((out / "run.json").read_text())
    assert record["timesteps"] == newest + 8 and len(record["commands"]) == 2  # the killed session is recorded
    assert run_cli(main, [*_train_argv(out, 8), "--resume", "--algo", "a2c"]) == 2
    assert "the run in" in capsys.readouterr().err  # resumed with another algorithm: refused before loading
    entries = read_manifest(str(out))
    damaged = out / FOLDER / entries[-1].file
    damaged.write_bytes(damaged.read_bytes()[:-1] + b"!")
    assert run_cli(main, [*_train_argv(out, 8), "--resume"]) == 0
    err = capsys.readouterr().err
    skipped = [line for line in err.splitlines() if "is corrupted" in line]
    assert len(skipped) == 1 and f"falling back to {entries[-2].file}" in skipped[0]
    assert _resumed(err) == (str(out / FOLDER / entries[-2].file), entries[-2].timesteps)


@pytest.mark.expensive
def test_twenty_random_sigkills_lose_no_step_before_the_last_checkpoint(tmp_path: Path) -> None:
    """The issue's figure: each resumed process is the next one killed, at a random moment within 3 s of resuming."""
    rng, out = random.Random(16), tmp_path / "run"
    lost, trained, skipped = [], [], 0
    process, err = _start(out)
    _wait_for(lambda: list((out / FOLDER).glob("model_*.zip")), process)
    start = 0
    for _ in range(20):
        time.sleep(rng.uniform(0.0, 3.0))
        _kill(process)
        newest = _newest_on_disk(out)
        process, err = _start(out, "--resume")
        _, timesteps = _wait_for(lambda err=err: _resumed(err.read_text()), process)  # type: ignore[misc]
        skipped += "falling back" in err.read_text()
        lost.append(newest - timesteps)
        trained.append(newest - start)
        start = timesteps
    _kill(process)
    print(
        f"\n{len(lost)} SIGKILLs; decisions checkpointed between kills: {trained}; resumes that skipped a listed "
        f"checkpoint a kill left unwritten: {skipped}; decisions lost before the last checkpoint: {lost}; "
        f"kills losing any: {sum(n > 0 for n in lost)}"
    )
    assert lost == [0] * 20

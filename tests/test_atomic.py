"""Atomic writes: a failed write keeps the old file, and every file a training run writes is renamed into place."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from sb3_mavsn.atomic import atomic_write_bytes
from sb3_mavsn.cli import run_cli
from sb3_mavsn.training.train import main


def test_a_failed_write_keeps_the_old_file_and_leaves_no_temporary(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "run.json"
    atomic_write_bytes(path, b"old")

    def fail(fd: int) -> None:
        raise OSError("disk full")

    monkeypatch.setattr(os, "fsync", fail)
    with pytest.raises(OSError, match="disk full"):
        atomic_write_bytes(path, b"new, but torn")
    assert path.read_bytes() == b"old" and sorted(p.name for p in tmp_path.iterdir()) == ["run.json"]


def test_every_file_of_a_training_run_is_renamed_into_place(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Model, imitation clone, checkpoints, manifest, run record, evaluations and results (TensorBoard aside)."""
    renamed: set[Path] = set()
    replace = os.replace

    def recording_replace(source: str, target: str) -> None:
        renamed.add(Path(target).resolve())
        replace(source, target)

    monkeypatch.setattr(os, "replace", recording_replace)
    config = tmp_path / "tiny.yml"
    config.write_text("MAVSN-v0:\n  n_steps: 8\n  batch_size: 8\n  n_epochs: 1\n")
    out = tmp_path / "run"
    argv = ["--agents", "1", "--n-envs", "1", "--timesteps", "16", "--config", str(config), "--out", str(out),
            "--checkpoint-every", "8", "--eval-every", "8", "--eval-episodes", "1", "--final-eval-episodes", "1",
            "--imitate-decisions", "8", "--imitate-rounds", "1", "--imitate-epochs", "1",
            "--set", "codec=raw", "max_steps=12"]  # fmt: skip
    assert run_cli(main, argv) == 0
    written = {p.resolve() for p in out.rglob("*") if p.is_file() and "tb" not in p.relative_to(out).parts}
    names = {p.name for p in written}
    assert {"model.zip", "imitation.zip", "run.json", "evaluations.json", "results.json", "results.csv"} <= names
    assert {"manifest.json", "model_000000008.zip", "model_000000016.zip"} <= names
    assert written <= renamed, f"written in place: {sorted(str(p) for p in written - renamed)}"

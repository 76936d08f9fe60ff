"""Training checkpoints that survive a killed process: checksummed, verified on resume, with a fallback.

A run folder's ``checkpoints/manifest.json`` lists every checkpoint with its timesteps, size and
SHA-256. A checkpoint is saved in two atomic steps (:mod:`sb3_mavsn.atomic`): first the manifest
entry, holding the checksum of the bytes about to be written, then the file. A process killed at
any moment (SIGKILL included) therefore leaves complete files only, and at worst one listed file
that is missing. :func:`latest_good` walks the entries newest first, reports each one that is
missing, truncated or corrupted in one line, and returns the newest that verifies: ``--resume``
loses only the decisions since it (a run folder from before manifests falls back to the zip
files' own CRCs). :func:`restore` reads a checkpoint with
:func:`sb3_mavsn.safe_load.read_sb3_zip`, so resuming unpickles nothing either.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import re
import zipfile
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

from stable_baselines3.common.base_class import BaseAlgorithm

from sb3_mavsn.atomic import atomic_write_bytes
from sb3_mavsn.safe_load import read_sb3_zip

FOLDER = "checkpoints"
"""The run folder's checkpoint folder."""
MANIFEST = "manifest.json"
MANIFEST_FORMAT = "sb3_mavsn.checkpoints/1"
_NAME = re.compile(r"model_\d{9}\.zip")


@dataclass(frozen=True)
class Checkpoint:
    """One manifest entry: the file (in the checkpoint folder), its timesteps, size in bytes and SHA-256."""

    file: str
    timesteps: int
    size: int
    sha256: str


def model_bytes(model: BaseAlgorithm) -> bytes:
    """``model.save`` into memory: the SB3 zip of the model."""
    buffer = io.BytesIO()
    model.save(buffer)
    return buffer.getvalue()


def read_manifest(run_folder: str) -> list[Checkpoint]:
    """The checkpoints a run folder's manifest lists, oldest first (none without a manifest).

    :raises ValueError: naming the manifest when it is not one written by :func:`save_checkpoint`.
    """
    path = os.path.join(run_folder, FOLDER, MANIFEST)
    if not os.path.isfile(path):
        return []
    try:
        body = json.loads(Path(path).read_text())
        if body["format"] != MANIFEST_FORMAT:
            raise ValueError(f"format {body['format']!r}, expected {MANIFEST_FORMAT!r}")
        entries = [Checkpoint(**entry) for entry in body["checkpoints"]]
    except (json.JSONDecodeError, UnicodeDecodeError, KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"checkpoint manifest {path!r} is malformed ({exc})") from None
    for entry in entries:
        if not _NAME.fullmatch(str(entry.file)):
            raise ValueError(
                f"checkpoint manifest {path!r} lists {entry.file!r}; expected a name like model_000000064.zip"
            )
    return sorted(entries, key=lambda entry: entry.timesteps)


def save_checkpoint(model: BaseAlgorithm, run_folder: str) -> str:
    """Save ``model`` as ``checkpoints/model_<timesteps>.zip``, its manifest entry first; returns the path."""
    folder = os.path.join(run_folder, FOLDER)
    os.makedirs(folder, exist_ok=True)
    data = model_bytes(model)
    entry = Checkpoint(f"model_{model.num_timesteps:09d}.zip", model.num_timesteps, len(data), _sha256(data))
    entries = [asdict(e) for e in read_manifest(run_folder) if e.file != entry.file] + [asdict(entry)]
    manifest = {"format": MANIFEST_FORMAT, "checkpoints": entries}
    atomic_write_bytes(os.path.join(folder, MANIFEST), json.dumps(manifest, indent=1).encode())
    path = os.path.join(folder, entry.file)
    atomic_write_bytes(path, data)
    return path


def problem(run_folder: str, entry: Checkpoint) -> str | None:
    """What is wrong with a listed checkpoint file (missing, truncated, corrupted), or None when it verifies."""
    path = os.path.join(run_folder, FOLDER, entry.file)
    if not os.path.isfile(path):
        return "is missing (the run stopped while writing it, or it was deleted)"
    data = Path(path).read_bytes()
    if len(data) != entry.size:
        return f"is truncated or damaged ({len(data):,} bytes; the manifest records {entry.size:,})"
    if _sha256(data) != entry.sha256:
        return "is corrupted (its SHA-256 differs from the manifest's)"
    return None


def latest_good(run_folder: str, report: Callable[[str], None]) -> tuple[str, Checkpoint] | None:
    """The newest listed checkpoint that verifies, as (path, entry); ``report`` gets one line per one skipped.

    :raises ValueError: for a malformed manifest.
    """
    if not os.path.isfile(os.path.join(run_folder, FOLDER, MANIFEST)):
        return _latest_unlisted(run_folder, report)
    entries = read_manifest(run_folder)
    for index in range(len(entries) - 1, -1, -1):
        wrong = problem(run_folder, entries[index])
        path = os.path.join(run_folder, FOLDER, entries[index].file)
        if wrong is None:
            return path, entries[index]
        fallback = f"falling back to {entries[index - 1].file}" if index else "no earlier checkpoint"
        report(f"checkpoint {path!r} {wrong}; {fallback}")
    return None


def _latest_unlisted(run_folder: str, report: Callable[[str], None]) -> tuple[str, Checkpoint] | None:
    """The newest checkpoint of a run from before manifests whose zip CRCs hold (one line per file checked)."""
    folder = os.path.join(run_folder, FOLDER)
    names = sorted(name for name in os.listdir(folder) if _NAME.fullmatch(name)) if os.path.isdir(folder) else []
    for name in reversed(names):
        path = os.path.join(folder, name)
        try:
            with zipfile.ZipFile(path) as archive:
                # the entry names too: a truncated zip can open as the torch zip stored inside it
                intact = archive.testzip() is None and {"data", "policy.pth"} <= set(archive.namelist())
        except (OSError, zipfile.BadZipFile):
            intact = False
        if intact:
            report(f"checkpoint {path!r} has no {MANIFEST} (a run from before checksums): checked by its zip CRCs only")
            data = Path(path).read_bytes()
            return path, Checkpoint(name, int(name[6:15]), len(data), _sha256(data))
        report(f"checkpoint {path!r} is truncated or corrupted (its zip CRCs fail); trying the one before")
    return None


def restore(model: BaseAlgorithm, path: str) -> None:
    """Load a checkpoint's weights, optimizer state and counters into ``model``, built as the saving run built it.

    :raises ValueError: naming the checkpoint when it needs unpickling or does not fit the model.
    """
    saved = read_sb3_zip(path)
    if saved.policy_class is not type(model.policy):
        raise ValueError(
            f"checkpoint {path!r} holds a {saved.policy_class.__name__}; this run builds {type(model.policy).__name__}"
        )
    if saved.optimizer_state is None:
        raise ValueError(f"checkpoint {path!r} has no optimizer state (policy.optimizer.pth)")
    try:
        model.policy.load_state_dict(saved.policy_state)
        model.policy.optimizer.load_state_dict(saved.optimizer_state)
        model.num_timesteps = int(saved.data["num_timesteps"])
        model._n_updates = int(saved.data.get("_n_updates", 0))
        model._episode_num = int(saved.data.get("_episode_num", 0))
    except (RuntimeError, ValueError, KeyError, TypeError) as exc:
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ValueError(f"checkpoint {path!r} does not fit this run's model ({reason})") from None


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()

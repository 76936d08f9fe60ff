"""``python -m sb3_mavsn.training.shipping``: ship a trained policy inside the package, with its model card.

Example::

    python -m sb3_mavsn.training.shipping --model runs/ppo/model.zip
    python -m sb3_mavsn.training.shipping --model runs/ppo/checkpoints/model_000020160.zip \\
        --command "python -m sb3_mavsn.train --agents 3 --out runs/ppo" --wall-time 1234 --notes results.md

The PPO/A2C zip is loaded on the CPU with SB3's loader, which unpickles it: ship only your own
runs. The policy is saved as a :mod:`sb3_mavsn.safe_load` policy file (weights and JSON
metadata, no pickle; no optimizer state or rollout). Before anything is written the result must
load with that module and give the original's weights and deterministic actions; then
``pretrained_ppo.pt`` and ``MODEL_CARD.md`` are written atomically to ``--out`` (default: the
package's ``sb3_mavsn/policies/weights``, which ``--model pretrained`` of ``sb3_mavsn.evaluate``
loads). The training record (env, agents, options, seed, commands, wall time) comes from the
``run.json`` next to the model, which ``sb3_mavsn.train`` writes; without one (a checkpoint, or
a run of an older version), give ``--command`` (the ``python -m sb3_mavsn.train ...`` line, read
with that command's parser) and ``--wall-time``. When given, ``--command`` replaces the
``run.json`` record's command line and what it names (env, agents, options; the imitation
rounds recorded there are kept), and ``--wall-time`` its wall time.
"""

from __future__ import annotations

import argparse
import contextlib
import inspect
import io
import json
import os
import shlex
import sys
from pathlib import Path
from typing import Any, cast

import numpy as np
import stable_baselines3
import torch
from stable_baselines3.common.base_class import BaseAlgorithm

from sb3_mavsn.atomic import atomic_write_bytes
from sb3_mavsn.cli import run_cli, set_flags
from sb3_mavsn.models import PRETRAINED, PRETRAINED_MODEL, load_model
from sb3_mavsn.safe_load import policy_file_bytes, policy_from_payload
from sb3_mavsn.training.train import RUN_RECORD, read_command, read_run_record

CARD = "MODEL_CARD.md"
CHECK_OBSERVATIONS = 32
"""Sampled observations on which the stripped model must act as the original."""
_NOT_HYPERPARAMETERS = {
    "policy",
    "env",
    "tensorboard_log",
    "verbose",
    "seed",
    "device",
    "stats_window_size",
    "rollout_buffer_class",
    "rollout_buffer_kwargs",
    "_init_setup_model",
}


def check_same_policy(model: BaseAlgorithm, data: bytes) -> None:
    """Load ``data`` (a policy file) as evaluation does and compare weights and deterministic actions with ``model``.

    :raises RuntimeError: if they differ (a bug, not bad input).
    """
    copy = policy_from_payload(torch.load(io.BytesIO(data), weights_only=True), "the shipped policy")
    ours, theirs = model.policy.state_dict(), copy.policy.state_dict()
    same = ours.keys() == theirs.keys() and all(torch.equal(ours[k], theirs[k]) for k in ours)
    space = model.observation_space
    space.seed(0)
    for _ in range(CHECK_OBSERVATIONS):
        observation = space.sample()
        first, _ = model.predict(observation, deterministic=True)
        second, _ = copy.predict(observation, deterministic=True)
        same = same and np.array_equal(first, second)
    if not same:
        raise RuntimeError("the stripped model does not reproduce the original's weights and actions")


def record_from_command(command: str, wall_time: float | None) -> dict[str, Any]:
    """The training record of a ``python -m sb3_mavsn.train ...`` command line (as ``run.json`` holds it).

    :raises ValueError: for another command, or arguments the train command rejects.
    """
    tokens = shlex.split(command)
    starts = [i for i in range(1, len(tokens)) if tokens[i - 1] == "-m" and tokens[i] == "sb3_mavsn.train"]
    if not starts:
        raise ValueError(f"--command {command!r} is not a 'python -m sb3_mavsn.train ...' command")
    errors = io.StringIO()
    try:
        with contextlib.redirect_stderr(errors), contextlib.redirect_stdout(errors):
            read = read_command(tokens[starts[0] + 1 :])  # --method and the quick start expanded as train does
    except SystemExit:
        reason = (errors.getvalue().strip().splitlines() or ["not accepted"])[-1]
        raise ValueError(f"--command {command!r}: {reason}") from None
    except ValueError as exc:
        raise ValueError(f"--command {command!r}: {exc}") from None
    args = read.args
    record = {"algo": args.algo, "method": args.method, "env": args.env, "agents": args.agents, "n_envs": args.n_envs}
    return {**record, "seed": args.seed, "options": read.options, "commands": [command], "wall_time_s": wall_time}


def hyperparameters(model: BaseAlgorithm) -> dict[str, str]:
    """The algorithm's constructor settings as the model holds them, as text (schedules by their repr)."""
    names = inspect.signature(type(model).__init__).parameters
    return {
        name: repr(getattr(model, name))
        for name in names
        if name not in _NOT_HYPERPARAMETERS and name != "self" and hasattr(model, name)
    }


def model_card(
    model: BaseAlgorithm,
    record: dict[str, Any],
    source: str,
    size_before: int,
    size_after: int,
    notes: str | None,
    target: str = str(PRETRAINED_MODEL),
) -> str:
    """``MODEL_CARD.md``: what the shipped file ``target`` is, how it was trained, its settings and optional results."""
    algo = type(model).__name__
    policy = type(model.policy).__name__
    options = ", ".join(f"`{k}={json.dumps(v)}`" for k, v in record["options"].items()) or "none (registered defaults)"
    wall = record["wall_time_s"]
    slots = record["agents"] * record["n_envs"]
    rows = [
        *([("method", f"`{record['method']}` (`sb3_mavsn.methods`)")] if record.get("method") else []),
        ("algorithm", algo),
        ("environment", f"`{record['env']}`"),
        ("agents", f"{record['agents']} (x {record['n_envs']} env copies = {slots} policy slots)"),
        ("env options", options),
        ("timesteps", f"{model.num_timesteps:,} agent decisions"),
        ("seed", str(record["seed"])),
        ("wall time", f"{wall:,.0f} s ({wall / 3600:.2f} h)"),
        ("source", f"`{source}`"),
        ("file size", f"{size_after / 1e6:.2f} MB ({size_before / 1e6:.2f} MB as the SB3 zip)"),
        ("versions", f"stable-baselines3 {stable_baselines3.__version__}, torch {torch.__version__}"),
    ]
    lines = [
        f"# Shipped {algo} policy: model card",
        "",
        f"`{Path(target).name}` is the policy of a Stable-Baselines3 {algo} model: one `{policy}` shared",
        "by every agent, saved without pickle (weights and JSON metadata, `sb3_mavsn.safe_load`) by",
        "`python -m sb3_mavsn.training.shipping`; the optimizer state is not shipped. Load it with",
        *_loading(target, record),
        "",
        "## Training",
        "",
        "| | |",
        "|---|---|",
        *(f"| {name} | {value} |" for name, value in rows),
        "",
        "Command (run from the repository root; later lines are `--resume` sessions):",
        "",
        "```",
        *record["commands"],
        "```",
        "",
        "## Hyperparameters",
        "",
        "| name | value |",
        "|---|---|",
        *(f"| `{name}` | `{value}` |" for name, value in hyperparameters(model).items()),
    ]
    if record.get("imitation"):
        lines += [
            "",
            "## Imitation warm start",
            "",
            "DAgger rounds of the privileged teacher before RL (`--imitate-decisions`, see",
            "`sb3_mavsn/training/imitation.py`); decisions so far, and the clone's fit after the round:",
            "",
            "| round | decisions | action loss | value loss | accuracy |",
            "|---:|---:|---:|---:|---:|",
            *(
                f"| {r['round']} | {r['decisions']:,} | {r['action_loss']:.3f} | {r['value_loss']:.3f} "
                f"| {r['accuracy']:.3f} |"
                for r in record["imitation"]
            ),
        ]
    if record.get("finetune"):
        lines += ["", *_finetuning(record["finetune"])]
    if record.get("evaluations"):
        lines += [
            "",
            "## Held-out training tasks",
            "",
            "SR and SPL (fractions) on the held-out training tasks during the run (`evaluations.json`):",
            "",
            "| decisions | SR | SPL |",
            "|---:|---:|---:|",
            *(f"| {e['timesteps']:,} | {e['SR']:.3f} | {e['SPL']:.3f} |" for e in record["evaluations"]),
        ]
    if notes:
        lines += ["", "## Results", "", notes.strip()]
    return "\n".join(lines) + "\n"


def _finetuning(finetune: dict[str, Any]) -> list[str]:
    """The card's section on where PPO fine-tuning started and which remedies it used."""
    return [
        "## Fine-tuning",
        "",
        "PPO started from the weights of another policy file (`--finetune-from`, see",
        "`sb3_mavsn/training/finetune.py`):",
        "",
        "| | |",
        "|---|---|",
        f"| start | `{finetune['start']}` (SHA-256 `{finetune['start_sha256'][:16]}...`) |",
        f"| KL weight towards the start | {finetune['kl_to_start']} |",
        f"| entropy floor (nats) | {finetune['entropy_floor']} |",
        f"| critic-only decisions at the start | {finetune['value_warmup']:,} |",
    ]


def _loading(target: str, record: dict[str, Any]) -> list[str]:
    """The card's lines on how to load ``target``: by name for the package's pretrained policy, else by path."""
    if Path(target).resolve() == PRETRAINED_MODEL:
        return [
            f'`python -m sb3_mavsn.evaluate --model {PRETRAINED}`, `sb3_mavsn.models.load_model("{PRETRAINED}")`',
            f'or `PolicyController("{PRETRAINED}")`.',
        ]
    package = PRETRAINED_MODEL.parents[2]  # sb3_mavsn/
    inside = Path(target).resolve().is_relative_to(package)
    shown = os.path.relpath(Path(target).resolve(), package.parent) if inside else target
    command = f"python -m sb3_mavsn.evaluate --model {shown} --env {record['env']}{set_flags(record['options'])}"
    where = " (from the repository root)" if inside else ""
    method = (
        f", or as its method: `python -m sb3_mavsn.reproduce TABLE --rows {record['method']}`"
        if record.get("method")
        else ""
    )
    return [f"`{command}`{where}, `sb3_mavsn.models.load_model(path)`{method}."]


def ship(
    model_path: str,
    out: str = str(PRETRAINED_MODEL.parent),
    command: str | None = None,
    wall_time: float | None = None,
    notes: str | None = None,
) -> dict[str, Any]:
    """Write the stripped model and its card to ``out``; returns their paths and the sizes before and after.

    :raises ValueError: for an unreadable model, or a training record that is missing or incomplete.
    """
    if wall_time is not None and wall_time < 0:
        raise ValueError(f"--wall-time is {wall_time!r}; expected seconds >= 0")
    model = cast(BaseAlgorithm, load_model(model_path, trust=True))
    folder = os.path.dirname(os.path.abspath(model_path))
    recorded = read_run_record(folder)
    record = {**(recorded or {}), **record_from_command(command, wall_time)} if command else recorded
    if record is None:
        raise ValueError(f"no {RUN_RECORD} next to {model_path!r}; give --command and --wall-time")
    if wall_time is not None:
        record["wall_time_s"] = wall_time
    evaluations = os.path.join(folder, "evaluations.json")
    if os.path.isfile(evaluations):
        record["evaluations"] = json.loads(Path(evaluations).read_text())
    if record.get("wall_time_s") is None:
        raise ValueError(f"no wall time for {model_path!r}; give --wall-time")
    data = policy_file_bytes(model)
    check_same_policy(model, data)
    os.makedirs(out, exist_ok=True)
    target, card = os.path.join(out, PRETRAINED_MODEL.name), os.path.join(out, CARD)
    size_before = os.path.getsize(model_path)
    atomic_write_bytes(target, data)
    atomic_write_bytes(card, model_card(model, record, model_path, size_before, len(data), notes, target).encode())
    return {"model": target, "card": card, "size_before": size_before, "size_after": len(data)}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m sb3_mavsn.training.shipping", description=__doc__.splitlines()[0])
    parser.add_argument("--model", required=True, help="a run's model.zip or a checkpoint zip")
    parser.add_argument("--out", default=str(PRETRAINED_MODEL.parent), help="folder (default: the package's)")
    parser.add_argument("--command", default=None, help=f"the train command line (default: from {RUN_RECORD})")
    parser.add_argument("--wall-time", type=float, default=None, help=f"seconds (default: from {RUN_RECORD})")
    parser.add_argument("--notes", default=None, help="a Markdown file for the card's Results section")
    args = parser.parse_args(argv)
    notes = None
    if args.notes is not None:
        if not os.path.isfile(args.notes):
            raise ValueError(f"--notes file {args.notes!r} does not exist")
        notes = Path(args.notes).read_text()
    shipped = ship(args.model, args.out, args.command, args.wall_time, notes)
    print(
        f"wrote {shipped['model']} ({shipped['size_after'] / 1e6:.2f} MB, from {shipped['size_before'] / 1e6:.2f} MB)"
        f" and {shipped['card']}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(run_cli(main))

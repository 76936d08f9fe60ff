"""``python -m sb3_mavsn.train``: train the high-level policy with PPO or A2C (parameter sharing).

Example::

    python -m sb3_mavsn.train --algo ppo --env MAVSN-v0 --agents 3 --timesteps 200000 --out runs/ppo
    python -m sb3_mavsn.train --method ours --env MAVSN-Apartments-v0   # a method of sb3_mavsn.methods
    python -m sb3_mavsn.train          # the quick start (QUICKSTART_ARGUMENTS), then a test table

``--method NAME`` puts the one recipe of every learned method (:data:`sb3_mavsn.methods.RECIPE_ARGUMENTS`)
before the command's own flags, which win, and trains with the method's env options and policy class.

Every agent of every env copy is one slot of an SB3 VecEnv sharing one policy: the YAML's
``policy`` (a dotted path, e.g. ``sb3_mavsn.policies.SpatialMAVSNPolicy``), else
:class:`~sb3_mavsn.policies.MAVSNPolicy`. Hyperparameters come from the RL-Zoo-format YAML
(``--config``, default ``zoo_configs/<algo>.yml`` when present, else the paper's: Adam,
learning rate 1e-4, gamma 0.99). The run folder gets TensorBoard logs (``tb/``), checkpoints
(``checkpoints/``, written atomically every ``--checkpoint-every`` decisions and on Ctrl-C, their
SHA-256 in ``checkpoints/manifest.json``: :mod:`sb3_mavsn.training.checkpoints`),
periodic evaluations on held-out training tasks (``evaluations.json``), ``model.zip`` and
``run.json`` (what was trained how: algo, env, agents, seed, options, hyperparameters,
timesteps, the commands and the wall time, summed over ``--resume`` sessions; rewritten at every
checkpoint). ``--resume`` continues from the newest checkpoint that matches its checksum (one
line on stderr for each one skipped), with the run's recorded hyperparameters, and keeps counting
timesteps; a process killed at any moment loses only the decisions since its last checkpoint.
Training tasks exclude the last :data:`HELD_OUT` tasks of the training set, which the periodic
evaluation uses. At the end
the command evaluates the model on ``--final-eval-episodes`` known-object TEST tasks with
``--agents`` agents, prints the paper's table and writes ``results.csv``/``results.json`` into
the run folder.
"""

from __future__ import annotations

import argparse
import functools
import importlib
import inspect
import json
import os
import shlex
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.policies import ActorCriticPolicy

import sb3_mavsn
from sb3_mavsn.atomic import atomic_write_bytes
from sb3_mavsn.cli import parse_options, run_cli
from sb3_mavsn.envs.registration import spec_options
from sb3_mavsn.policies import MAVSNPolicy
from sb3_mavsn.training.algorithms import MAVSNA2C, MAVSNPPO
from sb3_mavsn.training.checkpoints import MANIFEST, latest_good, model_bytes, restore, save_checkpoint
from sb3_mavsn.training.config import TrainConfig
from sb3_mavsn.training.finetune import FinetuneConfig, FinetunePPO

ALGOS: dict[str, type[BaseAlgorithm]] = {"ppo": MAVSNPPO, "a2c": MAVSNA2C}
HELD_OUT = 100
"""Training tasks kept out of training for the periodic evaluation."""
DEFAULT_OUT = os.path.join("runs", "train")
"""The run folder without ``--out`` (with ``--method``: ``runs/<slug>-<suite>``)."""
RUN_RECORD = "run.json"
"""The run folder's record of what was trained how (see :func:`train`)."""
PAPER_HYPERPARAMETERS = {"learning_rate": 1e-4, "gamma": 0.99}
QUICKSTART_ARGUMENTS = (
    "--method", "ours", "--imitate-decisions", "3000", "--imitate-rounds", "2", "--out", "runs/quickstart",
)  # fmt: skip
"""What ``python -m sb3_mavsn.train`` without arguments runs: the ``ours`` recipe cut to two DAgger
rounds of 3,000 decisions in the paper's setting, then the final table beside the random controller."""
REFERENCE_CONTROLLER = "random"
"""The controller the final table compares the trained model with, on the same tasks."""
_ZOO_ONLY_KEYS = {
    "n_timesteps",
    "n_envs",
    "normalize",
    "env_wrapper",
    "frame_stack",
    "callback",
    "env_kwargs",
}


def load_hyperparameters(path: str | None, algo: str, env_id: str) -> dict[str, Any]:
    """The ``env_id`` entry of an RL-Zoo YAML (without zoo-only keys), or the paper's defaults.

    :raises ValueError: for a missing or malformed file, or a file without ``env_id``.
    """
    if path is None:
        default = os.path.join("zoo_configs", f"{algo}.yml")
        if not os.path.isfile(default):
            return dict(PAPER_HYPERPARAMETERS)
        path = default
    if not os.path.isfile(path):
        raise ValueError(f"config file {path!r} does not exist")
    try:
        data = yaml.safe_load(Path(path).read_text())
    except yaml.YAMLError as exc:
        raise ValueError(f"config file {path!r} is not valid YAML: {exc}") from None
    if not isinstance(data, dict) or env_id not in data:
        raise ValueError(f"config file {path!r} has no entry for {env_id!r}")
    entry = {k: v for k, v in data[env_id].items() if k not in _ZOO_ONLY_KEYS}
    if isinstance(entry.get("policy_kwargs"), str):
        raise ValueError(f"config file {path!r}: give policy_kwargs as a mapping, not a Python string")
    return entry


def resolve_policy(name: str | None) -> type[ActorCriticPolicy]:
    """The policy class a config names by dotted path (``None``: :class:`~sb3_mavsn.policies.MAVSNPolicy`).

    :raises ValueError: for a name that is not an importable actor-critic policy class.
    """
    if name is None:
        return MAVSNPolicy
    module_name, _, attribute = str(name).rpartition(".")
    try:
        policy = getattr(importlib.import_module(module_name), attribute) if module_name else None
    except (ImportError, AttributeError):
        policy = None
    if not (isinstance(policy, type) and issubclass(policy, ActorCriticPolicy)):
        raise ValueError(
            f"policy {name!r} is not an importable actor-critic policy class; "
            "expected a dotted path such as 'sb3_mavsn.policies.SpatialMAVSNPolicy'"
        )
    return policy


def save_atomic(model: BaseAlgorithm, path: str) -> None:
    """``model.save`` through a temporary file and a rename."""
    atomic_write_bytes(path, model_bytes(model))


class CheckpointAndEvaluate(BaseCallback):
    """Checksummed checkpoints (:mod:`sb3_mavsn.training.checkpoints`) and held-out evaluation every so
    many agent decisions.

    :param on_checkpoint: called after each checkpoint (the run record is rewritten then).
    :param evaluate_at_start: evaluate before the first step too (a fine-tuned run's starting point).
    """

    def __init__(
        self,
        folder: str,
        checkpoint_every: int,
        eval_every: int,
        evaluate: Any,
        on_checkpoint: Callable[[], None],
        evaluate_at_start: bool = False,
    ) -> None:
        super().__init__()
        self.folder, self.checkpoint_every, self.eval_every, self.evaluate = (
            folder,
            checkpoint_every,
            eval_every,
            evaluate,
        )
        self.on_checkpoint, self.evaluate_at_start = on_checkpoint, evaluate_at_start
        self._next_checkpoint = self._next_eval = 0
        self.history: list[dict[str, float]] = []

    def _on_training_start(self) -> None:
        now = self.model.num_timesteps
        self._next_checkpoint = now + self.checkpoint_every
        self._next_eval = now + self.eval_every if self.eval_every else np.inf
        path = os.path.join(self.folder, "evaluations.json")
        if os.path.isfile(path):
            self.history = json.loads(Path(path).read_text())
        if self.evaluate_at_start and self.evaluate is not None:
            self._record_evaluation()

    def checkpoint(self) -> str:
        path = save_checkpoint(self.model, self.folder)
        self.on_checkpoint()
        return path

    def _on_step(self) -> bool:
        if self.model.num_timesteps >= self._next_checkpoint:
            self.checkpoint()
            self._next_checkpoint += self.checkpoint_every
        if self.model.num_timesteps >= self._next_eval:
            self._record_evaluation()
            self._next_eval += self.eval_every
        return True

    def _record_evaluation(self) -> None:
        result = {"timesteps": self.model.num_timesteps, **self.evaluate(self.model)}
        self.history.append(result)
        self.logger.record("eval/SR", result["SR"])
        self.logger.record("eval/SPL", result["SPL"])
        atomic_write_bytes(os.path.join(self.folder, "evaluations.json"), json.dumps(self.history, indent=1).encode())


def held_out_evaluator(env_id: str, num_agents: int, episodes: int, seed: int, options: dict[str, Any]) -> Any:
    """A function ``model -> {"SR", "SPL"}`` over the held-out training tasks (actions sampled)."""
    from sb3_mavsn.controllers import PolicyController
    from sb3_mavsn.evaluate import run_tasks, task_indices
    from sb3_mavsn.metrics import spl, success_rate

    def evaluate(model: BaseAlgorithm) -> dict[str, float]:
        env = sb3_mavsn.parallel_env(env_id, num_agents=num_agents, **options)
        records = run_tasks(env, PolicyController(model), task_indices(env.num_tasks, episodes), seed)
        env.close()
        outcomes = [r.success for r in records]
        optimal, steps = [r.optimal for r in records], [r.steps for r in records]
        return {"SR": success_rate(outcomes), "SPL": spl(outcomes, optimal, steps)}

    return evaluate


def read_run_record(folder: str) -> dict[str, Any] | None:
    """The ``run.json`` of a run folder, or None when there is none.

    :raises ValueError: for a file that is not a JSON object.
    """
    path = os.path.join(folder, RUN_RECORD)
    if not os.path.isfile(path):
        return None
    try:
        record = json.loads(Path(path).read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"run record {path!r} is not valid JSON: {exc}") from None
    if not isinstance(record, dict):
        raise ValueError(f"run record {path!r} is not a JSON object")
    return record


def recorded_finetune(recorded: dict[str, Any], out: str) -> FinetuneConfig:
    """The fine-tuning a resumed run's ``run.json`` records, its start file unchanged.

    :raises ValueError: when the start file is gone or no longer has the recorded SHA-256.
    """

    settings = {key: value for key, value in recorded.items() if key != "start_sha256"}
    try:
        finetune = FinetuneConfig(**settings)
    except ValueError as exc:
        raise ValueError(f"--resume: the fine-tuning of the run in {out!r} cannot go on: {exc}") from None
    if finetune.record()["start_sha256"] != recorded.get("start_sha256"):
        raise ValueError(f"--resume: the start policy {finetune.start!r} of the run in {out!r} changed since it began")
    return finetune


def train(config: TrainConfig) -> BaseAlgorithm:
    """Train (or resume) a MAVSN policy; returns the model (also saved as ``out/model.zip``).

    ``out/run.json`` is written at every checkpoint and at the end (and on Ctrl-C) with the
    config's ``command`` (the command line that ran this session) appended to those of earlier
    sessions and the wall time added to theirs. ``imitate_decisions > 0`` warm-starts a new model
    by imitating the env's privileged teacher (:func:`sb3_mavsn.training.imitation.imitate`,
    ``imitate_rounds`` DAgger rounds of that many decisions, ``imitate_epochs`` epochs each,
    teacher noise ``imitate_noise``) on the training tasks before PPO or A2C starts; the clone is
    saved as ``out/imitation.zip`` after every round. The env copies run in worker processes
    (:meth:`TrainConfig.worker_processes`), which changes speed, not results; the returned
    model's env holds them (``model.env.close()`` stops them), and a failed run stops them.
    ``finetune`` starts PPO from a trained policy's weights instead
    (:class:`~sb3_mavsn.training.finetune.FinetunePPO`, evaluated once before the first step).
    """
    started = time.monotonic()
    cfg = config
    algo, env_id, num_agents, seed, out = cfg.algo, cfg.env_id, cfg.num_agents, cfg.seed, cfg.out
    spec_options(env_id)
    resume = cfg.resume
    found = latest_good(out, functools.partial(print, file=sys.stderr)) if resume else None
    if resume and found is None:
        folder = os.path.join(out, "checkpoints")
        raise ValueError(f"--resume: no checkpoint in {folder!r} verifies against its manifest ({MANIFEST})")
    options = dict(cfg.options)
    os.makedirs(out, exist_ok=True)
    previous = (read_run_record(out) if resume else None) or {}
    if previous.get("algo", algo) != algo:
        raise ValueError(f"--algo {algo!r}: the run in {out!r} trains {previous['algo']!r}; resume it with that")
    if resume and previous.get("method") != cfg.method:
        raise ValueError(
            f"--method {cfg.method!r}: the run in {out!r} trains method {previous.get('method')!r}; resume it with that"
        )
    # a resumed run keeps its own hyperparameters
    hyper = previous.get("hyperparameters") or (
        dict(cfg.hyperparameters) if cfg.hyperparameters is not None else load_hyperparameters(cfg.config, algo, env_id)
    )
    policy = resolve_policy(hyper.get("policy"))
    finetune = cfg.finetune or (recorded_finetune(previous["finetune"], out) if previous.get("finetune") else None)
    total = sb3_mavsn.parallel_env(env_id, num_agents=num_agents, **options).num_tasks
    training = {**options, "task_range": (0, total - HELD_OUT)}
    held_out = {**options, "task_range": (total - HELD_OUT, total)}
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    workers = cfg.worker_processes(cores)
    vec = sb3_mavsn.make_vec_env(
        env_id, num_agents=num_agents, n_envs=cfg.n_envs, seed=seed, workers=workers, **training
    )
    try:  # the env copies may run in worker processes: stop them when training fails
        arguments = {k: v for k, v in hyper.items() if k != "policy"}
        common = {"seed": seed, "tensorboard_log": os.path.join(out, "tb"), "verbose": 0, **arguments}
        try:  # SB3 checks some settings with asserts and type errors: name them in one line
            if finetune is not None:
                model: BaseAlgorithm = FinetunePPO(policy, vec, finetune=finetune, **common)
            else:
                model = ALGOS[algo](policy, vec, **common)
        except (AssertionError, TypeError) as exc:
            reason = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
            raise ValueError(f"{algo} refused the hyperparameters {arguments}: {reason}") from None
        finetuned = finetune.record() if finetune is not None else None
        if found is not None:
            restore(model, found[0])
            print(f"resuming from {found[0]} ({model.num_timesteps} decisions)", file=sys.stderr, flush=True)
        imitation: list[dict[str, float]] = list(previous.get("imitation", []))

        def write_record() -> None:
            record = {
                "algo": algo,
                "method": cfg.method,
                "env": env_id,
                "agents": num_agents,
                "seed": seed,
                "n_envs": cfg.n_envs,
                "workers": workers,
                "options": options,
                "timesteps": model.num_timesteps,
                "hyperparameters": hyper,
                "imitation": imitation,
                **({"finetune": finetuned} if finetuned else {}),
                "commands": [*previous.get("commands", []), *([cfg.command] if cfg.command else [])],
                "wall_time_s": round(previous.get("wall_time_s", 0.0) + time.monotonic() - started, 1),
            }
            atomic_write_bytes(os.path.join(out, RUN_RECORD), json.dumps(record, indent=1).encode())

        if cfg.imitate_decisions:
            from sb3_mavsn.training.imitation import imitate

            def after_round(history: list[dict[str, float]]) -> None:
                """Keep the clone so far and the record of its rounds (a run stopped midway can be shipped)."""
                imitation[:] = history
                save_atomic(model, os.path.join(out, "imitation.zip"))
                write_record()

            log = functools.partial(print, file=sys.stderr, flush=True)
            imitate(
                model, env_id, num_agents, cfg.imitate_decisions, rounds=cfg.imitate_rounds, epochs=cfg.imitate_epochs,
                seed=seed, log=log, noise=cfg.imitate_noise, after_round=after_round, workers=max(workers, 1),
                **training,
            )  # fmt: skip

        evaluate = held_out_evaluator(env_id, num_agents, cfg.eval_episodes, seed, held_out) if cfg.eval_every else None
        callback = CheckpointAndEvaluate(
            out, cfg.checkpoint_every, cfg.eval_every, evaluate, write_record, finetune is not None and found is None
        )

        try:
            if cfg.timesteps:
                model.learn(
                    cfg.timesteps,
                    callback=CallbackList([callback]),
                    progress_bar=cfg.progress,
                    reset_num_timesteps=found is None,
                    tb_log_name=algo,
                )
        except KeyboardInterrupt:
            path = callback.checkpoint()
            print(f"\ninterrupted: saved {path}", file=sys.stderr)
            raise
        save_atomic(model, os.path.join(out, "model.zip"))
        write_record()
        return model
    except BaseException:
        vec.close()
        raise


def final_evaluation(
    model: BaseAlgorithm,
    method: str,
    env_id: str,
    num_agents: int,
    episodes: int,
    seed: int,
    options: dict[str, Any],
    folder: str,
) -> str:
    """The test-task table (known objects, ``num_agents`` agents) of a model beside the random
    controller (:data:`REFERENCE_CONTROLLER`: random sub-goals, or random primitive actions) on the
    same tasks; the model's results files go to ``folder``."""
    from sb3_mavsn.controllers import PolicyController, make_controller
    from sb3_mavsn.evaluate import comparison_table, evaluate, summarise, write_results

    controller = PolicyController(model)
    records = evaluate(env_id, lambda config: controller, [num_agents], ("known",), episodes, seed, **options)
    summary = summarise(records, [num_agents])
    reference = evaluate(
        env_id, lambda config: make_controller(REFERENCE_CONTROLLER, config), [num_agents], ("known",), episodes,
        seed, **options,
    )  # fmt: skip
    meta = {
        "env": env_id,
        "method": method,
        "model": os.path.join(folder, "model.zip"),
        "seed": seed,
        "options": options,
    }
    write_results(folder, records, summary, meta)
    return comparison_table([(method, summary), (REFERENCE_CONTROLLER, summarise(reference, [num_agents]))])


def build_parser() -> argparse.ArgumentParser:
    """The command-line parser (also reads recorded train commands, see ``sb3_mavsn.training.shipping``)."""
    parser = argparse.ArgumentParser(prog="python -m sb3_mavsn.train", description=__doc__.splitlines()[0])
    parser.add_argument("--algo", default="ppo", help=f"one of {sorted(ALGOS)}")
    parser.add_argument(
        "--method",
        default=None,
        help="a learned method of sb3_mavsn.methods (e.g. ours, central): its recipe, policy and env options; "
        "flags given too override the recipe's",
    )
    parser.add_argument("--env", default="MAVSN-v0")
    parser.add_argument("--agents", type=int, default=3)
    parser.add_argument("--timesteps", type=int, default=15_000, help="agent decisions to train for")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--n-envs", type=int, default=2, help="env copies (each with --agents slots)")
    parser.add_argument(
        "--workers",
        type=int,
        default=None,
        help="processes for the env copies and the imitation's student rounds (default: one per copy and core)",
    )
    parser.add_argument("--config", default=None, help="RL-Zoo YAML (default zoo_configs/<algo>.yml)")
    parser.add_argument(
        "--out", default=None, help="run folder (default runs/train; with --method runs/<slug>-<suite>)"
    )
    parser.add_argument("--resume", action="store_true")
    parser.add_argument("--checkpoint-every", type=int, default=5_000)
    parser.add_argument("--eval-every", type=int, default=10_000, help="0 disables evaluation")
    parser.add_argument("--eval-episodes", type=int, default=10)
    parser.add_argument(
        "--final-eval-episodes", type=int, default=20, help="test tasks of the final table (0 disables it)"
    )
    parser.add_argument(
        "--imitate-decisions", type=int, default=0, help="warm start: decisions per DAgger round (0: none)"
    )
    parser.add_argument("--imitate-rounds", type=int, default=4, help="DAgger rounds (the teacher plays the first)")
    parser.add_argument("--imitate-epochs", type=int, default=4, help="cloning epochs after each round")
    parser.add_argument(
        "--imitate-noise", type=float, default=0.1, help="teacher's random fraction and the label smoothing"
    )
    parser.add_argument(
        "--hyper",
        nargs="*",
        action="extend",
        default=[],
        metavar="KEY=VALUE",
        help="hyperparameters over the recipe's or the YAML's",
    )
    parser.add_argument(
        "--finetune-from", default=None, help="start PPO from this policy file (.pt) instead of imitation"
    )
    parser.add_argument("--kl-to-start", type=float, default=0.0, help="fine-tuning: KL weight towards the start")
    parser.add_argument("--entropy-floor", type=float, default=0.0, help="fine-tuning: entropy floor (nats)")
    parser.add_argument(
        "--value-warmup", type=int, default=0, help="fine-tuning: first decisions that train the critic only"
    )
    parser.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE", help="env options")
    return parser


@dataclass(frozen=True)
class Command:
    """A train command line read as the command runs it: the words as typed (the quick start's for
    none), its arguments with ``--method`` expanded, the recipe's hyperparameters (``None`` without
    ``--method``: from ``--config``) and the env options."""

    argv: list[str]
    args: argparse.Namespace
    hyperparameters: dict[str, Any] | None
    options: dict[str, Any]


def read_command(argv: Sequence[str]) -> Command:
    """Read a train command's arguments (none: :data:`QUICKSTART_ARGUMENTS`).

    With ``--method NAME`` the recipe's flags (:data:`sb3_mavsn.methods.RECIPE_ARGUMENTS`) come
    first and the command's own win; the method's env options come with it (``--set`` may add
    others, not change them), trained with PPO. With ``--resume`` as well, the run goes on with PPO:
    the imitation warm start is not repeated.

    :raises ValueError: for what the parser or the method refuses, in one line.
    :raises SystemExit: for arguments argparse rejects (it prints why).
    """
    argv = list(argv) or list(QUICKSTART_ARGUMENTS)
    parser = build_parser()
    args = parser.parse_args(argv)
    options = parse_options(args.set)
    if args.method is None:
        args.out = args.out or DEFAULT_OUT
        return Command(argv, args, with_overrides(args, None), options)
    from sb3_mavsn.methods import RECIPE_ARGUMENTS, method, suite_of

    chosen = method(args.method)
    reason = chosen.why_untrainable()
    if reason is not None:
        raise ValueError(reason)
    suite = suite_of(args.env)
    if args.algo != "ppo":
        raise ValueError(f"--algo {args.algo!r}: a method's recipe trains with ppo (its hyperparameters are PPO's)")
    for key, value in options.items():
        if key in chosen.options and chosen.options[key] != value:
            raise ValueError(
                f"--set {key}={value} changes what {chosen.slug!r} is ({key}={chosen.options[key]}); "
                "train the method that has it, or train without --method"
            )
    args = parser.parse_args([*RECIPE_ARGUMENTS, *argv])  # the command's own flags come later and win
    args.out = args.out or os.path.join("runs", f"{chosen.slug}-{suite}")
    if args.resume or args.finetune_from:
        args.imitate_decisions = 0
    return Command(argv, args, with_overrides(args, chosen.hyperparameters()), {**chosen.options, **options})


def with_overrides(args: argparse.Namespace, hyperparameters: dict[str, Any] | None) -> dict[str, Any] | None:
    """The hyperparameters with ``--hyper KEY=VALUE`` applied (over the recipe's, else the YAML's,
    which are then read here: ``args.config`` is cleared, the run takes these instead).

    :raises ValueError: for a key the algorithm's constructor does not take.
    """
    overrides = parse_options(args.hyper)
    if not overrides:
        return hyperparameters
    accepted = set(inspect.signature(ALGOS[args.algo].__init__).parameters) - {"self", "env", "policy"}
    for key in overrides:
        if key not in accepted:
            raise ValueError(f"--hyper {key}: {args.algo} has no such setting; expected one of {sorted(accepted)}")
    if hyperparameters is None:
        hyperparameters = load_hyperparameters(args.config, args.algo, args.env)
        args.config = None
    return {**hyperparameters, **overrides}


def finetune_config(args: argparse.Namespace) -> FinetuneConfig | None:
    """The fine-tuning the flags ask for, or None.

    :raises ValueError: for a remedy's flag without ``--finetune-from``, or a bad value.
    """
    remedies = {
        "--kl-to-start": args.kl_to_start,
        "--entropy-floor": args.entropy_floor,
        "--value-warmup": args.value_warmup,
    }
    if args.finetune_from is None:
        given = [flag for flag, value in remedies.items() if value]
        if given:
            raise ValueError(f"{given[0]} is a fine-tuning remedy; give --finetune-from POLICY.pt too")
        return None
    return FinetuneConfig(
        start=args.finetune_from,
        kl_to_start=args.kl_to_start,
        entropy_floor=args.entropy_floor,
        value_warmup=args.value_warmup,
    )


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    command = read_command(argv)
    args, hyperparameters, options = command.args, command.hyperparameters, command.options
    if args.final_eval_episodes < 0:
        raise ValueError(f"--final-eval-episodes is {args.final_eval_episodes}; expected 0 (none) or more")
    start = time.monotonic()
    try:
        model = train(
            TrainConfig(
                algo=args.algo,
                env_id=args.env,
                num_agents=args.agents,
                timesteps=args.timesteps,
                seed=args.seed,
                n_envs=args.n_envs,
                workers=args.workers,
                config=args.config,
                hyperparameters=hyperparameters,
                method=args.method,
                out=args.out,
                resume=args.resume,
                checkpoint_every=args.checkpoint_every,
                eval_every=args.eval_every,
                eval_episodes=args.eval_episodes,
                options=options,
                command=shlex.join(["python", "-m", "sb3_mavsn.train", *command.argv]),
                imitate_decisions=args.imitate_decisions,
                imitate_rounds=args.imitate_rounds,
                imitate_epochs=args.imitate_epochs,
                imitate_noise=args.imitate_noise,
                finetune=finetune_config(args),
            )
        )
    except KeyboardInterrupt:
        return 130
    path = os.path.join(args.out, "model.zip")
    print(f"trained {model.num_timesteps} decisions in {time.monotonic() - start:.0f} s: {path}")
    model.env.close()  # the env copies' worker processes
    if args.final_eval_episodes:
        table = final_evaluation(
            model,
            args.method or args.algo,
            args.env,
            args.agents,
            args.final_eval_episodes,
            args.seed,
            options,
            args.out,
        )
        print(f"\n{table}\n\nwrote {os.path.join(args.out, 'results.csv')} and results.json")
    return 0


if __name__ == "__main__":
    sys.exit(run_cli(main))

"""What a training run is: every option of :func:`sb3_mavsn.training.train.train` in one object,
constructed by keyword and checked once, with errors that name the command-line flag."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from sb3_mavsn.checks import is_int, is_number

if TYPE_CHECKING:
    from sb3_mavsn.training.finetune import FinetuneConfig

ALGO_NAMES = ("a2c", "ppo")


@dataclass(frozen=True, kw_only=True)
class TrainConfig:
    """The options of one training run (``python -m sb3_mavsn.train`` flag in brackets).

    :param algo: ``"ppo"`` or ``"a2c"`` (``--algo``).
    :param env_id: a registered id (``--env``).
    :param num_agents: agents per env copy (``--agents``).
    :param timesteps: agent decisions to train for; 0 with imitation: imitation only (``--timesteps``).
    :param seed: seeds the env copies, the model and the imitation (``--seed``).
    :param n_envs: env copies, each with ``num_agents`` slots (``--n-envs``).
    :param workers: worker processes for the copies, 0 (this process, the default here) ..
        ``n_envs``; ``None``: one per copy up to the machine's cores when ``n_envs > 1`` (the
        command's default, ``--workers``).
    :param config: RL-Zoo YAML of hyperparameters (``--config``).
    :param hyperparameters: the hyperparameters themselves (an RL-Zoo entry, ``policy`` included),
        instead of ``config``: a method's recipe (``--method``).
    :param method: the :mod:`sb3_mavsn.methods` slug this run trains (``--method``), kept in ``run.json``.
    :param out: the run folder (``--out``).
    :param resume: continue from the newest good checkpoint in ``out`` (``--resume``).
    :param checkpoint_every: decisions between checkpoints (``--checkpoint-every``).
    :param eval_every: decisions between held-out evaluations, 0: none (``--eval-every``).
    :param eval_episodes: held-out tasks per evaluation (``--eval-episodes``).
    :param progress: show a progress bar.
    :param options: env options (``--set``).
    :param command: the command line of this session, kept in ``run.json``.
    :param imitate_decisions: decisions per DAgger round of the warm start, 0: none (``--imitate-decisions``).
    :param imitate_rounds: DAgger rounds (``--imitate-rounds``).
    :param imitate_epochs: cloning epochs per round (``--imitate-epochs``).
    :param imitate_noise: the teacher's random fraction and the label smoothing (``--imitate-noise``).
    :param finetune: start PPO from a trained policy's weights, with its remedies (``--finetune-from``,
        :mod:`sb3_mavsn.training.finetune`); a resumed run keeps the one its ``run.json`` records.
    :raises ValueError: naming the flag of a bad value.
    """

    algo: str = "ppo"
    env_id: str = "MAVSN-v0"
    num_agents: int = 3
    timesteps: int = 15_000
    seed: int = 0
    n_envs: int = 2
    workers: int | None = 0
    config: str | None = None
    hyperparameters: Mapping[str, Any] | None = None
    method: str | None = None
    out: str = "runs/train"
    resume: bool = False
    checkpoint_every: int = 5_000
    eval_every: int = 10_000
    eval_episodes: int = 10
    progress: bool = True
    options: dict[str, Any] = field(default_factory=dict)
    command: str | None = None
    imitate_decisions: int = 0
    imitate_rounds: int = 4
    imitate_epochs: int = 4
    imitate_noise: float = 0.1
    finetune: FinetuneConfig | None = None

    def __post_init__(self) -> None:
        if self.algo not in ALGO_NAMES:
            raise ValueError(f"unknown algo {self.algo!r}; expected one of {list(ALGO_NAMES)}")
        if not is_int(self.timesteps) or self.timesteps < (0 if self.imitate_decisions else 1):
            raise ValueError(
                f"timesteps is {self.timesteps!r}; expected a positive integer "
                "(or 0 with --imitate-decisions: imitation only)"
            )
        if not is_int(self.n_envs) or self.n_envs < 1:
            raise ValueError(f"--n-envs is {self.n_envs!r}; expected a positive integer")
        if self.workers is not None and (not is_int(self.workers) or not 0 <= self.workers <= self.n_envs):
            raise ValueError(f"--workers is {self.workers!r}; expected 0 (this process) .. --n-envs ({self.n_envs})")
        if self.imitate_decisions:  # the messages name the CLI flags
            counts = (
                ("--imitate-decisions", self.imitate_decisions, "0 (none) or more"),
                ("--imitate-rounds", self.imitate_rounds, "at least 1"),
                ("--imitate-epochs", self.imitate_epochs, "at least 1"),
            )
            for flag, value, expected in counts:
                if not is_int(value) or value < 1:
                    raise ValueError(f"{flag} is {value}; expected {expected}")
            if not is_number(self.imitate_noise) or not 0.0 <= self.imitate_noise <= 1.0:
                raise ValueError(f"--imitate-noise is {self.imitate_noise}; expected a fraction in 0..1")
        if self.config is not None and self.hyperparameters is not None:
            raise ValueError(f"--config {self.config!r}: the hyperparameters are given already (a method's recipe)")
        if self.resume and self.imitate_decisions:
            raise ValueError(
                f"--imitate-decisions warm-starts a new model; with --resume the checkpoint goes on with {self.algo}"
            )

        if self.finetune is not None:
            if self.algo != "ppo":
                raise ValueError(f"--finetune-from fine-tunes with ppo; got --algo {self.algo!r}")
            if self.imitate_decisions:
                raise ValueError("--finetune-from starts from trained weights; it does not take --imitate-decisions")
            if self.resume:
                raise ValueError("--finetune-from with --resume: a resumed run keeps the fine-tuning of its run.json")

    def worker_processes(self, cores: int) -> int:
        """Worker processes for the env copies on a machine with ``cores`` cores (see ``workers``)."""
        if self.workers is not None:
            return self.workers
        return 0 if self.n_envs == 1 else min(self.n_envs, max(cores, 1))

"""``python -m sb3_mavsn.evaluate``: SR / SPL / EI on test tasks, in the paper's Table I layout.

Example::

    python -m sb3_mavsn.evaluate --controller frontier --env MAVSN-v0 --agents 1 2 3 --episodes 50
    python -m sb3_mavsn.evaluate --model pretrained --agents 1 2 3   # the policy shipped in the package
    python -m sb3_mavsn.evaluate --method ours --objects unknown --agents 4 --tasks 1105 --diagnose

``--method`` runs a registered method (:mod:`sb3_mavsn.methods`) as ``reproduce`` does: its
shipped weights for the suite of ``--env`` and its env options, ``--set`` on top. Episodes run
on evenly spaced tasks of the id's test set (the same tasks for every N), or on ``--tasks``, with
N agents starting at the task's first N start poses. EI compares each N-agent episode with
the single-agent episode of the same task (run as well when N = 1 is not requested). ``L_i``
is the optimal team schedule (:mod:`sb3_mavsn.sim.optimal`), ``D_i`` the primitive step of
the last agent's Done. The table goes to stdout; ``results.csv`` (one row per episode) and
``results.json`` (summary and rows) are written atomically to ``--out``. ``--compare A B ...``
prints one table of earlier results (their folders or ``results.json`` files), method by method.
``--diagnose`` also traces every episode, prints a table of why episodes failed and writes
``diagnosis.json`` next to ``results.json`` (:mod:`sb3_mavsn.diagnosis`; the results are the same).
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import math
import os
import sys
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
from tqdm import tqdm

import sb3_mavsn
from sb3_mavsn.atomic import atomic_write_bytes
from sb3_mavsn.checks import is_int
from sb3_mavsn.cli import parse_options, run_cli
from sb3_mavsn.controllers import CONTROLLERS, Controller, PolicyController, make_controller, step_actions
from sb3_mavsn.diagnosis import EpisodeDiagnosis, cause_table, diagnose, summarise_diagnoses, write_diagnosis
from sb3_mavsn.metrics import efficiency_improvement, spl, success_rate
from sb3_mavsn.models import PRETRAINED, env_spaces, load_model
from sb3_mavsn.processes import process_pool
from sb3_mavsn.scenes.families import load_scene
from sb3_mavsn.sim.optimal import optimal_steps
from sb3_mavsn.video import VideoWriter, episode_video_name


@dataclass(frozen=True)
class EpisodeRecord:
    """The outcome of one evaluation episode."""

    objects: str
    num_agents: int
    task_index: int
    scene: int
    num_targets: int
    success: bool
    steps: int
    optimal: int


def task_indices(num_tasks: int, episodes: int) -> list[int]:
    """``episodes`` task indices spread evenly over a task set (all when it is smaller)."""
    if episodes < 1:
        raise ValueError(f"episodes is {episodes!r}; expected at least 1")
    return sorted({int(i) for i in np.linspace(0, num_tasks - 1, min(episodes, num_tasks)).round()})


def chosen_tasks(tasks: Sequence[int], num_tasks: int) -> list[int]:
    """``tasks`` (indices into a task set of ``num_tasks``) sorted, each once.

    :raises ValueError: for an empty list or an index that is not one of the set's.
    """
    if len(tasks) == 0:
        raise ValueError("tasks is empty; expected at least one task index")
    for index in tasks:
        if not is_int(index) or not 0 <= index < num_tasks:
            raise ValueError(f"task index {index!r} is out of range; expected 0..{num_tasks - 1}")
    return sorted({int(i) for i in tasks})


def check_model_fits(model: object, env_id: str, **options: object) -> None:
    """Fail early, naming both, when ``model`` was trained on other observation or action spaces than
    ``env_id`` with ``options`` gives (for example a rooms model on the apartments id, 16 x 16 against
    24 x 24 sub-goal maps, or a sub-goal model with ``action_mode=primitive``); SB3 would fail at the
    first step or, for a smaller action space, not at all.

    :raises ValueError: when the spaces differ.
    """
    observations, actions = env_spaces(env_id, **options)
    pairs = {
        "observations": (model.observation_space, observations),  # type: ignore[attr-defined]
        "actions": (model.action_space, actions),  # type: ignore[attr-defined]
    }
    for kind, (trained, expected) in pairs.items():
        if trained != expected:
            given = f" with options {options}" if options else ""
            have, want = _describe(trained), _describe(expected)
            if have == want:  # same shapes, other bounds or dtypes
                have, want = repr(trained), repr(expected)
            raise ValueError(
                f"the model was trained on {kind} {have}, but {env_id}{given} gives {want}; "
                "evaluate it on the id and options it was trained on"
            )


def _describe(space: object) -> str:
    """Shapes of a Dict space's parts (what differs between the registered ids), else the space itself."""
    if hasattr(space, "spaces"):
        return str({key: sub.shape for key, sub in space.spaces.items()})  # type: ignore[attr-defined]
    return repr(space)


def run_episode(
    env: object,
    controller: Controller,
    task_index: int,
    seed: int,
    on_frame: Callable[[np.ndarray], None] | None = None,
) -> tuple[bool, int]:
    """Run one episode of a ``MAVSNParallelEnv``; returns (success, primitive steps).

    :param on_frame: when given, called with ``env.render()`` after the reset and after every
        decision (the env needs ``render_mode="rgb_array"``).
    """
    controller.reset(seed)
    observations, infos = env.reset(seed=seed, options={"task_index": task_index})  # type: ignore[attr-defined]
    names = list(env.possible_agents)  # type: ignore[attr-defined]
    if on_frame is not None:
        on_frame(env.render())  # type: ignore[attr-defined]
    while env.agents:  # type: ignore[attr-defined]
        actions = step_actions(controller, names, observations)
        observations, _, _, _, infos = env.step(actions)  # type: ignore[attr-defined]
        if on_frame is not None:
            on_frame(env.render())  # type: ignore[attr-defined]
    info = infos[names[0]]
    return bool(info["success"]), int(info["episode_steps"])


@dataclass(frozen=True)
class ControllerSpec:
    """What drives the agents, as plain data, so that worker processes can rebuild it.

    :param controller: a reference controller's name (:data:`~sb3_mavsn.controllers.CONTROLLERS`).
    :param model: a model file or ``"pretrained"`` (see :func:`load_model`); not with ``controller``.
    :param deterministic: with ``model``: argmax actions.
    :param trust_model: with ``model``: let SB3 unpickle a ``.zip``.
    :param env_id: the id the model is read for.
    :param options: the env options the model is read for, as sorted ``(key, value)`` pairs.
    """

    controller: str | None = None
    model: str | None = None
    deterministic: bool = False
    trust_model: bool = False
    env_id: str = "MAVSN-v0"
    options: tuple[tuple[str, object], ...] = ()
    _model: object = field(default=None, compare=False, repr=False)

    def __call__(self, config: object) -> Controller:
        """The controller for an env with ``config``."""
        if self.model is None:
            return make_controller(self.controller or "frontier", config)  # type: ignore[arg-type]
        return PolicyController(self.loaded_model(), self.deterministic)

    def loaded_model(self) -> object:
        """The model, loaded on first use by this spec (each worker process loads its own)."""
        if self._model is None:
            model = load_model(self.model, self.trust_model, self.env_id, **dict(self.options))  # type: ignore[arg-type]
            object.__setattr__(self, "_model", model)
        return self._model

    def __getstate__(self) -> dict[str, object]:
        return {**self.__dict__, "_model": None}


def evaluate(
    env_id: str,
    controller_factory: Callable[[object], Controller],
    agents: Sequence[int],
    objects: Sequence[str] = ("known",),
    episodes: int = 50,
    seed: int = 0,
    progress: bool = True,
    workers: int = 1,
    diagnoses: list[EpisodeDiagnosis] | None = None,
    video: str | None = None,
    single: bool = True,
    tasks: Sequence[int] | None = None,
    **options: object,
) -> list[EpisodeRecord]:
    """Run every (objects, N) cell on the same tasks; N = 1 too, unless ``single`` is false (EI needs it).

    :param episodes: tasks per cell, spread evenly over the test set (:func:`task_indices`).
    :param tasks: these test-task indices instead (:func:`chosen_tasks`); each episode is the one
        an evaluation of the whole set gives for that task (its seed is ``seed`` + the index).
    :param workers: processes the tasks of a cell are split over, in small jobs (:func:`task_chunks`)
        with a progress bar over tasks. Every episode's seed depends on its task only, so the
        records equal those of ``workers=1``; the factory must then pickle (a :class:`ControllerSpec`).
    :param diagnoses: when given, every episode is traced and its diagnosis appended, in the
        order of the records (the records stay the same).
    :param video: a folder that gets one video per episode (:mod:`sb3_mavsn.video`; the records stay the same).
    :raises ValueError: for ``workers < 1``, a task index out of range or a ``video`` folder that
        cannot be made.
    """
    if not is_int(workers) or workers < 1:
        raise ValueError(f"workers is {workers!r}; expected a positive integer")
    if video is not None:
        try:
            os.makedirs(video, exist_ok=True)
        except OSError as exc:
            raise ValueError(f"video folder {video!r} cannot be made: {exc}") from None
    records = []
    counts = sorted({1, *agents} if single else set(agents))
    pool = None
    if workers > 1:
        pool = process_pool(workers)
    try:
        for objects_set in objects:
            for n in counts:
                env = _cell_env(env_id, n, objects_set, options, video)
                indices = task_indices(env.num_tasks, episodes) if tasks is None else chosen_tasks(tasks, env.num_tasks)
                if pool is None:
                    factory = controller_factory(env.config)
                    records += run_tasks(env, factory, indices, seed, progress, diagnoses, video)
                else:  # a worker that dies raises BrokenProcessPool here instead of hanging
                    chunks = task_chunks(indices, workers)
                    traced = diagnoses is not None
                    jobs = [
                        pool.submit(
                            _run_chunk, env_id, n, objects_set, options, controller_factory, chunk, seed, traced, video
                        )
                        for chunk in chunks
                    ]
                    desc = f"{objects_set} N={n}"
                    with tqdm(total=len(indices), desc=desc, disable=not progress, leave=False) as bar:
                        for job, chunk in zip(jobs, chunks, strict=True):  # in task order, as one process gives them
                            chunk_records, chunk_diagnoses = job.result()
                            records += chunk_records
                            if diagnoses is not None:
                                diagnoses += chunk_diagnoses
                            bar.update(len(chunk))
                env.close()
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)
    return records


CHUNKS_PER_WORKER = 16
"""A cell's tasks are cut into this many jobs per worker, handed out as workers free up, so that
one worker's longer episodes do not leave the others idle at the end of the cell."""


def task_chunks(indices: Sequence[int], workers: int) -> list[list[int]]:
    """``indices`` in order, cut into at most ``workers * CHUNKS_PER_WORKER`` contiguous jobs of near-equal size."""
    jobs = min(len(indices), workers * CHUNKS_PER_WORKER)
    return [[int(i) for i in chunk] for chunk in np.array_split(np.asarray(indices), jobs)] if jobs else []


def _cell_env(env_id: str, n: int, objects_set: str, options: dict[str, object], video: str | None = None) -> object:
    """The test-split env of one (objects, N) cell (rendering frames when there is a ``video`` folder)."""
    render = {"render_mode": "rgb_array"} if video is not None else {}
    return sb3_mavsn.parallel_env(env_id, num_agents=n, split="test", objects=objects_set, **options, **render)


def _run_chunk(
    env_id: str,
    n: int,
    objects_set: str,
    options: dict[str, object],
    factory: Callable[[object], Controller],
    indices: list[int],
    seed: int,
    traced: bool,
    video: str | None = None,
) -> tuple[list[EpisodeRecord], list[EpisodeDiagnosis]]:
    """One worker's share of a cell (see :func:`evaluate`), with the diagnoses when ``traced``."""
    env = _cell_env(env_id, n, objects_set, options, video)
    diagnoses: list[EpisodeDiagnosis] = []
    try:
        traces = diagnoses if traced else None
        return run_tasks(env, factory(env.config), indices, seed, diagnoses=traces, video=video), diagnoses
    finally:
        env.close()


def run_tasks(
    env: object,
    controller: Controller,
    indices: Sequence[int],
    seed: int,
    progress: bool = False,
    diagnoses: list[EpisodeDiagnosis] | None = None,
    video: str | None = None,
) -> list[EpisodeRecord]:
    """One episode per task index (seed ``seed + index``) of a ``MAVSNParallelEnv``, with its optimal steps.

    :param diagnoses: when given, the env traces every episode and each one's diagnosis is appended.
    :param video: a folder that gets each episode's video (the env must render ``rgb_array`` frames).
    """
    config = env.config  # type: ignore[attr-defined]
    if video is not None and env.render_mode != "rgb_array":  # type: ignore[attr-defined]
        raise ValueError("video needs an env made with render_mode='rgb_array'")
    if diagnoses is not None:
        env.enable_trace()  # type: ignore[attr-defined]
    n = config.num_agents
    records = []
    for index in tqdm(indices, desc=f"{config.objects} N={n}", disable=not progress, leave=False):
        task = env.tasks[index]  # type: ignore[attr-defined]
        if video is None:
            success, steps = run_episode(env, controller, index, seed + index)
        else:
            with VideoWriter(os.path.join(video, episode_video_name(config.objects, n, index))) as writer:
                success, steps = run_episode(env, controller, index, seed + index, writer.add)
        if diagnoses is not None:
            diagnoses.append(diagnose(env.trace))  # type: ignore[attr-defined]
        scene = load_scene(config.family, task.scene)
        best = optimal_steps(scene, task.targets, task.starts[:n], config.resolution, config.resolution)
        records.append(EpisodeRecord(config.objects, n, index, task.scene, len(task.targets), success, steps, best))
    return records


def summarise(records: Sequence[EpisodeRecord], agents: Sequence[int]) -> dict[str, dict[int, dict[str, float]]]:
    """SR, SPL and EI (fractions) per objects set and N: NaN for a cell without episodes, and EI
    NaN too when some of its tasks have no N = 1 episode (kept cells may come without it)."""
    out: dict[str, dict[int, dict[str, float]]] = {}
    for objects_set in sorted({r.objects for r in records}):
        rows = [r for r in records if r.objects == objects_set]
        single = {r.task_index: r for r in rows if r.num_agents == 1}
        out[objects_set] = {}
        for n in agents:
            cell = [r for r in rows if r.num_agents == n]
            if not cell:
                out[objects_set][n] = {**dict.fromkeys(("SR", "SPL", "EI"), float("nan")), "episodes": 0}
                continue
            paired = n > 1 and all(r.task_index in single for r in cell)
            ones = [single[r.task_index] for r in cell] if paired else []
            out[objects_set][n] = {
                "SR": success_rate([r.success for r in cell]),
                "SPL": spl([r.success for r in cell], [r.optimal for r in cell], [r.steps for r in cell]),
                "EI": float("nan")
                if not paired
                else efficiency_improvement(
                    [r.success for r in cell],
                    [r.steps for r in cell],
                    [o.success for o in ones],
                    [o.steps for o in ones],
                ),
                "episodes": len(cell),
            }
    return out


def markdown_table(summary: dict[str, dict[int, dict[str, float]]], method: str) -> str:
    """The paper's Table I layout: SR, SPL, EI (%) per N, one row per objects set."""
    return comparison_table([(method, summary)])


def comparison_table(methods: Sequence[tuple[str, dict[str, dict[int, dict[str, float]]]]]) -> str:
    """One Table I for several methods: rows grouped by objects set, methods in the given order.

    :raises ValueError: if the methods were evaluated for different numbers of agents.
    """
    agents = sorted(next(iter(methods[0][1].values())))
    for method, summary in methods:
        for objects_set, cells in summary.items():
            if sorted(cells) != agents:
                raise ValueError(
                    f"{method} ({objects_set}) has N = {sorted(cells)}; expected N = {agents} as the first"
                )
    lines = table_header(agents)

    def pct(value: float) -> str:
        return "-" if math.isnan(value) else f"{100 * value:.2f}"

    objects_sets = list(dict.fromkeys(o for _, summary in methods for o in summary))
    for objects_set in objects_sets:
        for method, summary in methods:
            if objects_set in summary:
                cells = summary[objects_set]
                values = " | ".join(
                    f"{pct(cells[n]['SR'])} | {pct(cells[n]['SPL'])} | {pct(cells[n]['EI'])}" for n in agents
                )
                lines.append(f"| {objects_set.capitalize()} objects | {method} | {values} |")
    return "\n".join(lines)


def table_header(agents: Sequence[int]) -> list[str]:
    """The two header lines of the paper's layout: SR, SPL, EI per N."""
    head = "| Testing setting | Method | " + " | ".join(f"N={n} SR | N={n} SPL | N={n} EI" for n in agents) + " |"
    return [head, "|---|---|" + "---:|" * (3 * len(agents))]


def load_summary(path: str) -> tuple[str, dict[str, dict[int, dict[str, float]]]]:
    """The method name and summary of a ``results.json`` (or of the one in folder ``path``).

    :raises ValueError: for a missing file or one that is not a results file of this command.
    """
    if os.path.isdir(path):
        path = os.path.join(path, "results.json")
    if not os.path.isfile(path):
        raise ValueError(f"results file {path!r} does not exist")
    try:
        body = json.loads(Path(path).read_text())
        method = str(body["meta"]["method"])
        summary = {
            objects: {int(n): {k: (math.nan if v is None else v) for k, v in cell.items()} for n, cell in cells.items()}
            for objects, cells in body["summary"].items()
        }
    except (json.JSONDecodeError, KeyError, TypeError, ValueError, AttributeError) as exc:
        raise ValueError(f"results file {path!r} is not a results.json of sb3_mavsn.evaluate: {exc}") from None
    return method, summary


def write_results(folder: str, records: Sequence[EpisodeRecord], summary: dict, meta: dict) -> None:
    """``results.csv`` and ``results.json`` in ``folder`` (created), written atomically."""
    os.makedirs(folder, exist_ok=True)
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(EpisodeRecord.__dataclass_fields__))
    writer.writeheader()
    for r in records:
        writer.writerow(asdict(r))
    atomic_write_bytes(os.path.join(folder, "results.csv"), buffer.getvalue().encode())
    finite = {
        objects: {str(n): {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in cell.items()}
                  for n, cell in cells.items()}
        for objects, cells in summary.items()
    }  # fmt: skip
    body = {"meta": meta, "summary": finite, "episodes": [asdict(r) for r in records]}
    atomic_write_bytes(os.path.join(folder, "results.json"), json.dumps(body, indent=1, allow_nan=False).encode())


def method_spec(slug: str, env_id: str, overrides: dict[str, object]) -> tuple[ControllerSpec, dict[str, object]]:
    """What drives the agents of the registered method ``slug`` on ``env_id``'s suite (its shipped
    weights or controller), and its env options with ``overrides`` on top.

    :raises ValueError: for an unknown method, an id that is no suite's, or a method the package
        cannot run there (no weights shipped, or not built yet).
    """
    from sb3_mavsn.methods import method, suite_of  # sb3_mavsn.methods builds on this module

    entry, suite = method(slug), suite_of(env_id)
    spec = entry.spec(suite, overrides)
    if spec is None:
        raise ValueError(f"--method {slug!r} cannot run on {env_id}: {entry.missing(suite)}")
    return spec, {**entry.options, **overrides}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m sb3_mavsn.evaluate", description=__doc__.splitlines()[0])
    parser.add_argument(
        "--controller", choices=sorted(CONTROLLERS), default=None, help="reference controller (default frontier)"
    )
    parser.add_argument(
        "--model",
        default=None,
        help=f"a policy .pt, a trained PPO/A2C .zip or {PRETRAINED!r} (the shipped policy); not --controller",
    )
    parser.add_argument(
        "--method",
        default=None,
        metavar="SLUG",
        help="a registered method (sb3_mavsn.methods) with its shipped weights and env options for --env's suite",
    )
    parser.add_argument(
        "--trust-model",
        action="store_true",
        help="with a --model .zip: load it with SB3's loader, which unpickles it and can run code from it",
    )
    parser.add_argument(
        "--compare", nargs="+", metavar="RESULTS", help="print one table of earlier results (folders or results.json)"
    )
    parser.add_argument(
        "--deterministic", action="store_true", help="with --model or a learned --method: argmax actions, not sampled"
    )
    parser.add_argument("--env", default="MAVSN-v0", help="registered id (default MAVSN-v0)")
    parser.add_argument("--agents", type=int, nargs="+", default=[1, 2, 3], help="numbers of agents N")
    parser.add_argument("--objects", nargs="+", default=["known"], choices=["known", "unknown"])
    parser.add_argument("--episodes", type=int, default=50, help="tasks per (objects, N) cell")
    parser.add_argument(
        "--tasks",
        type=int,
        nargs="+",
        default=None,
        metavar="INDEX",
        help="run these test-task indices instead of --episodes evenly spaced ones (same episodes as in a full run)",
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workers", type=int, default=1, help="processes the tasks are split over (same results as 1)")
    parser.add_argument("--out", default=None, help="results folder (default runs/eval/<method>-<env>)")
    parser.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE", help="env options, e.g. sharing=central")
    parser.add_argument(
        "--diagnose", action="store_true", help="also classify why episodes fail: a table and diagnosis.json"
    )
    parser.add_argument(
        "--video",
        default=None,
        metavar="DIR",
        help="write one MP4 per episode there (top view above the agents' views)",
    )
    args = parser.parse_args(argv)
    if args.compare:
        print(comparison_table([load_summary(path) for path in args.compare]))
        return 0
    for n in args.agents:
        if not 1 <= n <= 5:
            raise ValueError(f"--agents {n} is out of range; expected 1..5")
    flags = ("model", "controller", "method")
    given = [f"--{flag} {getattr(args, flag)!r}" for flag in flags if getattr(args, flag) is not None]
    if len(given) > 1:
        raise ValueError(f"{' and '.join(given)} exclude each other; give one")
    if args.trust_model and args.model is None:
        raise ValueError("--trust-model applies to --model; no --model was given")
    options = parse_options(args.set)
    if not 1 <= args.workers <= 64:
        raise ValueError(f"--workers {args.workers} is out of range; expected 1..64")
    if args.method is not None:
        spec, options = method_spec(args.method, args.env, options)
        spec = replace(spec, deterministic=args.deterministic and spec.model is not None)
        method = args.method
    elif args.model is not None:
        spec = ControllerSpec(
            model=args.model,
            deterministic=args.deterministic,
            trust_model=args.trust_model,
            env_id=args.env,
            options=tuple(sorted(options.items())),
        )
        check_model_fits(spec.loaded_model(), args.env, **options)
        method = os.path.basename(args.model)
    else:
        spec = ControllerSpec(controller=args.controller)
        method = args.controller or "frontier"
    diagnoses: list[EpisodeDiagnosis] | None = [] if args.diagnose else None
    records = evaluate(
        args.env,
        spec,
        args.agents,
        args.objects,
        args.episodes,
        args.seed,
        workers=args.workers,
        diagnoses=diagnoses,
        video=args.video,
        tasks=args.tasks,
        **options,
    )
    summary = summarise(records, sorted(set(args.agents)))
    print(markdown_table(summary, method))
    folder = args.out or os.path.join("runs", "eval", f"{method}-{args.env}")
    meta = {"env": args.env, "method": method, "model": spec.model, "seed": args.seed, "options": options}
    if spec.model is not None:
        meta["deterministic"] = args.deterministic
    write_results(folder, records, summary, meta)
    print(f"\nwrote {os.path.join(folder, 'results.csv')} and results.json")
    if args.video is not None:
        print(f"wrote {len(records)} episode videos to {args.video}")
    if diagnoses is not None:
        print("\nWhy episodes fail\n\n" + cause_table(summarise_diagnoses(diagnoses)))
        write_diagnosis(folder, diagnoses, meta)
        print(f"\nwrote {os.path.join(folder, 'diagnosis.json')}")
    return 0


if __name__ == "__main__":
    sys.exit(run_cli(main))

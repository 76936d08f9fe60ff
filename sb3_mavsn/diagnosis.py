"""Why evaluation episodes fail: the causes of one traced episode, and their counts over many.

Pure functions of an :class:`~sb3_mavsn.envs.trace.EpisodeTrace` (``MAVSNParallelEnv.enable_trace``);
``python -m sb3_mavsn.evaluate --diagnose`` prints :func:`cause_table` and writes
``diagnosis.json`` (:func:`write_diagnosis`). The causes (docs/perception.md, "Why episodes fail"):

- each **wrong Found** (a Found after which the simulator found nothing), from what the agent's
  own labels claimed (:func:`false_found_kind`): ``wrong category`` when, for every target it
  claimed, at most half of the pixels it labelled as the target truly show that category (a
  Found with no claim counts here too); else, for the claim with the most true pixels, ``taken
  the same step`` when that target was findable but another agent found it first in the same
  step, ``too far`` when the true instances under those pixels are all at least the Found
  distance away, and ``too few pixels`` otherwise (a near instance with fewer than
  ``min_pixels`` pixels in view);
- each **target still unfound** at the end, the first of :data:`TARGET_CAUSES` that holds
  (:func:`target_cause`);
- per episode, the **map corruption** (own-map cells marking a target where none lies) and the
  **ground walked twice** (grid cells two or more agents stood on, of those any agent stood on)
  and the **moves back** (moves into a cell the same agent had stood on before, of all moves).
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass

from sb3_mavsn.atomic import atomic_write_bytes
from sb3_mavsn.envs.trace import AgentStep, EpisodeTrace
from sb3_mavsn.sim.simulator import FOUND_DISTANCE, Action

TARGET_CAUSES = ("never in view", "in view, never labelled", "labelled, never close", "close, no Found")
"""Why a target stayed unfound, in the order they are tested: no agent ever had an instance of it
with ``min_pixels`` ground-truth pixels in view; it was, but no agent's labels ever marked
``min_pixels`` of one instance's pixels as the target; they did, but a Found never would have
found it (never within the Found distance while seen enough); a Found would have found it at
some step, but none was issued then."""
FALSE_FOUND_KINDS = ("wrong category", "too far", "too few pixels", "taken the same step")
"""Kinds of wrong Found (see the module docstring)."""


@dataclass(frozen=True)
class EpisodeDiagnosis:
    """The causes of one episode's outcome."""

    objects: str
    num_agents: int
    task_index: int
    scene: int
    success: bool
    timeout: bool
    """Whether the step budget ran out."""
    steps: int
    unfound: dict[str, str]
    """Each target still unfound at the end -> its cause (one of :data:`TARGET_CAUSES`)."""
    false_founds: dict[str, int]
    """Wrong Founds of every kind of :data:`FALSE_FOUND_KINDS` (all agents)."""
    false_found_steps: int
    """Primitive steps in which at least one agent's Found found nothing."""
    map_corrupted: int
    """Cells of the agents' own maps (summed) marked with a target's class where no instance of it lies."""
    cells_walked: int
    """Grid cells at least one agent stood on."""
    cells_walked_by_several: int
    """Of those, the cells two or more agents stood on (ground the team covered twice)."""
    moves: int
    """Moves of all agents from one grid cell to another."""
    moves_back: int
    """Of those, the moves into a cell the same agent had stood on before."""


def is_false_found(step: AgentStep) -> bool:
    """Whether ``step`` is a Found after which the simulator found nothing."""
    return step.action == Action.FOUND and not step.found


def false_found_kind(step: AgentStep) -> str:
    """The kind (one of :data:`FALSE_FOUND_KINDS`) of a wrong Found.

    :raises ValueError: when ``step`` is no wrong Found.
    """
    if not is_false_found(step):
        raise ValueError(f"step {step.step} of agent {step.agent} is no wrong Found (action {step.action})")
    true = [c for c in step.claims if 2 * c.true > c.labelled]
    if not true:
        return "wrong category"
    claim = max(true, key=lambda c: c.true)
    if claim.target in step.findable:
        return "taken the same step"
    return "too far" if claim.distance >= FOUND_DISTANCE else "too few pixels"


def target_cause(steps: Sequence[AgentStep], target: str) -> str:
    """The first of :data:`TARGET_CAUSES` that explains why ``target`` stayed unfound in ``steps``."""
    if not any(target in s.in_view for s in steps):
        return TARGET_CAUSES[0]
    if not any(target in s.labelled for s in steps):
        return TARGET_CAUSES[1]
    if not any(target in s.findable for s in steps):
        return TARGET_CAUSES[2]
    return TARGET_CAUSES[3]


def diagnose(trace: EpisodeTrace) -> EpisodeDiagnosis:
    """The :class:`EpisodeDiagnosis` of a finished trace.

    :raises ValueError: for a trace of an episode that has not ended.
    """
    if not trace.finished:
        raise ValueError(f"the trace of task {trace.task_index} is not finished; diagnose it after the episode ends")
    wrong = [s for s in trace.steps if is_false_found(s)]
    kinds = [false_found_kind(s) for s in wrong]
    return EpisodeDiagnosis(
        objects=trace.objects,
        num_agents=trace.num_agents,
        task_index=trace.task_index,
        scene=trace.scene,
        success=trace.success,
        timeout=trace.truncated,
        steps=trace.episode_steps,
        unfound={t: target_cause(trace.steps, t) for t in trace.targets if t not in trace.found_by},
        false_founds={kind: kinds.count(kind) for kind in FALSE_FOUND_KINDS},
        false_found_steps=len({s.step for s in wrong}),
        map_corrupted=trace.map_corrupted,
        cells_walked=trace.cells_walked,
        cells_walked_by_several=trace.cells_walked_by_several,
        moves=trace.moves,
        moves_back=trace.moves_back,
    )


@dataclass(frozen=True)
class CellSummary:
    """Counts of causes over the episodes of one (objects, N) cell."""

    episodes: int
    failed: int
    timeout: int
    """Failed episodes that ran out of steps."""
    unfound_targets: dict[str, int]
    """Unfound targets of failed episodes per cause."""
    failed_by_cause: dict[str, int]
    """Failed episodes with at least one unfound target of each cause."""
    all_found_not_done: int
    """Failed episodes whose targets were all found."""
    false_founds: dict[str, int]
    """Wrong Founds per kind, all episodes."""
    false_found_steps: int
    """Primitive steps with a wrong Found, all episodes."""
    steps: int
    """Primitive steps, all episodes."""
    map_corrupted_failed: float | None
    """Mean map corruption of the failed episodes (``None``: none failed)."""
    map_corrupted_succeeded: float | None
    """Mean map corruption of the successful episodes (``None``: none succeeded)."""
    cells_walked: int
    """Grid cells walked by at least one agent, summed over the episodes."""
    cells_walked_by_several: int
    """Of those, the cells walked by two or more agents of the same episode."""
    moves: int
    """Moves from one grid cell to another, all agents and episodes."""
    moves_back: int
    """Of those, the moves into a cell the same agent had stood on before."""


def _mean(values: Sequence[int]) -> float | None:
    return sum(values) / len(values) if values else None


def summarise_diagnoses(diagnoses: Sequence[EpisodeDiagnosis]) -> dict[str, dict[int, CellSummary]]:
    """A :class:`CellSummary` per objects set and N (in the order the cells first appear)."""
    cells: dict[str, dict[int, list[EpisodeDiagnosis]]] = {}
    for d in diagnoses:
        cells.setdefault(d.objects, {}).setdefault(d.num_agents, []).append(d)
    return {objects: {n: _summarise_cell(by_n[n]) for n in sorted(by_n)} for objects, by_n in cells.items()}


def _summarise_cell(cell: Sequence[EpisodeDiagnosis]) -> CellSummary:
    failed = [d for d in cell if not d.success]
    causes = [c for d in failed for c in d.unfound.values()]
    return CellSummary(
        episodes=len(cell),
        failed=len(failed),
        timeout=sum(d.timeout for d in failed),
        unfound_targets={c: causes.count(c) for c in TARGET_CAUSES},
        failed_by_cause={c: sum(c in d.unfound.values() for d in failed) for c in TARGET_CAUSES},
        all_found_not_done=sum(not d.unfound for d in failed),
        false_founds={k: sum(d.false_founds[k] for d in cell) for k in FALSE_FOUND_KINDS},
        false_found_steps=sum(d.false_found_steps for d in cell),
        steps=sum(d.steps for d in cell),
        map_corrupted_failed=_mean([d.map_corrupted for d in failed]),
        map_corrupted_succeeded=_mean([d.map_corrupted for d in cell if d.success]),
        cells_walked=sum(d.cells_walked for d in cell),
        cells_walked_by_several=sum(d.cells_walked_by_several for d in cell),
        moves=sum(d.moves for d in cell),
        moves_back=sum(d.moves_back for d in cell),
    )


def _share(count: int, total: int) -> str:
    """``count (pct%)`` of ``total`` (``-`` for a share of nothing)."""
    return f"{count} ({100 * count / total:.1f}%)" if total else f"{count} (-)"


def cause_table(summary: dict[str, dict[int, CellSummary]]) -> str:
    """A Markdown table of :func:`summarise_diagnoses`, one column per (objects, N) cell: shares of
    the failed episodes for the episode causes (and the unfound targets), of the wrong Founds
    for their kinds, of all primitive steps for the steps with a wrong Found, and of the cells
    walked for those walked by several agents, and of the moves for those back onto an agent's
    own track."""
    cells = [(f"{objects} N={n}", cell) for objects, by_n in summary.items() for n, cell in by_n.items()]
    rows: dict[str, list[str]] = {}

    def row(name: str, value: Callable[[CellSummary], str]) -> None:
        rows[name] = [value(cell) for _, cell in cells]

    row("episodes", lambda c: str(c.episodes))
    row("failed episodes", lambda c: _share(c.failed, c.episodes))
    row("failed: timeout", lambda c: _share(c.timeout, c.failed))
    for cause in TARGET_CAUSES:
        row(
            f"failed: a target {cause}",
            lambda c, k=cause: f"{_share(c.failed_by_cause[k], c.failed)}; {c.unfound_targets[k]} targets",
        )
    row("failed: all found, not all Done", lambda c: _share(c.all_found_not_done, c.failed))
    row("wrong Founds", lambda c: str(sum(c.false_founds.values())))
    for kind in FALSE_FOUND_KINDS:
        row(f"wrong Found: {kind}", lambda c, k=kind: _share(c.false_founds[k], sum(c.false_founds.values())))
    row("steps with a wrong Found", lambda c: _share(c.false_found_steps, c.steps))
    row("map corrupted cells, mean per failed episode", lambda c: _number(c.map_corrupted_failed))
    row("map corrupted cells, mean per successful episode", lambda c: _number(c.map_corrupted_succeeded))
    row("cells walked by two or more agents", lambda c: _share(c.cells_walked_by_several, c.cells_walked))
    row("moves back onto the agent's own track", lambda c: _share(c.moves_back, c.moves))
    lines = ["| Cause | " + " | ".join(name for name, _ in cells) + " |", "|---|" + "---:|" * len(cells)]
    lines += [f"| {name} | " + " | ".join(values) + " |" for name, values in rows.items()]
    return "\n".join(lines)


def _number(value: float | None) -> str:
    return "-" if value is None else f"{value:.1f}"


def write_diagnosis(folder: str, diagnoses: Sequence[EpisodeDiagnosis], meta: dict) -> None:
    """``diagnosis.json`` (meta, summary, one diagnosis per episode) in ``folder`` (created), atomically."""
    os.makedirs(folder, exist_ok=True)
    summary = {
        objects: {str(n): asdict(cell) for n, cell in by_n.items()}
        for objects, by_n in summarise_diagnoses(diagnoses).items()
    }
    body = {"meta": meta, "summary": summary, "episodes": [asdict(d) for d in diagnoses]}
    atomic_write_bytes(os.path.join(folder, "diagnosis.json"), json.dumps(body, indent=1, allow_nan=False).encode())

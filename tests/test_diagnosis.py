"""Why episodes fail (``sb3_mavsn.diagnosis``): the classifier on hand-made traces, the summary and
its table, and ``evaluate --diagnose`` end to end (diagnosis.json's schema, results unchanged)."""

from __future__ import annotations

import json
import math
import pickle
from pathlib import Path

import pytest

from sb3_mavsn.cli import run_cli
from sb3_mavsn.diagnosis import (
    FALSE_FOUND_KINDS,
    TARGET_CAUSES,
    EpisodeDiagnosis,
    cause_table,
    diagnose,
    false_found_kind,
    summarise_diagnoses,
)
from sb3_mavsn.envs.trace import AgentStep, EpisodeTrace, FoundClaim
from sb3_mavsn.evaluate import ControllerSpec, evaluate, main
from sb3_mavsn.sim.simulator import Action

MOVE, FOUND = int(Action.MOVE_AHEAD), int(Action.FOUND)


def step(
    k: int,
    action: int = MOVE,
    found: tuple[str, ...] = (),
    findable: tuple[str, ...] = (),
    in_view: tuple[str, ...] = (),
    labelled: tuple[str, ...] = (),
    claims: tuple[FoundClaim, ...] = (),
    agent: int = 0,
) -> AgentStep:
    return AgentStep(k, agent, action, found, findable, in_view, labelled, claims)


def trace(*steps: AgentStep, targets: tuple[str, ...] = ("Fridge", "Mug"), found: tuple[str, ...] = ()) -> EpisodeTrace:
    return EpisodeTrace(
        "known",
        2,
        7,
        20,
        targets,
        10,
        steps=list(steps),
        truncated=True,
        episode_steps=len({s.step for s in steps}),
        found_by=dict.fromkeys(found, 0),
        finished=True,
    )


def test_each_unfound_target_gets_the_first_cause_that_holds() -> None:
    causes = {
        "never in view": [step(0), step(1, in_view=("Sofa",))],
        "in view, never labelled": [step(0, in_view=("Mug",)), step(1, in_view=("Mug",))],  # seen, mislabelled
        "labelled, never close": [step(0, in_view=("Mug",), labelled=("Mug",))],
        "close, no Found": [step(0, in_view=("Mug",), labelled=("Mug",), findable=("Mug",))],
    }
    assert tuple(causes) == TARGET_CAUSES
    for cause, steps in causes.items():
        d = diagnose(trace(*steps, found=("Fridge",)))
        assert d.unfound == {"Mug": cause} and d.timeout and not d.success


def test_a_found_on_another_category_is_wrong_category() -> None:
    mislabelled = FoundClaim("Mug", labelled=40, true=3, distance=0.4)  # 3 of 40 pixels really show a mug
    assert false_found_kind(step(0, FOUND, claims=(mislabelled,))) == "wrong category"
    assert false_found_kind(step(0, FOUND)) == "wrong category"  # nothing labelled near at all
    half = FoundClaim("Mug", labelled=40, true=20, distance=0.4)
    assert false_found_kind(step(0, FOUND, claims=(half,))) == "wrong category"  # no majority


def test_a_found_on_a_true_target_is_too_far_too_few_pixels_or_taken_the_same_step() -> None:
    far = FoundClaim("Mug", labelled=40, true=38, distance=1.3)
    assert false_found_kind(step(0, FOUND, claims=(far,))) == "too far"
    near = FoundClaim("Mug", labelled=12, true=12, distance=0.5)
    assert false_found_kind(step(0, FOUND, claims=(near,))) == "too few pixels"
    assert false_found_kind(step(0, FOUND, findable=("Mug",), claims=(near,))) == "taken the same step"
    wrong = FoundClaim("Fridge", labelled=90, true=0, distance=math.inf)
    assert false_found_kind(step(0, FOUND, claims=(wrong, far))) == "too far"  # the claim that is true counts
    with pytest.raises(ValueError, match="no wrong Found"):
        false_found_kind(step(3, FOUND, found=("Mug",)))


def test_an_unfinished_trace_is_an_error_naming_its_task() -> None:
    with pytest.raises(ValueError, match="task 7 is not finished"):
        diagnose(EpisodeTrace("known", 2, 7, 20, ("Mug",), 10))


def test_the_episode_counts_wrong_founds_by_kind_and_the_steps_they_take() -> None:
    far = FoundClaim("Mug", 40, 38, 1.3)
    steps = [
        step(0, FOUND, claims=(far,)),
        step(0, FOUND, claims=(FoundClaim("Mug", 40, 0, math.inf),), agent=1),
        step(1, FOUND, claims=(far,)),
        step(2, FOUND, found=("Fridge",), findable=("Fridge",)),
    ]
    d = diagnose(trace(*steps, found=("Fridge",)))
    assert d.false_founds == {"wrong category": 1, "too far": 2, "too few pixels": 0, "taken the same step": 0}
    assert d.false_found_steps == 2 and d.steps == 3
    assert pickle.loads(pickle.dumps(d)) == d  # diagnoses come back from evaluate's worker processes


def test_the_summary_counts_causes_of_failed_episodes_and_the_table_shows_them() -> None:
    failed = diagnose(trace(step(0, FOUND), step(1, in_view=("Mug",)), found=("Fridge",)))
    won = EpisodeDiagnosis(
        "known", 2, 8, 21, True, False, 10, {}, dict.fromkeys(FALSE_FOUND_KINDS, 0), 0, 3, 12, 3, 20, 5
    )
    stuck = EpisodeDiagnosis(
        "known", 2, 9, 22, False, True, 500, {}, dict.fromkeys(FALSE_FOUND_KINDS, 0), 0, 0, 8, 0, 10, 1
    )
    cell = summarise_diagnoses([failed, won, stuck])["known"][2]
    assert (cell.episodes, cell.failed, cell.timeout, cell.all_found_not_done) == (3, 2, 2, 1)
    assert cell.failed_by_cause["in view, never labelled"] == 1 and cell.unfound_targets["never in view"] == 0
    assert cell.false_founds["wrong category"] == 1 and cell.steps == 2 + 10 + 500
    assert cell.map_corrupted_succeeded == 3.0 and cell.map_corrupted_failed == 0.0
    table = cause_table({"known": {2: cell}})
    assert "| failed: a target in view, never labelled | 1 (50.0%); 1 targets |" in table
    assert "| wrong Found: wrong category | 1 (100.0%) |" in table
    assert "| cells walked by two or more agents | 3 (15.0%) |" in table  # the hand-made trace walked none
    assert "| moves back onto the agent's own track | 6 (20.0%) |" in table


def test_evaluate_diagnose_writes_diagnosis_json_and_leaves_the_results_alone(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["--controller", "frontier", "--agents", "2", "--episodes", "2", "--set", "codec=raw", "max_steps=40"]
    assert run_cli(main, [*argv, "--out", str(tmp_path / "plain")]) == 0
    assert run_cli(main, [*argv, "--out", str(tmp_path / "diag"), "--diagnose"]) == 0
    out = capsys.readouterr().out
    assert "Why episodes fail" in out and "| Cause | known N=1 | known N=2 |" in out
    plain, diag = (json.loads((tmp_path / d / "results.json").read_text()) for d in ("plain", "diag"))
    assert diag == plain
    assert not (tmp_path / "plain" / "diagnosis.json").exists()
    body = json.loads((tmp_path / "diag" / "diagnosis.json").read_text())
    assert body["meta"] == plain["meta"] and set(body["summary"]["known"]) == {"1", "2"}
    assert set(body["summary"]["known"]["2"]["false_founds"]) == set(FALSE_FOUND_KINDS)
    assert len(body["episodes"]) == 4
    for episode, record in zip(body["episodes"], plain["episodes"], strict=True):
        assert set(episode) == set(EpisodeDiagnosis.__dataclass_fields__)
        assert (episode["num_agents"], episode["task_index"]) == (record["num_agents"], record["task_index"])
        assert episode["success"] == record["success"] and episode["steps"] == record["steps"]
        assert set(episode["unfound"].values()) <= set(TARGET_CAUSES)


def test_worker_processes_give_the_diagnoses_of_one() -> None:
    one: list[EpisodeDiagnosis] = []
    two: list[EpisodeDiagnosis] = []
    options = {"codec": "raw", "max_steps": 20}
    spec = ControllerSpec(controller="frontier")
    records = evaluate("MAVSN-v0", spec, [1], episodes=2, progress=False, diagnoses=one, **options)
    assert evaluate("MAVSN-v0", spec, [1], episodes=2, progress=False, workers=2, diagnoses=two, **options) == records
    assert one == two and len(one) == len(records) == 2

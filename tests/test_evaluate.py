"""Reference controllers and the evaluate command: table layout, files, determinism, bad input."""

from __future__ import annotations

import json
import math
import os
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

import pytest

import sb3_mavsn
from sb3_mavsn import evaluate, models
from sb3_mavsn.cli import run_cli
from sb3_mavsn.controllers import FrontierController, action_probabilities, make_controller
from sb3_mavsn.envs.config import EnvConfig
from sb3_mavsn.evaluate import (
    ControllerSpec,
    EpisodeRecord,
    PolicyController,
    chosen_tasks,
    main,
    summarise,
    task_indices,
    write_results,
)
from sb3_mavsn.processes import torch_threads

FAST = ["--set", "codec=raw"]


def test_task_indices_spread_over_the_set() -> None:
    assert task_indices(100, 5) == [0, 25, 50, 74, 99]
    assert task_indices(3, 10) == [0, 1, 2]
    with pytest.raises(ValueError, match="episodes"):
        task_indices(10, 0)


def test_chosen_tasks_are_sorted_once_each_and_in_the_set() -> None:
    assert chosen_tasks([7, 2, 7], 10) == [2, 7]
    for bad, named in (([10], "task index 10"), ([-1], "task index -1"), ([], "empty"), ([1.5], "1.5")):
        with pytest.raises(ValueError, match=named):
            chosen_tasks(bad, 10)


def test_chosen_tasks_give_the_episodes_of_a_whole_run() -> None:
    spec = ControllerSpec(controller="frontier")
    whole = evaluate.evaluate("MAVSN-v0", spec, [2], episodes=3, seed=4, progress=False, codec="raw")
    middle = sorted({r.task_index for r in whole})[1]
    chosen = evaluate.evaluate("MAVSN-v0", spec, [2], seed=4, progress=False, tasks=[middle], codec="raw")
    assert chosen == [r for r in whole if r.task_index == middle] and len(chosen) == 2  # N = 1 and 2


def test_evaluate_a_registered_method_on_chosen_tasks(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["--method", "frontier", "--agents", "1", "--tasks", "3", "--out", str(tmp_path), *FAST]
    assert run_cli(main, argv) == 0
    assert "| Known objects | frontier |" in capsys.readouterr().out
    data = json.loads((tmp_path / "results.json").read_text())
    assert [r["task_index"] for r in data["episodes"]] == [3]
    assert data["meta"]["options"]["segmentation"] == "learned"  # the method's options, --set on top
    assert data["meta"]["options"]["codec"] == "raw"


@pytest.mark.parametrize(
    ("argv", "named"),
    [
        (["--method", "telepathy"], "'telepathy'"),
        (["--method", "ours", "--model", "pretrained"], "--method 'ours' exclude"),
        (["--method", "ours", "--env", "MAVSN-OneRoom-v0"], "'MAVSN-OneRoom-v0'"),
        (["--method", "rgb-rl"], "not buildable yet"),
        (["--tasks", "99999"], "task index 99999"),
    ],
)
def test_bad_method_or_task_is_a_one_line_error(
    argv: list[str], named: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert run_cli(main, ["--agents", "1", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert named in err and "\n" not in err


def test_summary_uses_single_agent_runs_for_ei() -> None:
    records = [
        EpisodeRecord("known", 1, 0, 20, 1, True, 40, 10),
        EpisodeRecord("known", 1, 1, 21, 2, False, 500, 12),
        EpisodeRecord("known", 2, 0, 20, 1, True, 20, 8),
        EpisodeRecord("known", 2, 1, 21, 2, True, 30, 10),
    ]
    cell = summarise(records, [1, 2])["known"][2]
    assert cell["SR"] == 1.0
    assert cell["SPL"] == pytest.approx((8 / 20 + 10 / 30) / 2)
    assert cell["EI"] == pytest.approx((40 - 20) / 40)  # task 1 failed alone, so only task 0 counts


def test_summary_of_partial_records_leaves_what_it_cannot_compute_undefined() -> None:
    records = [EpisodeRecord("known", 2, 0, 20, 1, True, 20, 8), EpisodeRecord("known", 1, 3, 21, 1, True, 9, 9)]
    summary = summarise(records, [1, 2, 3])["known"]
    assert summary[2]["SR"] == 1.0 and math.isnan(summary[2]["EI"])  # task 0 has no N = 1 episode
    assert summary[1]["SR"] == 1.0 and summary[3]["episodes"] == 0
    assert all(math.isnan(summary[3][k]) for k in ("SR", "SPL", "EI"))


def test_frontier_needs_maps_and_subgoals() -> None:
    with pytest.raises(ValueError, match="observation='map'"):
        FrontierController(EnvConfig(observation="rgb"))
    with pytest.raises(ValueError, match="'greedy'"):
        make_controller("greedy", EnvConfig())


def test_evaluate_prints_the_table_and_writes_csv_and_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["--controller", "frontier", "--agents", "1", "2", "--episodes", "2", "--out", str(tmp_path), *FAST]
    assert run_cli(main, argv) == 0
    table = capsys.readouterr().out
    assert "| Known objects | frontier |" in table and "N=2 EI" in table
    data = json.loads((tmp_path / "results.json").read_text())
    assert set(data["summary"]["known"]) == {"1", "2"} and data["summary"]["known"]["1"]["EI"] is None
    rows = (tmp_path / "results.csv").read_text().strip().splitlines()
    assert len(rows) == 1 + 4 and rows[0].startswith("objects,num_agents,task_index")
    assert run_cli(main, [*argv[:-2], "--out", str(tmp_path / "again"), *FAST]) == 0
    again = json.loads((tmp_path / "again" / "results.json").read_text())
    assert again["episodes"] == data["episodes"]


@pytest.mark.parametrize(
    ("argv", "named"),
    [
        (["--agents", "6"], "6"),
        (["--env", "MAVSN-v9"], "'MAVSN-v9'"),
        (["--set", "sharing=telepathy"], "'telepathy'"),
        (["--set", "colour=red"], "colour"),
    ],
)
def test_bad_input_is_a_one_line_error(argv: list[str], named: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert run_cli(main, ["--episodes", "1", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert named in err and "\n" not in err


def test_evaluate_a_saved_model(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import gymnasium
    from stable_baselines3 import PPO

    from sb3_mavsn.policies import MAVSNPolicy

    path = tmp_path / "tiny.zip"
    PPO(MAVSNPolicy, gymnasium.make("MAVSN-v0"), n_steps=8, batch_size=8, seed=0).save(path)
    argv = ["--model", str(path), "--agents", "1", "--episodes", "1", "--out", str(tmp_path / "eval"), *FAST]
    assert run_cli(main, [*argv, "max_steps=30"]) == 0
    assert "| Known objects | tiny.zip |" in capsys.readouterr().out


@pytest.mark.parametrize("content", [None, b"not a zip file"])
def test_missing_or_corrupted_model_is_a_one_line_error(
    tmp_path: Path, content: bytes | None, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "model.zip"
    if content is not None:
        path.write_bytes(content)
    assert run_cli(main, ["--model", str(path), "--episodes", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert str(path) in err and "\n" not in err


def test_evaluate_the_shipped_policy(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["--model", "pretrained", "--agents", "1", "--episodes", "2", "--out", str(tmp_path), *FAST]
    assert run_cli(main, argv) == 0
    table = capsys.readouterr().out
    assert "| Testing setting | Method | N=1 SR | N=1 SPL | N=1 EI |" in table
    assert "| Known objects | pretrained |" in table


def test_a_model_on_an_id_with_other_observations_is_a_one_line_error(capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["--model", "pretrained", "--env", "MAVSN-Apartments-v0", "--agents", "1", "--episodes", "1"]
    assert run_cli(main, argv) == 2
    err = capsys.readouterr().err.strip()
    assert "(90, 16, 16)" in err and "(90, 24, 24)" in err and "\n" not in err


def test_a_model_with_other_actions_is_a_one_line_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A primitive-action model would otherwise run on the sub-goal env, choosing only cells 0..6."""
    import gymnasium
    from stable_baselines3 import PPO

    from sb3_mavsn.policies import MAVSNPolicy

    path = tmp_path / "primitive.zip"
    PPO(MAVSNPolicy, gymnasium.make("MAVSN-v0", action_mode="primitive"), n_steps=8, batch_size=8).save(path)
    assert run_cli(main, ["--model", str(path), "--agents", "1", "--episodes", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert "Discrete(7)" in err and "Discrete(256)" in err and "\n" not in err


def test_missing_shipped_policy_is_a_one_line_error(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    missing = tmp_path / "pretrained_ppo.pt"
    monkeypatch.setattr(models, "PRETRAINED_MODEL", missing)
    with pytest.raises(ValueError, match="shipped pretrained policy"):
        PolicyController("pretrained")
    assert run_cli(main, ["--model", "pretrained", "--episodes", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert str(missing) in err and "\n" not in err


def test_policy_actions_are_sampled_reproducibly_or_taken_as_argmax() -> None:
    env = sb3_mavsn.parallel_env("MAVSN-v0", num_agents=1, split="test")
    observation = env.reset(seed=0, options={"task_index": 0})[0]["agent_0"]
    sampled = PolicyController("pretrained")
    runs = []
    for _ in range(2):
        sampled.reset(7)
        runs.append([sampled.act(0, observation) for _ in range(20)])
    assert runs[0] == runs[1] and len(set(runs[0])) > 1  # the same seed, the same draws; not a constant
    argmax = PolicyController(sampled.model, deterministic=True)
    expected, _ = sampled.model.predict(observation, deterministic=True)
    assert {argmax.act(0, observation) for _ in range(3)} == {int(expected)}


@pytest.mark.parametrize("slug", ["ours", "ours-no-semmap"])  # the spatial policy and the dense one
def test_action_probabilities_equal_sb3s_distribution_bit_for_bit(slug: str) -> None:
    """The lean forward of evaluation must draw what SB3's get_distribution would."""
    import numpy as np
    import torch

    from sb3_mavsn.methods import method

    row = method(slug)
    policy = PolicyController(row.weights_for("rooms"), **row.options).model.policy
    env = sb3_mavsn.parallel_env("MAVSN-v0", num_agents=2, split="test", **row.options)
    observations = env.reset(seed=0, options={"task_index": 0})[0]
    observations.update(env.step({a: 0 for a in env.agents})[0])
    for observation in observations.values():
        copy = {key: value.copy() for key, value in observation.items()}  # obs_to_tensor reshapes in place
        with torch_threads(1), torch.no_grad():
            expected = policy.get_distribution(policy.obs_to_tensor(copy)[0]).distribution.probs[0].double().numpy()
            assert np.array_equal(action_probabilities(policy, observation), expected)


def test_policy_forward_runs_on_one_torch_thread_whatever_the_process_uses() -> None:
    """Evaluation in one process and in one-thread workers must draw the same actions."""
    import torch

    env = sb3_mavsn.parallel_env("MAVSN-v0", num_agents=1, split="test")
    observation = env.reset(seed=0, options={"task_index": 0})[0]["agent_0"]
    controllers = [PolicyController("pretrained"), PolicyController("pretrained", deterministic=True)]
    seen: list[int] = []
    with torch_threads(2):
        for controller in controllers:
            extractor = controller.model.policy.features_extractor
            hook = extractor.register_forward_pre_hook(lambda *_: seen.append(torch.get_num_threads()))
            controller.act(0, observation)
            hook.remove()
        assert seen == [1, 1] and torch.get_num_threads() == 2  # one thread inside, the process's count after


def test_compare_prints_one_table_of_earlier_results(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    records = [
        EpisodeRecord(objects, n, 0, 20, 1, True, 40 // n, 10) for objects in ("known", "unknown") for n in (1, 2)
    ]
    for method in ("random", "frontier"):
        write_results(str(tmp_path / method), records, summarise(records, [1, 2]), {"method": method})
    assert run_cli(main, ["--compare", str(tmp_path / "random"), str(tmp_path / "frontier" / "results.json")]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert [line.split(" | ")[:2] for line in lines[2:]] == [
        ["| Known objects", "random"],
        ["| Known objects", "frontier"],
        ["| Unknown objects", "random"],
        ["| Unknown objects", "frontier"],
    ]
    assert lines[2].endswith("| 100.00 | 25.00 | - | 100.00 | 50.00 | 50.00 |")
    single = [r for r in records if r.num_agents == 1]
    write_results(str(tmp_path / "one"), single, summarise(single, [1]), {"method": "one"})
    assert run_cli(main, ["--compare", str(tmp_path / "random"), str(tmp_path / "one")]) == 2
    assert "one (known) has N = [1]" in capsys.readouterr().err
    (tmp_path / "bad.json").write_text("{}")
    assert run_cli(main, ["--compare", str(tmp_path / "bad.json")]) == 2
    assert "bad.json" in capsys.readouterr().err


@pytest.mark.parametrize("spec", [ControllerSpec(controller="frontier"), ControllerSpec(model="pretrained")])
def test_two_workers_give_the_records_of_one(spec: ControllerSpec) -> None:
    one = evaluate.evaluate("MAVSN-v0", spec, [1, 2], episodes=3, seed=5, progress=False)
    two = evaluate.evaluate("MAVSN-v0", spec, [1, 2], episodes=3, seed=5, progress=False, workers=2)
    assert one == two and len(one) == 6


@pytest.mark.parametrize(("tasks", "workers"), [(200, 2), (7, 2), (3, 4), (17, 1), (0, 2)])
def test_task_chunks_cover_the_tasks_in_order_in_small_even_jobs(tasks: int, workers: int) -> None:
    indices = list(range(5, 5 + 3 * tasks, 3))
    chunks = evaluate.task_chunks(indices, workers)
    assert [i for chunk in chunks for i in chunk] == indices
    assert len(chunks) == min(tasks, workers * evaluate.CHUNKS_PER_WORKER)
    sizes = {len(chunk) for chunk in chunks}
    assert not chunks or (max(sizes) - min(sizes) <= 1 and min(sizes) >= 1)


def test_workers_must_be_positive() -> None:
    with pytest.raises(ValueError, match="workers is 0"):
        evaluate.evaluate("MAVSN-v0", ControllerSpec(), [1], episodes=1, workers=0)


class _DiesInTheWorker:
    """A controller factory whose worker process exits at once (as an out-of-memory kill would)."""

    def __call__(self, config: object) -> object:
        os._exit(3)


def test_a_worker_that_dies_is_an_error_not_a_hang() -> None:
    with pytest.raises(BrokenProcessPool):
        evaluate.evaluate("MAVSN-v0", _DiesInTheWorker(), [1], episodes=2, progress=False, workers=2)

"""The methods registry (sb3_mavsn.methods) and ``python -m sb3_mavsn.reproduce``: options, errors, tables, files."""

from __future__ import annotations

import csv
import json
import shlex
import shutil
import sys
from pathlib import Path

import pytest

import sb3_mavsn
from sb3_mavsn import methods, policies
from sb3_mavsn.cli import run_cli
from sb3_mavsn.controllers import CONTROLLERS
from sb3_mavsn.evaluate import EpisodeRecord
from sb3_mavsn.methods import METHODS, PACKAGE, SUITES, TABLES, check_suite, method, shipped_weights, table
from sb3_mavsn.models import PRETRAINED_MODEL
from sb3_mavsn.reproduce import METRICS, format_table, main, reproduce
from sb3_mavsn.training.train import build_parser

TINY = ["--episodes", "1", "--agents", "1", "2", "--objects", "known", "--set", "max_steps=20"]


def _package_with(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, **folders: Path) -> Path:
    """A stand-in package folder whose ``policies/weights/<folder>/`` hold the given weights files."""
    for folder, source in folders.items():
        target = tmp_path / "package" / shipped_weights(*folder.rsplit("_", 1))
        target.parent.mkdir(parents=True)
        shutil.copy(source, target)
    monkeypatch.setattr(methods, "PACKAGE", tmp_path / "package")
    return tmp_path / "package"


@pytest.fixture
def ours_on_rooms(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """``ours`` with rooms weights (the shipped pretrained policy), and no other method's weights."""
    return _package_with(tmp_path, monkeypatch, ours_rooms=PRETRAINED_MODEL)


def test_every_method_builds_the_env_its_options_name() -> None:
    distinct = {tuple(sorted(m.options.items())): m for m in METHODS.values()}
    for options, entry in distinct.items():
        env = sb3_mavsn.parallel_env(SUITES["rooms"], 1, split="test", **dict(options))
        reported = {key: getattr(env.config, key) for key, _ in options}
        env.close()
        assert reported == dict(options), entry.slug
        assert env.config.action_mode == entry.action_mode


def test_map_methods_run_in_the_papers_setting() -> None:
    for entry in METHODS.values():
        if entry.options.get("observation", "map") == "map":
            assert entry.options["segmentation"] == "learned" and entry.options["codec"] == "autoencoder", entry.slug


def test_every_entry_names_what_exists() -> None:
    for entry in METHODS.values():
        assert (entry.controller is None) != (entry.policy is None and entry.gap is None), entry.slug
        assert entry.controller is None or entry.controller in CONTROLLERS, entry.slug
        assert entry.policy is None or hasattr(policies, entry.policy), entry.slug
        command = entry.train_command("rooms")
        if command is not None:  # the recipe is a command line the training command accepts
            build_parser().parse_args(shlex.split(command)[3:])
    for entry in TABLES.values():
        check_suite(entry.suite)
        for slug in (*entry.rows, *(s for rows in entry.paper.values() for s in rows)):
            method(slug)


def test_weights_are_found_in_their_method_folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    package = _package_with(tmp_path, monkeypatch, central_rooms=PRETRAINED_MODEL)
    central = method("central")
    assert central.weights_for("rooms") == str(package / "policies/weights/central-rooms/pretrained_ppo.pt")
    assert central.weights_for("apartments") is None
    assert "no shipped apartments weights; train them with python -m sb3_mavsn.train --method central" in str(
        central.missing("apartments")
    )
    assert method("frontier").weights_for("rooms") is None and method("frontier").missing("rooms") is None


def test_every_shipped_weights_folder_is_a_trainable_method_on_a_suite_with_a_card() -> None:
    for folder in (PACKAGE / "policies" / "weights").iterdir():
        if folder.is_dir():
            slug, _, suite = folder.name.rpartition("-")
            assert method(slug).trainable and method(slug).weights_for(suite) == str(folder / PRETRAINED_MODEL.name)
            assert (folder / "MODEL_CARD.md").is_file() and f"`{slug}`" in (folder / "MODEL_CARD.md").read_text()
    for slug in ("rgb-rl", "rgb-sp-rl", "cordial-sync"):
        assert method(slug).missing("rooms").startswith("not buildable yet"), slug


@pytest.mark.parametrize(
    ("call", "named"),
    [
        (lambda: method("oursx"), "'oursx'; expected one of ['central'"),
        (lambda: table("table4"), "'table4'; expected one of ['table1', 'table2', 'table3', 'table3-apartments']"),
        (lambda: method("ours").weights_for("houses"), "'houses'; expected one of ['apartments', 'rooms']"),
    ],
)
def test_lookup_errors_are_one_line_naming_the_valid_ones(call: object, named: str) -> None:
    with pytest.raises(ValueError, match="unknown") as caught:
        call()  # type: ignore[operator]
    assert named in str(caught.value) and "\n" not in str(caught.value)


def test_rooms_weights_on_apartments_are_a_one_line_error(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    _package_with(tmp_path, monkeypatch, ours_apartments=PRETRAINED_MODEL)
    with pytest.raises(ValueError, match=r"ours: its apartments weights .* do not fit MAVSN-Apartments-v0") as caught:
        method("ours").spec("apartments")
    assert "16, 16" in str(caught.value) and "24, 24" in str(caught.value) and "\n" not in str(caught.value)


def test_bad_overrides_fail_before_any_episode_runs(ours_on_rooms: Path) -> None:
    with pytest.raises(ValueError, match="max_step"):
        reproduce(TABLES["table1"], [1], ["known"], episodes=1, progress=False, max_step=20)
    with pytest.raises(ValueError, match=r"ours: its rooms weights .* do not fit"):  # the spaces change
        reproduce(TABLES["table1"], [1], ["known"], episodes=1, progress=False, action_mode="primitive")


def test_paper_figures_match_the_tex_cells_checked_by_hand() -> None:
    assert TABLES["table1"].paper_cell("cordial-sync", "known", 3) == {"SR": 36.80, "SPL": 16.61, "EI": 38.81}
    assert TABLES["table2"].paper_cell("ours", "unknown", 5) == {"SR": 41.33, "SPL": 15.72, "EI": 40.99}
    assert TABLES["table3"].paper_cell("ours-no-hiedec", "unknown", 4) == {"SR": 42.39, "SPL": 15.66, "EI": 38.80}
    assert TABLES["table1"].paper_cell("random", "known", 1) == {"SR": 8.02, "SPL": 3.12, "EI": None}
    assert TABLES["table1"].paper_cell("frontier", "known", 1) is None  # ours, not the paper's
    ablation = TABLES["table3-apartments"]  # the paper has no ablation on RoboTHOR: no figures to borrow
    assert (ablation.suite, ablation.rows) == ("apartments", TABLES["table3"].rows)
    assert ablation.paper_cell("ours-no-sp", "known", 3) is None
    for entry in TABLES.values():  # every row parses to 15 figures, EI undefined at N = 1 only
        for objects, rows in entry.paper.items():
            for slug in rows:
                cells = [entry.paper_cell(slug, objects, n) for n in range(1, 6)]
                assert [c["EI"] is None for c in cells] == [True, False, False, False, False], (entry.name, slug)


def test_table1_prints_every_row_missing_ones_included() -> None:
    entry = TABLES["table1"]
    cells = {s: {"known": {"1": dict.fromkeys(METRICS)}} for s in entry.rows}
    text = format_table(entry, cells, [1])
    for slug in entry.rows:
        assert f"| Known objects | {method(slug).name} |" in text
    assert "| Known objects | RGB+IR | missing | missing | missing |" in text
    assert "| Known objects | Central* (paper) | 45.19 | 18.25 | - |" in text
    assert "Frontier (paper)" not in text
    assert "Cordial Sync (cordial-sync): missing, not buildable yet" in text


def test_reproduce_prints_the_table_and_writes_csv_json_and_figure(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], ours_on_rooms: Path
) -> None:
    out_dir = tmp_path / "out"
    assert run_cli(main, ["table3", *TINY, "--out", str(out_dir)]) == 0
    out = capsys.readouterr().out
    for slug in TABLES["table3"].rows:
        assert f"| Known objects | {method(slug).name} |" in out
        assert f"| Known objects | {method(slug).name} (paper) |" in out
    missing = [line for line in out.splitlines() if "| missing | missing |" in line]
    assert len(missing) == 3  # w/o SemMap., w/o SP., w/o HieDec.: no weights
    assert {p.name for p in out_dir.iterdir()} == {"table3.csv", "table3.json", "table3.png", "rows"}
    assert (out_dir / "table3.png").read_bytes().startswith(b"\x89PNG")
    with open(out_dir / "table3.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 4 * 2 * 3 and {r["method"] for r in rows} == set(TABLES["table3"].rows)


def test_reproduce_json_is_one_object_in_the_schema(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch, ours_on_rooms: Path
) -> None:
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # without matplotlib: no figure, a note on stderr
    assert run_cli(main, ["table3", *TINY, "--out", str(tmp_path), "--json"]) == 0
    captured = capsys.readouterr()
    assert "matplotlib is not installed" in captured.err and not (tmp_path / "table3.png").exists()
    body = json.loads(captured.out)
    assert body == json.loads((tmp_path / "table3.json").read_text())
    assert set(body) == {"table", "suite", "episodes", "seed", "cells"}
    assert (body["table"], body["suite"], body["episodes"], body["seed"]) == ("table3", "rooms", 1, 0)
    assert list(body["cells"]) == list(TABLES["table3"].rows)
    for slug, by_objects in body["cells"].items():
        assert list(by_objects) == ["known"] and list(by_objects["known"]) == ["1", "2"]
        for n, figures in by_objects["known"].items():
            assert set(figures) == set(METRICS)
            if slug != "ours" or n == "1":
                assert figures["EI"] is None
    ours = body["cells"]["ours"]["known"]["1"]
    assert 0 <= ours["SR"] <= 100 and 0 <= ours["SPL"] <= 100
    assert body["cells"]["ours-no-sp"]["known"]["2"] == {"SR": None, "SPL": None, "EI": None}


@pytest.mark.parametrize(
    ("argv", "named"),
    [
        (["table9"], "'table9'"),
        (["table3", "--agents", "6"], "--agents 6"),
        (["table3", "--episodes", "0"], "--episodes 0"),
        (["table3", "--set", "max_step=20"], "max_step"),
        (["table3", "--kept", "--rows", "ours"], "--kept"),
        (["table3", "--kept", "--fresh"], "--kept"),
    ],
)
def test_bad_input_is_a_one_line_error(argv: list[str], named: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert run_cli(main, argv) == 2
    err = capsys.readouterr().err.strip()
    assert named in err and "\n" not in err


def test_a_cell_key_names_the_segmenter_its_options_select() -> None:
    import hashlib

    from sb3_mavsn.perception.segmenters import LEARNED_WEIGHTS
    from sb3_mavsn.reproduce import cell_key

    def segmenter_sha(overrides: dict[str, object]) -> object:
        key = cell_key("rooms", "frontier", "known", 3, 200, 0, overrides)
        return key["networks_sha256"]["segmenter"]  # type: ignore[index]

    shipped = {name: hashlib.sha256(path.read_bytes()).hexdigest() for name, path in LEARNED_WEIGHTS.items()}
    assert segmenter_sha({}) == shipped["learned"]  # frontier's paper setting
    assert segmenter_sha({"segmentation": "oracle"}) == shipped["learned"]
    assert segmenter_sha({"segmentation": "learned-v2"}) == shipped["learned-v2"] != shipped["learned"]


def test_cells_are_kept_and_reused_only_for_the_same_settings(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch, ours_on_rooms: Path
) -> None:
    import sb3_mavsn.reproduce as reproduce_module

    assert run_cli(main, ["table3", *TINY, "--out", str(tmp_path)]) == 0
    first = capsys.readouterr().out
    kept_files = sorted((tmp_path / "rows" / "ours").iterdir())
    assert [p.name.rsplit("-", 1)[0] for p in kept_files] == ["known-N1", "known-N2"]
    kept = json.loads(kept_files[1].read_text())
    assert kept["key"]["method"] == "ours" and kept["key"]["agents"] == 2 and kept["key"]["episodes"] == 1
    assert len(kept["key"]["weights_sha256"]) == 64 and len(kept["records"]) == 1
    assert kept["timing"]["workers"] == 1 and kept["timing"]["seconds"] > 0  # beside the key, not in it
    assert kept["key"]["version"] == sb3_mavsn.__version__ and set(kept["key"]["networks_sha256"]) == {
        "segmenter",
        "codec",
    }
    calls: list[str] = []
    real = reproduce_module.evaluate
    monkeypatch.setattr(reproduce_module, "evaluate", lambda *a, **k: calls.append(a[0]) or real(*a, **k))
    assert run_cli(main, ["table3", *TINY, "--out", str(tmp_path)]) == 0
    captured = capsys.readouterr()
    assert calls == [] and captured.out == first  # every evaluated cell reused, and said so
    assert f"reused 2 of 2 cells of ours kept in {tmp_path / 'rows' / 'ours'} (same settings" in captured.err
    assert run_cli(main, ["table3", *TINY, "--out", str(tmp_path), "--seed", "1"]) == 0
    assert calls == ["MAVSN-v0"] * 2  # another seed: both cells evaluated again
    assert run_cli(main, ["table3", *TINY, "--out", str(tmp_path), "--seed", "1", "--fresh"]) == 0
    assert calls == ["MAVSN-v0"] * 4  # --fresh: evaluated again
    assert run_cli(main, ["table3", *TINY, "--out", str(tmp_path), "--seed", "1", "--rows", "ours"]) == 0
    assert calls == ["MAVSN-v0"] * 4  # a row named by --rows evaluates only the cells not kept
    assert run_cli(main, ["table3", *TINY, "--out", str(tmp_path), "--seed", "1", "--rows", "ours", "--fresh"]) == 0
    assert calls == ["MAVSN-v0"] * 6
    assert run_cli(main, ["table1", *TINY, "--out", str(tmp_path), "--seed", "1", "--rows", "frontier"]) == 0
    assert calls == ["MAVSN-v0"] * 8  # Table I on the same suite: ours reused from Table III, frontier evaluated
    assert "reused 2 of 2 cells of ours" in capsys.readouterr().err


def test_a_table_is_built_from_cells_kept_by_earlier_runs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import sb3_mavsn.reproduce as reproduce_module

    quick = ["--episodes", "2", "--set", "max_steps=20", "--out", str(tmp_path), "--json"]
    one = ["table1", "--rows", "frontier", "--objects", "known", *quick]
    assert run_cli(main, [*one, "--agents", "1", "2"]) == 0
    assert run_cli(main, [*one, "--agents", "3"]) == 0  # N = 1 reused for EI, N = 3 evaluated
    assert "reused 1 of 2 cells of frontier" in capsys.readouterr().err
    assert run_cli(main, ["table1", "--rows", "frontier", "--objects", "unknown", "--agents", "1", *quick]) == 0
    capsys.readouterr()
    calls: list[object] = []
    real = reproduce_module.evaluate
    monkeypatch.setattr(reproduce_module, "evaluate", lambda *a, **k: calls.append(a[1]) or real(*a, **k))
    table = ["table1", "--objects", "known", "unknown", "--agents", "1", "2", "3", *quick]
    assert run_cli(main, [*table, "--rows", "random"]) == 0
    body = json.loads(capsys.readouterr().out)
    assert len(calls) == 6 and "frontier" not in str(calls)  # frontier's kept cells shown, not evaluated
    frontier = body["cells"]["frontier"]
    assert all(frontier["known"][n]["SR"] is not None for n in "123")
    assert frontier["unknown"]["1"]["SR"] is not None and frontier["unknown"]["2"] == dict.fromkeys(METRICS)
    assert run_cli(main, [*table[:-1], "--rows", "random"]) == 0  # the text table: unevaluated cells say so
    unknown = [
        line for line in capsys.readouterr().out.splitlines() if line.startswith("| Unknown objects | Frontier |")
    ]
    assert len(unknown) == 1 and unknown[0].count("missing") == 6 and " - |" in unknown[0]  # N = 2, 3; EI at N = 1
    monkeypatch.setattr(reproduce_module, "evaluate", real)
    assert run_cli(main, [*table, "--rows", "frontier", "--fresh"]) == 0
    again = json.loads(capsys.readouterr().out)["cells"]["frontier"]
    assert again["known"] == frontier["known"] and again["unknown"]["1"] == frontier["unknown"]["1"]


def test_ei_at_a_new_n_pairs_with_the_kept_n1_cell(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import sb3_mavsn.reproduce as reproduce_module

    asked: list[tuple[int, str]] = []

    def episodes(
        env_id: str, spec: object, agents: list[int], objects: list[str], count: int, *_: object, single: bool = True,
        **options: object,
    ) -> list[EpisodeRecord]:  # fmt: skip
        assert not single  # one cell at a time: N = 1 is a cell of its own
        asked.append((agents[0], objects[0]))
        steps = {1: 40, 3: 20}[agents[0]]  # every task solved, three agents in half the steps
        return [EpisodeRecord(objects[0], agents[0], i, 0, 1, True, steps, 10) for i in range(count)]

    monkeypatch.setattr(reproduce_module, "evaluate", episodes)
    entry = table("table1")
    first = reproduce(entry, [1], ["known"], 4, folder=str(tmp_path), only=["frontier"], progress=False)
    assert asked == [(1, "known")] and first["frontier"]["known"]["1"]["SR"] == 100.0
    later = reproduce(entry, [3], ["known"], 4, folder=str(tmp_path), only=["frontier"], progress=False)
    assert asked == [(1, "known"), (3, "known")]  # N = 1 came from the kept cell
    assert later["frontier"]["known"]["3"] == {"SR": 100.0, "SPL": 50.0, "EI": 50.0}


def test_only_the_named_rows_are_evaluated(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import sb3_mavsn.reproduce as reproduce_module

    evaluated: list[str] = []
    real = reproduce_module.evaluate
    monkeypatch.setattr(reproduce_module, "evaluate", lambda *a, **k: evaluated.append(a[1]) or real(*a, **k))
    assert run_cli(main, ["table1", *TINY, "--out", str(tmp_path), "--rows", "frontier"]) == 0
    out = capsys.readouterr().out
    assert len(evaluated) == 2 and [p.name for p in (tmp_path / "rows").iterdir()] == ["frontier"]
    assert "| Known objects | Frontier | missing" not in out
    assert "| Known objects | Random sub-goal | missing | missing" in out
    assert "Random sub-goal (random-subgoal): missing, not evaluated in this run" in out
    assert run_cli(main, ["table1", *TINY, "--rows", "frontierx"]) == 2
    assert "row 'frontierx' is not in table1; expected some of ['random'" in capsys.readouterr().err


def test_kept_evaluates_nothing_and_shows_every_kept_cell(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import sb3_mavsn.reproduce as reproduce_module

    assert run_cli(main, ["table1", *TINY, "--out", str(tmp_path), "--rows", "frontier"]) == 0
    made = capsys.readouterr().out
    evaluated: list[str] = []
    monkeypatch.setattr(reproduce_module, "evaluate", lambda *a, **k: evaluated.append(a[1]))
    assert run_cli(main, ["table1", *TINY, "--out", str(tmp_path), "--kept"]) == 0
    shown = capsys.readouterr().out
    assert evaluated == []
    frontier = [line for line in made.splitlines() if "| Frontier |" in line]
    assert frontier and all(line in shown for line in frontier)
    assert "| Known objects | Random sub-goal | missing | missing" in shown
    assert "Random sub-goal (random-subgoal): missing, no cell kept with these settings (--kept" in shown


RESULTS = Path(__file__).resolve().parents[1] / "docs" / "results"


def _kept_result_files() -> list[Path]:
    return sorted(RESULTS.glob("**/rows/*/*.json"))  # <suite>/rows and <setting>/<suite>/rows


@pytest.mark.parametrize("path", _kept_result_files(), ids=lambda p: str(p.relative_to(RESULTS)))
def test_results_kept_in_the_repository_were_made_with_the_shipped_weights(path: Path) -> None:
    """A cell behind the README's tables goes stale when a method's weights, the segmenter or the
    codec change (its key no longer matches, so ``reproduce --kept`` stops showing it)."""
    from sb3_mavsn.methods import method
    from sb3_mavsn.reproduce import cell_key

    body = json.loads(path.read_text())
    key = body["key"]
    assert path.parts[-4] == key["suite"] and path.parts[-2] == key["method"]
    row_options = json.loads(json.dumps(dict(method(key["method"]).options), default=str))
    overrides = {
        k: v for k, v in key["options"].items() if row_options.get(k, object()) != v
    }  # e.g. --set planner_obstacles=centres
    assert bool(overrides) == (path.parts[-5] != "results"), "cells made with --set belong in a folder of their own"
    expected = cell_key(
        key["suite"], key["method"], key["objects"], key["agents"], key["episodes"], key["seed"], overrides
    )
    assert key == expected
    records = [EpisodeRecord(**r) for r in body["records"]]
    assert len(records) == key["episodes"]
    assert {(r.objects, r.num_agents) for r in records} == {(key["objects"], key["agents"])}

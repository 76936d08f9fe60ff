"""The command-line entry points: outputs, and bad input as a one-line error with exit code 2."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import cv2
import pytest

from sb3_mavsn.bench import main as bench_main
from sb3_mavsn.cli import run_cli
from sb3_mavsn.comm.__main__ import main as comm_main
from sb3_mavsn.perception.__main__ import main as perception_main
from sb3_mavsn.scenes.__main__ import main as scenes_main
from sb3_mavsn.scenes.__main__ import summary


def test_show_writes_a_picture_of_the_scene(tmp_path: Path) -> None:
    out = tmp_path / "room.png"
    assert run_cli(scenes_main, ["show", "rooms", "3", "--out", str(out), "--task", "train", "known", "0"]) == 0
    image = cv2.imread(str(out))
    assert image is not None and image.shape[0] > 100 and image.shape[1] > 100


@pytest.mark.parametrize(
    ("argv", "named"),
    [
        (["show", "houses", "1", "--out", "x.png"], "'houses'"),
        (["show", "rooms", "120", "--out", "x.png"], "120"),
        (["show", "rooms", "1", "--out", "/no/such/folder/x.png"], "/no/such/folder"),
        (["show", "rooms", "25", "--out", "x.png", "--task", "test", "known", "999"], "999"),
    ],
)
def test_bad_input_is_one_line_and_exit_code_2(argv: list[str], named: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert run_cli(scenes_main, argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error:") and named in err and "\n" not in err


def test_unknown_benchmark_name_is_rejected(capsys: pytest.CaptureFixture[str]) -> None:
    assert run_cli(bench_main, ["gpu"]) == 2
    assert "'gpu'" in capsys.readouterr().err


def test_summary_counts_match_the_suites() -> None:
    data = summary()
    rooms, apartments = data["families"]["rooms"], data["families"]["apartments"]
    assert (rooms["train"]["scenes"], rooms["test"]["scenes"]) == (80, 40)
    assert rooms["train"]["tasks"] == {"known": 7900}
    assert rooms["test"]["tasks"] == {"known": 2000, "unknown": 2000}
    assert apartments["test"]["tasks"] == {"known": 743, "unknown": 742}
    assert data["catalog_categories"] >= 60
    assert all(0 < s["categories"] <= data["catalog_categories"] for f in data["families"].values() for s in f.values())


def test_module_entry_point_runs() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "sb3_mavsn.scenes", "show", "rooms", "-1", "--out", "x.png"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 2 and "-1" in proc.stderr and "Traceback" not in proc.stderr


@pytest.mark.parametrize(
    ("main", "argv", "named"),
    [
        (perception_main, ["train", "--frames", "many"], "'many' is not an integer; expected a positive integer"),
        (perception_main, ["train", "--workers", "0"], "0 is not a positive integer"),
        (perception_main, ["eval", "--seed", "1.5"], "'1.5' is not an integer; expected a seed"),
        (perception_main, ["train", "--agents-in-view", "half"], "'half' is not a number"),
        (comm_main, ["train", "--steps", "x"], "'x' is not an integer; expected a positive integer"),
    ],
)
def test_bad_numbers_on_the_command_line_name_the_text_and_what_was_expected(
    main, argv: list[str], named: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit):
        main(argv)
    assert named in capsys.readouterr().err

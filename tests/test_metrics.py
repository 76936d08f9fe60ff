"""SR, SPL and EI on hand-computed cases."""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest

from sb3_mavsn.metrics import efficiency_improvement, efficiency_ratios, spl, success_rate


def test_success_rate_is_the_fraction_of_successes() -> None:
    assert success_rate([True, False, True, True]) == 0.75
    with pytest.raises(ValueError, match="empty"):
        success_rate([])


def test_spl_weights_successes_by_optimal_over_actual_length() -> None:
    # task 1: success, L=10, D=20 -> 0.5; task 2: failure -> 0; task 3: success, D < L -> 1.
    assert spl([True, False, True], [10, 8, 6], [20, 8, 4]) == pytest.approx((0.5 + 0 + 1) / 3)


def test_spl_rejects_mismatched_or_non_positive_lengths() -> None:
    with pytest.raises(ValueError, match="differ in length"):
        spl([True], [1, 2], [1])
    with pytest.raises(ValueError, match="positive"):
        spl([True], [0], [3])


def test_ei_averages_over_tasks_both_solved() -> None:
    # Both solved: tasks 0 ((40-10)/40 = 0.75) and 2 ((20-30)/20 = -0.5); task 1 only the team, task 3 neither.
    ei = efficiency_improvement([True, True, True, False], [10, 5, 30, 9], [True, False, True, False], [40, 50, 20, 9])
    assert ei == pytest.approx((0.75 - 0.5) / 2)


def test_ei_is_nan_when_no_task_is_solved_by_both() -> None:
    assert math.isnan(efficiency_improvement([True], [3], [False], [5]))


def test_ei_ratios_are_the_terms_of_its_mean_in_task_order() -> None:
    # Both solved: tasks 0 ((40-10)/40) and 2 ((20-30)/20); a team 10x slower on task 3 gives -9.
    team = ([True, True, True, True], [10, 5, 30, 50])
    lone = ([True, False, True, True], [40, 50, 20, 5])
    assert efficiency_ratios(*team, *lone).tolist() == pytest.approx([0.75, -0.5, -9.0])
    assert efficiency_improvement(*team, *lone) == pytest.approx((0.75 - 0.5 - 9.0) / 3)
    assert efficiency_ratios([False], [3], [True], [5]).size == 0
    with pytest.raises(ValueError, match="differ in length"):
        efficiency_ratios([True], [3, 4], [True], [5])


def test_the_reading_ei_example_in_the_docs_prints_what_it_says(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    # docs/methods.md reads the kept rooms cells with efficiency_ratios; its last line says what it prints.
    root = Path(__file__).resolve().parents[1]
    section = (root / "docs" / "methods.md").read_text().split("## Reading EI", 1)[1]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)  # type: ignore[union-attr]
    expected = code.strip().splitlines()[-1].removeprefix("# ")
    monkeypatch.chdir(root)
    exec(compile(code, "docs/methods.md", "exec"), {"__name__": "reading_ei"})
    assert capsys.readouterr().out.strip() == expected

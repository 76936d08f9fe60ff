"""The MiniWorld yardstick says what to install when MiniWorld is missing."""

from __future__ import annotations

import sys

import pytest

from sb3_mavsn.benchmarks.sim import miniworld_steps_per_second


def test_missing_miniworld_says_what_to_install(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "pyglet", None)  # as on a machine without MiniWorld
    with pytest.raises(ModuleNotFoundError, match="pip install miniworld"):
        miniworld_steps_per_second(steps=1)

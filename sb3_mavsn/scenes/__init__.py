"""Scene suites: the object catalog, the ``rooms`` and ``apartments`` families and their tasks.

>>> from sb3_mavsn.scenes import load_scene, load_task_set
>>> scene = load_scene("rooms", 0)
>>> tasks = load_task_set("rooms", "test", "unknown")

The names below load lazily: the generators need the renderer (to check findability), and
the renderer needs this package's catalog, so importing ``sb3_mavsn.scenes.catalog`` must
not pull in the generators.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "FAMILIES": "families",
    "FamilySpec": "families",
    "family_spec": "families",
    "load_scene": "families",
    "scene_split": "families",
    "Scene": "model",
    "scene_from_json": "model",
    "TASK_SET_SIZES": "tasks",
    "Task": "tasks",
    "load_task_set": "tasks",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f"{__name__}.{_EXPORTS[name]}"), name)

"""Scene suites: the ``rooms`` and ``apartments`` families, their generators, validity checks and
frozen task sets. They sit above the simulator (the generators check findability by rendering);
the world model they are built from lives in :mod:`sb3_mavsn.world`.

>>> from sb3_mavsn.scenes import load_scene, load_task_set
>>> scene = load_scene("rooms", 0)
>>> tasks = load_task_set("rooms", "test", "unknown")
"""

from __future__ import annotations

from sb3_mavsn.scenes.families import FAMILIES, FamilySpec, family_spec, load_scene, scene_split
from sb3_mavsn.scenes.tasks import TASK_SET_SIZES, Task, load_task_set
from sb3_mavsn.world.model import Scene, scene_from_json

__all__ = [
    "FAMILIES",
    "TASK_SET_SIZES",
    "FamilySpec",
    "Scene",
    "Task",
    "family_spec",
    "load_scene",
    "load_task_set",
    "scene_from_json",
    "scene_split",
]

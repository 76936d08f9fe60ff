"""Scene suites: the object catalog, the ``rooms`` and ``apartments`` families and their tasks.

>>> from sb3_mavsn.scenes import load_scene, load_task_set
>>> scene = load_scene("rooms", 0)
>>> tasks = load_task_set("rooms", "test", "unknown")
"""

from sb3_mavsn.scenes.families import FAMILIES, FamilySpec, family_spec, load_scene, scene_split
from sb3_mavsn.scenes.model import Scene, scene_from_json
from sb3_mavsn.scenes.tasks import TASK_SET_SIZES, Task, load_task_set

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

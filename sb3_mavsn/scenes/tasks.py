"""Navigation tasks and the frozen, published task sets.

A task is a scene, ``M`` = 1..5 target categories (each with at least one instance in the
scene) and five distinct reachable start poses (horizon 0, random yaw); ``N`` agents use the
first ``N``. Sizes follow the paper: rooms 7,900 train / 4,000 test, apartments 5,940 train /
1,485 test. Test tasks are split into a known-objects set (targets drawn from
``KNOWN_TARGETS``) and an unknown-objects set (targets drawn from ``UNKNOWN_TARGETS``, never a
training target), half each (apartments: 743 known, 742 unknown). Training tasks use known
targets only. Task ``i`` of a set uses scene ``i mod S`` of the split's ``S`` scenes and
``M = 1 + (i div S) mod 5``, so scenes and task sizes are balanced.

The sets are generated once by :func:`generate_task_set` and frozen as gzipped JSON in the
suite folder (``envs/tasks/``, installed as ``sb3_mavsn.suite``); :func:`load_task_set`
reads the frozen file, and a test pins each file's checksum. Changing a generator means a
new id version, never silently new tasks.
"""

from __future__ import annotations

import gzip
import hashlib
import importlib.resources
import json
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from sb3_mavsn.atomic import atomic_write_bytes
from sb3_mavsn.scenes.families import FAMILIES, family_spec, load_scene
from sb3_mavsn.sim.navgrid import YAWS, reachable_mask
from sb3_mavsn.world.categories import KNOWN_TARGETS, UNKNOWN_TARGETS
from sb3_mavsn.world.pose import Pose

MAX_TARGETS = 5
NUM_STARTS = 5
OBJECT_SETS = ("known", "unknown")
TASK_SET_SIZES: dict[tuple[str, str, str], int] = {
    ("rooms", "train", "known"): 7900,
    ("rooms", "test", "known"): 2000,
    ("rooms", "test", "unknown"): 2000,
    ("apartments", "train", "known"): 5940,
    ("apartments", "test", "known"): 743,
    ("apartments", "test", "unknown"): 742,
}
"""Number of tasks of every published set ``(family, split, objects)``."""
_TASK_SEED = 20_211_100
TASK_FORMAT_VERSION = 1


@dataclass(frozen=True)
class Task:
    """One navigation task."""

    family: str
    scene: int
    targets: tuple[str, ...]
    starts: tuple[Pose, ...]

    def to_row(self) -> list:
        """Compact JSON row: ``[scene, targets, [[gx, gz, yaw, horizon], ...]]``."""
        return [self.scene, list(self.targets), [[p.gx, p.gz, p.yaw, p.horizon] for p in self.starts]]


def _check_set(family: str, split: str, objects: str) -> None:
    family_spec(family).split(split)
    if objects not in OBJECT_SETS:
        raise ValueError(f"objects {objects!r} is not one of {OBJECT_SETS}")
    if (family, split, objects) not in TASK_SET_SIZES:
        raise ValueError(f"there is no {objects}-objects task set for the {split} split (training uses known objects)")


def task_set_filename(family: str, split: str, objects: str) -> str:
    """File name of a frozen set inside the suite's ``tasks/`` folder."""
    return f"{family}_{split}_{objects}.json.gz"


def make_task(family: str, scene_index: int, m: int, pool: frozenset[str], rng: np.random.Generator) -> Task:
    """Draw one task with ``m`` targets from ``pool`` in the given scene."""
    scene = load_scene(family, scene_index)
    present = sorted(scene.categories() & pool)
    if len(present) < m:
        raise ValueError(f"{scene.name} has {len(present)} targets of the pool, fewer than M = {m}")
    targets = tuple(str(t) for t in rng.choice(present, size=m, replace=False))
    gx, gz = np.nonzero(reachable_mask(scene))
    picks = rng.choice(len(gx), size=NUM_STARTS, replace=False)
    yaws = rng.choice(YAWS, size=NUM_STARTS)
    starts = tuple(Pose(int(gx[k]), int(gz[k]), int(y), 0) for k, y in zip(picks, yaws, strict=False))
    return Task(family, scene_index, targets, starts)


def generate_task_set(family: str, split: str, objects: str) -> tuple[Task, ...]:
    """Generate a published task set from scratch (slow: builds every scene of the split)."""
    _check_set(family, split, objects)
    scenes = FAMILIES[family].split(split)
    pool = KNOWN_TARGETS if objects == "known" else UNKNOWN_TARGETS
    ids = (list(FAMILIES).index(family), ("train", "test").index(split), OBJECT_SETS.index(objects))
    rng = np.random.default_rng([_TASK_SEED, *ids])
    n = TASK_SET_SIZES[(family, split, objects)]
    return tuple(
        make_task(family, scenes[i % len(scenes)], 1 + (i // len(scenes)) % MAX_TARGETS, pool, rng) for i in range(n)
    )


def task_set_json(family: str, split: str, objects: str, tasks: tuple[Task, ...]) -> str:
    """Canonical JSON text of a task set (what the frozen file holds, uncompressed)."""
    body = {
        "format_version": TASK_FORMAT_VERSION,
        "family": family,
        "split": split,
        "objects": objects,
        "tasks": [t.to_row() for t in tasks],
    }
    return json.dumps(body, sort_keys=True, separators=(",", ":"))


def task_set_checksum(text: str) -> str:
    """SHA-256 of a task set's canonical JSON."""
    return hashlib.sha256(text.encode()).hexdigest()


def write_task_set(path: str, family: str, split: str, objects: str, tasks: tuple[Task, ...]) -> str:
    """Write a task set as reproducible gzip (no timestamp) atomically; return its checksum."""
    text = task_set_json(family, split, objects, tasks)
    atomic_write_bytes(path, gzip.compress(text.encode(), compresslevel=9, mtime=0))
    return task_set_checksum(text)


def read_task_set_text(family: str, split: str, objects: str) -> str:
    """Uncompressed canonical JSON of a frozen set, from the installed suite."""
    _check_set(family, split, objects)
    resource = importlib.resources.files("sb3_mavsn.suite").joinpath("tasks", task_set_filename(family, split, objects))
    return gzip.decompress(resource.read_bytes()).decode()


@lru_cache(maxsize=16)
def load_task_set(family: str, split: str, objects: str = "known") -> tuple[Task, ...]:
    """The frozen task set ``(family, split, objects)``.

    :raises ValueError: for an unknown family, split or object set, or a file in another format.
    """
    data = json.loads(read_task_set_text(family, split, objects))
    if data.get("format_version") != TASK_FORMAT_VERSION:
        raise ValueError(f"task set {family}/{split}/{objects}: format_version {data.get('format_version')!r}")
    return tuple(
        Task(family, int(scene), tuple(targets), tuple(Pose(*p) for p in starts))
        for scene, targets, starts in data["tasks"]
    )

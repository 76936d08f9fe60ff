"""``python -m sb3_mavsn.scenes``: summarise the suites, draw a scene, or re-freeze task sets.

- (no arguments): JSON with, per family and split, the scene count, the task counts
  (known / unknown for test) and the number of object categories present.
- ``show FAMILY INDEX --out FILE.png``: write a top-down picture of a scene, optionally with
  the targets and start poses of one task (``--task SPLIT OBJECTS I``).
- ``freeze --out DIR``: regenerate every published task set into ``DIR`` (maintainers; the
  output must match the frozen files unless a generator changed, which needs a new id version).
"""

from __future__ import annotations

import argparse
import json
import os
import sys

from sb3_mavsn.cli import run_cli
from sb3_mavsn.scenes.families import FAMILIES, family_spec, load_scene
from sb3_mavsn.scenes.tasks import (
    TASK_SET_SIZES,
    generate_task_set,
    load_task_set,
    task_set_filename,
    write_task_set,
)
from sb3_mavsn.world.categories import CATEGORIES, KNOWN_TARGETS, UNKNOWN_TARGETS


def summary() -> dict:
    """Counts of every family and split (generates every scene: about 20 s)."""
    out: dict = {
        "catalog_categories": len(CATEGORIES),
        "target_categories": {"known": len(KNOWN_TARGETS), "unknown": len(UNKNOWN_TARGETS)},
        "families": {},
    }
    for family, spec in FAMILIES.items():
        out["families"][family] = {}
        for split in ("train", "test"):
            indices = spec.split(split)
            present = set().union(*(load_scene(family, i).categories() for i in indices))
            tasks = {
                objects: len(load_task_set(family, s, objects))
                for (f, s, objects) in TASK_SET_SIZES
                if (f, s) == (family, split)
            }
            out["families"][family][split] = {"scenes": len(indices), "tasks": tasks, "categories": len(present)}
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m sb3_mavsn.scenes", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command")
    show = sub.add_parser("show", help="write a top-down picture of one scene")
    show.add_argument("family", help=f"one of {sorted(FAMILIES)}")
    show.add_argument("index", type=int)
    show.add_argument("--out", required=True, help="PNG file to write")
    show.add_argument(
        "--task",
        nargs=3,
        metavar=("SPLIT", "OBJECTS", "I"),
        help="mark the targets and starts of a task of this scene's split",
    )
    show.add_argument("--agents", type=int, default=3, help="start poses to draw with --task (default 3)")
    freeze = sub.add_parser("freeze", help="regenerate the published task sets")
    freeze.add_argument("--out", required=True, help="folder for the .json.gz files")
    args = parser.parse_args(argv)

    if args.command is None:
        print(json.dumps(summary(), indent=2))
    elif args.command == "show":
        from sb3_mavsn.sim.topdown import draw_topdown, write_png

        family_spec(args.family)
        scene = load_scene(args.family, args.index)
        targets: tuple[str, ...] = ()
        paths: list = []
        if args.task:
            split, objects, i = args.task[0], args.task[1], int(args.task[2])
            matching = [t for t in load_task_set(args.family, split, objects) if t.scene == args.index]
            if not 0 <= i < len(matching):
                raise ValueError(f"task {i} of {args.family}/{split}/{objects} in scene {args.index} does not exist")
            task = matching[i]
            targets = task.targets
            paths = [[p] for p in task.starts[: args.agents]]
        write_png(args.out, draw_topdown(scene, targets=targets, paths=paths))
        print(f"wrote {args.out} ({scene.name}, {len(scene.objects)} objects)")
    else:
        if not os.path.isdir(args.out):
            raise ValueError(f"output folder {args.out!r} does not exist")
        for family, split, objects in TASK_SET_SIZES:
            tasks = generate_task_set(family, split, objects)
            path = os.path.join(args.out, task_set_filename(family, split, objects))
            checksum = write_task_set(path, family, split, objects, tasks)
            print(f"{path}: {len(tasks)} tasks, sha256 {checksum}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(run_cli(main))

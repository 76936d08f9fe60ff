"""Tiny hand-made scenes for tests of the simulator, the renderer and user variants.

The procedural families are large and their contents hard to predict; a :func:`box_room`
holds exactly the boxes you list, so poses, distances and depths can be computed by hand::

    from sb3_mavsn.testing import box_room
    from sb3_mavsn.sim.simulator import Pose, Simulator

    scene = box_room(objects=[("Fridge", (1.0, 0.0, 3.0, 1.8, 1.8, 3.7))])
    sim = Simulator(scene, num_agents=1)
    sim.reset([Pose(7, 7, 0)], targets=["Fridge"])
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from sb3_mavsn.world.categories import CATEGORY_BY_NAME
from sb3_mavsn.world.model import Box, ObjectInstance, Room, Scene, Surface

FIXTURE_FAMILY = "testing"
"""Family name of the fixture scenes (not a procedural family: :func:`load_scene` rejects it)."""
_FLOOR = Surface((150, 111, 80), "plain")
_WALL = Surface((222, 216, 200), "plain")
_CEILING = Surface((240, 240, 236), "plain")


def _check_box(box: Sequence[float], what: str, width: float, depth: float, wall_height: float) -> Box:
    if len(box) != 6:
        raise ValueError(f"{what} is {box!r}; expected (x0, y0, z0, x1, y1, z1)")
    x0, y0, z0, x1, y1, z1 = (float(v) for v in box)
    if not (x0 < x1 and y0 < y1 and z0 < z1):
        raise ValueError(f"{what} is {box!r}; expected x0 < x1, y0 < y1 and z0 < z1")
    if not (x0 >= 0.0 and x1 <= width and z0 >= 0.0 and z1 <= depth and y0 >= 0.0 and y1 <= wall_height):
        raise ValueError(f"{what} is {box!r}; it leaves the room (0, 0, 0, {width}, {wall_height}, {depth})")
    return (x0, y0, z0, x1, y1, z1)


def box_room(
    width: float = 4.0,
    depth: float = 4.0,
    objects: Sequence[tuple[str, Sequence[float]]] = (),
    walls: Sequence[Sequence[float]] = (),
    camera_height: float = 1.5,
    wall_height: float = 2.5,
    index: int = 0,
) -> Scene:
    """A single "LivingRoom" with bounds ``(0, 0, width, depth)`` and the given boxes.

    Floor, walls and ceiling are plain; each object gets its category's colour and texture.
    An object whose box starts at ``y0 == 0`` stands on the floor (relation ``"floor"``, so it
    blocks walking); one starting above the floor floats with relation ``"on"`` and no parent
    (it blocks nothing). Object ids are ``"<Category>|<n>"`` counted per category.

    :param width: room extent along ``x`` in metres (a multiple of 0.25 keeps the grid exact).
    :param depth: room extent along ``z`` in metres.
    :param objects: ``(category, (x0, y0, z0, x1, y1, z1))`` pairs, catalog category names.
    :param walls: interior wall boxes (they block walking and draw with the Wall label).
    :param camera_height: the agents' camera height above the floor.
    :param wall_height: height of the walls and of the flat ceiling.
    :param index: the scene's index inside the ``"testing"`` family (only its name uses it).
    :raises ValueError: for an unknown category, a box that is not ordered or leaves the room,
        or non-positive sizes.
    """
    sizes = (("width", width), ("depth", depth), ("camera_height", camera_height), ("wall_height", wall_height))
    for name, value in sizes:
        if not float(value) > 0.0:
            raise ValueError(f"{name} is {value!r}; expected a positive number of metres")
    if not camera_height < wall_height:
        raise ValueError(f"camera_height {camera_height!r} must be below wall_height {wall_height!r}")
    width, depth, wall_height = float(width), float(depth), float(wall_height)
    wall_boxes = tuple(_check_box(w, f"walls[{i}]", width, depth, wall_height) for i, w in enumerate(walls))
    counts: dict[str, int] = {}
    instances = []
    for i, (category, box) in enumerate(objects):
        if category not in CATEGORY_BY_NAME:
            raise ValueError(f"objects[{i}] has category {category!r}, not a catalog category")
        checked = _check_box(box, f"objects[{i}] box", width, depth, wall_height)
        cat = CATEGORY_BY_NAME[category]
        n = counts.get(category, 0)
        counts[category] = n + 1
        relation = "floor" if checked[1] == 0.0 else "on"
        instances.append(
            ObjectInstance(f"{category}|{n}", category, checked, cat.color, cat.texture, relation, None, 0)
        )
    return Scene(
        family=FIXTURE_FAMILY,
        index=index,
        bounds=(0.0, 0.0, width, depth),
        wall_height=wall_height,
        camera_height=float(camera_height),
        rooms=(Room("LivingRoom", (0.0, 0.0, width, depth)),),
        walls=wall_boxes,
        objects=tuple(instances),
        floor=_FLOOR,
        wall=_WALL,
        ceiling=_CEILING,
    )


def sample_observations(count: int, env_id: str = "MAVSN-v0", seed: int = 0, **options: object) -> list[dict]:
    """``count`` observations of the gymnasium ``env_id`` under random actions (seeded): inputs on which
    to compare two policies, e.g. a model and its reloaded copy."""
    import gymnasium  # the ids are registered: importing this module imported the package

    env = gymnasium.make(env_id, **options)
    observations = [env.reset(seed=seed)[0]]
    env.action_space.seed(seed)
    while len(observations) < count:
        observation, _, terminated, truncated, _ = env.step(env.action_space.sample())
        observations.append(env.reset()[0] if terminated or truncated else observation)
    env.close()
    return observations


def random_episode(env_id: str = "MAVSN-v0", seed: int = 0, **options: object) -> tuple[Any, list[bytes]]:
    """One seeded episode of the parallel ``env_id`` under random actions: the env after it and
    everything it returned (observations, then rewards, per step) as bytes, to check that two
    settings give the same episode."""
    from sb3_mavsn.envs.mavsn_v0 import parallel_env  # the env stack only when asked: box_room needs the world model

    env = parallel_env(env_id, **options)
    observations, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    returned: list[bytes] = []
    while env.agents:
        for agent in sorted(observations):
            returned += [observations[agent][key].tobytes() for key in sorted(observations[agent])]
        observations, rewards, *_ = env.step({a: int(rng.integers(env.action_space(a).n)) for a in env.agents})
        returned.append(repr(sorted(rewards.items())).encode())
    return env, returned

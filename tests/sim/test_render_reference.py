"""Rendered outputs are bit-identical to the renderer of commit 85058ef (before the speed work).

The expected digests below were computed once with that commit's renderer and pasted here as
literals: any change of a single pixel, label, instance id or depth bit in the covered views
fails. They cover both families, every yaw x horizon, other agents in view, 128x128 and an
odd non-square size, and a short lock-step random walk of three agents through
:meth:`Simulator.observe`, each drawn whole and through the view cache. If the *scenes*
change on purpose, :data:`SCENE_DIGESTS` fails first and says so: recompute the digests
with the reference renderer (``git show 85058ef``).
"""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from sb3_mavsn.scenes.families import load_scene
from sb3_mavsn.sim.navgrid import HORIZONS, YAWS
from sb3_mavsn.sim.render import View
from sb3_mavsn.sim.simulator import VIEW_CACHE, Action, Pose, Simulator
from sb3_mavsn.world.model import Scene

SCENES = (("rooms", 3), ("rooms", 52), ("rooms", 117), ("apartments", 8), ("apartments", 66))
SIZES = ((128, 128), (61, 37))
OUTPUTS = ("rgb", "depth", "semantic", "instance")


def digest(arrays: list[np.ndarray]) -> str:
    """Short sha256 of the arrays' bytes, dtypes and shapes, in order."""
    h = hashlib.sha256()
    for a in arrays:
        h.update(f"{a.dtype.str}{a.shape}".encode())
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()[:16]


def scene_digest(scene: Scene) -> str:
    """Digest of what the renderer reads from a scene (so a scene change is told apart)."""
    parts = [scene.bounds, scene.wall_height, scene.camera_height, scene.walls, scene.floor, scene.wall]
    parts += [scene.ceiling, [(o.category, o.box, o.color, o.texture) for o in scene.objects]]
    return hashlib.sha256(repr(parts).encode()).hexdigest()[:16]


def cluster(sim: Simulator, seed: int) -> list[tuple[int, int]]:
    """Three free grid points: a random one and two others within 1.5 m of it."""
    rng = np.random.default_rng(seed)
    gx, gz = np.nonzero(sim.free)
    first = int(rng.integers(len(gx)))
    near = np.nonzero((np.hypot(gx - gx[first], gz - gz[first]) <= 6) & (np.arange(len(gx)) != first))[0]
    others = rng.choice(near, size=2, replace=False)
    return [(int(gx[n]), int(gz[n])) for n in (first, *others)]


def orientation_views(family: str, index: int, width: int, height: int, rgb: bool, view_cache: int) -> list[View]:
    """Agent 0's view at every yaw x horizon from two clusters of three agents."""
    scene = load_scene(family, index)
    sim = Simulator(scene, 3, width, height, view_cache)
    views = []
    for seed in (0, 1):
        points = cluster(sim, seed)
        for yaw in YAWS:
            for horizon in HORIZONS:
                poses = [Pose(*points[0], yaw, horizon), Pose(*points[1], 90), Pose(*points[2], 180, 30)]
                sim.reset(poses, [scene.objects[0].category])
                views.append(sim.view(0, rgb=rgb))
    return views


def walk_views(family: str, index: int, rgb: bool, view_cache: int) -> list[View]:
    """Every agent's view along 40 seeded random lock-step actions of three agents."""
    scene = load_scene(family, index)
    sim = Simulator(scene, 3, view_cache=view_cache)
    points = cluster(sim, 2)
    sim.reset([Pose(*p, 0) for p in points], [scene.objects[0].category])
    rng = np.random.default_rng(3)
    views = list(sim.observe(rgb))
    for row in rng.integers(0, int(Action.FOUND) + 1, size=(40, 3)):
        sim.step(row.tolist())
        views += sim.observe(rgb)
    return views


def output_digests(views: list[View], outputs: tuple[str, ...] = OUTPUTS) -> dict[str, str]:
    return {name: digest([getattr(v, name) for v in views]) for name in outputs}


# Computed with the renderer of commit 85058ef (see the module docstring); do not regenerate
# them with the code under test.
SCENE_DIGESTS = {
    ("rooms", 3): "1553366ff92a1bdb",
    ("rooms", 52): "14eef12b504f91f2",
    ("rooms", 117): "af5dae0d00df421b",
    ("apartments", 8): "a5a8b40e4e18a959",
    ("apartments", 66): "f3ca635f41098cd4",
}
ORIENTATION_DIGESTS = {
    ("rooms", 3, 128, 128): {
        "rgb": "a04ed4a60032d44a",
        "depth": "337ede8d24806e0e",
        "semantic": "aeae5b93e63a0d98",
        "instance": "fd04dd2aec936db8",
    },
    ("rooms", 3, 61, 37): {
        "rgb": "2f8e57e57e17cab9",
        "depth": "a5289858c1d21aa6",
        "semantic": "8f0e2f0feb1e7588",
        "instance": "3ed05b5f48e1e997",
    },
    ("rooms", 52, 128, 128): {
        "rgb": "676c39096119afcf",
        "depth": "bdda7561a60ae41c",
        "semantic": "8dcd5ca2109ee04a",
        "instance": "508f4891c2709d79",
    },
    ("rooms", 52, 61, 37): {
        "rgb": "fba28b396ec29b32",
        "depth": "4155a7b937b9c7b8",
        "semantic": "10a2cb20f7ff1f9b",
        "instance": "22ce676e91119fc4",
    },
    ("rooms", 117, 128, 128): {
        "rgb": "9c5f3ccdd5197973",
        "depth": "788322d74c9a5131",
        "semantic": "42d89a3cd66f5140",
        "instance": "7219cc954e544aa9",
    },
    ("rooms", 117, 61, 37): {
        "rgb": "35e91ff4c7101777",
        "depth": "4d7d628a9c4d9890",
        "semantic": "3f50d6e0e6b659c9",
        "instance": "811785b68e41b5ba",
    },
    ("apartments", 8, 128, 128): {
        "rgb": "025d4533f357ae49",
        "depth": "1a95532edad46ade",
        "semantic": "cf75ce9b3040ab3a",
        "instance": "306421b75dceb410",
    },
    ("apartments", 8, 61, 37): {
        "rgb": "ede28775bbf15db8",
        "depth": "051d1c2846be593c",
        "semantic": "a6401709a7c27ae5",
        "instance": "edd4dca177bb4aab",
    },
    ("apartments", 66, 128, 128): {
        "rgb": "2adf44fec7ec505a",
        "depth": "619671e4daaae74a",
        "semantic": "6d8618ec56833503",
        "instance": "ba3fe662fe18ca66",
    },
    ("apartments", 66, 61, 37): {
        "rgb": "41dec30c5432d656",
        "depth": "4a97ea6d644d8e65",
        "semantic": "49484b796590f17b",
        "instance": "fec555fad5579e97",
    },
}
WALK_DIGESTS = {
    ("rooms", 52): {
        "rgb": "6a78b2327643cc48",
        "depth": "7313f83601e6b47c",
        "semantic": "34d3ba8df77aa562",
        "instance": "f9046f5a38a5718e",
    },
    ("apartments", 66): {
        "rgb": "b43c9b2343ea3992",
        "depth": "54c4ad8c029b33cd",
        "semantic": "c726afc9b0700a01",
        "instance": "485a05a5e2dc7a7c",
    },
}


@pytest.mark.parametrize(("family", "index"), SCENES)
def test_reference_scenes_are_unchanged(family: str, index: int) -> None:
    assert scene_digest(load_scene(family, index)) == SCENE_DIGESTS[family, index], (
        "the scene itself changed: the render digests below no longer apply to it"
    )


@pytest.mark.parametrize("size", SIZES, ids=lambda s: f"{s[0]}x{s[1]}")
@pytest.mark.parametrize(("family", "index"), SCENES)
def test_every_orientation_renders_as_the_reference(family: str, index: int, size: tuple[int, int]) -> None:
    expected = ORIENTATION_DIGESTS[(family, index, *size)]
    # Drawn whole (no view cache), and through the cache that the walk below reuses.
    assert output_digests(orientation_views(family, index, *size, rgb=True, view_cache=0)) == expected
    assert output_digests(orientation_views(family, index, *size, rgb=True, view_cache=VIEW_CACHE)) == expected
    # Without colour the other three outputs are the same, and colour is not drawn.
    bare = orientation_views(family, index, *size, rgb=False, view_cache=0)
    assert all(v.rgb is None for v in bare)
    assert output_digests(bare, OUTPUTS[1:]) == {k: expected[k] for k in OUTPUTS[1:]}


@pytest.mark.parametrize(("family", "index"), list(WALK_DIGESTS))
def test_a_random_walk_observes_as_the_reference(family: str, index: int) -> None:
    expected = WALK_DIGESTS[family, index]
    for view_cache in (0, VIEW_CACHE):
        assert output_digests(walk_views(family, index, rgb=True, view_cache=view_cache)) == expected
        bare = walk_views(family, index, rgb=False, view_cache=view_cache)
        assert output_digests(bare, OUTPUTS[1:]) == {k: expected[k] for k in OUTPUTS[1:]}

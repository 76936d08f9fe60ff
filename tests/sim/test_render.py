"""Renderer against analytic geometry: z-depth, image orientation, segmentation, agents, formats.

The reference here is written from the documented conventions only (yaw 0 faces +z, 90 faces
+x, positive horizon looks down, 90 degree horizontal field of view, z-buffer depth), with
numpy slab tests instead of the numba kernels.
"""

from __future__ import annotations

import gc
import math

import numpy as np
import pytest

from sb3_mavsn.scenes.families import load_scene
from sb3_mavsn.sim.navgrid import HORIZONS, YAWS, grid_to_world
from sb3_mavsn.sim.raycast import NEAR
from sb3_mavsn.sim.render import AGENT_BODY_HALF_WIDTH, Renderer, View, _RayTables
from sb3_mavsn.sim.simulator import Pose, Simulator
from sb3_mavsn.testing import box_room
from sb3_mavsn.world.camera import camera_rotation, direction_table
from sb3_mavsn.world.labels import AGENT_LABEL, CEILING_LABEL, FLOOR_LABEL, WALL_LABEL, category_label
from sb3_mavsn.world.model import Scene

W, H = 96, 64
FORWARD = {0: (0.0, 1.0), 90: (1.0, 0.0), 180: (0.0, -1.0), 270: (-1.0, 0.0)}
RIGHT = {0: (1.0, 0.0), 90: (0.0, -1.0), 180: (-1.0, 0.0), 270: (0.0, 1.0)}


# ------------------------------------------------------------------- reference model
def axes(yaw: float, horizon: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World right, up and forward of a camera (from the conventions, not from the module)."""
    y, p = math.radians(yaw), math.radians(horizon)
    forward = np.array([math.sin(y) * math.cos(p), -math.sin(p), math.cos(y) * math.cos(p)])
    right = np.array([math.cos(y), 0.0, -math.sin(y)])
    return right, np.cross(forward, right), forward


def rays(yaw: float, horizon: float, width: int, height: int) -> np.ndarray:
    """World direction ``(H, W, 3)`` of each pixel centre, scaled to unit forward component."""
    focal = width / 2  # 90 degree horizontal field of view
    u = (np.arange(width) + 0.5 - width / 2) / focal
    v = -(np.arange(height) + 0.5 - height / 2) / focal
    right, up, forward = axes(yaw, horizon)
    return forward + u[None, :, None] * right + v[:, None, None] * up


def _inv(d: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore"):
        return np.where(d != 0.0, 1.0 / np.where(d != 0.0, d, 1.0), 1e30)


def candidates(scene: Scene, cam: np.ndarray, dirs: np.ndarray, slack: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Hit distance of every ray with every surface ``(S, H, W)`` (inf for a miss) and the surfaces' ids.

    A box counts as hit when the ray's entry and exit differ by at least ``-slack``: a positive
    slack also takes rays that graze an edge, a negative one leaves them out.
    """
    dx, dy, dz = dirs[..., 0], dirs[..., 1], dirs[..., 2]
    x0, z0, x1, z1 = scene.bounds
    inf = np.inf
    with np.errstate(divide="ignore", invalid="ignore"):
        tx = np.where(dx > 0, (x1 - cam[0]) / dx, np.where(dx < 0, (x0 - cam[0]) / dx, inf))
        tz = np.where(dz > 0, (z1 - cam[2]) / dz, np.where(dz < 0, (z0 - cam[2]) / dz, inf))
        tf = np.where(dy < 0, -cam[1] / dy, inf)
        tc = np.where(dy > 0, (scene.wall_height - cam[1]) / dy, inf)
    ts, ids = [tf, tc, tx, tz], [0, 1, 2, 2]
    boxes = [*scene.walls, *(o.box for o in scene.objects)]
    inv = [_inv(dx), _inv(dy), _inv(dz)]
    for b, box in enumerate(boxes):
        tmin = np.full(dx.shape, -inf)
        tmax = np.full(dx.shape, inf)
        for axis in range(3):
            ta = (box[axis] - cam[axis]) * inv[axis]
            tb = (box[axis + 3] - cam[axis]) * inv[axis]
            tmin = np.maximum(tmin, np.minimum(ta, tb))
            tmax = np.minimum(tmax, np.maximum(ta, tb))
        ts.append(np.where((tmin <= tmax + slack) & (tmin >= NEAR), tmin, inf))
        ids.append(3 + b)
    return np.stack(ts), np.array(ids)


def reference(scene: Scene, x: float, z: float, yaw: float, horizon: float, width: int = W, height: int = H):
    """Reference depth and instance ids, and a mask of the pixels whose first hit is unambiguous
    (no grazed edge, no two surfaces within 0.1 mm)."""
    cam = np.array([x, scene.camera_height, z])
    dirs = rays(yaw, horizon, width, height)
    t, ids = candidates(scene, cam, dirs, slack=-1e-5)
    loose, _ = candidates(scene, cam, dirs, slack=1e-5)
    order = np.argsort(t, axis=0)
    best = np.take_along_axis(t, order[:1], 0)[0]
    second = np.take_along_axis(t, order[1:2], 0)[0]
    first_id, second_id = ids[order[0]], ids[order[1]]
    clear = ((second - best > 1e-4) | (first_id == second_id)) & (loose.min(axis=0) == best)
    return best, first_id, clear


def assert_matches_reference(view: View, scene: Scene, x: float, z: float, yaw: float, horizon: float) -> None:
    depth, inst, clear = reference(scene, x, z, yaw, horizon, view.depth.shape[1], view.depth.shape[0])
    assert clear.mean() > 0.9
    np.testing.assert_allclose(view.depth[clear], depth[clear], rtol=2e-5, atol=1e-4)
    bad = np.argwhere(clear & (view.instance != inst))
    assert len(bad) == 0, f"{len(bad)} pixels differ, first {bad[:5].tolist()} at pose {(x, z, yaw, horizon)}"


# ----------------------------------------------------------------------------- scenes
@pytest.fixture(scope="module")
def empty() -> Scene:
    return box_room(4.0, 4.0)


def test_camera_rotation_follows_the_conventions() -> None:
    for yaw in (*YAWS, 37):
        for horizon in (*HORIZONS, -12):
            r = camera_rotation(yaw, horizon)
            right, up, forward = axes(yaw, horizon)
            np.testing.assert_allclose(r, np.stack([right, up, forward], axis=1), atol=1e-12)
            np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-12)
            assert np.linalg.det(r) == pytest.approx(1.0)
    # Spelled out: yaw 90 faces +x with its right side towards -z; horizon 30 looks down.
    np.testing.assert_allclose(camera_rotation(90, 0)[:, 2], [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(camera_rotation(90, 0)[:, 0], [0, 0, -1], atol=1e-12)
    assert camera_rotation(0, 30)[1, 2] == pytest.approx(-0.5)


@pytest.mark.parametrize(("yaw", "x", "z"), [(0, 2.0, 2.5), (90, 2.5, 2.0), (180, 2.0, 1.5), (270, 1.5, 2.0)])
def test_a_wall_square_to_the_view_has_one_z_depth(empty: Scene, yaw: int, x: float, z: float) -> None:
    # 1.5 m from the wall: the side walls (>= 2.02 m), floor (>= 2.29 m) and ceiling
    # (>= 1.52 m) are all farther, so every pixel sees that wall, at z-depth exactly 1.5.
    view = Renderer(empty, W, H).render(x, z, yaw, 0)
    np.testing.assert_allclose(view.depth, 1.5, atol=1e-5)
    assert (view.semantic == WALL_LABEL).all()
    assert (view.instance == 2).all()
    # A corner pixel's Euclidean distance would be about 2.2 m: this is not range.
    corner = rays(yaw, 0, W, H)[0, 0]
    assert 1.5 * np.linalg.norm(corner) > 2.1


def test_floor_depth_below_the_horizon_is_height_over_tangent() -> None:
    scene = box_room(8.0, 8.0)
    view = Renderer(scene, W, H).render(4.0, 0.5, 0, 0)
    focal = W / 2
    col = W // 2
    checked = 0
    for i in range(H // 2, H):
        tan_below = (i + 0.5 - H / 2) / focal
        expected = 1.5 / tan_below
        if expected < 7.5 and view.semantic[i, col] == FLOOR_LABEL:
            assert view.depth[i, col] == pytest.approx(expected, abs=1e-4)
            checked += 1
    assert checked >= 20
    # Above the horizon row nothing is floor; the floor rows nearer the bottom are nearer.
    assert not (view.semantic[: H // 2] == FLOOR_LABEL).any()
    floor_rows = np.nonzero(view.semantic[:, col] == FLOOR_LABEL)[0]
    assert floor_rows.max() == H - 1 and np.all(np.diff(floor_rows) == 1)
    assert np.all(np.diff(view.depth[floor_rows, col]) < 0)


@pytest.mark.parametrize(
    ("x", "z", "yaw", "horizon", "expected", "label"),
    [
        (2.0, 0.5, 0, 30, 3.0, FLOOR_LABEL),  # 1.5 / sin 30
        (0.5, 2.0, 90, 60, 1.5 / math.sin(math.radians(60)), FLOOR_LABEL),
        (2.0, 0.5, 0, -30, 2.0, CEILING_LABEL),  # (2.5 - 1.5) / sin 30
        (3.5, 2.0, 270, 0, 3.5, WALL_LABEL),
    ],
)
def test_centre_pixel_of_an_odd_image_hits_the_optical_axis(
    empty: Scene, x: float, z: float, yaw: int, horizon: int, expected: float, label: int
) -> None:
    view = Renderer(empty, 65, 33).render(x, z, yaw, horizon)
    assert view.depth[16, 32] == pytest.approx(expected, abs=1e-4)
    assert view.semantic[16, 32] == label


@pytest.mark.parametrize("yaw", YAWS)
@pytest.mark.parametrize("horizon", HORIZONS)
def test_empty_room_matches_the_analytic_shell(empty: Scene, yaw: int, horizon: int) -> None:
    x, z = 1.3, 2.9
    view = Renderer(empty, W, H).render(x, z, yaw, horizon)
    assert_matches_reference(view, empty, x, z, yaw, horizon)
    labels = {0: FLOOR_LABEL, 1: CEILING_LABEL, 2: WALL_LABEL}
    for k, label in labels.items():
        assert (view.semantic[view.instance == k] == label).all()
    assert set(np.unique(view.instance).tolist()) <= set(labels)


@pytest.mark.parametrize("yaw", YAWS)
@pytest.mark.parametrize("side", [1, -1])
def test_image_left_and_right_follow_the_camera(yaw: int, side: int) -> None:
    cx, cz = 3.0, 3.0
    fx, fz = FORWARD[yaw]
    rx, rz = RIGHT[yaw]
    bx, bz = cx + 1.5 * fx + 0.7 * side * rx, cz + 1.5 * fz + 0.7 * side * rz
    scene = box_room(6.0, 6.0, objects=[("Vase", (bx - 0.15, 1.35, bz - 0.15, bx + 0.15, 1.65, bz + 0.15))])
    renderer = Renderer(scene, W, H)
    view = renderer.render(cx, cz, yaw, 0)
    rows, cols = np.nonzero(view.instance == renderer.object_instance(0))
    assert len(cols) > 20
    if side > 0:
        assert cols.min() >= W // 2, "a box to the camera's right must be in the right half"
    else:
        assert cols.max() < W // 2, "a box to the camera's left must be in the left half"
    assert rows.min() < H // 2 <= rows.max(), "a box at camera height straddles the middle row"


def test_image_up_is_world_up() -> None:
    high = (1.85, 2.1, 3.0, 2.15, 2.4, 3.3)
    low = (1.85, 0.2, 3.0, 2.15, 0.5, 3.3)
    scene = box_room(objects=[("Vase", high), ("Apple", low)])
    renderer = Renderer(scene, W, H)
    view = renderer.render(2.0, 1.5, 0, 0)
    high_rows = np.nonzero(view.instance == renderer.object_instance(0))[0]
    low_rows = np.nonzero(view.instance == renderer.object_instance(1))[0]
    assert len(high_rows) and len(low_rows)
    assert high_rows.max() < H // 2 <= low_rows.min()
    assert (view.semantic[0] == CEILING_LABEL).all() and (view.semantic[-1] == FLOOR_LABEL).any()


# --------------------------------------------------------------------- segmentation
FURNISHED = [
    ("Fridge", (0.9, 0.0, 2.0, 1.6, 1.8, 2.6)),
    ("Sofa", (2.4, 0.0, 1.5, 3.4, 0.8, 2.2)),
    ("Vase", (1.9, 1.0, 1.2, 2.1, 1.3, 1.4)),
    ("Apple", (2.6, 0.8, 1.6, 2.75, 0.95, 1.75)),  # on the sofa
]


@pytest.fixture(scope="module")
def furnished() -> Scene:
    return box_room(objects=FURNISHED, walls=[(0.0, 0.0, 3.4, 1.2, 2.5, 3.5)])


@pytest.mark.parametrize("horizon", [0, 30])
def test_segmentation_agrees_with_the_geometry(furnished: Scene, horizon: int) -> None:
    x, z, yaw = 2.0, 0.4, 0
    renderer = Renderer(furnished, W, H)
    view = renderer.render(x, z, yaw, horizon)
    cam = np.array([x, furnished.camera_height, z])
    dirs = rays(yaw, horizon, W, H)
    hits = cam + view.depth[..., None].astype(np.float64) * dirs
    for k, obj in enumerate(furnished.objects):
        mask = view.instance == renderer.object_instance(k)
        assert mask.sum() > 10, obj.object_id
        assert (view.semantic[mask] == category_label(obj.category)).all()
        # The hit lies on the box: inside it (to float32 rounding) and on one of its faces.
        p = hits[mask]
        lo, hi = np.array(obj.box[:3]), np.array(obj.box[3:])
        assert (p >= lo - 1e-4).all() and (p <= hi + 1e-4).all(), obj.object_id
        on_face = (np.abs(p - lo) < 1e-4) | (np.abs(p - hi) < 1e-4)
        assert on_face.any(axis=1).all(), obj.object_id
        # Depth lies between the entry and exit of the ray through the box.
        t, _ = candidates(box_room(objects=[(obj.category, obj.box)]), cam, dirs)
        np.testing.assert_allclose(view.depth[mask], t[4][mask], atol=1e-4)
    floor = view.instance == 0
    assert floor.sum() > 50
    assert (view.semantic[floor] == FLOOR_LABEL).all()
    np.testing.assert_allclose(hits[floor][:, 1], 0.0, atol=1e-4)
    wall = view.instance == 3
    assert wall.sum() > 10 or horizon > 0
    assert (view.semantic[wall] == WALL_LABEL).all()
    assert (view.semantic == renderer.instance_labels[view.instance]).all()
    assert_matches_reference(view, furnished, x, z, yaw, horizon)


def test_a_wall_running_past_the_camera_is_clipped_at_the_near_plane() -> None:
    # The wall starts behind the camera and passes 0.25 m to its left: its corners behind the
    # camera must not shrink or drop it.
    scene = box_room(walls=[(1.0, 0.0, 0.5, 1.1, 2.5, 3.5)], objects=[("Sofa", (2.8, 0.0, 1.0, 3.6, 0.8, 1.2))])
    for yaw, horizon in ((0, 0), (0, 30), (90, 0), (180, -30), (270, 60), (45, 0)):
        view = Renderer(scene, W, H).render(1.35, 1.9, yaw, horizon)
        assert_matches_reference(view, scene, 1.35, 1.9, yaw, horizon)
    assert (Renderer(scene, W, H).render(1.35, 1.9, 270, 0).instance == 3).mean() > 0.6


@pytest.mark.parametrize(("family", "index"), [("rooms", 0), ("apartments", 60)])
def test_generated_scenes_match_the_reference_z_buffer(family: str, index: int) -> None:
    scene = load_scene(family, index)
    renderer = Renderer(scene, W, H)
    sim = Simulator(scene, 1)
    gx, gz = np.nonzero(sim.free)
    rng = np.random.default_rng(index)
    for n in rng.choice(len(gx), size=12, replace=False):
        x, z = grid_to_world(scene.bounds, gx[n], gz[n])
        yaw, horizon = int(rng.choice(YAWS)), int(rng.choice(HORIZONS))
        view = renderer.render(float(x), float(z), yaw, horizon, rgb=False)
        assert_matches_reference(view, scene, float(x), float(z), yaw, horizon)


# ---------------------------------------------------------------------------- agents
def test_other_agents_are_drawn_with_the_agent_label() -> None:
    scene = box_room(objects=[("Apple", (3.6, 0.0, 3.6, 3.7, 0.1, 3.7))])
    sim = Simulator(scene, 3, W, H)
    sim.reset([Pose(7, 4, 0), Pose(7, 8, 0), Pose(12, 4, 0)], ["Apple"])
    r = sim.renderer
    view = sim.view(0)
    body = view.instance == r.agent_instance(1)
    assert body.sum() > 50
    assert (view.semantic[body] == AGENT_LABEL).all()
    assert not (view.instance == r.agent_instance(0)).any(), "an agent never sees its own body"
    # Agent 1 stands 1.0 m ahead: the near face of its body is 1.0 - half width away.
    assert view.depth[body].min() == pytest.approx(1.0 - AGENT_BODY_HALF_WIDTH, abs=1e-4)
    # Agent 1 faces away from both others; agent 2 (5 grid points to +x) is out of agent 0's view.
    assert not (sim.view(1).semantic == AGENT_LABEL).any()
    assert not (view.instance == r.agent_instance(2)).any()
    sim.step([1, 1, 2])  # agent 0 turns to face +x, towards agent 2
    seen = sim.view(0)
    assert (seen.instance == r.agent_instance(2)).sum() > 50
    assert (seen.semantic == AGENT_LABEL).sum() == (seen.instance == r.agent_instance(2)).sum()


# ---------------------------------------------------------------------------- format
def test_view_shapes_and_dtypes_for_a_non_square_image(furnished: Scene) -> None:
    view = Renderer(furnished, 96, 64).render(2.0, 0.4, 0, 30)
    assert view.rgb is not None
    assert view.rgb.shape == (64, 96, 3) and view.rgb.dtype == np.uint8
    assert view.depth.shape == (64, 96) and view.depth.dtype == np.float32
    assert view.semantic.shape == (64, 96) and view.semantic.dtype == np.int16
    assert view.instance.shape == (64, 96) and view.instance.dtype == np.int32
    sim = Simulator(furnished, 1, width=96, height=64)
    sim.reset([Pose(8, 1, 0, 30)], ["Sofa"])
    sview = sim.view(0)
    assert sview.rgb.shape == (64, 96, 3) and sview.depth.shape == (64, 96)


def test_rgb_false_skips_colour_only(furnished: Scene) -> None:
    renderer = Renderer(furnished, W, H)
    full = renderer.render(2.0, 0.4, 0, 30)
    bare = renderer.render(2.0, 0.4, 0, 30, rgb=False)
    assert bare.rgb is None
    np.testing.assert_array_equal(bare.semantic, full.semantic)
    np.testing.assert_array_equal(bare.instance, full.instance)
    np.testing.assert_array_equal(bare.depth, full.depth)
    assert bare.semantic.dtype == np.int16


def test_colours_follow_the_instances(furnished: Scene) -> None:
    renderer = Renderer(furnished, W, H)
    view = renderer.render(2.0, 0.4, 0, 30)
    again = renderer.render(2.0, 0.4, 0, 30)
    np.testing.assert_array_equal(view.rgb, again.rgb)
    assert view.rgb is not again.rgb and view.depth is not again.depth
    again.depth[:] = 0
    assert renderer.render(2.0, 0.4, 0, 30).depth.min() > 0, "views must not share buffers"
    for k, obj in enumerate(furnished.objects):
        pix = view.rgb[view.instance == renderer.object_instance(k)].astype(float)
        colour = np.array(obj.color, dtype=float)
        # Shading scales all three channels alike: the mean pixel is parallel to the colour.
        mean = pix.mean(axis=0)
        cos = mean @ colour / np.linalg.norm(mean) / np.linalg.norm(colour)
        assert cos > 0.995, obj.object_id
    apple = view.rgb[view.instance == renderer.object_instance(3)]
    assert (apple[:, 0] > apple[:, 1]).all(), "the apple is red"


@pytest.mark.parametrize(
    ("width", "height", "name", "text"),
    [
        (7, 64, "width", "7"),
        (0, 64, "width", "0"),
        (2049, 64, "width", "2049"),
        (96.0, 64, "width", "96.0"),
        ("96", 64, "width", "'96'"),
        (96, -8, "height", "-8"),
        (96, None, "height", "None"),
    ],
)
def test_bad_image_size_raises(empty: Scene, width: object, height: object, name: str, text: str) -> None:
    with pytest.raises(ValueError, match=rf"{name} is {text};"):
        Renderer(empty, width, height)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=rf"{name} is {text};"):
        Simulator(empty, 1, width, height)  # type: ignore[arg-type]


def test_kept_views_render_as_fresh_ones() -> None:
    # A cache of 3 poses for 4 camera poses, so that bases are reused, evicted and drawn
    # again, with colour asked for and not, and bodies that move while the camera stays.
    scene = load_scene("rooms", 52)
    sim = Simulator(scene, 1)
    gx, gz = np.nonzero(sim.free)
    points = np.stack(grid_to_world(scene.bounds, gx, gz), axis=1)
    kept, fresh = Renderer(scene, W, H, view_cache=3), Renderer(scene, W, H)
    rng = np.random.default_rng(5)
    cameras = points[rng.choice(len(points), size=2, replace=False)]
    reused = with_bodies = 0
    for _ in range(40):
        a = int(rng.integers(2))
        positions = np.array([cameras[a], *points[rng.choice(len(points), size=2)]])
        orientation = [((0, 0), (90, 30))[int(rng.integers(2))]]
        rgb = bool(rng.integers(2))
        reused += (*cameras[a], *orientation[0]) in kept._base_slots
        got = kept.render_agents(positions, [0], orientation, rgb)[0]
        want = fresh.render_agents(positions, [0], orientation, rgb)[0]
        for name in ("depth", "semantic", "instance", *(("rgb",) if rgb else ())):
            np.testing.assert_array_equal(getattr(got, name), getattr(want, name), err_msg=name)
        assert (got.rgb is None) == (not rgb)
        with_bodies += rgb and bool((got.instance >= kept.agent_instance(1)).any())
    assert reused >= 10 and with_bodies >= 5


def test_bad_view_cache_raises(empty: Scene) -> None:
    for bad in (-1, 2.0, True, "4"):
        with pytest.raises(ValueError, match="view_cache is"):
            Renderer(empty, W, H, view_cache=bad)  # type: ignore[arg-type]


def test_more_orientations_than_the_ray_stack_holds() -> None:
    # Agents use 16 orientations; a caller that sweeps many more makes a stack of ray tables
    # start over, and every orientation of one call must still get its own rays.
    rays = _RayTables(W, H)
    rays.slots_of([(float(yaw), 0.0) for yaw in range(_RayTables.MAX_SLOTS - 1)])
    assert len(rays.slots) == _RayTables.MAX_SLOTS - 1
    batch = [(300.5, 0.0), (301.5, 30.0), (0.0, 0.0), (300.5, 0.0)]
    slots = rays.slots_of(batch)
    assert len(rays.slots) == 3 and slots[0] == slots[3]
    for (yaw, horizon), slot in zip(batch, slots, strict=True):
        dirs, inv, rotation = direction_table(W, H, yaw, horizon)
        np.testing.assert_array_equal(rays.tables[slot, 0], dirs.T)
        np.testing.assert_array_equal(rays.tables[slot, 1], inv.T)
        np.testing.assert_array_equal(rays.rotations[slot], rotation)


def test_views_are_kept_while_only_other_agents_turn_or_look() -> None:
    scene = box_room(objects=[("Apple", (3.6, 0.0, 3.6, 3.7, 0.1, 3.7))])
    sim = Simulator(scene, 3, W, H)
    sim.reset([Pose(7, 4, 0), Pose(7, 8, 0), Pose(12, 4, 0)], ["Apple"])
    first = sim.view(0)
    assert (first.semantic == AGENT_LABEL).any(), "agent 1's body is in agent 0's view"
    sim.step([5, 1, 3])  # agent 0 calls Found (its pose stays), 1 turns, 2 looks up
    assert sim.view(0) is first
    assert sim.view(1) is not first and sim.poses[1].yaw == 90
    fresh = Simulator(scene, 3, W, H)
    fresh.reset(sim.poses, ["Apple"])
    for name in ("rgb", "depth", "semantic", "instance"):
        np.testing.assert_array_equal(getattr(sim.view(0), name), getattr(fresh.view(0), name))
    sim.step([5, 0, 5])  # agent 1 moves: its body moves in agent 0's view
    assert sim.poses[1].gx == 8
    moved = sim.view(0)
    assert moved is not first and not np.array_equal(moved.instance, first.instance)


def test_a_new_renderer_reuses_the_bases_of_one_that_is_gone(furnished: Scene, empty: Scene) -> None:
    gone = Renderer(furnished, W, H, view_cache=4)
    gone.render(2.0, 0.4, 0, 30)
    bases = gone._bases
    del gone
    gc.collect()
    # The spare arrays still hold the furnished room's base; the empty room must not show it.
    kept = Renderer(empty, W, H, view_cache=4)
    view = kept.render(2.0, 0.4, 0, 30)
    assert kept._bases is bases
    want = Renderer(empty, W, H).render(2.0, 0.4, 0, 30)
    for name in ("rgb", "depth", "semantic", "instance"):
        np.testing.assert_array_equal(getattr(view, name), getattr(want, name))


# ------------------------------------------------------------------ visibility counts
@pytest.mark.parametrize(("family", "index"), [("rooms", 3), ("apartments", 2)])
def test_instance_pixels_count_what_a_whole_view_shows(family: str, index: int) -> None:
    """The counts of the rays inside the objects' screen rectangles equal those of the whole
    view, at every orientation, for objects near, far, behind and hidden."""
    scene = load_scene(family, index)
    renderer = Renderer(scene, 128, 128)
    idents = np.array([renderer.object_instance(k) for k in range(len(scene.objects))])
    gx, gz = np.nonzero(Simulator(scene, 1).free)
    rng = np.random.default_rng(index)
    visible = 0
    for n in rng.choice(len(gx), size=6, replace=False):
        x, z = (float(v) for v in grid_to_world(scene.bounds, gx[n], gz[n]))
        for yaw in YAWS:
            for horizon in HORIZONS:
                view = renderer.render(x, z, yaw, horizon, rgb=False)
                whole = np.bincount(view.instance.ravel(), minlength=renderer.num_instances)
                counts = renderer.instance_pixels(x, z, yaw, horizon, idents)
                np.testing.assert_array_equal(counts, whole[idents])
                visible += int((counts > 0).sum())
    assert visible > 50  # the poses see objects, not only walls


def test_instance_pixels_refuse_ids_that_are_not_objects(furnished: Scene) -> None:
    renderer = Renderer(furnished, W, H)
    with pytest.raises(ValueError, match=r"instance ids \[2\] are not objects; expected 4\.\."):
        renderer.instance_pixels(1.0, 1.0, 0, 0, np.array([renderer.object_instance(0), 2]))

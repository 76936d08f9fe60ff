"""Regions split into level and upright faces (:attr:`NetConfig.faces`) and which networks read them."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from sb3_mavsn.perception.__main__ import main
from sb3_mavsn.perception.learned import LearnedSegmenter
from sb3_mavsn.perception.network import (
    FACE_MIN_PIXELS,
    NetConfig,
    RegionNet,
    _level_pixels,
    region_graph,
)
from sb3_mavsn.perception.training import gather_graphs, region_bound_confusion, scoring_frames, train_regionnet
from sb3_mavsn.world.camera import FIELD_OF_VIEW_DEG
from sb3_mavsn.world.labels import NUM_LABELS

SIDE = 64
FOCAL = 0.5 * SIDE / math.tan(math.radians(FIELD_OF_VIEW_DEG) / 2)
UP_PER_METRE = -(np.arange(SIDE) + 0.5 - SIDE / 2) / FOCAL
"""Each row's height above the optical axis per metre of depth (image up is positive)."""


def _wall_under_a_ceiling(wall: float = 2.0, ceiling: float = 1.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A level view of one grey: a wall facing the camera ``wall`` m ahead under a ceiling
    ``ceiling`` m above the camera; returns rgb, depth (z-depth) and where the ceiling is."""
    rise = np.maximum(UP_PER_METRE, 1e-9)
    column = np.where(ceiling / rise < wall, ceiling / rise, wall)
    depth = np.repeat(column[None, :, None], SIDE, axis=2).astype(np.float32)
    rgb = np.full((1, SIDE, SIDE, 3), 200, dtype=np.uint8)
    return rgb, depth, depth[0] < wall


def test_a_ceiling_of_the_walls_colour_is_one_region_without_faces_and_its_own_with_them() -> None:
    rgb, depth, is_ceiling = _wall_under_a_ceiling()
    assert is_ceiling.sum() > FACE_MIN_PIXELS and not is_ceiling.all()
    assert region_graph(rgb, depth, np.zeros(1)).num_regions == 1  # colour and depth continue over the crease
    graph = region_graph(rgb, depth, np.zeros(1), faces=True)
    assert graph.num_regions == 2
    regions = graph.regions[0]
    crease = np.flatnonzero(is_ceiling[:, 0])[-1]  # the last ceiling row: its step down reaches the wall
    away = np.ones(SIDE, dtype=bool)
    away[crease : crease + 2] = False
    ceiling_id, wall_id = regions[0, 0], regions[-1, 0]
    assert ceiling_id != wall_id
    assert (regions[away] == np.where(is_ceiling[away], ceiling_id, wall_id)).all()


def test_a_face_under_the_fewest_pixels_rejoins_its_region() -> None:
    """The ceiling of the first view shows over the first 4 columns of its 3 top rows only: a level
    face too small to keep, so the view stays one region."""
    rgb, depth, is_ceiling = _wall_under_a_ceiling(wall=2.0, ceiling=2.0 * UP_PER_METRE[2] - 1e-3)
    assert is_ceiling[:3].all() and not is_ceiling[3:].any()
    depth[0, :, 4:] = 2.0
    assert FACE_MIN_PIXELS > 3 * 4
    assert _level_pixels(depth[0], FOCAL, 0.0, 1.0)[:2, :4].all()  # the corner is level ...
    assert region_graph(rgb, depth, np.zeros(1), faces=True).num_regions == 1  # ... but rejoins the wall


@pytest.mark.parametrize("horizon", [0.0, 30.0, -30.0])
def test_level_pixels_follow_the_worlds_vertical_of_a_tilted_camera(horizon: float) -> None:
    """A floor 1.5 m below the camera is level and a wall 8 m ahead upright, whatever the camera horizon
    (positive looks down)."""
    tilt = math.radians(horizon)
    sin, cos = math.sin(tilt), math.cos(tilt)
    down = sin - UP_PER_METRE * cos  # metres of fall per metre of depth along each row
    forward = cos + UP_PER_METRE * sin  # level distance per metre of depth
    floor_depth = np.where(down > 1e-6, 1.5 / np.maximum(down, 1e-6), np.inf)
    wall_depth = 8.0 / forward
    column = np.minimum(floor_depth, wall_depth)
    depth = np.repeat(column[:, None], SIDE, axis=1).astype(np.float32)
    level = _level_pixels(depth, FOCAL, sin, cos)
    on_floor = floor_depth < wall_depth
    inside = np.ones(SIDE, dtype=bool)
    crease = np.flatnonzero(np.diff(on_floor.astype(int)))
    for row in crease:
        inside[row : row + 2] = False
    assert on_floor.any() and (~on_floor).any()
    assert (level[inside] == on_floor[inside, None]).all()


def test_a_faces_network_reads_split_regions_and_needs_an_upright_config() -> None:
    assert NetConfig.from_dict({"num_labels": NUM_LABELS, "hidden": 8, "rounds": 1}).faces is False
    with pytest.raises(ValueError, match="malformed"):
        NetConfig.from_dict({"num_labels": NUM_LABELS, "hidden": 8, "rounds": 1, "faces": True})
    rgb, depth, _ = _wall_under_a_ceiling()
    torch.manual_seed(0)
    net = RegionNet(NetConfig(NUM_LABELS, hidden=8, rounds=1, upright=True, faces=True)).eval()
    graph = region_graph(rgb, depth, np.zeros(1), faces=True)
    net.set_normalisation(graph.features)
    with torch.no_grad():
        logits = net.graph_logits(graph)
    labels = net.predict(rgb, depth, np.zeros(1))  # predict splits the faces itself
    assert np.array_equal(labels[0], logits.argmax(dim=1).numpy()[graph.regions[0]])
    data = gather_graphs(2, "train", seed=0, resolution=32, upright=True)
    assert not data.faces
    with pytest.raises(ValueError, match="faces"):
        train_regionnet(data, NetConfig(NUM_LABELS, hidden=8, upright=True, faces=True), epochs=1, progress=False)


def test_train_with_faces_writes_a_faces_network_and_refuses_flat_heights(tmp_path) -> None:
    weights = tmp_path / "faces.pt"
    assert main(["train", "--frames", "4", "--epochs", "1", "--hidden", "8", "--faces", "--out", str(weights)]) == 0
    assert LearnedSegmenter.from_file(weights).net.config.faces
    with pytest.raises(ValueError, match=r"--faces .* cannot go with --flat"):
        main(["train", "--frames", "4", "--faces", "--flat", "--out", str(tmp_path / "flat.pt")])


def test_the_region_bound_of_faces_gets_at_least_as_many_pixels_right(capsys) -> None:
    """Faces refine the regions (every face lies inside one region), so their majority labels are right
    on at least as many pixels."""
    test = scoring_frames("apartments", frames=3, seed=2)
    plain = region_bound_confusion(NetConfig(NUM_LABELS, upright=True), test)
    split = region_bound_confusion(NetConfig(NUM_LABELS, upright=True, faces=True), test)
    assert plain.sum() == split.sum() == 3 * 128 * 128
    assert np.trace(split) >= np.trace(plain) > 0.5 * plain.sum()
    assert main(["eval", "--frames", "2", "--no-baseline", "--region-bound"]) == 0
    assert capsys.readouterr().out.count("its regions with their majority true labels") == 2

"""The extent and occlusion descriptors (:attr:`NetConfig.extents`) and which networks read them."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from sb3_mavsn.perception.__main__ import main
from sb3_mavsn.perception.frames import GENERATED_FRAMES_PER_SCENE
from sb3_mavsn.perception.learned import LearnedSegmenter
from sb3_mavsn.perception.network import BASE_FEATURES, NUM_FEATURES, NetConfig, RegionNet, region_graph
from sb3_mavsn.perception.training import HELD_OUT_SCENES, family_frames, gather_graphs, train_regionnet
from sb3_mavsn.world.camera import FIELD_OF_VIEW_DEG
from sb3_mavsn.world.labels import NUM_LABELS

FOCAL = 0.5 * 32 / math.tan(math.radians(FIELD_OF_VIEW_DEG) / 2)


def _box_in_front_of_a_wall() -> tuple[np.ndarray, np.ndarray]:
    """A 32x32 frame: a green block of 6 columns x 5 rows at 2 m in front of a red wall at 4 m."""
    rgb = np.full((1, 32, 32, 3), (200, 40, 40), dtype=np.uint8)
    depth = np.full((1, 32, 32), 4.0, dtype=np.float32)
    rgb[0, 10:15, 12:18] = (40, 200, 40)
    depth[0, 10:15, 12:18] = 2.0
    return rgb, depth


def test_a_fronto_parallel_block_has_its_exact_width_no_depth_and_occludes_the_wall() -> None:
    rgb, depth = _box_in_front_of_a_wall()
    graph = region_graph(rgb, depth, np.zeros(1), extents=True)
    assert graph.num_regions == 2 and graph.features.shape[1] == NUM_FEATURES
    without = region_graph(rgb, depth, np.zeros(1))
    assert np.array_equal(without.features, graph.features[:, :BASE_FEATURES])
    block = graph.regions[0, 12, 14]
    wall = 1 - block
    lateral, forward, occluded = graph.features[block, BASE_FEATURES:]
    assert math.isclose(lateral, math.log(6 * 2.0 / FOCAL), rel_tol=1e-5)  # 6 pixel footprints at 2 m
    assert math.isclose(forward, math.log(0.01), rel_tol=1e-5)  # one depth: no extent along the view
    assert occluded == 0.0  # nothing nearer borders the block
    assert graph.features[wall, BASE_FEATURES + 2] == 1.0  # every boundary pair of the wall is the block in front
    assert math.isclose(graph.features[wall, BASE_FEATURES], math.log(32 * 4.0 / FOCAL), rel_tol=1e-5)


def test_a_receding_floor_has_a_forward_extent_that_a_level_camera_measures_from_depth() -> None:
    """Rows 84-127 of a 128x128 level view show a floor 1.5 m below the camera, the rows above a wall."""
    focal = 4 * FOCAL
    offsets = np.arange(128) + 0.5 - 64
    depth = np.where(offsets > 20, 1.5 * focal / np.maximum(offsets, 1e-6), 3.0).astype(np.float32)
    depth = np.repeat(depth[None, :, None], 128, axis=2)
    rgb = np.full((1, 128, 128, 3), (200, 200, 90), dtype=np.uint8)
    rgb[0, 84:] = (90, 90, 200)
    graph = region_graph(rgb, depth, np.zeros(1), extents=True)
    floor = graph.regions[0, 127, 0]
    assert (graph.regions[0, 84:] == floor).all() and graph.num_regions == 2
    expected = math.log(float(depth[0, 84, 0]) - float(depth[0, 127, 0]) + 0.01)
    assert math.isclose(graph.features[floor, BASE_FEATURES + 1], expected, rel_tol=1e-5)


def test_an_extents_network_reads_the_extents_and_old_configs_load_without_them() -> None:
    assert NetConfig.from_dict({"num_labels": NUM_LABELS, "hidden": 8, "rounds": 1}).extents is False
    rgb, depth = _box_in_front_of_a_wall()
    torch.manual_seed(0)
    net = RegionNet(NetConfig(NUM_LABELS, hidden=8, rounds=1, upright=True, extents=True)).eval()
    graph = region_graph(rgb, depth, np.zeros(1), extents=True)
    net.set_normalisation(graph.features)
    assert net.embed[0].in_features == net.feature_mean.shape[0] == NUM_FEATURES
    edges, weights = torch.from_numpy(graph.edges), torch.from_numpy(graph.weights)
    features = torch.from_numpy(graph.features)
    changed = features.clone()
    changed[:, BASE_FEATURES:] += 3.0
    with torch.no_grad():
        logits = net(features, edges, weights)
        assert not torch.equal(logits, net(changed, edges, weights))
    labels = net.predict(rgb, depth, np.zeros(1))  # predict computes the extents itself
    assert np.array_equal(labels[0], logits.argmax(dim=1).numpy()[graph.regions[0]])
    assert RegionNet(NetConfig(NUM_LABELS, hidden=8)).embed[0].in_features == BASE_FEATURES
    data = gather_graphs(2, "train", seed=0, resolution=32, upright=True)
    with pytest.raises(ValueError, match="extents"):
        train_regionnet(data, NetConfig(NUM_LABELS, hidden=8, upright=True, extents=True), epochs=1, progress=False)


def test_eval_scores_held_out_generated_scenes_that_training_cannot_reach(tmp_path, capsys) -> None:
    weights = tmp_path / "tiny.pt"
    assert main(["train", "--frames", "4", "--epochs", "1", "--hidden", "8", "--extents", "--out", str(weights)]) == 0
    assert LearnedSegmenter.from_file(weights).net.config.extents
    capsys.readouterr()
    assert main(["eval", "--weights", str(weights), "--frames", "3", "--held-out", "--seed", "4"]) == 0
    out = capsys.readouterr().out
    assert f"3 frames of held-out generated scenes from {HELD_OUT_SCENES}, seed 4" in out
    assert "nearest colour" not in out  # the baseline is fitted for the test scenes only
    for command in ("train", "eval"):
        with pytest.raises(SystemExit):
            main([command, "--seed", "-1"])
        assert "-1 is not a seed" in capsys.readouterr().err
    with pytest.raises(ValueError, match="held-out scenes"):
        gather_graphs(2 * GENERATED_FRAMES_PER_SCENE * HELD_OUT_SCENES + 1, "generated")


def test_rendering_in_worker_processes_gives_the_same_region_graphs() -> None:
    settings = {"split": "train", "seed": 3, "resolution": 32, "upright": True, "floor": True, "extents": True}
    alone = gather_graphs(6, **settings)
    shared = gather_graphs(6, workers=2, **settings)
    for field in ("features", "labels", "areas", "edges", "weights", "region_start", "edge_start"):
        assert np.array_equal(getattr(alone, field), getattr(shared, field)), field
    assert alone.num_frames == 6 and (alone.upright, alone.floor, alone.extents) == (True, True, True)
    with pytest.raises(ValueError, match="workers is 0; expected a positive integer"):
        gather_graphs(6, workers=0)


def test_family_shares_split_the_frames_and_bad_shares_are_refused() -> None:
    assert family_frames(7) == {"apartments": 4, "rooms": 3}  # the equal split of every earlier run
    assert family_frames(160_000, {"apartments": 0.7, "rooms": 0.3}) == {"apartments": 112_000, "rooms": 48_000}
    data = gather_graphs(5, seed=2, resolution=32, shares={"apartments": 0.2, "rooms": 0.8})
    assert data.num_frames == 5
    for shares, message in (
        ({"rooms": 1.0}, "expected one share for each of"),
        ({"apartments": 0.0, "rooms": 1.0}, "expected positive fractions"),
        ({"apartments": 0.5, "rooms": 0.6}, "expected 1"),
        ({"apartments": 0.1, "rooms": 0.9}, "expected at least one frame for each family"),
    ):
        with pytest.raises(ValueError, match=message):
            family_frames(5, shares)

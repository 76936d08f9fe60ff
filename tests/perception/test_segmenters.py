"""Segmenters: the oracle, the shipped learned segmenter, its training CLI and its input checks."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from sb3_mavsn.perception.__main__ import main
from sb3_mavsn.perception.frames import GENERATED_FRAMES_PER_SCENE, Frames, sample_frames
from sb3_mavsn.perception.learned import DEFAULT_WEIGHTS, LearnedSegmenter
from sb3_mavsn.perception.nearest_colour import NearestColourSegmenter
from sb3_mavsn.perception.network import (
    _BY_SUM,
    _LOG1P,
    HEIGHT_FEATURES,
    NUM_RELATIONS,
    WEIGHTS_FORMAT,
    NetConfig,
    RegionNet,
    _adjacency,
    _find_regions,
    _pixel_terms,
    _same_region,
    region_graph,
)
from sb3_mavsn.perception.scores import confusion, mean_iou
from sb3_mavsn.perception.segmenters import LEARNED_WEIGHTS, OracleSegmenter, make_segmenter
from sb3_mavsn.perception.training import gather_graphs, train_regionnet
from sb3_mavsn.scenes.families import generated_scene, load_scene
from sb3_mavsn.sim.navgrid import grid_to_world, reachable_mask
from sb3_mavsn.sim.render import Renderer, View
from sb3_mavsn.world.labels import AGENT_LABEL, CATALOG_DIGEST, NUM_LABELS, NUM_STRUCTURE_LABELS, category_label


@pytest.fixture(scope="module")
def view() -> View:
    scene = load_scene("rooms", 25)  # a test kitchen
    gx, gz = np.nonzero(reachable_mask(scene))
    x, z = grid_to_world(scene.bounds, gx[len(gx) // 2], gz[len(gz) // 2])
    return Renderer(scene, 128, 128).render(float(x), float(z), 90, 30)


@pytest.fixture(scope="module")
def test_frames() -> dict[str, Frames]:
    return {family: sample_frames(family, "test", 6, seed=11) for family in ("rooms", "apartments")}


def test_oracle_returns_a_copy_of_the_renderer_labels(view: View) -> None:
    oracle = make_segmenter("oracle")
    assert isinstance(oracle, OracleSegmenter) and not oracle.needs_rgb
    labels = oracle.segment(view)
    assert labels.dtype == np.int16 and np.array_equal(labels, view.semantic)
    labels[0, 0] += 1
    assert not np.array_equal(labels, view.semantic)
    assert np.array_equal(oracle.segment_views([view, view]), np.stack([view.semantic] * 2))


@pytest.mark.parametrize("name", list(LEARNED_WEIGHTS))
def test_shipped_weights_load_as_plain_tensors_and_segment_a_frame(name: str, view: View) -> None:
    payload = torch.load(LEARNED_WEIGHTS[name], weights_only=True)
    assert payload["format"] == WEIGHTS_FORMAT
    assert payload["meta"]["num_labels"] == NUM_LABELS and payload["meta"]["resolution"] == 128
    assert payload["meta"]["catalog_digest"] == CATALOG_DIGEST and payload["config"]["upright"]
    assert LEARNED_WEIGHTS[name].stat().st_size <= 10_000_000
    seg = make_segmenter(name)
    assert isinstance(seg, LearnedSegmenter) and seg.needs_rgb and seg is LearnedSegmenter.shipped(name)
    labels = seg.segment(view)
    assert labels.shape == (128, 128) and labels.dtype == np.int16
    assert labels.min() >= 0 and labels.max() < NUM_LABELS
    assert np.array_equal(seg.segment_views([view, view]), np.stack([labels, labels]))


@pytest.mark.parametrize("family", ["rooms", "apartments"])
def test_learned_beats_nearest_colour_by_a_wide_margin(family: str, test_frames: dict[str, Frames]) -> None:
    frames = test_frames[family]
    # The baseline is fitted on the very frames it is scored on: a generous reference.
    colour = NearestColourSegmenter.fit(frames).predict(frames.rgb)
    learned = LearnedSegmenter.from_file().segment_arrays(frames.rgb, frames.depth, frames.horizon)
    baseline = mean_iou(confusion(frames.semantic, colour, NUM_LABELS))
    score = mean_iou(confusion(frames.semantic, learned, NUM_LABELS))
    assert score > baseline + 0.25, (score, baseline)


def test_regions_partition_the_frame(test_frames: dict[str, Frames]) -> None:
    frames = test_frames["rooms"]
    graph = region_graph(frames.rgb[:2], frames.depth[:2])
    assert graph.regions.shape == (2, 128, 128)
    assert np.array_equal(np.unique(graph.regions), np.arange(graph.num_regions))
    assert graph.regions[0].max() < graph.regions[1].min()  # frames own disjoint id ranges
    assert graph.features.shape[0] == graph.num_regions and np.isfinite(graph.features).all()
    assert (graph.edges[:, 0] != graph.edges[:, 1]).all()


def _flood_fill_regions(terms: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """Reference: regions by flood fill from each unlabelled pixel in raster order."""
    h, w = depth.shape
    out = np.full((h, w), -1)
    count = 0
    for start in np.ndindex(h, w):
        if out[start] >= 0:
            continue
        out[start], stack = count, [start]
        while stack:
            y, x = stack.pop()
            for v, u in ((y - 1, x), (y + 1, x), (y, x - 1), (y, x + 1)):
                if 0 <= v < h and 0 <= u < w and out[v, u] < 0 and _same_region.py_func(terms, depth, y, x, v, u):
                    out[v, u] = count
                    stack.append((v, u))
        count += 1
    return out


def test_regions_are_the_connected_components_in_raster_order() -> None:
    """A U-shaped region (its arms meet only at the bottom) cut by a depth step, with and without noise pixels."""
    rgb = np.full((12, 12, 3), (200, 40, 40), dtype=np.uint8)
    rgb[:9, 3:9] = (40, 200, 40)  # splits the red into a U
    depth = np.full((12, 12), 2.0, dtype=np.float32)
    depth[:, 10:] = 3.0  # a depth step cuts off the red on the right
    noisy = rgb.copy()
    noisy[np.random.default_rng(1).random((12, 12)) < 0.1] = (40, 40, 200)
    for frame in (rgb, noisy):
        terms = _pixel_terms(frame, _LOG1P, _BY_SUM)
        regions = np.empty((12, 12), dtype=np.int64)
        count = _find_regions(terms, depth, np.zeros((12, 12), dtype=bool), regions)
        expected = _flood_fill_regions(terms, depth)
        assert count == expected.max() + 1 and np.array_equal(regions, expected)
    assert regions.shape == (12, 12) and count > 3
    clean = np.empty((12, 12), dtype=np.int64)
    assert _find_regions(_pixel_terms(rgb, _LOG1P, _BY_SUM), depth, np.zeros((12, 12), dtype=bool), clean) == 3
    assert clean[0, 0] == clean[0, 9] == 0 and clean[0, 3] == 1 and clean[0, 11] == 2


def test_adjacency_matches_its_definition() -> None:
    """Edges sorted and unique; relation k's weight is the edge's share of its region's relation-k pairs."""
    rng = np.random.default_rng(0)
    count = 7
    pairs = np.stack([rng.integers(0, count, 500), rng.integers(0, count, 500), rng.integers(0, 3, 500)], axis=1)
    pairs = pairs[pairs[:, 0] != pairs[:, 1]]
    edges, weights = _adjacency(pairs, count)
    keys = pairs[:, 0] * count + pairs[:, 1]
    assert np.array_equal(edges[:, 0] * count + edges[:, 1], np.unique(keys))
    assert weights.dtype == np.float32
    for (region, neighbour), row in zip(edges, weights, strict=True):
        mine = pairs[(pairs[:, 0] == region) & (pairs[:, 1] == neighbour)]
        around = pairs[pairs[:, 0] == region]
        for k in range(NUM_RELATIONS):
            share = (mine[:, 2] == k).sum() / max((around[:, 2] == k).sum(), 1) if k else len(mine) / len(around)
            assert row[k] == np.float32(share)
    empty_edges, empty_weights = _adjacency(np.zeros((0, 3), dtype=np.int64), count)
    assert empty_edges.shape == (0, 2) and empty_weights.shape == (0, NUM_RELATIONS)


def test_train_cli_writes_a_loadable_weights_file(tmp_path, view: View) -> None:
    out = tmp_path / "tiny.pt"
    assert main(["train", "--frames", "8", "--epochs", "1", "--hidden", "16", "--out", str(out)]) == 0
    payload = torch.load(out, weights_only=True)
    assert payload["meta"]["frames"] == 8 and payload["meta"]["epochs"] == 1
    assert LearnedSegmenter.from_file(out).segment(view).shape == (128, 128)
    assert not list(tmp_path.glob(".tmp-*"))  # written atomically, nothing left behind


def test_bad_weights_files_raise_value_errors_naming_them(tmp_path) -> None:
    missing = tmp_path / "missing.pt"
    with pytest.raises(ValueError, match=r"missing\.pt"):
        LearnedSegmenter.from_file(missing)
    corrupted = tmp_path / "corrupted.pt"
    corrupted.write_bytes(DEFAULT_WEIGHTS.read_bytes()[:1000])
    with pytest.raises(ValueError, match=r"corrupted\.pt.*corrupted"):
        make_segmenter("learned", corrupted)
    foreign = tmp_path / "foreign.pt"
    torch.save({"weights": torch.zeros(3)}, foreign)
    with pytest.raises(ValueError, match=r"foreign\.pt"):
        LearnedSegmenter.from_file(foreign)
    mismatched = tmp_path / "mismatched.pt"
    payload = torch.load(DEFAULT_WEIGHTS, weights_only=True)
    payload["config"]["hidden"] += 1
    torch.save(payload, mismatched)
    with pytest.raises(ValueError, match="does not match"):
        LearnedSegmenter.from_file(mismatched)


def test_eval_cli_turns_a_bad_weights_file_into_exit_code_2(tmp_path, capsys) -> None:
    from sb3_mavsn.cli import run_cli

    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a torch file")
    assert run_cli(main, ["eval", "--weights", str(bad), "--frames", "2"]) == 2
    assert "bad.pt" in capsys.readouterr().err


def test_wrong_shaped_inputs_raise_value_errors_naming_them(view: View) -> None:
    seg = LearnedSegmenter.from_file()
    one = np.zeros(1)
    with pytest.raises(ValueError, match="rgb"):
        seg.segment_arrays(view.rgb, view.depth, one)  # missing batch axis
    with pytest.raises(ValueError, match="rgb"):
        seg.segment_arrays(view.rgb[None].astype(np.float32), view.depth[None], one)
    with pytest.raises(ValueError, match="depth"):
        seg.segment_arrays(view.rgb[None], view.depth[None, :64], one)
    with pytest.raises(ValueError, match="horizons"):
        seg.segment_arrays(view.rgb[None], view.depth[None], np.zeros(2))
    no_colour = View(rgb=None, depth=view.depth, semantic=view.semantic, instance=view.instance)
    with pytest.raises(ValueError, match="rgb"):
        seg.segment(no_colour)


def test_unknown_segmenter_name_raises() -> None:
    with pytest.raises(ValueError, match="'maskrcnn'"):
        make_segmenter("maskrcnn")


def test_weights_for_another_catalog_version_are_refused_in_one_line(tmp_path) -> None:
    other = tmp_path / "other_catalog.pt"
    payload = torch.load(DEFAULT_WEIGHTS, weights_only=True)
    payload["meta"]["catalog_digest"] = "0123456789abcdef"
    torch.save(payload, other)
    with pytest.raises(ValueError, match="0123456789abcdef") as error:
        LearnedSegmenter.from_file(other)
    assert CATALOG_DIGEST in str(error.value) and "\n" not in str(error.value)


def test_frames_can_show_other_agents_and_stay_reproducible() -> None:
    with_agents = sample_frames("rooms", "train", 40, seed=4, resolution=32, agents_in_view=1.0)
    assert (with_agents.semantic == AGENT_LABEL).any(axis=(1, 2)).mean() > 0.5
    again = sample_frames("rooms", "train", 40, seed=4, resolution=32, agents_in_view=1.0)
    assert np.array_equal(with_agents.rgb, again.rgb) and np.array_equal(with_agents.horizon, again.horizon)
    alone = sample_frames("rooms", "train", 40, seed=4, resolution=32)
    assert not (alone.semantic == AGENT_LABEL).any()
    assert set(np.unique(alone.horizon)) <= {-30.0, 0.0, 30.0, 60.0}
    with pytest.raises(ValueError, match="agents_in_view"):
        sample_frames("rooms", "train", 4, agents_in_view=1.5)


def test_upright_heights_equal_flat_ones_at_horizon_zero_and_follow_the_tilt_otherwise(
    test_frames: dict[str, Frames],
) -> None:
    frames = test_frames["rooms"]
    flat = region_graph(frames.rgb[:2], frames.depth[:2])
    level = region_graph(frames.rgb[:2], frames.depth[:2], np.zeros(2))
    assert np.array_equal(flat.features, level.features)
    tilted = region_graph(frames.rgb[:1], frames.depth[:1], np.array([30.0]))
    # a camera looking down sees every point lower relative to itself than the image suggests
    assert (tilted.features[:, 24] <= flat.features[: tilted.num_regions, 24] + 1e-6).all()
    assert not np.allclose(tilted.features[:, 24], flat.features[: tilted.num_regions, 24])


def test_views_without_a_horizon_and_mismatched_training_features_are_refused(view: View) -> None:
    seg = LearnedSegmenter.from_file()
    no_horizon = View(rgb=view.rgb, depth=view.depth, semantic=view.semantic, instance=view.instance)
    with pytest.raises(ValueError, match="horizon"):
        seg.segment(no_horizon)
    with pytest.raises(ValueError, match="horizon"):
        seg.segment_views([view, no_horizon])
    data = gather_graphs(2, "train", seed=0, resolution=32, upright=False)
    with pytest.raises(ValueError, match="upright"):
        train_regionnet(data, NetConfig(NUM_LABELS, hidden=8, upright=True), epochs=1, progress=False)


def test_weights_without_a_catalog_digest_are_refused_in_one_line(tmp_path) -> None:
    older = tmp_path / "no_digest.pt"
    payload = torch.load(DEFAULT_WEIGHTS, weights_only=True)
    del payload["meta"]["catalog_digest"]
    torch.save(payload, older)
    with pytest.raises(ValueError, match="carry no catalog_digest") as error:
        LearnedSegmenter.from_file(older)
    assert CATALOG_DIGEST in str(error.value) and "\n" not in str(error.value)


def test_generated_frames_come_from_consecutive_generated_scenes() -> None:
    frames = sample_frames("rooms", "generated", 2 * GENERATED_FRAMES_PER_SCENE, seed=2, resolution=32, first_scene=3)
    later = sample_frames("rooms", "generated", GENERATED_FRAMES_PER_SCENE, seed=2, resolution=32, first_scene=4)
    assert not np.array_equal(frames.rgb[:GENERATED_FRAMES_PER_SCENE], later.rgb)
    again = sample_frames("rooms", "generated", 2 * GENERATED_FRAMES_PER_SCENE, seed=2, resolution=32, first_scene=3)
    assert np.array_equal(frames.rgb, again.rgb) and np.array_equal(frames.semantic, again.semantic)
    scene = generated_scene("rooms", 3)
    assert set(np.unique(frames.semantic[:GENERATED_FRAMES_PER_SCENE])) <= {
        *range(NUM_STRUCTURE_LABELS),
        *(category_label(obj.category) for obj in scene.objects),
    }


def test_floor_heights_shift_exactly_the_height_descriptors_by_the_camera_height(
    test_frames: dict[str, Frames],
) -> None:
    frames = test_frames["apartments"]
    above_camera = region_graph(frames.rgb[:2], frames.depth[:2], frames.horizon[:2])
    above_floor = region_graph(frames.rgb[:2], frames.depth[:2], frames.horizon[:2], frames.camera_heights[:2])
    assert frames.camera_height == 0.9
    others = np.ones(above_camera.features.shape[1], dtype=bool)
    others[HEIGHT_FEATURES] = False
    assert np.array_equal(above_camera.features[:, others], above_floor.features[:, others])
    lifted = above_camera.features[:, HEIGHT_FEATURES] + np.float32(0.9)
    assert np.array_equal(lifted, above_floor.features[:, HEIGHT_FEATURES])
    # the floor, seen at the bottom of a level view, lies near height 0 above the floor
    level = sample_frames("rooms", "test", 4, seed=2)
    graph = region_graph(level.rgb, level.depth, level.horizon, level.camera_heights)
    on_floor = np.bincount(graph.regions.ravel(), weights=(level.semantic == 0).ravel(), minlength=graph.num_regions)
    floor_regions = np.flatnonzero(on_floor > 0.9 * np.bincount(graph.regions.ravel(), minlength=graph.num_regions))
    assert len(floor_regions) > 0 and np.abs(graph.features[floor_regions, 24]).max() < 0.05


def test_a_floor_network_asks_for_camera_heights_and_needs_upright_heights(view: View) -> None:
    net = RegionNet(NetConfig(NUM_LABELS, hidden=8, rounds=1, upright=True, floor=True))
    with pytest.raises(ValueError, match="camera heights"):
        net.predict(view.rgb[None], view.depth[None], np.array([view.horizon]))
    labels = net.predict(view.rgb[None], view.depth[None], np.array([view.horizon]), np.array([view.camera_height]))
    seg = LearnedSegmenter(net, {"catalog_digest": CATALOG_DIGEST})
    assert np.array_equal(seg.segment(view), labels[0])
    no_height = View(view.rgb, view.depth, view.semantic, view.instance, view.horizon)
    with pytest.raises(ValueError, match="camera height"):
        seg.segment_views([view, no_height])
    with pytest.raises(ValueError, match="camera_heights"):
        seg.segment_arrays(view.rgb[None], view.depth[None], np.array([30.0]), np.array([1.5, 1.5]))
    with pytest.raises(ValueError, match="malformed"):
        NetConfig.from_dict({"num_labels": NUM_LABELS, "hidden": 8, "rounds": 1, "upright": False, "floor": True})
    data = gather_graphs(2, "train", seed=0, resolution=32, upright=True)
    with pytest.raises(ValueError, match="floor"):
        train_regionnet(data, NetConfig(NUM_LABELS, hidden=8, upright=True, floor=True), epochs=1, progress=False)


def test_views_carry_their_camera_height_and_no_other_segmenter_is_shipped(view: View) -> None:
    assert view.camera_height == load_scene("rooms", 25).camera_height == 1.5
    with pytest.raises(ValueError, match="learned-v9"):
        LearnedSegmenter.shipped("learned-v9")
    assert LearnedSegmenter.shipped("learned") is LearnedSegmenter.from_file()


def test_a_narrow_message_network_sends_a_projection_along_edges_only(test_frames: dict[str, Frames]) -> None:
    old = NetConfig.from_dict({"num_labels": NUM_LABELS, "hidden": 8, "rounds": 2})
    assert old.message == 0 and old.message_width == 8 and len(RegionNet(old).send) == 0
    with pytest.raises(ValueError, match="malformed"):
        NetConfig.from_dict({"num_labels": NUM_LABELS, "hidden": 8, "rounds": 2, "message": -1})
    torch.manual_seed(0)
    net = RegionNet(NetConfig(NUM_LABELS, hidden=8, rounds=2, message=3)).eval()
    assert [layer.out_features for layer in net.send] == [3, 3]
    assert [layer.in_features for layer in net.mix] == [8 + NUM_RELATIONS * 3] * 2
    frames = test_frames["rooms"]
    graph = region_graph(frames.rgb[:2], frames.depth[:2])
    first = int(graph.regions[1].min())  # frame 1's regions follow frame 0's
    src, dst = graph.edges[:, 0], graph.edges[:, 1]
    region = int(src[src < first][0])  # a region of frame 0 with a neighbour
    neighbour = int(dst[src == region][0])
    stranger = first + 1  # a region of frame 1
    features = torch.from_numpy(graph.features)
    edges, weights = torch.from_numpy(graph.edges), torch.from_numpy(graph.weights)

    def logits_with(changed_region: int) -> torch.Tensor:
        changed = features.clone()
        changed[changed_region] += 2.0
        with torch.no_grad():
            return net(changed, edges, weights)[region]

    with torch.no_grad():
        base = net(features, edges, weights)[region]
    assert not torch.equal(base, logits_with(neighbour))  # messages flow along an edge
    assert torch.equal(base, logits_with(stranger))  # and nowhere else


def test_train_cli_writes_a_narrow_message_network(tmp_path) -> None:
    out = tmp_path / "narrow.pt"
    assert main(["train", "--frames", "8", "--epochs", "1", "--hidden", "16", "--message", "4", "--out", str(out)]) == 0
    config = LearnedSegmenter.from_file(out).net.config
    assert (config.hidden, config.message) == (16, 4)
    with pytest.raises(SystemExit):
        main(["train", "--frames", "8", "--message", "0", "--out", str(out)])

"""Per-label logit offsets fitted for mIoU and folded into a segmenter's classifier bias."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest
import torch

from sb3_mavsn.perception.__main__ import main
from sb3_mavsn.perception.calibration import (
    RegionScores,
    family_scores,
    fit_offsets,
    offset_miou,
    with_offsets,
)
from sb3_mavsn.perception.network import NetConfig, RegionNet, load_weights
from sb3_mavsn.perception.training import family_frames, gather_graphs, region_logits
from sb3_mavsn.world.labels import NUM_LABELS


def _scores(seed: int, favoured: float, noise: float = 1.0, regions: int = 3000, labels: int = 5) -> RegionScores:
    """Regions whose logits point at their label, with label 0 pushed up by ``favoured``."""
    rng = np.random.default_rng(seed)
    truth = rng.choice(labels, size=regions, p=np.linspace(1.0, 2.0, labels) / np.linspace(1.0, 2.0, labels).sum())
    logits = 2.0 * np.eye(labels)[truth] + noise * rng.standard_normal((regions, labels))
    logits[:, 0] += favoured
    return RegionScores(logits.astype(np.float32), truth, rng.uniform(1.0, 50.0, regions))


def test_an_over_favoured_label_is_pushed_back_and_miou_rises() -> None:
    families = [_scores(0, favoured=1.5), _scores(1, favoured=1.5)]
    offsets, history = fit_offsets(families)
    assert history[-1] > history[0] + 0.05
    assert history == sorted(history)
    assert offsets[0] - offsets[1:].mean() < -0.8  # most of the 1.5 taken back
    assert offset_miou(families, offsets) == pytest.approx(history[-1], abs=1e-12)


def test_logits_that_are_already_right_get_no_offsets() -> None:
    truth = np.arange(40) % 4
    exact = RegionScores((5.0 * np.eye(4)[truth]).astype(np.float32), truth, np.ones(40))
    offsets, history = fit_offsets([exact])
    assert np.array_equal(offsets, np.zeros(4, dtype=np.float32))
    assert history == [1.0, 1.0]  # one sweep that moved nothing ends the ascent


def test_bad_families_and_sweeps_are_refused() -> None:
    with pytest.raises(ValueError, match="families is empty"):
        fit_offsets([])
    with pytest.raises(ValueError, match=r"families have \[5, 3\] labels"):
        fit_offsets([_scores(0, 0.0), _scores(0, 0.0, labels=3)])
    with pytest.raises(ValueError, match="sweeps is 0"):
        fit_offsets([_scores(0, 0.0)], sweeps=0)
    with pytest.raises(ValueError, match=r"logits \(4, 2\), labels \(3,\)"):
        RegionScores(np.zeros((4, 2)), np.zeros(3, dtype=np.int64), np.ones(4))


@pytest.fixture(scope="module")
def net_and_data():
    data = gather_graphs(6, "train", seed=0, resolution=32, upright=True)
    torch.manual_seed(0)
    net = RegionNet(NetConfig(NUM_LABELS, hidden=8, upright=True)).eval()
    net.set_normalisation(data.features)
    return net, data


def test_offsets_fold_into_the_bias_of_a_copy(net_and_data) -> None:
    net, data = net_and_data
    before = {k: v.clone() for k, v in net.state_dict().items()}
    offsets = np.linspace(-1.0, 1.0, NUM_LABELS).astype(np.float32)
    calibrated = with_offsets(net, offsets)
    np.testing.assert_allclose(region_logits(data, calibrated), region_logits(data, net) + offsets, atol=1e-5)
    assert all(torch.equal(before[k], v) for k, v in net.state_dict().items())
    with pytest.raises(ValueError, match=rf"shape \(3,\); expected finite values of shape \({NUM_LABELS},\)"):
        with_offsets(net, np.zeros(3))
    with pytest.raises(ValueError, match="expected finite values"):
        with_offsets(net, np.full(NUM_LABELS, np.nan))


def test_family_scores_split_the_regions_in_the_gathered_order(net_and_data) -> None:
    net, data = net_and_data
    scores = family_scores(data, net, family_frames(data.num_frames))
    assert sum(len(s.labels) for s in scores.values()) == len(data.labels)
    first = scores[sorted(scores)[0]]
    np.testing.assert_array_equal(first.labels, data.labels[: len(first.labels)])
    with pytest.raises(ValueError, match="adds up to 7; expected the 6 of data"):
        family_scores(data, net, {"apartments": 4, "rooms": 3})


def test_calibrate_cli_writes_weights_that_name_their_source(tmp_path) -> None:
    source, out = tmp_path / "source.pt", tmp_path / "calibrated.pt"
    assert main(["train", "--frames", "8", "--epochs", "1", "--hidden", "16", "--out", str(source)]) == 0
    assert main(["calibrate", "--weights", str(source), "--frames", "8", "--sweeps", "1", "--out", str(out)]) == 0
    net, meta = load_weights(out)
    original, _ = load_weights(source)
    calibration = meta["calibration"]
    assert calibration["source"] == {"file": "source.pt", "sha256": hashlib.sha256(source.read_bytes()).hexdigest()}
    shift = (net.classifier.bias - original.classifier.bias).detach().numpy()
    np.testing.assert_allclose(shift, calibration["offsets"], atol=0.006)  # offsets are recorded to 2 decimals
    assert torch.equal(net.classifier.weight, original.classifier.weight)
    objective = calibration["objective"]
    assert objective == sorted(objective)
    with pytest.raises(ValueError, match="calibrated already"):
        main(["calibrate", "--weights", str(out), "--frames", "8", "--out", str(tmp_path / "again.pt")])

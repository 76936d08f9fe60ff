"""Training a segmenter further from given weights, and averaging its weights over epochs (SWA)."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest
import torch

from sb3_mavsn.perception.__main__ import main
from sb3_mavsn.perception.network import NetConfig, RegionNet, load_weights
from sb3_mavsn.perception.training import GraphSet, gather_graphs, train_regionnet
from sb3_mavsn.world.labels import NUM_LABELS

CONFIG = NetConfig(NUM_LABELS, hidden=8, upright=True)


@pytest.fixture(scope="module")
def data() -> GraphSet:
    return gather_graphs(6, "train", seed=0, resolution=32, upright=True)


def _start(data: GraphSet) -> RegionNet:
    torch.manual_seed(3)
    net = RegionNet(CONFIG).eval()
    net.set_normalisation(data.features * 2.0)  # not the data's own: must be kept, not recomputed
    return net


def _state(net: RegionNet) -> dict[str, torch.Tensor]:
    return {k: v.detach().clone() for k, v in net.state_dict().items()}


def test_averaging_at_zero_learning_rate_returns_the_start_and_leaves_it_untouched(data: GraphSet) -> None:
    start = _start(data)
    before = _state(start)
    net, summary = train_regionnet(data, CONFIG, epochs=3, batch_frames=2, lr=0.0, progress=False, start=start,
                                   average=True)  # fmt: skip
    assert net is not start and all(torch.equal(before[k], v) for k, v in start.state_dict().items())
    for key, value in net.state_dict().items():
        torch.testing.assert_close(value, before[key], rtol=0, atol=1e-6)
    assert summary["schedule"] == "constant, weights averaged over the epochs"


def test_the_average_lies_between_the_start_and_the_last_epoch(data: GraphSet) -> None:
    start = _start(data)
    one, _ = train_regionnet(data, CONFIG, 1, 2, lr=1e-2, progress=False, start=start, average=True)
    two, _ = train_regionnet(data, CONFIG, 2, 2, lr=1e-2, progress=False, start=start, average=True)
    # the 2-epoch run's first epoch is the 1-epoch run (same seed, batches and optimiser state),
    # so its mean is half that epoch's weights and half the second's: it differs from both ends
    w0, w1, w2 = (torch.cat([p.detach().flatten() for p in n.parameters()]) for n in (start, one, two))
    assert not torch.allclose(w2, w1) and not torch.allclose(w2, w0)
    assert torch.equal(one.feature_mean, start.feature_mean)


def test_a_start_of_another_architecture_is_refused(data: GraphSet) -> None:
    wider = RegionNet(NetConfig(NUM_LABELS, hidden=16, upright=True))
    with pytest.raises(ValueError, match=r"start network has NetConfig\(.*hidden=16.*; expected NetConfig\(.*hidden=8"):
        train_regionnet(data, CONFIG, 1, progress=False, start=wider)


def test_train_cli_starts_from_weights_and_names_them(tmp_path, monkeypatch) -> None:
    first, second = tmp_path / "first.pt", tmp_path / "second.pt"
    tiny = ["--frames", "8", "--epochs", "1", "--hidden", "16"]
    assert main(["train", *tiny, "--out", str(first)]) == 0
    assert main(["train", *tiny, "--start", str(first), "--average", "--lr", "1e-3", "--out", str(second)]) == 0
    _, meta = load_weights(second)
    assert meta["start"] == {"file": "first.pt", "sha256": hashlib.sha256(first.read_bytes()).hexdigest()}
    assert meta["schedule"] == "constant, weights averaged over the epochs"

    def no_rendering(*args: object, **kwargs: object) -> None:
        raise AssertionError("frames were rendered before the start was checked")

    monkeypatch.setattr("sb3_mavsn.perception.__main__.gather_graphs", no_rendering)
    with pytest.raises(ValueError, match=r"--start '.*first\.pt' has hidden=16 \(this run: 32\)"):
        main(["train", "--frames", "8", "--hidden", "32", "--start", str(first), "--out", str(second)])
    assert np.isfinite(meta["final_loss"])

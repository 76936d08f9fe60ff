"""Distilling a segmenter from teachers: their mean probabilities per region, and the student's loss."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest
import torch

from sb3_mavsn.perception.__main__ import main
from sb3_mavsn.perception.network import NetConfig, RegionNet, load_weights
from sb3_mavsn.perception.training import GraphSet, gather_graphs, teacher_probabilities, train_regionnet
from sb3_mavsn.world.labels import NUM_LABELS


@pytest.fixture(scope="module")
def data() -> GraphSet:
    return gather_graphs(6, "train", seed=0, resolution=32, upright=True)


def _net(data: GraphSet, seed: int) -> RegionNet:
    torch.manual_seed(seed)
    net = RegionNet(NetConfig(NUM_LABELS, hidden=8, upright=True)).eval()
    net.set_normalisation(data.features)
    return net


def _weights(net: RegionNet) -> list[torch.Tensor]:
    return [p.detach().clone() for p in net.parameters()]


def test_teacher_probabilities_are_the_mean_softmax_of_each_frame_on_its_own(data: GraphSet) -> None:
    teachers = [_net(data, 1), _net(data, 2)]
    probs = teacher_probabilities(data, teachers, batch_frames=4)  # batches of 4 frames and a last one of 2
    assert probs.shape == (len(data.labels), NUM_LABELS) and probs.dtype == np.float32
    np.testing.assert_allclose(probs.sum(axis=1), 1.0, atol=1e-5)
    for frame in range(data.num_frames):
        features, edges, weights, _, _ = data.batch(np.array([frame]))
        with torch.inference_mode():
            alone = sum(torch.softmax(t(features, edges, weights), dim=1) for t in teachers) / 2
        np.testing.assert_allclose(probs[data.regions_of(np.array([frame]))], alone.numpy(), atol=1e-6)
    assert not np.allclose(probs, teacher_probabilities(data, teachers[:1]))  # both teachers count


def test_no_weight_on_the_teachers_trains_the_plain_network_bit_for_bit(data: GraphSet) -> None:
    config = NetConfig(NUM_LABELS, hidden=8, upright=True)
    plain, _ = train_regionnet(data, config, epochs=2, batch_frames=2, progress=False)
    soft = teacher_probabilities(data, [_net(data, 1)])
    distilled, summary = train_regionnet(
        data, config, epochs=2, batch_frames=2, progress=False, soft_targets=soft, soft_weight=0.0
    )
    assert all(torch.equal(a, b) for a, b in zip(_weights(plain), _weights(distilled), strict=True))
    assert summary["soft_weight"] == 0.0


def test_a_student_follows_its_teachers_where_they_disagree_with_the_labels(data: GraphSet) -> None:
    config = NetConfig(NUM_LABELS, hidden=16, upright=True)
    wrong = (data.labels + 1) % NUM_LABELS  # every region's label shifted by one
    soft = np.eye(NUM_LABELS, dtype=np.float32)[wrong]
    student, _ = train_regionnet(
        data, config, epochs=40, batch_frames=6, lr=1e-2, progress=False, soft_targets=soft, soft_weight=1.0
    )
    features, edges, weights, labels, areas = data.batch(np.arange(data.num_frames))
    with torch.inference_mode():
        predicted = student(features, edges, weights).argmax(dim=1).numpy()
    agree = np.average(predicted == wrong, weights=areas.numpy())
    assert agree > 0.8 and np.average(predicted == labels.numpy(), weights=areas.numpy()) < 0.2


def test_bad_soft_targets_and_teachers_are_refused_naming_them(data: GraphSet) -> None:
    config = NetConfig(NUM_LABELS, hidden=8, upright=True)
    soft = teacher_probabilities(data, [_net(data, 1)])
    with pytest.raises(ValueError, match=r"soft_weight is 1\.5; expected a number in 0\.\.1"):
        train_regionnet(data, config, epochs=1, progress=False, soft_targets=soft, soft_weight=1.5)
    with pytest.raises(ValueError, match=r"soft_targets have shape"):
        train_regionnet(data, config, epochs=1, progress=False, soft_targets=soft[1:])
    with pytest.raises(ValueError, match="teachers is empty"):
        teacher_probabilities(data, [])
    flat = RegionNet(NetConfig(NUM_LABELS, hidden=8, upright=False))
    with pytest.raises(ValueError, match=r"teacher 1\.upright is False but the graphs are gathered with upright=True"):
        teacher_probabilities(data, [_net(data, 1), flat])


def test_train_cli_distils_and_names_its_teachers_by_digest(tmp_path) -> None:
    teacher = tmp_path / "teacher.pt"
    student = tmp_path / "student.pt"
    tiny = ["--frames", "8", "--epochs", "1", "--hidden", "16"]
    assert main(["train", *tiny, "--out", str(teacher)]) == 0
    assert main(["train", *tiny, "--teachers", str(teacher), "--soft-weight", "0.5", "--out", str(student)]) == 0
    _, meta = load_weights(student)
    digest = hashlib.sha256(teacher.read_bytes()).hexdigest()
    assert meta["teachers"] == [{"file": "teacher.pt", "sha256": digest}] and meta["soft_weight"] == 0.5
    assert "--teachers" in str(meta["command"])
    with pytest.raises(SystemExit):
        main(["train", *tiny, "--teachers", str(teacher), "--soft-weight", "2", "--out", str(student)])
    with pytest.raises(ValueError, match=r"--soft-weight 0\.5 needs --teachers"):
        main(["train", *tiny, "--soft-weight", "0.5", "--out", str(student)])


def test_train_cli_refuses_a_teacher_of_other_descriptors_before_rendering(tmp_path, monkeypatch) -> None:
    teacher = tmp_path / "teacher.pt"
    assert main(["train", "--frames", "8", "--epochs", "1", "--hidden", "16", "--out", str(teacher)]) == 0

    def no_rendering(*args: object, **kwargs: object) -> None:
        raise AssertionError("frames were rendered before the teachers were checked")

    monkeypatch.setattr("sb3_mavsn.perception.__main__.gather_graphs", no_rendering)
    with pytest.raises(ValueError, match=r"teacher '.*teacher\.pt'\.extents is False .* extents=True"):
        main(["train", "--frames", "8", "--extents", "--teachers", str(teacher), "--out", str(tmp_path / "s.pt")])

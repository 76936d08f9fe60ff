"""Map autoencoder: shapes, round trips, the shipped weights, their IoU on test maps, the train CLI, errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from torch.nn import functional as F  # noqa: N812 - the universal torch spelling

from sb3_mavsn.comm.__main__ import main
from sb3_mavsn.comm.autoencoder import (
    BLOCK,
    DEFAULT_WEIGHTS,
    FRAME_SHAPE,
    MESSAGE_DTYPE,
    PATCH,
    CodecConfig,
    MapAutoencoder,
    MapCodec,
    block_layout,
    compression_ratio,
    pack_blocks,
)
from sb3_mavsn.comm.dataset import TOUR, VIEW, gather_scene
from sb3_mavsn.comm.training import evaluate
from sb3_mavsn.mapping.semantic_map import EXPLORED, MAP_CAP, NUM_CHANNELS, MapFrame, SemanticMap

IOU_FLOOR = 0.55
"""Pooled IoU the shipped weights must reach on the maps of ``room_maps`` (measured 0.637)."""


@pytest.fixture(scope="module")
def tiny() -> MapCodec:
    torch.manual_seed(0)
    return MapCodec(MapAutoencoder(CodecConfig(hidden=8, bottleneck=2, latent=16)), (0.5, 0.5, 0.5))


@pytest.fixture(scope="module")
def shipped() -> MapCodec:
    return MapCodec.load()


@pytest.fixture(scope="module")
def room_maps():
    """A few single views and tour maps of one TEST room (and its shape)."""
    return gather_scene("rooms", 20, views=4, walks=1, walk_steps=24, seed=3)


def random_map(rng: np.random.Generator, shape: tuple[int, int] = (90, 70)) -> np.ndarray:
    m = np.zeros((NUM_CHANNELS, *shape), dtype=np.uint8)
    m[EXPLORED, 10:60, 5:40] = 1
    m[3, 20:30, 10:20] = rng.integers(1, MAP_CAP + 1, size=(10, 10))
    return m


def test_round_trip_shapes_dtype_and_range(tiny: MapCodec) -> None:
    m = random_map(np.random.default_rng(0))
    message = tiny.encode(m)
    assert message.shape == (16,) and message.dtype == MESSAGE_DTYPE == np.float16
    assert tiny.message_bytes == 32 == message.nbytes
    out = tiny.decode(message, m.shape[1:])
    assert out.shape == m.shape and out.dtype == np.uint8
    assert int(out.max()) <= MAP_CAP and int(out[EXPLORED].max()) <= 1
    assert tiny.decode(message, m.shape).shape == m.shape  # (K + 2, L, W) is accepted too
    receiver = SemanticMap(MapFrame((0.0, 0.0, 4.5, 3.5), (90, 70)))
    receiver.merge(out)


def test_first_layer_is_a_4x4_stride_4_convolution(tiny: MapCodec) -> None:
    model = tiny.model
    m = random_map(np.random.default_rng(1), FRAME_SHAPE)
    channel, i, j = np.nonzero(m)
    where, offset = block_layout(np.zeros_like(i), channel, i, j, model.config.blocks)
    unique, rows = pack_blocks(where, offset, m[channel, i, j].astype(np.float32))
    with torch.no_grad():
        dense = np.zeros((model.config.blocks[0] * model.config.blocks[1], BLOCK), dtype=np.float32)
        dense[unique] = rows
        via_blocks = model.conv1(torch.from_numpy(dense)).view(*model.config.blocks, -1)
        kernel = model.conv1.weight.view(-1, PATCH, PATCH, NUM_CHANNELS).permute(0, 3, 1, 2)
        via_conv = F.conv2d(torch.from_numpy(m.astype(np.float32))[None], kernel, model.conv1.bias, stride=PATCH)
    assert torch.allclose(via_blocks.permute(2, 0, 1), via_conv[0], atol=1e-4)


def test_shipped_weights_load_plainly_and_fit_the_limits(shipped: MapCodec) -> None:
    payload = torch.load(DEFAULT_WEIGHTS, map_location="cpu", weights_only=True)
    assert payload["format"] == "sb3_mavsn.map_autoencoder/1"
    assert DEFAULT_WEIGHTS.stat().st_size <= 10 * 2**20
    m = random_map(np.random.default_rng(2))
    message = shipped.encode(m)
    assert message.shape == (shipped.config.latent,) and message.dtype == np.float16
    assert shipped.decode(message, m.shape[1:]).shape == m.shape
    assert compression_ratio(FRAME_SHAPE, shipped) >= 50


def test_zero_map_decodes_to_nearly_nothing(shipped: MapCodec) -> None:
    zeros = np.zeros((NUM_CHANNELS, *FRAME_SHAPE), dtype=np.uint8)
    out = shipped.decode(shipped.encode(zeros), FRAME_SHAPE)
    assert np.count_nonzero(out) <= 1e-3 * out.size


def test_shipped_weights_reach_the_iou_floor_on_test_maps(shipped: MapCodec, room_maps) -> None:
    assert set(room_maps.kinds) == {VIEW, TOUR}
    scores = evaluate(shipped, room_maps)
    assert scores["iou"] >= IOU_FLOOR
    inter = union = 0
    for k in range(len(room_maps)):  # the score counts exactly what decode() returns
        original = room_maps.dense(k)
        decoded = shipped.decode(shipped.encode(original), original.shape)
        inter += np.count_nonzero((decoded > 0) & (original > 0))
        union += np.count_nonzero((decoded > 0) | (original > 0))
    assert inter / union == pytest.approx(scores["iou"], abs=1e-9)
    assert scores["ratio_min"] == NUM_CHANNELS * math.prod(room_maps.shapes[0]) / shipped.message_bytes


def test_train_cli_with_a_tiny_budget_writes_a_loadable_file(tmp_path) -> None:
    out = tmp_path / "ae.pt"
    argv = ["train", "--scenes", "1", "--views", "4", "--walks", "0", "--epochs", "1", "--latent", "8",
            "--hidden", "8", "--bottleneck", "2", "--out", str(out), "--quiet"]  # fmt: skip
    assert main(argv) == 0
    codec = MapCodec.load(out)
    assert codec.config.latent == 8 and codec.meta["command"].startswith("python -m sb3_mavsn.comm train")
    torch.load(out, weights_only=True)


def test_corrupted_or_foreign_weights_raise_naming_the_file(tmp_path) -> None:
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a torch file")
    with pytest.raises(ValueError, match=r"bad\.pt"):
        MapCodec.load(bad)
    foreign = tmp_path / "foreign.pt"
    torch.save({"format": "something/else"}, foreign)
    with pytest.raises(ValueError, match=r"foreign\.pt"):
        MapCodec.load(foreign)
    with pytest.raises(ValueError, match=r"missing\.pt"):
        MapCodec.load(tmp_path / "missing.pt")


@pytest.mark.parametrize(
    "bad",
    [
        np.zeros((NUM_CHANNELS - 1, 10, 10), dtype=np.uint8),
        np.zeros((NUM_CHANNELS, FRAME_SHAPE[0] + 1, 10), dtype=np.uint8),
        np.zeros((NUM_CHANNELS, 10, 10), dtype=np.float32),
        np.full((NUM_CHANNELS, 10, 10), MAP_CAP + 1, dtype=np.uint8),
    ],
)
def test_wrong_maps_raise_naming_the_map(tiny: MapCodec, bad: np.ndarray) -> None:
    with pytest.raises(ValueError, match="map"):
        tiny.encode(bad)


def test_wrong_messages_and_shapes_raise(tiny: MapCodec) -> None:
    message = tiny.encode(np.zeros((NUM_CHANNELS, 10, 10), dtype=np.uint8))
    with pytest.raises(ValueError, match="message"):
        tiny.decode(message.astype(np.float32), (10, 10))
    with pytest.raises(ValueError, match="message"):
        tiny.decode(message[:-1], (10, 10))
    with pytest.raises(ValueError, match="shape"):
        tiny.decode(message, (10, FRAME_SHAPE[1] + 1))

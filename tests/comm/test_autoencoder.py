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
    HALF,
    MESSAGE_DTYPE,
    CodecConfig,
    MapAutoencoder,
    MapCodec,
    MapLink,
    _to_patches,
    block_layout,
    blocks_of,
    channel_scale,
    compression_ratio,
    pack_blocks,
    quantise,
)
from sb3_mavsn.comm.dataset import TOUR, VIEW, MapSet, gather_scene
from sb3_mavsn.comm.training import BlockSet, evaluate
from sb3_mavsn.mapping.semantic_map import EXPLORED, MAP_CAP, NUM_CHANNELS, MapFrame, SemanticMap

IOU_FLOOR = 0.9
"""Pooled IoU the shipped weights must reach on the maps of ``room_maps`` (measured 0.945)."""


@pytest.fixture(scope="module")
def tiny() -> MapCodec:
    torch.manual_seed(0)
    return MapCodec(MapAutoencoder(CodecConfig(hidden=8, width=8, code=4)), (0.5, 0.5, 0.5))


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
    assert blocks_of((90, 70)) == (23, 18)
    assert message.shape == (23 * 18 * 4,) and message.dtype == MESSAGE_DTYPE == np.int8
    assert tiny.message_bytes((90, 70)) == message.nbytes
    out = tiny.decode(message, m.shape[1:])
    assert out.shape == m.shape and out.dtype == np.uint8
    assert int(out.max()) <= MAP_CAP and int(out[EXPLORED].max()) <= 1
    assert tiny.decode(message, m.shape).shape == m.shape  # (K + 2, L, W) is accepted too
    receiver = SemanticMap(MapFrame((0.0, 0.0, 4.5, 3.5), (90, 70)))
    receiver.merge(out)


def test_first_layer_is_a_2x2_stride_2_convolution(tiny: MapCodec) -> None:
    model = tiny.model
    m = random_map(np.random.default_rng(1), (48, 40))
    channel, i, j = np.nonzero(m)
    blocks = blocks_of(m.shape[1:])
    where, offset = block_layout(channel, i, j, blocks)
    unique, rows = pack_blocks(where, offset, m[channel, i, j].astype(np.float32))
    with torch.no_grad():
        via_blocks = model.conv1(_to_patches(torch.from_numpy(rows)))  # (N, 4 patches, hidden)
        kernel = model.conv1.weight.view(-1, HALF, HALF, NUM_CHANNELS).permute(0, 3, 1, 2)
        via_conv = F.conv2d(torch.from_numpy(m.astype(np.float32))[None], kernel, model.conv1.bias, stride=HALF)[0]
    for n, b in enumerate(unique):
        bi, bj = divmod(int(b), blocks[1])
        for p in range(HALF * HALF):
            pi, pj = divmod(p, HALF)
            assert torch.allclose(via_blocks[n, p], via_conv[:, 2 * bi + pi, 2 * bj + pj], atol=1e-4)


def test_empty_blocks_share_one_code_and_the_shortcut_decodes_exactly(tiny: MapCodec) -> None:
    m = np.zeros((NUM_CHANNELS, 16, 16), dtype=np.uint8)
    m[[3, EXPLORED], 4:8, 4:8] = 1  # only block (1, 1) is set
    codes = tiny.encode(m).reshape(16, -1)
    block = m[:, 4:8, 4:8].transpose(1, 2, 0).reshape(1, -1) / np.tile(channel_scale(MAP_CAP), 16)
    with torch.no_grad():
        empty = quantise(tiny.model.encode(torch.zeros(1, BLOCK)))[0]
        busy = quantise(tiny.model.encode(torch.from_numpy(block.astype(np.float32))))[0]
    assert all((codes[k] == empty.numpy()).all() for k in range(16) if k != 5)
    assert (codes[5] == busy.numpy()).all()
    block_logits, _ = tiny.logits(tiny.encode(m), m.shape)
    with torch.no_grad():
        direct = tiny.model.decode(torch.from_numpy(codes).float() / 127)
    assert torch.allclose(block_logits, direct, atol=1e-5)


def test_mirrored_blocks_are_the_blocks_of_the_mirrored_map() -> None:
    m = random_map(np.random.default_rng(4), (32, 20))
    m[5, 3, 2] = 2  # an asymmetric cell
    flipped = m[:, ::-1, :].copy()
    blocks = BlockSet.of(MapSet.from_dense([m, flipped], [VIEW, VIEW], [0, 0], ["x"]), MAP_CAP)
    n = len(blocks.kind) // 2
    mirrored = blocks.rows(np.arange(n), np.tile([True, False], (n, 1)))
    plain = blocks.rows(np.arange(n, 2 * n), np.zeros((n, 2), dtype=bool))
    assert sorted(map(bytes, mirrored)) == sorted(map(bytes, plain))
    assert blocks.empty_per_block[VIEW] == pytest.approx((2 * 8 * 5 - 2 * n) / (2 * n))


def test_shipped_weights_load_plainly_and_fit_the_limits(shipped: MapCodec) -> None:
    payload = torch.load(DEFAULT_WEIGHTS, map_location="cpu", weights_only=True)
    assert payload["format"] == "sb3_mavsn.map_autoencoder/2"
    assert DEFAULT_WEIGHTS.stat().st_size <= 10 * 2**20
    m = random_map(np.random.default_rng(2))
    message = shipped.encode(m)
    assert message.shape == (shipped.message_bytes((90, 70)),) and message.dtype == np.int8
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
    shape = tuple(int(n) for n in room_maps.shapes[0])
    assert scores["ratio_min"] == NUM_CHANNELS * math.prod(shape) / shipped.message_bytes(shape)


def test_train_cli_with_a_tiny_budget_writes_a_loadable_file(tmp_path) -> None:
    out = tmp_path / "ae.pt"
    argv = ["train", "--scenes", "1", "--views", "4", "--walks", "0", "--steps", "3", "--batch-size", "32",
            "--code", "4", "--hidden", "8", "--width", "8", "--out", str(out), "--quiet"]  # fmt: skip
    assert main(argv) == 0
    codec = MapCodec.load(out)
    assert codec.config.code == 4 and codec.meta["command"].startswith("python -m sb3_mavsn.comm train")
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
        np.zeros((NUM_CHANNELS, 0, 10), dtype=np.uint8),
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
        tiny.decode(message, (10, 14))  # a map of another block grid
    with pytest.raises(ValueError, match="shape"):
        tiny.decode(message, (0, 10))


def test_a_link_codes_a_growing_map_as_the_codec_does(tiny: MapCodec) -> None:
    link = MapLink(tiny)
    m = random_map(np.random.default_rng(5))
    for step in range(3):
        m[4 + step, 30 : 50 + 10 * step, 40:60] = step + 1  # the map grows between messages
        message = link.send(m)
        expected = tiny.encode(m)
        assert np.abs(message.astype(np.int16) - expected).max() <= 1  # float rounding may move one level
        decoded = link.receive(message, m.shape)
        np.testing.assert_array_equal(decoded, tiny.decode(message, m.shape))
        assert not decoded.flags.writeable and not message.flags.writeable
    assert link.send(m) is message  # nothing changed: the same message, nothing coded again
    m[4, 30:40, 40:60] = 0  # values go down (votes evidence) and blocks empty again
    message = link.send(m)
    assert np.abs(message.astype(np.int16) - tiny.encode(m)).max() <= 1
    np.testing.assert_array_equal(link.receive(message, m.shape), tiny.decode(message, m.shape))


@pytest.mark.parametrize("shape", [(24, 16), (13, 30)])
def test_a_link_starts_over_for_a_map_of_another_grid(tiny: MapCodec, shape: tuple[int, int]) -> None:
    link = MapLink(tiny)
    first = random_map(np.random.default_rng(6))[:, :16, :24].copy()
    link.receive(link.send(first), first.shape)
    other = random_map(np.random.default_rng(7))[:, : shape[0], : shape[1]]  # not C-contiguous, another grid
    message = link.send(other)
    assert np.abs(message.astype(np.int16) - tiny.encode(np.ascontiguousarray(other))).max() <= 1
    decoded = link.receive(message, other.shape)
    assert decoded.shape == (NUM_CHANNELS, *shape)
    np.testing.assert_array_equal(decoded, tiny.decode(message, other.shape))


def test_a_link_refuses_a_map_above_cap_and_starts_over(tiny: MapCodec) -> None:
    link = MapLink(tiny)
    m = random_map(np.random.default_rng(8))
    link.send(m)
    bad = m.copy()
    bad[5, 40, 20] = MAP_CAP + 1  # only a changed cell is above cap: the link checks what changed
    with pytest.raises(ValueError, match=f"values up to {MAP_CAP + 1}; expected at most cap = {MAP_CAP}"):
        link.send(bad)
    m[6, 50:60, 30:40] = 2
    message = link.send(m)  # coded again from an empty map, as a first message
    assert np.abs(message.astype(np.int16) - tiny.encode(m)).max() <= 1
    np.testing.assert_array_equal(link.receive(message, m.shape), tiny.decode(message, m.shape))


def test_blocks_since_names_the_blocks_decoded_after_a_version(tiny: MapCodec) -> None:
    link = MapLink(tiny)
    m = random_map(np.random.default_rng(9))
    link.receive(link.send(m), m.shape)
    first = link.version
    assert len(link.blocks_since(0)) == math.prod(blocks_of(m.shape[1:]))  # a new map: every block
    assert len(link.blocks_since(first)) == 0
    m[7, 0:4, 0:4] = 3  # block 0 only
    link.receive(link.send(m), m.shape)
    since = link.blocks_since(first)
    assert link.version > first and since.tolist() == [0] and len(link.blocks_since(link.version)) == 0


def test_a_link_told_the_present_channels_codes_as_one_that_compares_all(tiny: MapCodec) -> None:
    told, plain = MapLink(tiny), MapLink(tiny)
    m = random_map(np.random.default_rng(10))
    for step in range(3):
        m[8 + step, 10 + 5 * step : 20 + 5 * step, 30:40] = 2
        if step == 2:
            m[3] = 0  # a channel the sender no longer holds: still compared, the last message held it
        present = np.flatnonzero(m.reshape(NUM_CHANNELS, -1).any(axis=1))
        np.testing.assert_array_equal(told.send(m, channels=present), plain.send(m))

"""``received_maps="latest"``: a receiver's map is the max of each sender's latest message, so a
label a sender gives up fades, and a label another sender still holds stays."""

from __future__ import annotations

import numpy as np
import pytest

from sb3_mavsn.comm.area import receivers
from sb3_mavsn.comm.autoencoder import MapCodec
from sb3_mavsn.comm.inbox import Inbox
from sb3_mavsn.comm.protocol import CommProtocol
from sb3_mavsn.envs.config import EnvConfig
from sb3_mavsn.mapping.semantic_map import EXPLORED, MAP_CAP, NUM_CHANNELS, OCCUPIED, MapFrame, SemanticMap
from sb3_mavsn.testing import random_episode

SHAPE = (30, 26)
FRAME = MapFrame.of((0.0, 0.0, 0.05 * SHAPE[0], 0.05 * SHAPE[1]), SHAPE)


def random_map(rng: np.random.Generator) -> np.ndarray:
    """A sparse map: a few patches of a few classes, values up to the cap."""
    data = np.zeros((NUM_CHANNELS, *SHAPE), dtype=np.uint8)
    for _ in range(4):
        i, j, c = rng.integers(0, SHAPE[0] - 3), rng.integers(0, SHAPE[1] - 3), rng.integers(0, 6)
        data[[c, OCCUPIED, EXPLORED], i : i + 3, j : j + 3] = rng.integers(1, MAP_CAP + 1, size=(3, 1, 1))
    return data


@pytest.mark.parametrize("given_blocks", [False, True])
def test_received_is_the_max_of_each_senders_latest_map(given_blocks: bool) -> None:
    """Over rounds of maps that grow and shrink, the received map equals the max of what each
    sender sent last, whether the inbox finds the changed blocks or is told them."""
    rng = np.random.default_rng(2)
    inbox, received = Inbox(3, (NUM_CHANNELS, *SHAPE), patch=4), SemanticMap(FRAME)
    latest = {s: np.zeros((NUM_CHANNELS, *SHAPE), dtype=np.uint8) for s in (1, 2)}
    for _ in range(12):
        sender = int(rng.integers(1, 3))
        message = random_map(rng)
        channels = np.flatnonzero(message.reshape(NUM_CHANNELS, -1).any(axis=1))
        blocks = None
        if given_blocks:  # a decoder knows them: every block where the two maps differ
            differ = (message != latest[sender]).any(axis=0)
            padded = np.zeros((-(-SHAPE[0] // 4) * 4, -(-SHAPE[1] // 4) * 4), dtype=bool)
            padded[: SHAPE[0], : SHAPE[1]] = differ
            blocks = np.flatnonzero(padded.reshape(padded.shape[0] // 4, 4, -1, 4).any(axis=(1, 3)))
        inbox.hear(sender, message, channels, received, blocks)
        latest[sender] = message
        np.testing.assert_array_equal(inbox.latest(sender), message)
        np.testing.assert_array_equal(received.data, np.maximum(latest[1], latest[2]))
    assert received.data.any()


def test_a_label_fades_when_its_sender_drops_it_unless_another_sender_holds_it() -> None:
    empty = np.zeros((NUM_CHANNELS, *SHAPE), dtype=np.uint8)
    table = empty.copy()
    table[3, 5:8, 5:8] = 2
    inbox, received = Inbox(3, empty.shape, patch=8), SemanticMap(FRAME)
    inbox.hear(1, table, np.array([3]), received)
    inbox.hear(2, table, np.array([3]), received)
    inbox.hear(1, empty, np.array([], dtype=np.int64), received)
    assert received.marked([3]).any()  # agent 2 still holds it
    inbox.hear(2, empty, np.array([], dtype=np.int64), received)
    assert not received.data.any()
    # The max protocol keeps it for good.
    kept = SemanticMap(FRAME)
    kept.merge(table)
    kept.merge(empty)
    assert kept.marked([3]).any()


def test_the_latest_protocol_gives_receivers_the_max_of_the_latest_decoded_maps() -> None:
    codec = MapCodec.load()
    protocol = CommProtocol(3, SHAPE, codec, received_maps="latest")
    decoded: dict[int, np.ndarray] = {}
    for s, link in enumerate(protocol._links):
        receive = link.receive
        link.receive = lambda message, shape, receive=receive, s=s: (
            decoded.__setitem__(s, receive(message, shape).copy()) or decoded[s]
        )
    own = [SemanticMap(FRAME) for _ in range(3)]
    received = [SemanticMap(FRAME) for _ in range(3)]
    heard = {(s, r): np.zeros((NUM_CHANNELS, *SHAPE), dtype=np.uint8) for s in range(3) for r in range(3)}
    rng = np.random.default_rng(3)
    positions = np.array([[1.0, 1.0], [1.0, 3.0], [1.0, 5.0]])
    for step in range(6):
        yaws = np.array([0.0, 180.0, 180.0]) if step % 3 else np.array([180.0, 0.0, 0.0])
        own = [SemanticMap(FRAME) for _ in range(3)]  # maps that change wholesale, labels come and go
        for m in own:
            m.merge(random_map(rng))
        decoded.clear()
        protocol.map_round(positions, yaws, own, received)
        for s, message_map in decoded.items():
            for r in receivers(positions, yaws, s):
                heard[s, r] = message_map
        for r in range(3):
            expected = np.maximum.reduce([heard[s, r] for s in range(3)])
            np.testing.assert_array_equal(received[r].data, expected)
    assert any(m.data.any() for m in received)


def test_bad_received_maps_is_named() -> None:
    with pytest.raises(ValueError, match="received_maps is 'sum'"):
        EnvConfig(received_maps="sum")
    with pytest.raises(ValueError, match="received_maps is 'all'"):
        CommProtocol(2, SHAPE, received_maps="all")


def test_a_stack_of_another_shape_is_refused() -> None:
    with pytest.raises(ValueError, match="stack is a uint8 array of shape"):
        SemanticMap(FRAME).assign_max_blocks(np.zeros((2, 3, *SHAPE), dtype=np.uint8), np.array([0]), 4, np.array([0]))


def test_latest_equals_max_when_every_map_only_grows() -> None:
    """Oracle labels with the raw channel: own max maps only grow, so each sender's latest
    message holds all its earlier ones and the two modes give the same episode."""

    def run(received_maps: str) -> list[bytes]:
        env, returned = random_episode(seed=5, num_agents=3, codec="raw", max_steps=40, received_maps=received_maps)
        assert any(know.received.data.any() for know in env._know)  # messages were heard
        return returned

    assert run("latest") == run("max")


def test_kept_single_agent_cells_are_the_same_with_latest_messages() -> None:
    """One agent hears nothing, so the kept N = 1 cells with ``received_maps="latest"`` hold the
    records of the same cells without it."""
    import json
    from pathlib import Path

    results = Path(__file__).resolve().parents[2] / "docs" / "results"
    pairs = 0
    for latest in sorted(results.glob("received-latest/*/rows/*/known-N1-*.json")):
        suite, method = latest.parts[-4], latest.parts[-2]
        (before,) = results.glob(f"segmenter-v3/{suite}/rows/{method}/known-N1-*.json")
        assert json.loads(latest.read_text())["records"] == json.loads(before.read_text())["records"]
        pairs += 1
    assert pairs >= 3

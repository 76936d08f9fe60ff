"""The map round of the communication protocol: what receivers merge, in and out of range."""

from __future__ import annotations

import numpy as np

from sb3_mavsn.comm.area import receivers
from sb3_mavsn.comm.autoencoder import MapCodec
from sb3_mavsn.comm.protocol import CommProtocol
from sb3_mavsn.mapping.semantic_map import EXPLORED, MAP_CAP, NUM_CHANNELS, OCCUPIED, MapFrame, SemanticMap

SHAPE = (30, 26)
PATCH_VALUES = np.array([MAP_CAP, 2, 1], dtype=np.uint8)[:, None, None]
"""A class, the occupied and the explored channel of a 3 x 3 patch."""


def test_receivers_that_missed_messages_still_get_the_whole_decoded_map() -> None:
    """Each receiver merges only the blocks decoded since it last heard a sender; its received
    map must equal merging every decoded map it heard as a whole."""
    codec = MapCodec.load()
    frame = MapFrame.of((0.0, 0.0, 0.05 * SHAPE[0], 0.05 * SHAPE[1]), SHAPE)
    protocol = CommProtocol(3, SHAPE, codec)
    decoded: list[np.ndarray] = []
    for link in protocol._links:  # record what each message decodes to
        receive = link.receive
        link.receive = lambda message, shape, receive=receive: (
            decoded.append(receive(message, shape).copy()) or (decoded[-1])
        )
    own = [SemanticMap(frame) for _ in range(3)]
    received = [SemanticMap(frame) for _ in range(3)]
    expected = [SemanticMap(frame) for _ in range(3)]
    rng = np.random.default_rng(1)
    positions = np.array([[1.0, 1.0], [1.0, 3.0], [1.0, 5.0]])
    heard = 0
    for step in range(8):
        yaws = np.array([0.0, 180.0, 180.0]) if step % 3 else np.array([180.0, 0.0, 0.0])  # who hears whom flips
        for m in own:
            grown = m.data  # a patch a step, so most blocks stay as they were
            i, j, c = rng.integers(0, SHAPE[0] - 3), rng.integers(0, SHAPE[1] - 3), rng.integers(0, NUM_CHANNELS - 2)
            grown[[c, OCCUPIED, EXPLORED], i : i + 3, j : j + 3] = PATCH_VALUES
            m.merge(grown)
        decoded.clear()
        protocol.map_round(positions, yaws, own, received)
        senders = [s for s in range(3) if receivers(positions, yaws, s)]
        assert len(decoded) == len(senders)
        for s, message_map in zip(senders, decoded, strict=True):
            for r in receivers(positions, yaws, s):
                expected[r].merge(message_map)
                heard += 1
        for r in range(3):
            np.testing.assert_array_equal(received[r].data, expected[r].data)
            np.testing.assert_array_equal(received[r].present, expected[r].present)
    assert heard >= 8 and received[0].data.any()

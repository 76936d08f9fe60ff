"""Bandwidth accounting on a hand-computed episode, and the found-event message."""

from __future__ import annotations

import pytest

from sb3_mavsn.comm.bandwidth import (
    FOUND_EVENT_BYTES,
    BandwidthMeter,
    decode_found,
    encode_found,
    raw_map_bytes,
)


def test_raw_map_bytes_counts_every_channel_and_cell() -> None:
    assert raw_map_bytes((240, 192)) == 88 * 240 * 192
    assert raw_map_bytes((10, 20)) == 17_600


def test_meter_on_a_hand_computed_episode() -> None:
    meter = BandwidthMeter(num_agents=3, message_bytes=2048, raw_bytes=100_000)
    # round 1: agent 0 reaches 1 and 2, agent 1 reaches nobody, agent 2 reaches 0
    assert meter.map_round(0, [1, 2]) == 4096
    assert meter.map_round(1, []) == 0
    assert meter.map_round(2, [0]) == 2048
    # agent 1 finds something and tells the other two
    assert meter.found_event(1) == 2 * FOUND_EVENT_BYTES
    summary = meter.summary()
    assert summary["map_rounds"] == 3
    assert summary["messages"] == 5
    assert summary["bytes"] == 3 * 2048 + 4
    assert summary["sent_bytes"] == [4096, 4, 2048]
    assert summary["received_bytes"] == [2048 + 2, 2048, 2048 + 2]
    assert summary["sent_messages"] == [2, 2, 1]
    assert summary["received_messages"] == [2, 1, 2]
    # reference: 3 rounds, each a raw map to the 2 other agents, plus the same found event
    assert summary["raw_broadcast_bytes"] == 3 * 2 * 100_000 + 4
    assert summary["saving"] == pytest.approx((600_000 + 4) / (6144 + 4))
    meter.reset()
    assert meter.total_bytes == 0 and meter.raw_broadcast_bytes == 0


@pytest.mark.parametrize("receivers", [[0], [1, 1], [3]])
def test_meter_rejects_bad_receivers(receivers: list[int]) -> None:
    meter = BandwidthMeter(3, 10, 100)
    with pytest.raises(ValueError, match="receivers"):
        meter.map_round(0, receivers)
    with pytest.raises(ValueError, match="sender"):
        meter.map_round(5, [])


def test_found_event_is_two_bytes_and_round_trips() -> None:
    message = encode_found(85, 4)
    assert len(message) == FOUND_EVENT_BYTES == 2
    assert decode_found(message) == (85, 4)
    with pytest.raises(ValueError, match="category"):
        encode_found(86, 0)
    with pytest.raises(ValueError, match="found-event"):
        decode_found(b"\x00")

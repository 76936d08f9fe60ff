"""Bytes on the air: message sizes and a per-episode :class:`BandwidthMeter`.

- A **map message** is one sender's encoded map, sent once to each receiver in its
  communication area (:func:`~sb3_mavsn.comm.area.receivers`):
  :meth:`~sb3_mavsn.comm.autoencoder.MapCodec.message_bytes` bytes (one int8 number per code
  element, 16 per 4 x 4-cell block by default).
- A **found-event message** is :data:`FOUND_EVENT_BYTES` = 2 bytes: the found category's
  index (uint8, ``0 .. K - 1``, ``K`` = 86 < 256) and the finder's agent id (uint8).
- A **pose-event message** is :data:`POSE_EVENT_BYTES` = 3 bytes: the sender's agent id and
  its grid point (uint8 each; a family's extent is at most 48 points of 0.25 m), broadcast
  every primitive step under ``teammate_radius`` > 0
  (:mod:`~sb3_mavsn.perception.teammates`).
- The **reference** is what the paper avoids: every agent broadcasting its raw dense uint8
  map, :func:`raw_map_bytes` bytes, to every other agent in every round.

A round is one call of :meth:`BandwidthMeter.map_round` per agent (with an empty receiver
list when nobody is in the sender's area); found and pose events cost the same in both schemes.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from sb3_mavsn.checks import is_integer
from sb3_mavsn.mapping.semantic_map import NUM_CHANNELS
from sb3_mavsn.world.labels import NUM_CATEGORIES

FOUND_EVENT_BYTES = 2
"""Bytes of a found-event message: category index and finder id, one uint8 each."""
POSE_EVENT_BYTES = 3
"""Bytes of a pose-event message: sender id and grid point (x, z), one uint8 each."""


def raw_map_bytes(shape: tuple[int, int]) -> int:
    """Bytes of a raw dense uint8 ``(K + 2, L, W)`` map of ``shape`` ``(L, W)``."""
    return NUM_CHANNELS * math.prod(int(n) for n in shape)


def encode_found(category: int, finder: int) -> bytes:
    """The found-event message of ``finder`` having found category index ``category``.

    :raises ValueError: for a category outside ``0 .. K - 1`` or a finder outside ``0 .. 255``.
    """
    if not is_integer(category) or not 0 <= category < NUM_CATEGORIES:
        raise ValueError(f"category is {category!r}; expected a category index in 0..{NUM_CATEGORIES - 1}")
    if not is_integer(finder) or not 0 <= finder < 256:
        raise ValueError(f"finder is {finder!r}; expected an agent id in 0..255")
    return bytes((int(category), int(finder)))


def decode_found(message: bytes) -> tuple[int, int]:
    """``(category, finder)`` of a found-event message.

    :raises ValueError: for a message that is not :data:`FOUND_EVENT_BYTES` bytes.
    """
    if not isinstance(message, bytes | bytearray) or len(message) != FOUND_EVENT_BYTES:
        raise ValueError(f"found-event message is {message!r}; expected {FOUND_EVENT_BYTES} bytes")
    return message[0], message[1]


class BandwidthMeter:
    """Counts messages and bytes per sender and receiver over one episode.

    :param num_agents: agents in the episode.
    :param message_bytes: bytes of one map message.
    :param raw_bytes: bytes of one raw dense map (the broadcast reference).
    """

    def __init__(self, num_agents: int, message_bytes: int, raw_bytes: int) -> None:
        for name, value in (("num_agents", num_agents), ("message_bytes", message_bytes), ("raw_bytes", raw_bytes)):
            if not is_integer(value) or value < 1:
                raise ValueError(f"{name} is {value!r}; expected a positive integer")
        self.num_agents = int(num_agents)
        self.message_bytes = int(message_bytes)
        self.raw_bytes = int(raw_bytes)
        self.reset()

    def reset(self) -> None:
        """Start a new episode: every count back to 0."""
        n = self.num_agents
        self.sent_messages = np.zeros(n, dtype=np.int64)
        self.sent_bytes = np.zeros(n, dtype=np.int64)
        self.received_messages = np.zeros(n, dtype=np.int64)
        self.received_bytes = np.zeros(n, dtype=np.int64)
        self.map_rounds = 0
        self.found_bytes = 0
        self.pose_bytes = 0

    def _receivers(self, sender: int, receivers: Sequence[int]) -> list[int]:
        if not is_integer(sender) or not 0 <= sender < self.num_agents:
            raise ValueError(f"sender is {sender!r}; expected an agent id in 0..{self.num_agents - 1}")
        out = [int(r) for r in receivers]
        if len(set(out)) != len(out) or any(not 0 <= r < self.num_agents or r == sender for r in out):
            raise ValueError(
                f"receivers are {list(receivers)!r}; expected distinct agent ids in 0..{self.num_agents - 1} "
                f"other than the sender {sender}"
            )
        return out

    def _count(self, sender: int, receivers: list[int], size: int) -> int:
        self.sent_messages[sender] += len(receivers)
        self.sent_bytes[sender] += len(receivers) * size
        for r in receivers:
            self.received_messages[r] += 1
            self.received_bytes[r] += size
        return len(receivers) * size

    def map_round(self, sender: int, receivers: Sequence[int], size: int | None = None) -> int:
        """Count ``sender``'s map message to each of ``receivers``; returns the bytes sent.

        :param size: bytes of this message when it differs from :attr:`message_bytes` (a
            :class:`~sb3_mavsn.comm.autoencoder.MapLink` codes only what changed since the last one).
        :raises ValueError: for an unknown sender, receivers that repeat, are unknown or include
            the sender, or a negative size.
        """
        chosen = self._receivers(sender, receivers)
        if size is not None and (not is_integer(size) or size < 0):
            raise ValueError(f"size is {size!r}; expected a message size in bytes >= 0")
        self.map_rounds += 1
        return self._count(int(sender), chosen, self.message_bytes if size is None else int(size))

    def _event(self, sender: int, receivers: Sequence[int] | None, size: int) -> int:
        """Count a ``size``-byte event message from ``sender`` to ``receivers`` (all others when ``None``)."""
        if receivers is None:
            receivers = [a for a in range(self.num_agents) if a != sender]
        return self._count(int(sender), self._receivers(sender, receivers), size)

    def found_event(self, finder: int, receivers: Sequence[int] | None = None) -> int:
        """Count a found-event message from ``finder`` to ``receivers`` (every other agent when ``None``)."""
        sent = self._event(finder, receivers, FOUND_EVENT_BYTES)
        self.found_bytes += sent
        return sent

    def pose_event(self, sender: int) -> int:
        """Count a pose-event message from ``sender`` to every other agent."""
        sent = self._event(sender, None, POSE_EVENT_BYTES)
        self.pose_bytes += sent
        return sent

    @property
    def total_bytes(self) -> int:
        """Bytes sent this episode (maps, found and pose events)."""
        return int(self.sent_bytes.sum())

    @property
    def raw_broadcast_bytes(self) -> int:
        """Bytes the reference scheme would have sent for the same rounds, found and pose events."""
        return self.map_rounds * (self.num_agents - 1) * self.raw_bytes + self.found_bytes + self.pose_bytes

    def summary(self) -> dict[str, object]:
        """The episode's counts as plain numbers and lists."""
        total = self.total_bytes
        return {
            "map_rounds": self.map_rounds,
            "messages": int(self.sent_messages.sum()),
            "bytes": total,
            "found_bytes": self.found_bytes,
            "pose_bytes": self.pose_bytes,
            "raw_broadcast_bytes": self.raw_broadcast_bytes,
            "saving": self.raw_broadcast_bytes / total if total else math.nan,
            "sent_bytes": self.sent_bytes.tolist(),
            "received_bytes": self.received_bytes.tolist(),
            "sent_messages": self.sent_messages.tolist(),
            "received_messages": self.received_messages.tolist(),
        }

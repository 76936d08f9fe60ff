"""The communication protocol of one episode: who receives whose map, coding, merging and found
events, every byte counted by a :class:`~sb3_mavsn.comm.bandwidth.BandwidthMeter`.

Per decision each agent encodes its *own* map (what it saw itself) and sends it to the agents
inside its communication area (:func:`~sb3_mavsn.comm.area.receivers`); each receiver decodes it
and merges it into its *received* map: by default (``received_maps="max"``) a max over every
message heard, whatever the own maps' evidence; with ``"latest"`` the max over each sender's
latest message (:class:`~sb3_mavsn.comm.inbox.Inbox`), so a label its sender gave up fades. With no
codec the message is the raw uint8 map; with the shipped autoencoder a
:class:`~sb3_mavsn.comm.autoencoder.MapLink` per sender codes only what changed since its last
message, so message sizes vary. A sender nobody hears sends nothing (its
link state stays as it was). Found events (:data:`~sb3_mavsn.comm.bandwidth.FOUND_EVENT_BYTES`
each) go to every other agent in every sharing mode, so every agent knows when the task is done.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from sb3_mavsn.comm.area import receivers
from sb3_mavsn.comm.bandwidth import BandwidthMeter, raw_map_bytes
from sb3_mavsn.comm.inbox import RECEIVED_MAPS, Inbox
from sb3_mavsn.mapping.semantic_map import NUM_CHANNELS, SemanticMap

RAW_PATCH = 8
"""Cells per side of the blocks in which a raw-map receiver with ``received_maps="latest"``
compares a sender's map with the one it last heard."""

ALL_CHANNELS = np.arange(NUM_CHANNELS)
"""A decoded message may hold a non-zero cell in any channel (the decoder's noise)."""

if TYPE_CHECKING:  # the autoencoder needs torch; the raw channel does not
    from sb3_mavsn.comm.autoencoder import MapCodec


class CommProtocol:
    """Map sharing and found events among ``num_agents`` agents for one episode.

    :param num_agents: agents in the episode.
    :param map_shape: ``(L, W)`` cells of every agent's map.
    :param codec: the message codec, or ``None`` for the raw map.
    :param received_maps: how receivers combine messages, one of :data:`~sb3_mavsn.comm.inbox.RECEIVED_MAPS`.
    :raises ValueError: for another ``received_maps``.
    """

    def __init__(
        self,
        num_agents: int,
        map_shape: tuple[int, int],
        codec: MapCodec | None = None,
        received_maps: str = "max",
    ) -> None:
        if received_maps not in RECEIVED_MAPS:
            raise ValueError(f"received_maps is {received_maps!r}; expected one of {RECEIVED_MAPS}")
        raw = raw_map_bytes(map_shape)
        self.meter = BandwidthMeter(num_agents, raw if codec is None else codec.message_bytes(map_shape), raw)
        self._links = None
        self._merged = np.zeros((num_agents, num_agents), dtype=np.int64)
        """``[sender, receiver]``: the sender's link version the receiver last merged."""
        if codec is not None:
            from sb3_mavsn.comm.autoencoder import MapLink

            self._links = [MapLink(codec) for _ in range(num_agents)]
        self._inboxes = None
        if received_maps == "latest":
            patch = RAW_PATCH if codec is None else MapLink.patch
            shape = (NUM_CHANNELS, *map_shape)
            self._inboxes = [Inbox(num_agents, shape, patch) for _ in range(num_agents)]

    def map_round(
        self, positions: np.ndarray, yaws: np.ndarray, own: Sequence[SemanticMap], received: Sequence[SemanticMap]
    ) -> None:
        """Every agent sends ``own[a]`` to the agents in its area, who merge it into ``received``.

        :param positions: ``(N, 2)`` agent positions (metres).
        :param yaws: ``(N,)`` agent yaws (degrees).
        """
        for sender, semantic_map in enumerate(own):
            heard_by = receivers(positions, yaws, sender)
            if not heard_by:
                self.meter.map_round(sender, [])
                continue
            if self._links is None:  # the raw map: the meter's message_bytes; receivers merge it as it is
                self.meter.map_round(sender, heard_by)
                for r in heard_by:
                    if self._inboxes is None:
                        received[r].merge(semantic_map)
                    else:
                        self._inboxes[r].hear(sender, semantic_map.view, semantic_map.present, received[r])
                continue
            link = self._links[sender]
            data = semantic_map.view  # the link keeps its own copy of what it sent
            message = link.send(data, channels=semantic_map.present)
            decoded = link.receive(message, data.shape)
            self.meter.map_round(sender, heard_by, size=message.nbytes)
            for r in heard_by:  # only the blocks decoded since r last heard this sender
                blocks = link.blocks_since(self._merged[sender, r])
                if self._inboxes is None:
                    received[r].merge_blocks(decoded, blocks, link.patch)
                else:
                    self._inboxes[r].hear(sender, decoded, ALL_CHANNELS, received[r], blocks)
                self._merged[sender, r] = link.version

    def found_events(self, finder: int, count: int) -> None:
        """``finder`` tells every other agent of ``count`` categories it found."""
        for _ in range(count):
            self.meter.found_event(finder)

    def pose_event(self, sender: int) -> None:
        """``sender`` tells every other agent where it stands (``teammate_radius`` > 0)."""
        self.meter.pose_event(sender)

    def bytes_sent(self, agent: int) -> int:
        """Bytes ``agent`` sent this episode (maps, found and pose events)."""
        return int(self.meter.sent_bytes[agent])

    def bytes_received(self, agent: int) -> int:
        """Bytes ``agent`` received this episode."""
        return int(self.meter.received_bytes[agent])

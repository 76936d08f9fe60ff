"""One receiver's latest map from each sender, for ``received_maps="latest"``.

Under the default ``received_maps="max"`` a receiver max-merges every message it hears, so a
class cell its sender has since given up (a votes own map handed the voxel to another label, or
the autoencoder decodes the block otherwise) stays on the receiver's map for the rest of the
episode. An :class:`Inbox` keeps the map of the last message heard from each sender instead, and
the receiver's *received* map is the element-wise max of those: a label fades when its sender
drops it, and returns when the sender's map holds it again. Per message only the blocks that
changed since the receiver last heard that sender are copied and re-maxed, so a round costs a
few blocks, not a sweep of the whole map.
"""

from __future__ import annotations

import numpy as np

from sb3_mavsn.comm.blocks import update_changed_blocks
from sb3_mavsn.mapping.semantic_map import SemanticMap

RECEIVED_MAPS = ("max", "latest")
"""How a receiver combines the messages it hears: ``"max"`` (every message, max-merged) or
``"latest"`` (each sender's latest message, :class:`Inbox`)."""


class Inbox:
    """The latest map heard from each of ``num_agents`` senders by one receiver.

    :param num_agents: agents in the episode (the receiver's own slot stays empty).
    :param shape: ``(K + 2, L, W)`` of the maps.
    :param patch: cells per side of the blocks it copies and re-maxes (a decoder's block side,
        so that its changed blocks can be passed to :meth:`hear`).
    """

    def __init__(self, num_agents: int, shape: tuple[int, int, int], patch: int) -> None:
        self.patch = patch
        self._maps = np.zeros((num_agents, *shape), dtype=np.uint8)
        self._held = np.zeros((num_agents, shape[0]), dtype=np.bool_)
        """``[sender, channel]``: the channel may hold a non-zero cell of that sender's map."""

    def latest(self, sender: int) -> np.ndarray:
        """The map of the last message heard from ``sender`` (read-only view; zeros before any)."""
        view = self._maps[sender].view()
        view.flags.writeable = False
        return view

    def hear(
        self,
        sender: int,
        message_map: np.ndarray,
        channels: np.ndarray,
        received: SemanticMap,
        blocks: np.ndarray | None = None,
    ) -> None:
        """Replace ``sender``'s map by ``message_map`` and make ``received`` the max over senders again.

        :param message_map: uint8 ``(K + 2, L, W)``: the decoded message, or the raw map.
        :param channels: the channels ``message_map`` may hold non-zero cells in.
        :param received: the receiver's received map (a max map), written in the changed blocks.
        :param blocks: the flat block indices in which ``message_map`` may differ from the last
            one heard (known to a decoder); ``None``: found by comparing the two maps.
        """
        held = self._held[sender]
        held[np.asarray(channels, dtype=np.int64)] = True
        touched = np.flatnonzero(held)
        if blocks is None:  # compares and copies in one pass, then the max over senders in those blocks
            blocks = update_changed_blocks(message_map, self._maps[sender], self.patch, touched)
            if len(blocks):
                received.assign_max_blocks(self._maps, blocks, self.patch, touched)
        else:  # copies cell by cell and re-takes the max only where this sender's went down
            received.replace_blocks(self._maps, sender, message_map, blocks, self.patch, touched)

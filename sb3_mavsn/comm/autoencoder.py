"""The map autoencoder of the paper's Information Processing part, and :class:`MapCodec`.

**Input.** A sender's semantic map is uint8 ``(K + 2, L, W)`` in its scene's frame (any
``L, W``). The network reads a cell as ``value / scale`` with ``scale`` = ``cap`` for the
class and occupied channels and 1 for the 0/1 explored channel (:func:`channel_scale`). The
map is cut into 4 x 4-cell *blocks* (20 x 20 cm; the last row and column are padded with
empty cells), each laid out as ``16 (K + 2)`` numbers (:func:`block_layout`).

**Network** (the paper: encoder = two convolutions and a fully connected layer to a 1-D
vector; decoder = a fully connected layer and two upsampling convolutions):

- encoder: conv 2 x 2 stride 2 (``K + 2`` -> ``hidden``, ReLU), conv 2 x 2 stride 2
  (``hidden`` -> ``width``, ReLU), fully connected ``width`` -> ``code`` numbers per block
  position, ``tanh``;
- decoder: fully connected ``code`` -> ``width`` (ReLU), transposed conv 2 x 2 stride 2
  (-> ``hidden``, ReLU), transposed conv 2 x 2 stride 2 (-> ``K + 2`` logits).

*Why the fully connected layers act per block position* (a design change from the first
release, whose one dense layer mapped the whole 240 x 192-cell frame to 1,440 numbers):
that dense layer held almost all weights yet could not keep 5 cm detail (test IoU 0.58,
object classes 0.001), and a dense layer wide enough to keep it would need ~10^9 weights.
Applied to each 20 cm block position with shared weights (a 1 x 1 convolution), the same
layer keeps the layout; the message is still one vector, the block codes in row-major order.
Kernels equal strides, so every layer is a matrix product on one block's numbers and blocks
are coded independently; an all-empty block (most of a map) is coded once, not per block.

**Message**: ``int8``, ``round(127 * code)`` for each of ``ceil(L / 4) x ceil(W / 4)``
blocks (the receiver knows ``(L, W)``: same scene, same frame). With the default ``code`` =
16 that is 16 bytes per 16 cells x 88 channels: a compression ratio of 88 on any map whose
sides are multiples of 4 (:func:`compression_ratio`). Training adds uniform noise of half a
quantisation step to the code, so the decoder learns to read quantised codes.

**Decoding**: a cell's value is ``clip(round(scale * p), 1, scale)`` where its probability
``p = sigmoid(logit)`` exceeds the threshold of its channel group, else 0; the three
thresholds (class channels, occupied, explored) are tuned on training maps for the pooled IoU
and stored with the weights.

**Weights file**: ``{"format", "config", "thresholds", "meta", "state_dict"}`` of plain types
and float16 tensors, written atomically; it loads with ``torch.load(..., weights_only=True)``.
"""

from __future__ import annotations

import io
import math
import os
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F  # noqa: N812 - the universal torch spelling

from sb3_mavsn.atomic import atomic_write_bytes
from sb3_mavsn.checks import is_int
from sb3_mavsn.comm.blocks import block_grid, gather_block_rows, scatter_block_rows, update_changed_blocks
from sb3_mavsn.mapping.block_merge import block_peaks
from sb3_mavsn.mapping.semantic_map import EXPLORED, MAP_CAP, NUM_CHANNELS, OCCUPIED
from sb3_mavsn.weights_io import load_payload

FRAME_SHAPE = (240, 240)
"""Cells ``(L, W)`` of the largest map the environments send (12 x 12 m, apartments)."""
PATCH = 4
"""Cells per block side (two stride-2 layers)."""
HALF = PATCH // 2
"""Cells per side of the first layer's patch."""
BLOCK = PATCH * PATCH * NUM_CHANNELS
"""Numbers per block: ``4 x 4`` cells of ``K + 2`` channels."""
QUANT = 127
"""Quantisation levels on each side of 0 (int8 codes)."""
WEIGHTS_FORMAT = "sb3_mavsn.map_autoencoder/2"
"""Tag stored in every weights file; a file without it (or of the first release) is rejected."""
DEFAULT_WEIGHTS = Path(__file__).resolve().parent / "weights" / "autoencoder.pt"
"""The shipped weights."""
MESSAGE_DTYPE = np.dtype(np.int8)
"""Element type of a message."""
GROUPS = ("classes", "occupied", "explored")
"""Channel groups with their own decoding threshold."""
INITIAL_LOGIT = -4.0
"""Initial bias of the output logits: most cells of a non-empty block are still empty."""


@dataclass(frozen=True)
class CodecConfig:
    """Architecture of a :class:`MapAutoencoder`.

    :param hidden: channels after the first convolution (per 2 x 2-cell patch).
    :param width: channels after the second convolution (per block).
    :param code: message numbers per block.
    :param cap: map saturation the network reads values against.
    """

    hidden: int = 64
    width: int = 256
    code: int = 16
    cap: int = MAP_CAP

    def __post_init__(self) -> None:
        for name in ("hidden", "width", "code", "cap"):
            value = getattr(self, name)
            if not is_int(value) or value < 1:
                raise ValueError(f"{name} is {value!r}; expected a positive integer")

    @classmethod
    def from_dict(cls, data: object) -> CodecConfig:
        """A config from :func:`dataclasses.asdict` output.

        :raises ValueError: for unknown keys or bad values.
        """
        if not isinstance(data, dict):
            raise ValueError(f"config is {type(data).__name__}; expected a dict")
        try:
            return cls(**data)
        except TypeError as exc:
            raise ValueError(f"config {data!r} does not fit CodecConfig: {exc}") from None


def blocks_of(shape: tuple[int, int]) -> tuple[int, int]:
    """Block grid ``(ceil(L / 4), ceil(W / 4))`` of a map of ``shape`` cells."""
    return block_grid(shape, PATCH)


def _to_patches(rows: torch.Tensor) -> torch.Tensor:
    """Blocks ``(N, BLOCK)`` -> their four 2 x 2 patches ``(N, 4, 4 (K + 2))`` (row-major)."""
    x = rows.view(len(rows), HALF, HALF, HALF, HALF, NUM_CHANNELS)  # (N, pi, di, pj, dj, C)
    return x.permute(0, 1, 3, 2, 4, 5).reshape(len(rows), HALF * HALF, HALF * HALF * NUM_CHANNELS)


def _from_patches(patches: torch.Tensor) -> torch.Tensor:
    """Inverse of :func:`_to_patches`."""
    x = patches.view(len(patches), HALF, HALF, HALF, HALF, NUM_CHANNELS)  # (N, pi, pj, di, dj, C)
    return x.permute(0, 1, 3, 2, 4, 5).reshape(len(patches), BLOCK)


class MapAutoencoder(nn.Module):
    """Encoder and decoder of one block (see the module docstring)."""

    def __init__(self, config: CodecConfig) -> None:
        super().__init__()
        self.config = c = config
        patch_inputs = HALF * HALF * NUM_CHANNELS
        self.conv1 = nn.Linear(patch_inputs, c.hidden)
        self.conv2 = nn.Linear(HALF * HALF * c.hidden, c.width)
        self.fc_enc = nn.Linear(c.width, c.code)
        self.fc_dec = nn.Linear(c.code, c.width)
        self.up1 = nn.Linear(c.width, HALF * HALF * c.hidden)
        self.up2 = nn.Linear(c.hidden, patch_inputs)
        nn.init.constant_(self.up2.bias, INITIAL_LOGIT)

    def encode(self, rows: torch.Tensor) -> torch.Tensor:
        """Codes ``(N, code)`` in ``(-1, 1)`` of blocks ``(N, BLOCK)`` (``value / scale``)."""
        h = F.relu(self.conv1(_to_patches(rows)))
        h = F.relu(self.conv2(h.reshape(len(rows), HALF * HALF * self.config.hidden)))
        return torch.tanh(self.fc_enc(h))

    def decode(self, codes: torch.Tensor) -> torch.Tensor:
        """Block logits ``(N, BLOCK)`` of codes ``(N, code)``."""
        h = F.relu(self.fc_dec(codes))
        h = F.relu(self.up1(h)).view(len(codes), HALF * HALF, self.config.hidden)
        return _from_patches(self.up2(h))


def block_layout(channel: np.ndarray, i: np.ndarray, j: np.ndarray, blocks: tuple[int, int]) -> tuple[np.ndarray, ...]:
    """Flat block index (row-major over ``blocks``) and position within its block of cells ``(channel, i, j)``."""
    where = (i // PATCH) * blocks[1] + j // PATCH
    offset = ((i % PATCH) * PATCH + j % PATCH) * NUM_CHANNELS + channel
    return where, offset


def pack_blocks(where: np.ndarray, offset: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Non-empty blocks: their flat indices ``(N,)`` and contents ``(N, BLOCK)`` float32."""
    unique, row = np.unique(where, return_inverse=True)
    rows = np.zeros((len(unique), BLOCK), dtype=np.float32)
    rows[row, offset] = values
    return unique, rows


def unpack_blocks(cells: torch.Tensor, blocks: tuple[int, int], shape: tuple[int, int]) -> torch.Tensor:
    """Blocks ``(rows * cols, BLOCK)`` -> map ``(K + 2, L, W)`` (padding cut off)."""
    x = cells.view(blocks[0], blocks[1], PATCH, PATCH, NUM_CHANNELS).permute(4, 0, 2, 1, 3)
    return x.reshape(NUM_CHANNELS, blocks[0] * PATCH, blocks[1] * PATCH)[:, : shape[0], : shape[1]]


def channel_scale(cap: int) -> np.ndarray:
    """Largest value of each channel: ``cap``, but 1 for the explored channel (0/1)."""
    scale = np.full(NUM_CHANNELS, float(cap), dtype=np.float32)
    scale[EXPLORED] = 1.0
    return scale


def group_of_channel() -> np.ndarray:
    """Index into :data:`GROUPS` of each map channel."""
    groups = np.zeros(NUM_CHANNELS, dtype=np.int64)
    groups[OCCUPIED], groups[EXPLORED] = 1, 2
    return groups


def quantise(codes: torch.Tensor) -> torch.Tensor:
    """int8 message numbers of codes in ``(-1, 1)``."""
    return torch.round(codes * QUANT).to(torch.int8)


def _check_map(semantic_map: np.ndarray, cap: int | None) -> None:
    """Refuse anything but a uint8 ``(K + 2, L, W)`` map, or (unless ``cap`` is ``None``) one with
    values above ``cap``."""
    if (
        not isinstance(semantic_map, np.ndarray)
        or semantic_map.dtype != np.uint8
        or semantic_map.ndim != 3
        or semantic_map.shape[0] != NUM_CHANNELS
        or 0 in semantic_map.shape
    ):
        what = (
            f"{semantic_map.dtype} array of shape {semantic_map.shape}"
            if isinstance(semantic_map, np.ndarray)
            else type(semantic_map).__name__
        )
        raise ValueError(f"map is a {what}; expected a uint8 ({NUM_CHANNELS}, L, W) array with L, W >= 1")
    if cap is not None and int(semantic_map.max()) > cap:
        _refuse_peak(int(semantic_map.max()), cap)


def _refuse_peak(peak: int, cap: int) -> None:
    raise ValueError(f"map holds values up to {peak}; expected at most cap = {cap}")


class MapCodec:
    """Encodes a semantic map into a message and decodes it back.

    :param model: the trained autoencoder.
    :param thresholds: decoding probability threshold per channel group (:data:`GROUPS`).
    :param meta: free-form facts about the weights (training data, scores).
    """

    def __init__(self, model: MapAutoencoder, thresholds: tuple[float, float, float], meta: dict | None = None) -> None:
        if len(thresholds) != len(GROUPS) or not all(0.0 < t < 1.0 for t in thresholds):
            raise ValueError(f"thresholds are {thresholds!r}; expected {len(GROUPS)} probabilities in (0, 1)")
        self.model = model.eval()
        self.config = model.config
        self.thresholds = tuple(float(t) for t in thresholds)
        self.meta = dict(meta or {})
        logit = np.log(np.array(self.thresholds) / (1.0 - np.array(self.thresholds)))
        self._logit_threshold = torch.from_numpy(np.tile(logit[group_of_channel()].astype(np.float32), PATCH**2))
        self._scale = channel_scale(self.config.cap)
        self.block_scale = torch.from_numpy(np.tile(self._scale, PATCH**2))
        self._empty_code = self.encode_rows(torch.zeros(1, BLOCK))[0]
        self._empty_logits = self.decode_codes(self._empty_code[None])[0]

    def encode_rows(self, rows: torch.Tensor) -> torch.Tensor:
        """int8 codes ``(N, code)`` of block inputs ``(N, BLOCK)`` (``value / scale``)."""
        with torch.inference_mode():
            return quantise(self.model.encode(rows))

    def decode_codes(self, codes: torch.Tensor) -> torch.Tensor:
        """Block logits ``(N, BLOCK)`` of int8 codes ``(N, code)``."""
        with torch.inference_mode():
            return self.model.decode(codes.float() / QUANT)

    def block_logits(self, codes: torch.Tensor) -> torch.Tensor:
        """Block logits of a message's codes ``(rows * cols, code)``; empty-block codes get the logits
        computed once at construction."""
        busy = (codes != self._empty_code).any(dim=1)
        out = self._empty_logits.repeat(len(codes), 1)
        out[busy] = self.decode_codes(codes[busy])
        return out

    def message_bytes(self, shape: tuple[int, int] = FRAME_SHAPE) -> int:
        """Bytes of the message of an ``(L, W)``-cell map."""
        rows, cols = blocks_of(shape)
        return rows * cols * self.config.code * MESSAGE_DTYPE.itemsize

    @classmethod
    def load(cls, path: str | os.PathLike[str] | None = None) -> MapCodec:
        """The codec stored at ``path`` (the shipped :data:`DEFAULT_WEIGHTS` when ``None``).

        :raises ValueError: if the file is missing, corrupted, of another format or does not
            fit its architecture.
        """
        model, thresholds, meta = load_weights(DEFAULT_WEIGHTS if path is None else path)
        return cls(model, thresholds, meta)

    def encode(self, semantic_map: np.ndarray) -> np.ndarray:
        """The message of one map: a 1-D int8 array of ``ceil(L / 4) * ceil(W / 4) * code`` numbers.

        :param semantic_map: uint8 ``(K + 2, L, W)``, values ``0 .. cap``.
        :raises ValueError: for a map of the wrong type, shape or values.
        """
        _check_map(semantic_map, self.config.cap)
        blocks = blocks_of(semantic_map.shape[1:])
        channel, i, j = np.nonzero(semantic_map)
        where, offset = block_layout(channel, i, j, blocks)
        unique, rows = pack_blocks(where, offset, semantic_map[channel, i, j] / self._scale[channel])
        message = self._empty_code.repeat(blocks[0] * blocks[1], 1)
        if len(unique):
            message[torch.from_numpy(unique)] = self.encode_rows(torch.from_numpy(rows))
        return message.numpy().reshape(-1)

    def message_codes(self, message: np.ndarray, shape: tuple[int, ...]) -> tuple[torch.Tensor, tuple[int, int]]:
        """The block codes ``(rows * cols, code)`` of a message for a map of ``shape``, checked."""
        size = tuple(int(n) for n in shape)
        if len(size) == 3 and size[0] == NUM_CHANNELS:
            size = size[1:]
        if len(size) != 2 or min(size) < 1:
            raise ValueError(f"shape is {tuple(shape)!r}; expected (L, W) with L, W >= 1")
        expected = self.message_bytes(size)  # type: ignore[arg-type]
        if not isinstance(message, np.ndarray) or message.dtype != MESSAGE_DTYPE or message.shape != (expected,):
            what = (
                f"{message.dtype} array of shape {message.shape}"
                if isinstance(message, np.ndarray)
                else type(message).__name__
            )
            raise ValueError(f"message is a {what}; expected an int8 array of shape ({expected},) for a {size} map")
        codes = message.reshape(-1, self.config.code).copy()  # a message may be read-only (MapLink.send)
        return torch.from_numpy(codes), size  # type: ignore[return-value]

    def logits(self, message: np.ndarray, shape: tuple[int, ...]) -> tuple[torch.Tensor, tuple[int, int]]:
        """Block logits ``(rows * cols, BLOCK)`` a message decodes to, and the map's ``(L, W)``.

        :raises ValueError: for a message of the wrong dtype or length, or a bad shape.
        """
        codes, size = self.message_codes(message, shape)
        return self.block_logits(codes), size

    def block_values(self, logits: torch.Tensor) -> torch.Tensor:
        """Decoded uint8 block contents ``(N, BLOCK)`` of block logits (the decoding rule above)."""
        with torch.inference_mode():  # whole-tensor ops, then a select: no masked gathers and scatters
            on = logits > self._logit_threshold
            values = (torch.sigmoid(logits) * self.block_scale).round_().clamp_(min=1).minimum(self.block_scale)
            return torch.where(on, values, 0).to(torch.uint8)

    def decode(self, message: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
        """The map a message carries: uint8 ``(K + 2, L, W)`` with values ``0 .. cap``.

        :param message: a message from :meth:`encode`.
        :param shape: ``(L, W)`` (or ``(K + 2, L, W)``) of the sender's (= receiver's) map.
        :raises ValueError: for a message of the wrong dtype or length, or a bad shape.
        """
        logits, size = self.logits(message, shape)
        return unpack_blocks(self.block_values(logits), blocks_of(size), size).numpy().copy()


class MapLink:
    """One sender's stream of messages, coding only the blocks that changed since its last one.

    Blocks are coded independently, so re-encoding only the blocks of the map that changed, and
    re-decoding only the codes that changed, gives the message and the map of
    :meth:`MapCodec.encode` and :meth:`MapCodec.decode` (up to float rounding in batched
    products); a sender's map grows a few blocks per step, so this is many times faster. The
    first message of a map shape is coded the same way, against an empty map. The bytes on the
    air are still the whole message.

    :param codec: the codec.
    """

    patch = PATCH
    """Cells per side of a block (:meth:`blocks_since` counts blocks of this size)."""

    def __init__(self, codec: MapCodec) -> None:
        self.codec = codec
        self._scale = channel_scale(codec.config.cap)
        self._map = np.zeros((NUM_CHANNELS, 0, 0), dtype=np.uint8)
        """The last map sent (C-contiguous)."""
        self._held = np.zeros(NUM_CHANNELS, dtype=np.bool_)
        """The channels of ``_map`` that may hold non-zero cells."""
        self._message = np.zeros(0, dtype=MESSAGE_DTYPE)
        self._codes = np.zeros((0, codec.config.code), dtype=MESSAGE_DTYPE)
        """The codes of the last message received, ``(rows * cols, code)``."""
        self._decoded = np.zeros((NUM_CHANNELS, 0, 0), dtype=np.uint8)
        """The last decoded map, padded to whole blocks ``(K + 2, rows * 4, cols * 4)``."""
        self.version = 0
        """Counts the received messages that changed the decoded map."""
        self._block_version = np.zeros(0, dtype=np.int64)
        """Per block of the decoded map, the :attr:`version` at which it last changed."""

    def send(self, semantic_map: np.ndarray, channels: np.ndarray | None = None) -> np.ndarray:
        """The message of ``semantic_map`` (see :meth:`MapCodec.encode`), read-only: the link
        keeps it to code the next one.

        :param channels: the channels that may hold non-zero cells (e.g. :attr:`SemanticMap.present`),
            so that only those, and the ones the last map sent held, are compared; default all.
        """
        _check_map(semantic_map, None)  # values: only the changed blocks', the rest were checked when sent
        blocks = blocks_of(semantic_map.shape[1:])
        if self._map.shape != semantic_map.shape:  # a new map: against an empty one
            self._map = np.zeros(semantic_map.shape, dtype=np.uint8)
            self._held[:] = False
            self._message = self.codec._empty_code.repeat(blocks[0] * blocks[1], 1).numpy().reshape(-1)
        current = np.ascontiguousarray(semantic_map)
        if channels is None:
            self._held[:] = True
        else:
            self._held[np.asarray(channels, dtype=np.int64)] = True
        changed = update_changed_blocks(current, self._map, PATCH, np.flatnonzero(self._held))  # self._map := current
        if len(changed):
            peak = int(block_peaks(current, changed, PATCH).max())
            if peak > self.codec.config.cap:
                self._map = np.zeros((NUM_CHANNELS, 0, 0), dtype=np.uint8)  # start over: nothing went out
                _refuse_peak(peak, self.codec.config.cap)
            try:
                rows = torch.from_numpy(gather_block_rows(current, changed, PATCH, self._scale))
                codes = self.codec.encode_rows(rows).numpy()
            except BaseException:
                self._map = np.zeros((NUM_CHANNELS, 0, 0), dtype=np.uint8)  # start over: those blocks never went out
                raise
            self._message = self._message.copy()  # the message sent before stays as it was
            self._message.reshape(-1, self.codec.config.code)[changed] = codes
            self._message.flags.writeable = False
        return self._message

    def receive(self, message: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
        """The map ``message`` carries (see :meth:`MapCodec.decode`) as a read-only view, valid until
        the next call; only the codes that changed are decoded, into the previous map."""
        codes, size = self.codec.message_codes(message, shape)
        blocks = blocks_of(size)
        padded = (NUM_CHANNELS, blocks[0] * PATCH, blocks[1] * PATCH)
        if self._decoded.shape != padded:  # a new map: against an empty one
            self._codes = self.codec._empty_code.repeat(len(codes), 1).numpy()
            empty = self.codec.block_values(self.codec._empty_logits[None]).repeat(len(codes), 1)
            self._decoded = unpack_blocks(empty, blocks, padded[1:]).numpy().copy()
            self.version += 1
            self._block_version = np.full(len(codes), self.version, dtype=np.int64)
        changed = np.flatnonzero((codes.numpy() != self._codes).any(axis=1))
        if len(changed):
            values = self.codec.block_values(self.codec.decode_codes(codes[torch.from_numpy(changed)]))
            scatter_block_rows(self._decoded, values.numpy(), changed, PATCH)
            self._codes = codes.numpy().copy()
            self.version += 1
            self._block_version[changed] = self.version
        view = self._decoded[:, : size[0], : size[1]]
        view.flags.writeable = False
        return view

    def blocks_since(self, version: int) -> np.ndarray:
        """Flat indices of the decoded map's ``PATCH``-cell blocks that changed after :attr:`version`
        was ``version`` (all blocks once the map's shape changed): what a receiver that merged the
        decoded map at that version still has to merge (:meth:`SemanticMap.merge_blocks`)."""
        return np.flatnonzero(self._block_version > version)


def compression_ratio(shape: tuple[int, int] = FRAME_SHAPE, codec: MapCodec | None = None) -> float:
    """Bytes of a raw dense uint8 ``(K + 2, *shape)`` map over the bytes of its message.

    :param shape: the map's ``(L, W)``; the default is the largest map the environments send.
    :param codec: the codec; the shipped one when ``None``.
    """
    codec = MapCodec.load() if codec is None else codec
    return NUM_CHANNELS * math.prod(shape) / codec.message_bytes(shape)


def save_weights(
    path: str | os.PathLike[str], model: MapAutoencoder, thresholds: tuple[float, ...], meta: dict[str, object]
) -> None:
    """Write a weights file atomically (see the module docstring)."""
    payload = {
        "format": WEIGHTS_FORMAT,
        "config": asdict(model.config),
        "thresholds": [float(t) for t in thresholds],
        "meta": dict(meta),
        "state_dict": {k: v.detach().cpu().to(torch.float16).clone() for k, v in model.state_dict().items()},
    }
    buffer = io.BytesIO()
    torch.save(payload, buffer)
    atomic_write_bytes(path, buffer.getvalue())


def load_weights(path: str | os.PathLike[str]) -> tuple[MapAutoencoder, tuple[float, float, float], dict]:
    """The model (eval mode, float32), thresholds and metadata stored at ``path``.

    :raises ValueError: naming the file if it is missing, corrupted, of another format or does
        not fit its architecture.
    """
    path = os.fspath(path)
    payload = load_payload(path, "autoencoder", WEIGHTS_FORMAT)
    try:
        model = MapAutoencoder(CodecConfig.from_dict(payload.get("config")))
        state = {k: v.float() for k, v in payload["state_dict"].items()}
        model.load_state_dict(state)
        thresholds = tuple(float(t) for t in payload["thresholds"])
    except (KeyError, RuntimeError, TypeError, AttributeError, ValueError) as exc:
        raise ValueError(f"autoencoder weights file {path!r} does not match its architecture: {exc}") from None
    if len(thresholds) != len(GROUPS):
        raise ValueError(
            f"autoencoder weights file {path!r} holds {len(thresholds)} thresholds; expected {len(GROUPS)}"
        )
    meta = payload.get("meta")
    return model.eval(), thresholds, dict(meta) if isinstance(meta, dict) else {}  # type: ignore[return-value]

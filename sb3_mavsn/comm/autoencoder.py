"""The map autoencoder of the paper's Information Processing part, and :class:`MapCodec`.

**Input frame.** A sender's semantic map is uint8 ``(K + 2, L, W)`` in its scene's frame
(cell ``(0, 0)`` at the scene's corner, see :class:`~sb3_mavsn.mapping.semantic_map.MapFrame`).
The encoder pads it with zero cells beyond ``L`` and ``W`` to :data:`FRAME_SHAPE`
``(240, 192)`` cells, 12 x 9.6 m, which covers the largest scene of both families (the
apartments reach 240 x 190 cells); the decoder returns the top-left ``(L, W)`` cells, so the
receiver (same scene, same frame) merges the result with
:meth:`~sb3_mavsn.mapping.semantic_map.SemanticMap.merge` directly. The network reads a cell
as ``value / scale`` with ``scale`` = ``cap`` for the class and occupied channels and 1 for
the 0/1 explored channel (:func:`channel_scale`).

**Network** (the paper: encoder = two convolutions and a fully connected layer to a 1-D
vector; decoder = a fully connected layer and two upsampling convolutions):

- encoder: conv 4 x 4 stride 4 (``K + 2`` -> ``hidden``, ReLU), conv ``s x s`` stride ``s``
  (``hidden`` -> ``bottleneck``, ReLU; a ``15 x 12`` grid for ``s = 4``), fully connected
  to ``latent`` numbers;
- decoder: fully connected (``latent`` -> ``expansion`` x grid, ReLU), transposed conv
  ``s x s`` stride ``s`` (-> ``hidden``, ReLU), transposed conv 4 x 4 stride 4 (-> ``K + 2``
  logits).

Kernels equal strides, so each convolution is one matrix product on non-overlapping patches;
that is how they are computed (cells are laid out as 4 x 4 *blocks* of ``16 (K + 2)``
numbers), which lets the encoder and the training loss skip empty blocks. The fully connected
layers start as identities (the default ``latent`` = 15 x 12 x 8 = 1440 equals the grid's
size), so training starts from a plain convolutional autoencoder and the position-specific
weights, which see little data each, only have to learn corrections; this trained faster than
the default initialisation in our pilots.

**Message**: the latent vector as ``float16`` (:attr:`MapCodec.message_bytes` =
``2 * latent``: 2880 bytes by default). **Decoding**: a cell's value is
``clip(round(scale * p), 1, scale)`` where its probability ``p = sigmoid(logit)`` exceeds the
threshold of its channel group, else 0; the three thresholds (class channels, occupied,
explored) are tuned on training maps for the pooled IoU and stored with the weights.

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
from sb3_mavsn.mapping.semantic_map import EXPLORED, MAP_CAP, NUM_CHANNELS, OCCUPIED
from sb3_mavsn.weights_io import load_payload

FRAME_SHAPE = (240, 192)
"""Cells ``(L, W)`` the encoder sees: 12 x 9.6 m, the largest scene of both families."""
PATCH = 4
"""Kernel and stride of the outer convolutions (cells per block side)."""
BLOCK = PATCH * PATCH * NUM_CHANNELS
"""Numbers per block: ``4 x 4`` cells of ``K + 2`` channels."""
WEIGHTS_FORMAT = "sb3_mavsn.map_autoencoder/1"
"""Tag stored in every weights file; a file without it is rejected."""
DEFAULT_WEIGHTS = Path(__file__).resolve().parent / "weights" / "autoencoder.pt"
"""The shipped weights."""
MESSAGE_DTYPE = np.dtype(np.float16)
"""Element type of a message."""
GROUPS = ("classes", "occupied", "explored")
"""Channel groups with their own decoding threshold."""
INITIAL_LOGIT = -5.0
"""Initial bias of the output logits: maps are mostly empty (about 1 % of cells are set)."""
ACTIVE_INPUTS = 18
"""Typical number of set cells x channels in a non-empty block (scales the first layer's initialisation)."""


@dataclass(frozen=True)
class CodecConfig:
    """Architecture of a :class:`MapAutoencoder`.

    :param hidden: channels after the first convolution.
    :param bottleneck: channels after the second convolution.
    :param expansion: channels per grid position after the decoder's fully connected layer.
    :param stride: kernel and stride of the inner convolutions.
    :param latent: length of the message vector.
    :param cap: map saturation the network reads values against.
    """

    hidden: int = 64
    bottleneck: int = 8
    expansion: int = 8
    stride: int = 4
    latent: int = 1440
    cap: int = MAP_CAP

    def __post_init__(self) -> None:
        for name in ("hidden", "bottleneck", "expansion", "stride", "latent", "cap"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} is {value!r}; expected a positive integer")
        if any(n % (PATCH * self.stride) for n in FRAME_SHAPE):
            raise ValueError(f"stride {self.stride} does not divide the block grid of {FRAME_SHAPE}")

    @property
    def blocks(self) -> tuple[int, int]:
        """Block grid ``(L / 4, W / 4)``."""
        return FRAME_SHAPE[0] // PATCH, FRAME_SHAPE[1] // PATCH

    @property
    def grid(self) -> tuple[int, int]:
        """Grid of the bottleneck ``(L / (4 s), W / (4 s))``."""
        return self.blocks[0] // self.stride, self.blocks[1] // self.stride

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


def _patches(x: torch.Tensor, s: int) -> torch.Tensor:
    """``(B, H, W, C)`` -> ``(B, H / s, W / s, s * s * C)`` (row-major within each patch)."""
    B, H, W, C = x.shape
    return x.reshape(B, H // s, s, W // s, s, C).permute(0, 1, 3, 2, 4, 5).reshape(B, H // s, W // s, s * s * C)


def _unpatches(x: torch.Tensor, s: int, C: int) -> torch.Tensor:
    """Inverse of :func:`_patches`."""
    B, H, W, _ = x.shape
    return x.reshape(B, H, W, s, s, C).permute(0, 1, 3, 2, 4, 5).reshape(B, H * s, W * s, C)


class MapAutoencoder(nn.Module):
    """Encoder and decoder (see the module docstring); activations are channels-last."""

    def __init__(self, config: CodecConfig) -> None:
        super().__init__()
        self.config = config
        c = config
        positions = c.grid[0] * c.grid[1]
        self.conv1 = nn.Linear(BLOCK, c.hidden)
        self.conv2 = nn.Linear(c.stride * c.stride * c.hidden, c.bottleneck)
        self.fc_enc = nn.Linear(positions * c.bottleneck, c.latent)
        self.fc_dec = nn.Linear(c.latent, positions * c.expansion)
        self.up1 = nn.Linear(c.expansion, c.stride * c.stride * c.hidden)
        self.up2 = nn.Linear(c.hidden, BLOCK)
        for fc in (self.fc_enc, self.fc_dec):  # start as a convolutional autoencoder (see the module docstring)
            nn.init.eye_(fc.weight)
            nn.init.zeros_(fc.bias)
        nn.init.normal_(self.conv1.weight, std=math.sqrt(2.0 / ACTIVE_INPUTS))  # inputs are sparse
        nn.init.zeros_(self.conv1.bias)
        nn.init.constant_(self.up2.bias, INITIAL_LOGIT)

    def encode_blocks(self, rows: torch.Tensor, where: torch.Tensor, batch: int) -> torch.Tensor:
        """Latent ``(batch, latent)`` of maps given by their non-empty blocks.

        :param rows: ``(N, BLOCK)`` block contents (``value / cap``).
        :param where: ``(N,)`` flat block index ``b * blocks + i * W_blocks + j``.
        """
        c = self.config
        nb = c.blocks[0] * c.blocks[1]
        h = F.relu(self.conv1.bias).expand(batch * nb, c.hidden).clone()  # an empty block gives the bias
        h[where] = F.relu(self.conv1(rows))
        h = _patches(h.view(batch, *c.blocks, c.hidden), c.stride)
        h = F.relu(self.conv2(h))
        return self.fc_enc(h.reshape(batch, -1))

    def hidden(self, z: torch.Tensor) -> torch.Tensor:
        """Decoder activations ``(B, L / 4, W / 4, hidden)`` before the last layer."""
        c = self.config
        h = F.relu(self.fc_dec(z)).view(-1, *c.grid, c.expansion)
        return _unpatches(F.relu(self.up1(h)), c.stride, c.hidden)

    def logits(self, hidden: torch.Tensor) -> torch.Tensor:
        """Block logits ``(..., BLOCK)`` from decoder activations ``(..., hidden)``."""
        return self.up2(hidden)


def block_layout(
    batch: np.ndarray, channel: np.ndarray, i: np.ndarray, j: np.ndarray, blocks: tuple[int, int]
) -> tuple[np.ndarray, np.ndarray]:
    """Flat block index and position within its block of cells ``(channel, i, j)`` of map ``batch``."""
    where = (batch * blocks[0] + i // PATCH) * blocks[1] + j // PATCH
    offset = ((i % PATCH) * PATCH + j % PATCH) * NUM_CHANNELS + channel
    return where, offset


def pack_blocks(where: np.ndarray, offset: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Non-empty blocks: their flat indices ``(N,)`` and contents ``(N, BLOCK)`` float32.

    Repeated cells keep their largest value.
    """
    unique, row = np.unique(where, return_inverse=True)
    rows = np.zeros((len(unique), BLOCK), dtype=np.float32)
    np.maximum.at(rows, (row, offset), values)
    return unique, rows


def channel_scale(cap: int) -> np.ndarray:
    """Largest value of each channel: ``cap``, but 1 for the explored channel (0/1)."""
    scale = np.full(NUM_CHANNELS, float(cap), dtype=np.float32)
    scale[EXPLORED] = 1.0
    return scale


def _check_map(semantic_map: np.ndarray, cap: int) -> None:
    if (
        not isinstance(semantic_map, np.ndarray)
        or semantic_map.dtype != np.uint8
        or semantic_map.ndim != 3
        or semantic_map.shape[0] != NUM_CHANNELS
        or not 1 <= semantic_map.shape[1] <= FRAME_SHAPE[0]
        or not 1 <= semantic_map.shape[2] <= FRAME_SHAPE[1]
    ):
        what = (
            f"{semantic_map.dtype} array of shape {semantic_map.shape}"
            if isinstance(semantic_map, np.ndarray)
            else type(semantic_map).__name__
        )
        raise ValueError(
            f"map is a {what}; expected a uint8 ({NUM_CHANNELS}, L, W) array with L <= {FRAME_SHAPE[0]}, "
            f"W <= {FRAME_SHAPE[1]}"
        )
    if semantic_map.size and int(semantic_map.max()) > cap:
        raise ValueError(f"map holds values up to {int(semantic_map.max())}; expected at most cap = {cap}")


def group_of_channel() -> np.ndarray:
    """Index into :data:`GROUPS` of each map channel."""
    groups = np.zeros(NUM_CHANNELS, dtype=np.int64)
    groups[OCCUPIED], groups[EXPLORED] = 1, 2
    return groups


class MapCodec:
    """Encodes a semantic map into a fixed-size message and decodes it back.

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
        per_channel = logit[group_of_channel()].astype(np.float32)
        self._logit_threshold = torch.from_numpy(np.tile(per_channel, PATCH * PATCH))
        self._scale = channel_scale(self.config.cap)
        self._block_scale = torch.from_numpy(np.tile(self._scale, PATCH * PATCH))

    @property
    def message_bytes(self) -> int:
        """Bytes of one message."""
        return self.config.latent * MESSAGE_DTYPE.itemsize

    @classmethod
    def load(cls, path: str | os.PathLike[str] | None = None) -> MapCodec:
        """The codec stored at ``path`` (the shipped :data:`DEFAULT_WEIGHTS` when ``None``).

        :raises ValueError: if the file is missing, corrupted, of another format or does not
            fit its architecture.
        """
        model, thresholds, meta = load_weights(DEFAULT_WEIGHTS if path is None else path)
        return cls(model, thresholds, meta)

    def encode(self, semantic_map: np.ndarray) -> np.ndarray:
        """The message of one map: a 1-D :data:`MESSAGE_DTYPE` array of ``latent`` numbers.

        :param semantic_map: uint8 ``(K + 2, L, W)``, values ``0 .. cap``, ``L, W`` within
            :data:`FRAME_SHAPE`.
        :raises ValueError: for a map of the wrong type, shape or values.
        """
        return self.encode_many([semantic_map])[0]

    def encode_many(self, maps: list[np.ndarray]) -> np.ndarray:
        """Messages ``(n, latent)`` of several maps (see :meth:`encode`)."""
        if not maps:
            return np.empty((0, self.config.latent), dtype=MESSAGE_DTYPE)
        parts = []
        for b, m in enumerate(maps):
            _check_map(m, self.config.cap)
            channel, i, j = np.nonzero(m)
            parts.append((np.full(len(i), b), channel, i, j, m[channel, i, j]))
        batch, channel, i, j, values = (np.concatenate(p) for p in zip(*parts, strict=True))
        where, offset = block_layout(batch, channel, i, j, self.config.blocks)
        unique, rows = pack_blocks(where, offset, values / self._scale[channel])
        with torch.inference_mode():
            z = self.model.encode_blocks(torch.from_numpy(rows), torch.from_numpy(unique), len(maps))
        return z.numpy().astype(MESSAGE_DTYPE)

    def decode(self, message: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
        """The map a message carries: uint8 ``(K + 2, L, W)`` with values ``0 .. cap``.

        :param message: a message from :meth:`encode`.
        :param shape: ``(L, W)`` (or ``(K + 2, L, W)``) of the receiver's map.
        :raises ValueError: for a message of the wrong dtype or length, or a shape outside the frame.
        """
        if (
            not isinstance(message, np.ndarray)
            or message.dtype != MESSAGE_DTYPE
            or message.shape != (self.config.latent,)
        ):
            what = (
                f"{message.dtype} array of shape {message.shape}"
                if isinstance(message, np.ndarray)
                else type(message).__name__
            )
            raise ValueError(f"message is a {what}; expected a {MESSAGE_DTYPE} array of shape ({self.config.latent},)")
        if not np.isfinite(message).all():
            raise ValueError("message holds non-finite numbers")
        size = tuple(int(n) for n in shape)
        if len(size) == 3 and size[0] == NUM_CHANNELS:
            size = size[1:]
        if len(size) != 2 or not (1 <= size[0] <= FRAME_SHAPE[0] and 1 <= size[1] <= FRAME_SHAPE[1]):
            raise ValueError(f"shape is {tuple(shape)!r}; expected (L, W) within {FRAME_SHAPE}")
        rows, cols = -(-size[0] // PATCH), -(-size[1] // PATCH)  # only the blocks covering (L, W)
        with torch.inference_mode():
            z = torch.from_numpy(message.astype(np.float32))[None]
            logits = self.model.logits(self.model.hidden(z)[:, :rows, :cols])
            on = logits > self._logit_threshold
            scale = self._block_scale.expand_as(logits)[on]
            values = torch.zeros(logits.shape, dtype=torch.uint8)
            values[on] = (torch.sigmoid(logits[on]) * scale).round().clamp(min=1).minimum(scale).to(torch.uint8)
            cells = _unpatches(values, PATCH, NUM_CHANNELS)[0].permute(2, 0, 1)
        return cells[:, : size[0], : size[1]].numpy().copy()


def compression_ratio(shape: tuple[int, int] = FRAME_SHAPE, codec: MapCodec | None = None) -> float:
    """Bytes of a raw dense uint8 ``(K + 2, *shape)`` map over the bytes of one message.

    :param shape: the map's ``(L, W)``; the default is the full frame (the largest scene).
    :param codec: the codec; the shipped one when ``None``.
    """
    codec = MapCodec.load() if codec is None else codec
    return NUM_CHANNELS * math.prod(shape) / codec.message_bytes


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

"""Pretraining and scoring the map autoencoder.

**Training** (:func:`train`): maps from :func:`~sb3_mavsn.comm.dataset.gather_maps` over the
TRAINING scenes of :func:`~sb3_mavsn.comm.dataset.choose_scenes`, cut into 4 x 4-cell blocks
(:class:`BlockSet`). The network codes blocks independently, so it trains on batches of
blocks: half from single-view maps and half from tour maps (uniform over the non-empty
blocks of each kind), each mirrored within the block along ``x`` and/or ``z`` at random (a
mirrored block is a block of the mirrored map). The loss is the paper's pixel-wise distance:
binary cross-entropy between the decoded probabilities and ``value / scale``
(:func:`~sb3_mavsn.comm.autoencoder.channel_scale`), averaged over every cell and channel of
the maps; the all-empty block (most of a map), whose target is 0, enters with the weight of
the empty blocks per non-empty block in the data. Uniform noise of half a quantisation step
is added to the codes. Adam with a cosine-decayed learning rate. The three decoding
thresholds are then tuned on :data:`TUNING_MAPS` training maps of each kind
(:func:`tune_thresholds`).

**Score** (:func:`evaluate`): the autoencoder IoU is ``|P & T| / |P | T|`` where ``T`` and
``P`` are the cells with a value above 0 in the original and the decoded map, pooled over
every channel, every cell of each map's own ``(L, W)`` extent and every map (micro-average);
it is also given per map kind, per channel group, and on the 0.25 m navigation grid (both
maps max-pooled over 5 x 5 cells). :func:`autoencoder_iou` scores maps from TEST scenes
(:func:`eval_maps`); :func:`~sb3_mavsn.comm.autoencoder.compression_ratio` gives the ratio.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field

import numpy as np
import torch
from torch.nn import functional as F  # noqa: N812 - the universal torch spelling
from tqdm import tqdm

from sb3_mavsn.checks import is_int, is_number
from sb3_mavsn.comm.autoencoder import (
    BLOCK,
    FRAME_SHAPE,
    GROUPS,
    NUM_CHANNELS,
    PATCH,
    QUANT,
    CodecConfig,
    MapAutoencoder,
    MapCodec,
    block_layout,
    blocks_of,
    channel_scale,
    compression_ratio,
    group_of_channel,
    unpack_blocks,
)
from sb3_mavsn.comm.dataset import TOUR, VIEW, MapSet, choose_scenes, gather_maps

THRESHOLD_GRID = (0.01, 0.02, 0.03, 0.05, 0.075, *(round(0.05 * k, 2) for k in range(2, 20)))
"""Candidate decoding thresholds."""
TUNING_MAPS = 64
"""Training maps of each kind the decoding thresholds are tuned on."""
NAV_POOL = 5
"""Cells per side of a 0.25 m navigation-grid cell (the coarse IoU's pooling)."""
EVAL_SCENES = 8
"""Test scenes :func:`autoencoder_iou` draws maps from (4 rooms, 4 apartments)."""


@dataclass(frozen=True)
class TrainConfig:
    """Budget and data of one pretraining run.

    :param scenes: training scenes (half rooms, half apartments).
    :param steps: optimiser steps.
    :param views: single-view maps per scene.
    :param walks: random walks per scene (each gives tour maps at the checkpoints, plus one full tour).
    :param walk_steps: steps of each walk.
    :param batch: blocks per step.
    :param lr: initial Adam learning rate.
    :param seed: seeds the data, the initialisation and the sampling.
    :param class_weight: loss weight of set object-class cells (rare, and what receivers need most).
    :param codec: the architecture.
    """

    scenes: int = 20
    steps: int = 6000
    views: int = 1000
    walks: int = 6
    walk_steps: int = 320
    batch: int = 1024
    lr: float = 2e-3
    seed: int = 0
    class_weight: float = 1.0
    codec: CodecConfig = field(default_factory=CodecConfig)

    def __post_init__(self) -> None:
        for name in ("lr", "class_weight"):
            value = getattr(self, name)
            if not is_number(value) or not value > 0:
                raise ValueError(f"{name} is {value!r}; expected a positive number")
        for name in ("batch", "views", "steps"):
            value = getattr(self, name)
            if not is_int(value) or value < 1:
                raise ValueError(f"{name} is {value!r}; expected a positive integer")


@dataclass(frozen=True)
class BlockSet:
    """The non-empty 4 x 4-cell blocks of a :class:`~sb3_mavsn.comm.dataset.MapSet`, stored sparse.

    Block ``b`` holds the cells ``offset[start[b]:start[b + 1]]`` (positions within the block,
    see :func:`~sb3_mavsn.comm.autoencoder.block_layout`) with network inputs
    ``value[...]`` (``value / scale``); ``kind[b]`` is its map's kind. ``empty_per_block``
    gives, per kind, the empty blocks of the maps' extents per non-empty block.
    """

    start: np.ndarray
    offset: np.ndarray
    value: np.ndarray
    kind: np.ndarray
    empty_per_block: dict[int, float]

    @classmethod
    def of(cls, maps: MapSet, cap: int) -> BlockSet:
        """Cut every map of ``maps`` into blocks."""
        scale = channel_scale(cap)
        keys, offsets, values, kinds, total = [], [], [], [], {VIEW: 0, TOUR: 0}
        base = 0
        for k in range(len(maps)):
            shape = tuple(int(n) for n in maps.shapes[k])
            rows, cols = blocks_of(shape)
            index, raw = maps.entries(k)
            channel, rest = np.divmod(index.astype(np.int64), shape[0] * shape[1])
            i, j = np.divmod(rest, shape[1])
            where, offset = block_layout(channel, i, j, (rows, cols))
            keys.append(where + base)
            offsets.append(offset.astype(np.int16))
            values.append(raw / scale[channel])
            kinds.append(np.full(len(where), maps.kinds[k], dtype=np.uint8))
            total[int(maps.kinds[k])] += rows * cols
            base += rows * cols
        key = np.concatenate(keys)
        order = np.argsort(key, kind="stable")
        key = key[order]
        firsts = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
        kind = np.concatenate(kinds)[order][firsts]
        busy = {q: int(np.sum(kind == q)) for q in (VIEW, TOUR)}
        return cls(
            start=np.r_[firsts, len(key)].astype(np.int64),
            offset=np.concatenate(offsets)[order],
            value=np.concatenate(values).astype(np.float32)[order],
            kind=kind,
            empty_per_block={q: (total[q] - busy[q]) / busy[q] for q in busy if busy[q]},
        )

    def rows(self, blocks: np.ndarray, flips: np.ndarray) -> np.ndarray:
        """Dense inputs ``(n, BLOCK)`` of ``blocks``, mirrored per ``flips`` ``(n, 2)`` (x, z)."""
        counts = self.start[blocks + 1] - self.start[blocks]
        owner = np.repeat(np.arange(len(blocks)), counts)
        cells = np.repeat(self.start[blocks] - np.r_[0, np.cumsum(counts)[:-1]], counts) + np.arange(counts.sum())
        position, channel = np.divmod(self.offset[cells].astype(np.int64), NUM_CHANNELS)
        di, dj = np.divmod(position, PATCH)
        di = np.where(flips[owner, 0], PATCH - 1 - di, di)
        dj = np.where(flips[owner, 1], PATCH - 1 - dj, dj)
        out = np.zeros((len(blocks), BLOCK), dtype=np.float32)
        out[owner, (di * PATCH + dj) * NUM_CHANNELS + channel] = self.value[cells]
        return out


def block_loss(
    model: MapAutoencoder, rows: torch.Tensor, empty_weight: float, rng: torch.Generator, class_weight: float = 1.0
) -> torch.Tensor:
    """Mean per-cell BCE of ``rows`` plus ``empty_weight`` empty blocks per row (see the module docstring).

    ``class_weight`` multiplies the loss of set cells of the object-class channels.
    """
    inputs = torch.cat([rows, torch.zeros(1, BLOCK)])
    codes = model.encode(inputs)
    codes = codes + (torch.rand(codes.shape, generator=rng) - 0.5) / QUANT
    logits = model.decode(codes)
    positive = torch.from_numpy(np.tile(np.where(group_of_channel() == 0, class_weight, 1.0), PATCH * PATCH))
    cells = F.binary_cross_entropy_with_logits(logits, inputs, reduction="none", pos_weight=positive.float())
    cells = cells.sum(dim=1)
    total = cells[:-1].sum() + empty_weight * len(rows) * cells[-1]
    return total / ((1.0 + empty_weight) * len(rows) * BLOCK)


def fit(maps: MapSet, config: TrainConfig, progress: bool = True) -> tuple[MapAutoencoder, list[float]]:
    """Train a fresh autoencoder on ``maps``; returns it and the mean loss of each tenth of the run."""
    torch.manual_seed(config.seed)
    noise = torch.Generator().manual_seed(config.seed)
    rng = np.random.default_rng(config.seed)
    blocks = BlockSet.of(maps, config.codec.cap)
    pools = [np.flatnonzero(blocks.kind == q) for q in (VIEW, TOUR) if q in blocks.empty_per_block]
    empty_weight = float(np.mean(list(blocks.empty_per_block.values())))
    model = MapAutoencoder(config.codec)
    optimiser = torch.optim.Adam(model.parameters(), lr=config.lr)
    schedule = torch.optim.lr_scheduler.LambdaLR(optimiser, lambda s: 0.5 * (1 + math.cos(math.pi * s / config.steps)))
    losses: list[float] = []
    curve: list[float] = []
    tenths = {math.ceil(config.steps * k / 10) for k in range(1, 11)}
    bar = tqdm(range(config.steps), desc="training autoencoder", unit="step", disable=not progress)
    share = -(-config.batch // len(pools))  # blocks drawn from each kind per step
    for step in bar:
        chosen = np.concatenate([rng.choice(p, size=share) for p in pools])[: config.batch]
        rows = torch.from_numpy(blocks.rows(chosen, rng.random((len(chosen), 2)) < 0.5))
        loss = block_loss(model, rows, empty_weight, noise, config.class_weight)
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
        schedule.step()
        losses.append(float(loss.detach()))
        if step + 1 in tenths:
            curve.append(float(np.mean(losses)))
            losses = []
            bar.set_postfix(loss=f"{curve[-1]:.2e}")
    return model.eval(), curve


def iou_counts(
    codec: MapCodec,
    maps: MapSet,
    thresholds: tuple[float, ...] = THRESHOLD_GRID,
    pools: tuple[int, ...] = (1,),
) -> np.ndarray:
    """Counts ``(len(pools), n_maps, len(thresholds), len(GROUPS), 2)`` of (intersection, union) cells.

    A cell counts as decoded when its probability exceeds the threshold (the rule of
    :meth:`MapCodec.decode`); only cells in each map's own extent count. With ``pool`` ``p > 1``
    both maps are first max-pooled over ``p x p`` cells (a coarse cell is set when any of its
    cells is).
    """
    edges = torch.tensor([math.log(t / (1 - t)) for t in thresholds], dtype=torch.float32)
    if not bool(torch.all(edges[1:] > edges[:-1])):
        raise ValueError(f"thresholds {thresholds!r} are not increasing")
    groups = torch.from_numpy(group_of_channel())[:, None, None]
    T, G = len(thresholds), len(GROUPS)
    out = np.zeros((len(pools), len(maps), T, G, 2), dtype=np.int64)
    for k in range(len(maps)):
        truth = maps.dense(k)
        size = truth.shape[1:]
        block_logits, _ = codec.logits(codec.encode(truth), size)
        with torch.inference_mode():
            logits = unpack_blocks(block_logits, blocks_of(size), size)[None]
            for q, pool in enumerate(pools):
                cell, true = logits, torch.from_numpy(truth[None] > 0)
                if pool > 1:
                    cell = F.max_pool2d(cell, pool, ceil_mode=True)
                    true = F.max_pool2d(true.float(), pool, ceil_mode=True) > 0
                level = torch.bucketize(cell[0].contiguous(), edges)  # decoded at threshold t <=> level > t
                key = (groups * (T + 1) + level) * 2 + true[0]
                hist = torch.bincount(key.reshape(-1), minlength=G * (T + 1) * 2).reshape(G, T + 1, 2).numpy()
                above = np.cumsum(hist[:, ::-1], axis=1)[:, ::-1][:, 1:]  # (G, T, 2): cells with level > t
                out[q, k, :, :, 0] = above[:, :, 1].T
                out[q, k, :, :, 1] = (hist[:, :, 1].sum(1)[:, None] + above[:, :, 0]).T
    return out


def tune_thresholds(codec: MapCodec, maps: MapSet) -> tuple[float, float, float]:
    """Per-group thresholds from :data:`THRESHOLD_GRID` that maximise the pooled IoU on ``maps``.

    Coordinate ascent, one group at a time given the others. A group the network cannot
    predict better than "nothing" ends up with a high threshold (few decoded cells), which is
    what a receiver wants: no hallucinated objects.
    """
    counts = iou_counts(codec, maps)[0].sum(0)  # (thresholds, groups, 2)
    chosen = [THRESHOLD_GRID.index(0.5)] * len(GROUPS)
    for _ in range(3):
        for g in range(len(GROUPS)):
            others = sum(counts[chosen[h], h] for h in range(len(GROUPS)) if h != g)
            ratio = (counts[:, g, 0] + others[0]) / np.maximum(1, counts[:, g, 1] + others[1])
            chosen[g] = int(np.argmax(ratio))
    return tuple(THRESHOLD_GRID[t] for t in chosen)  # type: ignore[return-value]


def evaluate(codec: MapCodec, maps: MapSet) -> dict[str, float]:
    """IoU (overall, per map kind and per channel group; at 5 cm and on the 0.25 m grid) and compression ratios."""
    grid = tuple(sorted(set(codec.thresholds)))
    index = [grid.index(t) for t in codec.thresholds]
    raw = iou_counts(codec, maps, grid, pools=(1, NAV_POOL))
    counts = np.stack([raw[:, :, index[g], g] for g in range(len(GROUPS))], axis=2)  # (pools, maps, groups, 2)

    def ratio(c: np.ndarray) -> float:
        return float(c[..., 0].sum() / c[..., 1].sum()) if c[..., 1].sum() else math.nan

    scores: dict[str, float] = {}
    for q, suffix in enumerate(("", "_25cm")):
        c = counts[q]
        scores[f"iou{suffix}"] = ratio(c)
        scores[f"iou{suffix}_views"] = ratio(c[maps.kinds == VIEW])
        scores[f"iou{suffix}_tours"] = ratio(c[maps.kinds == TOUR])
        scores.update({f"iou{suffix}_{name}": ratio(c[:, g]) for g, name in enumerate(GROUPS)})
    ratios = [compression_ratio(tuple(int(n) for n in shape), codec) for shape in maps.shapes]
    return {
        **scores,
        "maps": len(maps),
        "message_bytes_full_frame": codec.message_bytes(FRAME_SHAPE),
        "ratio_full_frame": compression_ratio(FRAME_SHAPE, codec),
        "ratio_mean": float(np.mean(ratios)),
        "ratio_min": float(np.min(ratios)),
    }


def eval_maps(scenes: int = EVAL_SCENES, views: int = 24, walks: int = 2, seed: int = 1) -> MapSet:
    """Maps from TEST scenes for scoring (each scene: ``views`` views, ``walks`` walks' tours, a full tour)."""
    return gather_maps(choose_scenes(scenes, "test"), views, walks, seed=seed)


def autoencoder_iou(codec: MapCodec | None = None, scenes: int = EVAL_SCENES) -> float:
    """Pooled IoU of the shipped (or given) codec on maps from ``scenes`` TEST scenes."""
    return evaluate(MapCodec.load() if codec is None else codec, eval_maps(scenes))["iou"]


def train(config: TrainConfig, progress: bool = True) -> tuple[MapCodec, dict]:
    """Gather training maps, fit the autoencoder, tune its thresholds; returns the codec and a report."""
    started = time.perf_counter()
    maps = gather_maps(choose_scenes(config.scenes, "train"), config.views, config.walks, config.walk_steps,
                       seed=config.seed, progress=progress)  # fmt: skip
    gathered = time.perf_counter()
    model, curve = fit(maps, config, progress)
    rng = np.random.default_rng(config.seed + 1)
    pools = [np.flatnonzero(maps.kinds == kind) for kind in (VIEW, TOUR)]
    tune = np.concatenate([rng.choice(p, size=min(TUNING_MAPS, len(p)), replace=False) for p in pools if len(p)])
    provisional = MapCodec(model, (0.5, 0.5, 0.5))
    thresholds = tune_thresholds(provisional, maps.subset(tune))
    codec = MapCodec(model, thresholds)
    train_scores = evaluate(codec, maps.subset(tune))
    report = {
        "config": {**asdict(config), "codec": asdict(config.codec)},
        "scenes": list(maps.scene_names),
        "maps": {"views": int(np.sum(maps.kinds == VIEW)), "tours": int(np.sum(maps.kinds == TOUR))},
        "samples": config.steps * config.batch,
        "loss_curve": curve,
        "thresholds": list(thresholds),
        "tuning_maps": len(tune),
        "train_iou": train_scores["iou"],
        "gather_s": round(gathered - started, 1),
        "wall_s": round(time.perf_counter() - started, 1),
    }
    codec.meta = report
    return codec, report

"""Pretraining and scoring the map autoencoder.

**Training** (:func:`train`): maps from :func:`~sb3_mavsn.comm.dataset.gather_maps` over the
TRAINING scenes of :func:`~sb3_mavsn.comm.dataset.choose_scenes`. Each batch is half single
views and half tour maps (uniform within each kind), 2 % empty maps (an agent that has seen
nothing yet), each mirrored along ``x`` and/or ``z`` within its scene extent at random. The
loss is the paper's pixel-wise distance: binary cross-entropy between the decoded
probabilities and ``value / scale`` (:func:`~sb3_mavsn.comm.autoencoder.channel_scale`),
averaged over every cell and channel of the full frame. It is computed exactly on every
non-empty block and estimated on an equal number of randomly drawn empty blocks (weighted by
the inverse draw rate, so the estimate is unbiased); Adam with a cosine-decayed learning
rate. One epoch is as many samples as there are maps. The three decoding thresholds are then
tuned on :data:`TUNING_MAPS` training maps of each kind (:func:`tune_thresholds`).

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

from sb3_mavsn.comm.autoencoder import (
    FRAME_SHAPE,
    GROUPS,
    NUM_CHANNELS,
    PATCH,
    CodecConfig,
    MapAutoencoder,
    MapCodec,
    _unpatches,
    block_layout,
    channel_scale,
    group_of_channel,
    pack_blocks,
)
from sb3_mavsn.comm.dataset import TOUR, VIEW, MapSet, choose_scenes, gather_maps

EMPTY_SHARE = 0.02
"""Share of training samples that are empty maps."""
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
    :param epochs: passes over the gathered maps (fractions allowed).
    :param views: single-view maps per scene.
    :param walks: random walks per scene (each gives tour maps at the checkpoints, plus one full tour).
    :param walk_steps: steps of each walk.
    :param batch: maps per step.
    :param lr: initial Adam learning rate.
    :param seed: seeds the data, the initialisation and the sampling.
    :param codec: the architecture.
    """

    scenes: int = 20
    epochs: float = 2.0
    views: int = 1000
    walks: int = 6
    walk_steps: int = 320
    batch: int = 4
    lr: float = 3e-3
    seed: int = 0
    codec: CodecConfig = field(default_factory=CodecConfig)

    def __post_init__(self) -> None:
        if not (isinstance(self.epochs, int | float) and math.isfinite(self.epochs) and self.epochs > 0):
            raise ValueError(f"epochs is {self.epochs!r}; expected a positive number")
        if not (isinstance(self.lr, int | float) and self.lr > 0):
            raise ValueError(f"lr is {self.lr!r}; expected a positive number")
        for name in ("batch", "views"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} is {value!r}; expected a positive integer")


def _cells(maps: MapSet, k: int, flip_x: bool, flip_z: bool) -> tuple[np.ndarray, ...]:
    index, values = maps.entries(k)
    L, W = (int(n) for n in maps.shapes[k])
    channel, rest = np.divmod(index.astype(np.int64), L * W)
    i, j = np.divmod(rest, W)
    return channel, (L - 1 - i) if flip_x else i, (W - 1 - j) if flip_z else j, values


def batch_blocks(
    maps: MapSet, ids: np.ndarray, flips: np.ndarray, config: CodecConfig
) -> tuple[np.ndarray, np.ndarray]:
    """Non-empty blocks of maps ``ids`` (``-1`` = an empty map), mirrored per ``flips`` ``(n, 2)``."""
    parts = [
        (np.full(len(cells[0]), b), *cells)
        for b, k in enumerate(ids)
        if k >= 0
        for cells in [_cells(maps, int(k), bool(flips[b, 0]), bool(flips[b, 1]))]
    ]
    if not parts:
        return np.empty(0, np.int64), np.empty((0, PATCH * PATCH * NUM_CHANNELS), np.float32)
    batch, channel, i, j, values = (np.concatenate(p) for p in zip(*parts, strict=True))
    where, offset = block_layout(batch, channel, i, j, config.blocks)
    return pack_blocks(where, offset, values / channel_scale(config.cap)[channel])


def block_loss(
    model: MapAutoencoder, where: np.ndarray, rows: np.ndarray, batch: int, rng: np.random.Generator
) -> torch.Tensor:
    """Mean per-cell BCE over the full frames of a batch (empty blocks estimated, see the module docstring)."""
    c = model.config
    total = batch * c.blocks[0] * c.blocks[1]
    empty = np.setdiff1d(np.arange(total), where, assume_unique=True)
    drawn = rng.choice(empty, size=min(len(empty), max(len(where), batch)), replace=False)
    z = model.encode_blocks(torch.from_numpy(rows), torch.from_numpy(where), batch)
    hidden = model.hidden(z).reshape(total, c.hidden)
    loss = F.binary_cross_entropy_with_logits(model.logits(hidden[where]), torch.from_numpy(rows), reduction="sum")
    if len(drawn):  # the target of an empty block is 0, where BCE is softplus(logit)
        loss = loss + len(empty) / len(drawn) * F.softplus(model.logits(hidden[drawn])).sum()
    return loss / (total * rows.shape[1])


def _sampler(maps: MapSet, rng: np.random.Generator):
    """Endless map ids: half views and half tours (cycling reshuffled), a few empty maps (-1)."""
    pools = [np.flatnonzero(maps.kinds == kind) for kind in (VIEW, TOUR)]
    pools = [p for p in pools if len(p)]
    orders = [rng.permutation(p) for p in pools]
    cursor = [0] * len(pools)
    while True:
        if rng.random() < EMPTY_SHARE:
            yield -1
            continue
        q = int(rng.integers(len(pools)))
        if cursor[q] == len(orders[q]):
            orders[q], cursor[q] = rng.permutation(pools[q]), 0
        cursor[q] += 1
        yield int(orders[q][cursor[q] - 1])


def fit(maps: MapSet, config: TrainConfig, progress: bool = True) -> tuple[MapAutoencoder, list[float]]:
    """Train a fresh autoencoder on ``maps``; returns it and the mean loss of each tenth of the run."""
    torch.manual_seed(config.seed)
    rng = np.random.default_rng(config.seed)
    model = MapAutoencoder(config.codec)
    steps = max(1, math.ceil(config.epochs * len(maps) / config.batch))
    optimiser = torch.optim.Adam(model.parameters(), lr=config.lr)
    schedule = torch.optim.lr_scheduler.LambdaLR(optimiser, lambda s: 0.5 * (1 + math.cos(math.pi * s / steps)))
    sampler = _sampler(maps, rng)
    losses: list[float] = []
    curve: list[float] = []
    tenths = {math.ceil(steps * k / 10) for k in range(1, 11)}
    bar = tqdm(range(steps), desc="training autoencoder", unit="step", disable=not progress)
    for step in bar:
        ids = np.array([next(sampler) for _ in range(config.batch)])
        where, rows = batch_blocks(maps, ids, rng.random((config.batch, 2)) < 0.5, config.codec)
        loss = block_loss(model, where, rows, config.batch, rng)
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
    batch: int = 8,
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
    for start in range(0, len(maps), batch):
        ids = range(start, min(start + batch, len(maps)))
        dense = [maps.dense(k) for k in ids]
        with torch.inference_mode():
            z = torch.from_numpy(codec.encode_many(dense).astype(np.float32))
            blocks = codec.model.logits(codec.model.hidden(z))
            logits = _unpatches(blocks, PATCH, NUM_CHANNELS).permute(0, 3, 1, 2)
            for b, (k, truth) in enumerate(zip(ids, dense, strict=True)):
                L, W = truth.shape[1:]
                for q, pool in enumerate(pools):
                    cell, true = logits[b : b + 1, :, :L, :W], torch.from_numpy(truth[None] > 0)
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
    raw_bytes = NUM_CHANNELS * maps.shapes.prod(axis=1)
    return {
        **scores,
        "maps": len(maps),
        "message_bytes": codec.message_bytes,
        "ratio_full_frame": NUM_CHANNELS * math.prod(FRAME_SHAPE) / codec.message_bytes,
        "ratio_mean": float(np.mean(raw_bytes) / codec.message_bytes),
        "ratio_min": float(np.min(raw_bytes) / codec.message_bytes),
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
    tune = np.concatenate([rng.choice(p, size=min(TUNING_MAPS, len(p)), replace=False) for p in pools])
    provisional = MapCodec(model, (0.5, 0.5, 0.5))
    thresholds = tune_thresholds(provisional, maps.subset(tune))
    codec = MapCodec(model, thresholds)
    train_scores = evaluate(codec, maps.subset(tune))
    report = {
        "config": {**asdict(config), "codec": asdict(config.codec)},
        "scenes": list(maps.scene_names),
        "maps": {"views": int(np.sum(maps.kinds == VIEW)), "tours": int(np.sum(maps.kinds == TOUR))},
        "samples": max(1, math.ceil(config.epochs * len(maps) / config.batch)) * config.batch,
        "loss_curve": curve,
        "thresholds": list(thresholds),
        "tuning_maps": len(tune),
        "train_iou": train_scores["iou"],
        "gather_s": round(gathered - started, 1),
        "wall_s": round(time.perf_counter() - started, 1),
    }
    codec.meta = report
    return codec, report

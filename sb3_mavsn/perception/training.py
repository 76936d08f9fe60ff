"""Training and scoring the learned segmenter on frames rendered in the scene families.

Frames come from :func:`~sb3_mavsn.perception.frames.sample_frames` over the TRAINING scenes
of both families, or over scenes of the ``"generated"`` pool (drawn from the same generators
outside every train and test scene: many more object instances). Each frame is reduced at
once to its region graph (:func:`~sb3_mavsn.perception.network.region_graph`) and each region
to its ground-truth majority label and pixel count, so even tens of thousands of frames take
little memory.

The loss is a cross-entropy per region weighted by ``area * s_c``, ``s_c = sqrt(f_ref / f_c)``
for a label of training-set pixel frequency ``f_c``: a label's weight grows like
``sqrt(f_c)`` rather than ``f_c``, so small objects (which count as much as walls in mIoU)
are not drowned out, while big regions still weigh more than specks.
"""

from __future__ import annotations

import contextlib
import copy
import math
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import torch
from torch.nn import functional as F  # noqa: N812 - the universal torch spelling
from tqdm import tqdm

from sb3_mavsn.checks import is_int, is_number
from sb3_mavsn.perception.frames import GENERATED_FRAMES_PER_SCENE, Frames, sample_frames
from sb3_mavsn.perception.network import NetConfig, RegionNet, region_graph
from sb3_mavsn.perception.scores import confusion
from sb3_mavsn.processes import process_pool
from sb3_mavsn.scenes.families import FAMILIES, GENERATED, family_spec
from sb3_mavsn.world.labels import NUM_LABELS

FRAMES_PER_SCENE_CHUNK = 8
"""Frames rendered per scene in one pass before they are reduced to regions."""
GENERATED_SCENES_PER_CHUNK = 64
"""Scenes of the ``"generated"`` pool rendered in one pass before their frames are reduced to regions."""
AGENTS_IN_VIEW = 0.25
"""Share of training and test frames that show other agents (the ``Agent`` label)."""
HELD_OUT_SCENES = 100_000
"""First scene of the ``"generated"`` pool that no training run reaches (training draws its
scenes from 0 on, :data:`~sb3_mavsn.perception.frames.GENERATED_FRAMES_PER_SCENE` frames
each): frames of scenes from here on choose between candidate weights, so that the test
scenes are not used to choose."""
SOFT_WEIGHT = 0.75
"""Share of a region's training loss that is the cross-entropy against its teachers'
probabilities when a segmenter is distilled (:func:`train_regionnet`); the rest is the one
against its label."""
TEST_FRAMES = 3000
"""Test frames per family of the scoring protocol. Small classes cover only a few pixels of a
frame, so fewer frames give a noisy mIoU: at 150 frames its spread over frame seeds was 0.02
(rooms, ``learned-v2``), at 3,000 about 0.005 (the model card's "Scoring protocol")."""


_Chunk = tuple[str, str, int, int, int, tuple[int, float, bool, bool, bool, bool]]
"""One chunk of :func:`gather_graphs`: ``family, split, frames, frame seed, first frame`` and
``(resolution, agents_in_view, upright, floor, extents, faces)``."""


@dataclass(frozen=True)
class GraphSet:
    """Region graphs of many frames, concatenated.

    ``features`` ``(R, F)``, ``labels`` ``(R,)`` majority labels, ``areas`` ``(R,)`` pixel
    counts; ``edges`` ``(E, 2)`` global region ids and ``weights`` ``(E, K)``; frame ``k``
    owns regions ``region_start[k]:region_start[k + 1]`` and edges ``edge_start[k]:edge_start[k + 1]``.
    """

    features: np.ndarray
    labels: np.ndarray
    areas: np.ndarray
    edges: np.ndarray
    weights: np.ndarray
    region_start: np.ndarray
    edge_start: np.ndarray
    upright: bool = False
    """Whether the height descriptors are along the world's vertical (:class:`NetConfig` ``upright``)."""
    floor: bool = False
    """Whether the height descriptors are above the floor (:class:`NetConfig` ``floor``)."""
    extents: bool = False
    """Whether the descriptors include extents and occlusion (:class:`NetConfig` ``extents``)."""
    faces: bool = False
    """Whether the regions are split into level and upright faces (:class:`NetConfig` ``faces``)."""

    @property
    def num_frames(self) -> int:
        """Frames in the set."""
        return len(self.region_start) - 1

    def regions_of(self, frames: np.ndarray) -> np.ndarray:
        """Global ids of the regions of ``frames``, frame by frame (the rows of :meth:`batch`)."""
        r0, r1 = self.region_start[frames], self.region_start[frames + 1]
        return np.concatenate([np.arange(a, b) for a, b in zip(r0, r1, strict=True)])

    def batch(self, frames: np.ndarray) -> tuple[torch.Tensor, ...]:
        """``features, edges, weights, labels, areas`` of ``frames`` with batch-local region ids."""
        r0, r1 = self.region_start[frames], self.region_start[frames + 1]
        e0, e1 = self.edge_start[frames], self.edge_start[frames + 1]
        regions = self.regions_of(frames)
        edge_ids = np.concatenate([np.arange(a, b) for a, b in zip(e0, e1, strict=True)])
        local_start = np.concatenate([[0], np.cumsum(r1 - r0)[:-1]])
        shift = np.repeat(local_start - r0, e1 - e0)
        edges = self.edges[edge_ids] + shift[:, None]
        return (
            torch.from_numpy(self.features[regions]),
            torch.from_numpy(edges),
            torch.from_numpy(self.weights[edge_ids]),
            torch.from_numpy(self.labels[regions]),
            torch.from_numpy(self.areas[regions]),
        )


def _chunk_graphs(job: _Chunk) -> tuple[np.ndarray, ...]:
    """Render one chunk of frames and reduce it to ``features, labels, areas, edges, weights``
    and the region and edge count of each frame (module level, so that worker processes can run it)."""
    family, split, m, frame_seed, start, (resolution, agents_in_view, upright, floor, extents, faces) = job
    first = start // GENERATED_FRAMES_PER_SCENE
    frames = sample_frames(family, split, m, frame_seed, resolution, agents_in_view, first_scene=first)
    graph = region_graph(
        frames.rgb,
        frames.depth,
        frames.horizon if upright else None,
        frames.camera_heights if floor else None,
        extents,
        faces,
    )
    votes = label_votes(graph.regions, frames.semantic, graph.num_regions)
    frame_of_region = graph.regions[:, 0, 0]  # each frame's first id
    return (
        graph.features,
        votes.argmax(axis=1),
        votes.sum(axis=1).astype(np.float32),
        graph.edges,
        graph.weights,
        np.diff(np.append(frame_of_region, graph.num_regions)),
        np.bincount(np.searchsorted(frame_of_region, graph.edges[:, 0], side="right") - 1, minlength=m),
    )


def label_votes(regions: np.ndarray, semantic: np.ndarray, count: int) -> np.ndarray:
    """``(count, NUM_LABELS)`` pixel counts of each true label in each of ``count`` regions
    (``regions`` and ``semantic`` of the same shape): a region's majority label is its row's argmax."""
    return np.bincount(regions.ravel() * NUM_LABELS + semantic.ravel(), minlength=count * NUM_LABELS).reshape(
        count, NUM_LABELS
    )


def family_frames(count: int, shares: Mapping[str, float] | None = None) -> dict[str, int]:
    """Frames of each family out of ``count``: ``shares`` (family -> fraction, summing to 1) rounded
    down, the rest to the last family in name order; without shares an equal split, the extra
    frames to the first families.

    :raises ValueError: for shares that name other families, are not positive or do not sum to 1,
        or a family left without a frame.
    """
    families = sorted(FAMILIES)
    if shares is None:
        frames_of = {f: count // len(families) + int(k < count % len(families)) for k, f in enumerate(families)}
    else:
        if sorted(shares) != families:
            raise ValueError(f"shares name {sorted(shares)!r}; expected one share for each of {families!r}")
        bad = {f: v for f, v in shares.items() if not is_number(v) or not v > 0}
        if bad:
            raise ValueError(f"shares {bad!r}; expected positive fractions")
        if not math.isclose(sum(shares.values()), 1.0, abs_tol=1e-9):
            raise ValueError(f"shares {dict(shares)!r} sum to {sum(shares.values())}; expected 1")
        frames_of = {f: math.floor(count * shares[f]) for f in families[:-1]}
        frames_of[families[-1]] = count - sum(frames_of.values())
    if min(frames_of.values()) < 1:
        raise ValueError(f"frames is {count!r}, {frames_of} a family; expected at least one frame for each family")
    return frames_of


def gather_graphs(
    count: int,
    split: str = "train",
    seed: int = 0,
    resolution: int = 128,
    progress: bool = False,
    agents_in_view: float = AGENTS_IN_VIEW,
    upright: bool = False,
    floor: bool = False,
    extents: bool = False,
    faces: bool = False,
    workers: int = 1,
    shares: Mapping[str, float] | None = None,
) -> GraphSet:
    """Region graphs of ``count`` frames of ``split`` scenes, half from each family unless ``shares``
    say otherwise (``agents_in_view``: see :func:`~sb3_mavsn.perception.frames.sample_frames`; ``upright``:
    heights along the world's vertical, ``floor``: above the floor, ``extents``: the extent
    and occlusion descriptors and ``faces``: regions split into level and upright faces, see
    :class:`~sb3_mavsn.perception.network.NetConfig`).

    :param split: ``"train"`` or ``"generated"`` (``"test"`` works too, for scoring).
    :param workers: processes that render and reduce chunks of frames; every chunk has its own
        seed and the chunks are joined in order, so the set is the same for any ``workers``.
    :param shares: each family's share of the frames (:func:`family_frames`); default equal.
    :raises ValueError: if a family gets no frame or reaches the held-out generated scenes
        (:data:`HELD_OUT_SCENES`), for bad shares, a bad split or ``workers`` below 1.
    """
    if not is_int(workers) or workers < 1:
        raise ValueError(f"workers is {workers!r}; expected a positive integer")
    frames_of = family_frames(count, shares)
    most = GENERATED_FRAMES_PER_SCENE * HELD_OUT_SCENES
    if split == GENERATED and max(frames_of.values()) > most:
        raise ValueError(
            f"frames is {count!r} ({frames_of}); expected at most {most} a family from generated scenes, "
            f"which would reach the held-out scenes from {HELD_OUT_SCENES} on"
        )
    jobs: list[_Chunk] = []
    settings = (resolution, agents_in_view, upright, floor, extents, faces)
    for k, family in enumerate(sorted(FAMILIES)):
        share = frames_of[family]
        if split == GENERATED:
            chunk = GENERATED_FRAMES_PER_SCENE * GENERATED_SCENES_PER_CHUNK
        else:
            chunk = FRAMES_PER_SCENE_CHUNK * len(family_spec(family).split(split))
        for c, start in enumerate(range(0, share, chunk)):
            jobs.append((family, split, min(chunk, share - start), seed * 1_000_003 + k * 10_007 + c, start, settings))
    parts: list[tuple[np.ndarray, ...]] = []
    with (
        tqdm(total=count, desc="render frames", unit="frame", disable=not progress) as bar,
        process_pool(workers) if workers > 1 else contextlib.nullcontext() as pool,
    ):
        for job, part in zip(jobs, (pool.map if pool else map)(_chunk_graphs, jobs), strict=True):  # in chunk order
            parts.append(part)
            bar.update(job[2])
    region_counts = np.concatenate([p[5] for p in parts])
    edge_counts = np.concatenate([p[6] for p in parts])
    offsets = np.repeat(np.cumsum([0] + [len(p[0]) for p in parts[:-1]]), [len(p[3]) for p in parts])
    return GraphSet(
        features=np.concatenate([p[0] for p in parts]),
        labels=np.concatenate([p[1] for p in parts]),
        areas=np.concatenate([p[2] for p in parts]),
        edges=np.concatenate([p[3] for p in parts]) + offsets[:, None],
        weights=np.concatenate([p[4] for p in parts]),
        region_start=np.concatenate([[0], np.cumsum(region_counts)]),
        edge_start=np.concatenate([[0], np.cumsum(edge_counts)]),
        upright=upright,
        floor=floor,
        extents=extents,
        faces=faces,
    )


def label_scales(labels: np.ndarray, areas: np.ndarray, fraction: float = 0.25) -> np.ndarray:
    """Per-label ``s_c = sqrt(f_ref / f_c)`` from pixel frequencies ``f_c``; labels without pixels get 0.

    ``f_ref`` is the frequency at which ``sum_c f_c min(1, s_c) = fraction`` (a scale-free
    anchor: labels rarer than ``f_ref`` get ``s_c > 1``).
    """
    freq = np.bincount(labels, weights=areas, minlength=NUM_LABELS)
    freq /= freq.sum()
    present = freq > 0
    lo, hi = 1e-12, 1.0
    for _ in range(60):  # bisection on log f_ref; the kept share rises with f_ref
        mid = math.sqrt(lo * hi)
        kept = float(np.sum(freq[present] * np.minimum(1.0, np.sqrt(mid / freq[present]))))
        lo, hi = (mid, hi) if kept < fraction else (lo, mid)
    scales = np.zeros(NUM_LABELS)
    scales[present] = np.sqrt(hi / freq[present])
    return scales


class Descriptors(Protocol):
    """Which descriptors a region graph carries: a :class:`GraphSet`'s or a training run's settings."""

    upright: bool
    floor: bool
    extents: bool
    faces: bool


def check_descriptors(config: NetConfig, gathered: Descriptors, who: str = "config") -> None:
    """Raise unless ``config`` reads the descriptors ``gathered`` carries (a network would
    otherwise predict from other features than it was trained on)."""
    for name in ("upright", "floor", "extents", "faces"):
        if getattr(config, name) != getattr(gathered, name):
            raise ValueError(
                f"{who}.{name} is {getattr(config, name)} but the graphs are gathered with "
                f"{name}={getattr(gathered, name)}; expected the same"
            )


@torch.inference_mode()
def teacher_probabilities(data: GraphSet, teachers: Sequence[RegionNet], batch_frames: int = 256) -> np.ndarray:
    """``(R, num_labels)`` float32: the mean of the ``teachers``' softmax over every region of ``data``.

    Each frame's probabilities are those of its own graph (a region's messages come from its own
    frame only), so batching frames does not change them beyond rounding.

    :raises ValueError: for no teachers, or a teacher that reads other descriptors or labels.
    """
    if not teachers:
        raise ValueError("teachers is empty; expected at least one RegionNet")
    for k, teacher in enumerate(teachers):
        check_descriptors(teacher.config, data, f"teacher {k}")
        if teacher.config.num_labels != NUM_LABELS:
            raise ValueError(f"teacher {k} has {teacher.config.num_labels} labels; expected {NUM_LABELS}")
        teacher.eval()
    out = np.empty((len(data.labels), NUM_LABELS), dtype=np.float32)
    for regions, graph in frame_batches(data, batch_frames):
        out[regions] = (sum(torch.softmax(t(*graph), dim=1) for t in teachers) / len(teachers)).numpy()
    return out


@torch.inference_mode()
def region_logits(data: GraphSet, net: RegionNet, batch_frames: int = 256) -> np.ndarray:
    """``(R, num_labels)`` float32: ``net``'s logits of every region of ``data``, each frame's
    from its own graph.

    :raises ValueError: for a network that reads other descriptors than ``data`` carries.
    """
    check_descriptors(net.config, data, "net")
    net.eval()
    out = np.empty((len(data.labels), net.config.num_labels), dtype=np.float32)
    for regions, graph in frame_batches(data, batch_frames):
        out[regions] = net(*graph).numpy()
    return out


def frame_batches(data: GraphSet, batch_frames: int) -> Iterator[tuple[np.ndarray, tuple[torch.Tensor, ...]]]:
    """Consecutive batches of ``batch_frames`` whole frames of ``data``: each batch's global region
    ids and its ``features, edges, weights`` (a network's inputs, batch-local ids)."""
    for first in range(0, data.num_frames, batch_frames):
        frames = np.arange(first, min(first + batch_frames, data.num_frames))
        yield data.regions_of(frames), data.batch(frames)[:3]


def train_regionnet(
    data: GraphSet,
    config: NetConfig,
    epochs: int,
    batch_frames: int = 64,
    lr: float = 2e-3,
    seed: int = 0,
    progress: bool = True,
    soft_targets: np.ndarray | None = None,
    soft_weight: float = SOFT_WEIGHT,
    start: RegionNet | None = None,
    average: bool = False,
) -> tuple[RegionNet, dict[str, object]]:
    """Train a :class:`RegionNet` on ``data``, from scratch or from ``start``; returns it (eval
    mode) and a summary.

    AdamW with a one-cycle learning-rate schedule over batches of ``batch_frames`` whole
    frames (message passing needs a frame's regions together). With ``soft_targets`` (teachers'
    probabilities per region, :func:`teacher_probabilities`) each region's loss is
    ``soft_weight`` times the cross-entropy against them plus ``1 - soft_weight`` times the one
    against its label (distillation), under the same ``area * s_c`` weights. ``start`` (a
    network of ``config``) is copied and trained further, its input normalisation kept. With
    ``average`` the learning rate stays ``lr`` and the network returned is the mean of the
    weights at the end of every epoch (stochastic weight averaging, for a ``start`` that was
    trained to convergence).

    :raises ValueError: for a non-positive ``epochs`` or ``batch_frames``, a ``soft_weight``
        outside 0..1, soft targets of another shape, a ``start`` of another config, or when
        ``config`` and ``data`` disagree on ``upright``, ``floor``, ``extents`` or ``faces`` (the network
        would predict from other features than it was trained on).
    """
    check_descriptors(config, data)
    if start is not None and start.config != config:
        raise ValueError(f"start network has {start.config}; expected {config}")
    for name, value in (("epochs", epochs), ("batch_frames", batch_frames)):
        if value <= 0:
            raise ValueError(f"{name} is {value!r}; expected a positive integer")
    if not is_number(soft_weight) or not 0.0 <= soft_weight <= 1.0:
        raise ValueError(f"soft_weight is {soft_weight!r}; expected a number in 0..1")
    if soft_targets is not None and soft_targets.shape != (len(data.labels), NUM_LABELS):
        raise ValueError(f"soft_targets have shape {soft_targets.shape}; expected {(len(data.labels), NUM_LABELS)}")
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    if start is None:
        net = RegionNet(config)
        net.set_normalisation(data.features)
    else:
        net = copy.deepcopy(start)
    scales = torch.as_tensor(label_scales(data.labels, data.areas), dtype=torch.float32)
    steps_per_epoch = -(-data.num_frames // batch_frames)
    steps = epochs * steps_per_epoch
    opt = torch.optim.AdamW(net.parameters(), lr=lr, weight_decay=1e-4)
    if average:
        schedule: torch.optim.lr_scheduler.LRScheduler = torch.optim.lr_scheduler.ConstantLR(opt, factor=1.0)
    else:
        schedule = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=lr, total_steps=steps, pct_start=0.1)
    mean = {name: torch.zeros_like(p) for name, p in net.named_parameters()} if average else {}
    net.train()
    start = time.perf_counter()
    bar = tqdm(total=steps, desc="train segmenter", unit="step", disable=not progress)
    running = float("nan")
    for _ in range(epochs):
        order = rng.permutation(data.num_frames)
        for b in range(steps_per_epoch):
            frames = order[b * batch_frames : (b + 1) * batch_frames]
            features, edges, weights, labels, areas = data.batch(frames)
            w = areas * scales[labels]
            logits = net(features, edges, weights)
            per_region = F.cross_entropy(logits, labels, reduction="none")
            if soft_targets is not None:
                soft = torch.from_numpy(soft_targets[data.regions_of(frames)])
                soft_loss = -(soft * F.log_softmax(logits, dim=1)).sum(dim=1)
                per_region = soft_weight * soft_loss + (1.0 - soft_weight) * per_region
            loss = (per_region * w).sum() / w.sum()
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            schedule.step()
            running = loss.item() if math.isnan(running) else 0.98 * running + 0.02 * loss.item()
            bar.set_postfix(loss=f"{running:.3f}", refresh=False)
            bar.update()
        with torch.no_grad():
            for name, p in net.named_parameters() if average else ():
                mean[name] += p / epochs
    bar.close()
    if average:
        with torch.no_grad():
            for name, p in net.named_parameters():
                p.copy_(mean[name])
    net.eval()
    summary: dict[str, object] = {
        "frames": data.num_frames,
        "regions": len(data.labels),
        "epochs": epochs,
        "steps": steps,
        "batch_frames": batch_frames,
        "lr": lr,
        "seed": seed,
        "final_loss": round(running, 4),
        **({"soft_weight": soft_weight} if soft_targets is not None else {}),
        **({"schedule": "constant, weights averaged over the epochs"} if average else {}),
        "train_seconds": round(time.perf_counter() - start, 1),
    }
    return net, summary


def test_confusion(
    segment: Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray], np.ndarray],
    family: str,
    frames: int = TEST_FRAMES,
    seed: int = 1,
    agents_in_view: float = AGENTS_IN_VIEW,
    held_out: bool = False,
) -> np.ndarray:
    """Confusion matrix of ``segment(rgb, depth, horizons, camera_heights) -> labels`` on
    :func:`scoring_frames` ``(family, frames, seed, agents_in_view, held_out)``."""
    return segmented_confusion(segment, scoring_frames(family, frames, seed, agents_in_view, held_out))


def scoring_frames(
    family: str,
    frames: int = TEST_FRAMES,
    seed: int = 1,
    agents_in_view: float = AGENTS_IN_VIEW,
    held_out: bool = False,
) -> Frames:
    """``frames`` frames of ``family``'s TEST scenes, ``agents_in_view`` of them with other agents in
    view; with ``held_out``, frames of generated scenes from :data:`HELD_OUT_SCENES` on instead."""
    split, first = (GENERATED, HELD_OUT_SCENES) if held_out else ("test", 0)
    return sample_frames(family, split, frames, seed, agents_in_view=agents_in_view, first_scene=first)


def segmented_confusion(
    segment: Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray], np.ndarray], test: Frames
) -> np.ndarray:
    """Confusion matrix of ``segment(rgb, depth, horizons, camera_heights) -> labels`` on ``test``."""
    heights = test.camera_heights
    predicted = [segment(test.rgb[c], test.depth[c], test.horizon[c], heights[c]) for c in _chunks(len(test.rgb))]
    return confusion(test.semantic, np.concatenate(predicted), NUM_LABELS)


def region_bound_confusion(config: NetConfig, test: Frames) -> np.ndarray:
    """Confusion matrix on ``test`` of labelling every region that a network of ``config`` reads with
    its majority true label: the most pixels any classifier of those regions gets right, so its
    mIoU is what the regions allow (only ``faces`` of the config changes the regions)."""
    predicted = []
    for c in _chunks(len(test.rgb)):
        graph = region_graph(test.rgb[c], test.depth[c], test.horizon[c], faces=config.faces)
        votes = label_votes(graph.regions, test.semantic[c], graph.num_regions)
        predicted.append(votes.argmax(axis=1)[graph.regions])
    return confusion(test.semantic, np.concatenate(predicted), NUM_LABELS)


def _chunks(frames: int) -> list[slice]:
    """Batches of 32 frames out of ``frames``."""
    return [slice(i, i + 32) for i in range(0, frames, 32)]

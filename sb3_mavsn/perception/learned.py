"""The learned segmenter: region proposals classified by a small torch graph network
(:mod:`sb3_mavsn.perception.network`), the project's stand-in for the paper's Mask R-CNN. Kept
apart from :mod:`sb3_mavsn.perception.segmenters` so that the oracle needs no torch."""

from __future__ import annotations

import time
from collections.abc import Sequence
from functools import cache
from pathlib import Path

import numpy as np

from sb3_mavsn.perception.label_memo import DEFAULT_CAPACITY, LabelMemo, frame_key
from sb3_mavsn.perception.network import RegionNet, load_weights
from sb3_mavsn.perception.scores import mean_iou
from sb3_mavsn.perception.segmenters import LEARNED_WEIGHTS, Segmenter
from sb3_mavsn.processes import torch_threads
from sb3_mavsn.sim.render import View
from sb3_mavsn.world.labels import CATALOG_DIGEST, NUM_LABELS

DEFAULT_WEIGHTS = LEARNED_WEIGHTS["learned"]
"""The trained weights shipped with the package under ``segmentation="learned"``."""


class LearnedSegmenter(Segmenter):
    """The trained network (runs in torch's current thread count).

    :param net: a trained :class:`RegionNet`, used in eval mode.
    :param meta: the training metadata stored beside its weights.
    :param memo: frames whose labels are kept for when the same frame comes again
        (:class:`~sb3_mavsn.perception.label_memo.LabelMemo`; 0 keeps none). The labels are the
        same either way, as long as ``net`` is not changed afterwards (a segmenter for other
        weights is a new one: ``LearnedSegmenter(net, meta)``).
    """

    def __init__(self, net: RegionNet, meta: dict[str, object] | None = None, memo: int = DEFAULT_CAPACITY) -> None:
        self.meta = dict(meta or {})
        digest = self.meta.get("catalog_digest")
        if net.config.num_labels != NUM_LABELS or digest not in (None, CATALOG_DIGEST):
            raise ValueError(
                f"segmenter weights were trained for catalog {digest or 'unknown'} with {net.config.num_labels} "
                f"labels; this package's catalog is {CATALOG_DIGEST} with {NUM_LABELS} labels "
                "(retrain: python -m sb3_mavsn.perception train)"
            )
        self.net = net.eval()
        self.memo = LabelMemo(memo)

    @classmethod
    def from_file(cls, path: str | Path | None = None) -> LearnedSegmenter:
        """Load weights from ``path`` (default: the shipped :data:`DEFAULT_WEIGHTS`, loaded once per process).

        :raises ValueError: if the file is missing, corrupted, of another format, or saved without
            the catalog digest its labels follow (older weights: their labels cannot be checked).
        """
        if path is None:
            return cls.shipped("learned")
        net, meta = load_weights(path)
        if "catalog_digest" not in meta:
            raise ValueError(
                f"segmenter weights {str(path)!r} carry no catalog_digest, so their labels cannot be checked "
                f"against this package's catalog {CATALOG_DIGEST} (retrain: python -m sb3_mavsn.perception train)"
            )
        return cls(net, meta)

    @staticmethod
    def shipped(name: str) -> LearnedSegmenter:
        """The segmenter shipped as ``name`` (a key of :data:`~sb3_mavsn.perception.segmenters.LEARNED_WEIGHTS`),
        loaded once per process.

        :raises ValueError: for another name.
        """
        if name not in LEARNED_WEIGHTS:
            raise ValueError(f"no segmenter is shipped as {name!r}; expected one of {tuple(LEARNED_WEIGHTS)}")
        return _shipped_segmenter(name)

    def segment(self, view: View) -> np.ndarray:
        """Labels ``(H, W)`` int16 of one view.

        :raises ValueError: if the view carries no colour image or has unsupported shapes.
        """
        if view.rgb is None:
            raise ValueError("view has no rgb image (rendered with rgb=False); the learned segmenter needs colour")
        return self.segment_arrays(view.rgb[None], view.depth[None], _horizons([view]), self._camera_heights([view]))[0]

    def segment_views(self, views: Sequence[View]) -> np.ndarray:
        """Labels ``(N, H, W)`` int16 of same-sized views, in one network pass."""
        if any(v.rgb is None for v in views):
            raise ValueError("a view has no rgb image (rendered with rgb=False); the learned segmenter needs colour")
        rgb, depth = np.stack([v.rgb for v in views]), np.stack([v.depth for v in views])
        return self.segment_arrays(rgb, depth, _horizons(views), self._camera_heights(views))

    def segment_arrays(
        self, rgb: np.ndarray, depth: np.ndarray, horizons: np.ndarray, camera_heights: np.ndarray | None = None
    ) -> np.ndarray:
        """Labels ``(N, H, W)`` int16 for ``rgb`` ``(N, H, W, 3)`` uint8, ``depth`` ``(N, H, W)`` metres,
        camera ``horizons`` ``(N,)`` in degrees and ``camera_heights`` ``(N,)`` in metres above the
        floor (read by a network with :attr:`~sb3_mavsn.perception.network.NetConfig.floor` only).

        The network was trained on 128x128 frames.

        :raises ValueError: naming ``rgb``, ``depth``, ``horizons`` or ``camera_heights`` when its
            shape or dtype is wrong, or when a floor network gets no camera heights.
        """
        rgb, depth = np.asarray(rgb), np.asarray(depth)
        if rgb.ndim != 4 or rgb.shape[-1] != 3 or rgb.dtype != np.uint8 or 0 in rgb.shape:
            raise ValueError(f"rgb has shape {rgb.shape} and dtype {rgb.dtype}; expected (N, H, W, 3) uint8, N >= 1")
        if depth.shape != rgb.shape[:3] or not np.issubdtype(depth.dtype, np.floating):
            raise ValueError(f"depth has shape {depth.shape} and dtype {depth.dtype}; expected {rgb.shape[:3]} float")
        horizons = _per_frame(horizons, len(rgb), "horizons", "degrees")
        if camera_heights is not None:
            camera_heights = _per_frame(camera_heights, len(rgb), "camera_heights", "metres")
        if not self.memo.capacity:
            return self.net.predict(rgb, depth, horizons, camera_heights)
        heights = [None] * len(rgb) if camera_heights is None else list(camera_heights)
        keys = [frame_key(c, d, float(h), g) for c, d, h, g in zip(rgb, depth, horizons, heights, strict=True)]
        labels = np.empty(depth.shape, dtype=np.int16)
        missing: dict[bytes, list[int]] = {}
        for k, key in enumerate(keys):
            kept = self.memo.get(key)
            if kept is None:
                missing.setdefault(key, []).append(k)
            else:
                labels[k] = kept
        if missing:
            first = [frames[0] for frames in missing.values()]
            fresh = self.net.predict(
                rgb[first], depth[first], horizons[first], None if camera_heights is None else camera_heights[first]
            )
            for (key, frames), frame_labels in zip(missing.items(), fresh, strict=True):
                labels[frames] = frame_labels
                self.memo.put(key, frame_labels)
        return labels

    def _camera_heights(self, views: Sequence[View]) -> np.ndarray | None:
        """The camera heights of ``views`` for a network that reads them, else ``None``.

        :raises ValueError: if such a network gets a view without one.
        """
        if not self.net.config.floor:
            return None
        return _view_values(views, "camera_height", "camera height", "this segmenter")


def _horizons(views: Sequence[View]) -> np.ndarray:
    """The camera horizons of ``views``.

    :raises ValueError: if a view carries none (the shipped network reads heights along the world's vertical).
    """
    return _view_values(views, "horizon", "camera horizon", "the learned segmenter")


def _view_values(views: Sequence[View], field: str, what: str, reader: str) -> np.ndarray:
    """``(N,)`` float64: every view's ``field``.

    :raises ValueError: if a view carries none (``what``, which ``reader`` needs).
    """
    if any(getattr(v, field) is None for v in views):
        raise ValueError(f"a view has no {what} (View.{field} is None); {reader} needs it")
    return np.array([getattr(v, field) for v in views], dtype=np.float64)


def _per_frame(values: object, frames: int, name: str, unit: str) -> np.ndarray:
    """``values`` as ``(frames,)`` finite float64.

    :raises ValueError: naming ``name`` for another shape or a non-finite value.
    """
    array = np.asarray(values, dtype=np.float64)
    if array.shape != (frames,) or not np.all(np.isfinite(array)):
        raise ValueError(f"{name} has shape {array.shape}; expected ({frames},) finite {unit}")
    return array


@cache
def _shipped_segmenter(name: str) -> LearnedSegmenter:
    return LearnedSegmenter(*load_weights(LEARNED_WEIGHTS[name]))


def segmenter_ms(repeats: int = 10, weights: str | Path | None = None) -> float:
    """Median wall time in milliseconds of :meth:`LearnedSegmenter.segment` on one 128x128 view, over
    ``repeats`` passes through 10 test views of each family, with torch limited to one thread
    (restored afterwards)."""
    from sb3_mavsn.perception.frames import sample_frames

    loaded = LearnedSegmenter.from_file(weights)
    seg = LearnedSegmenter(loaded.net, loaded.meta, memo=0)  # the same views again: time the network, not the memo
    views = []
    for family in ("rooms", "apartments"):
        f = sample_frames(family, "test", 10, seed=3)
        blank = np.zeros(f.semantic.shape[1:], dtype=np.int32)
        views += [
            View(c, d, s, blank, h, f.camera_height)
            for c, d, s, h in zip(f.rgb, f.depth, f.semantic, f.horizon, strict=True)
        ]
    with torch_threads(1):
        for v in views:
            seg.segment(v)
        times = []
        for _ in range(repeats):
            for v in views:
                start = time.perf_counter()
                seg.segment(v)
                times.append(time.perf_counter() - start)
    return 1000.0 * float(np.median(times))


def learned_miou(family: str, frames: int | None = None, seed: int = 1, weights: str | Path | None = None) -> float:
    """mIoU of the learned segmenter on ``frames`` frames of ``family``'s TEST scenes, a quarter of
    them with other agents in view (:data:`~sb3_mavsn.perception.training.AGENTS_IN_VIEW`);
    ``frames`` defaults to :data:`~sb3_mavsn.perception.training.TEST_FRAMES`.

    :raises ValueError: for an unknown family or bad weights.
    """
    from sb3_mavsn.perception.training import TEST_FRAMES, test_confusion

    count = TEST_FRAMES if frames is None else frames
    return mean_iou(test_confusion(LearnedSegmenter.from_file(weights).segment_arrays, family, count, seed=seed))

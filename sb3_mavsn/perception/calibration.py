"""Per-label offsets of a segmenter's logits that raise its mIoU, folded into its classifier's bias.

The network is trained on a weighted cross-entropy (:mod:`sb3_mavsn.perception.training`), whose
best decision between two labels is where their weighted likelihoods meet, not where mIoU is
largest: each label's IoU is its true positives over the union of its true and predicted
pixels, so a label that takes a little too much of its look-alike's pixels, or too little,
loses IoU that a shift of its logit would win back. :func:`fit_offsets` finds one additive
offset per label by coordinate ascent on the mean over families of the region-level mIoU
(each region counted with its pixels under its majority label), and :func:`with_offsets` adds
them to the classifier's bias, so the calibrated network costs what the original does.

The offsets are fitted on new views of the generated *training* scenes (the segmenter fits
those no better than unseen scenes, ``docs/perception.md``), so the held-out generated scenes
stay the set that chooses between weights and the test scenes the set that reports.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import torch

from sb3_mavsn.checks import is_int
from sb3_mavsn.perception.network import RegionNet
from sb3_mavsn.perception.scores import mean_iou
from sb3_mavsn.perception.training import GraphSet, region_logits

OFFSET_STEPS = np.round(np.arange(-2.0, 2.0001, 0.1), 1)
"""Changes of one label's offset tried at each step of the ascent (logit units)."""
MIN_GAIN = 1e-6
"""Smallest rise of the objective that moves an offset (rounding noise does not)."""


@dataclass(frozen=True)
class RegionScores:
    """One family's regions: ``logits`` ``(R, L)``, majority ``labels`` ``(R,)`` and pixel ``areas`` ``(R,)``."""

    logits: np.ndarray
    labels: np.ndarray
    areas: np.ndarray

    def __post_init__(self) -> None:
        rows = len(self.logits)
        if self.logits.ndim != 2 or self.labels.shape != (rows,) or self.areas.shape != (rows,):
            raise ValueError(
                f"logits {self.logits.shape}, labels {self.labels.shape}, areas {self.areas.shape}; "
                "expected (R, L), (R,) and (R,)"
            )

    @property
    def num_labels(self) -> int:
        """L."""
        return self.logits.shape[1]

    def miou(self, predicted: np.ndarray) -> float:
        """Region-level mIoU of ``predicted`` labels ``(R,)`` (over the labels present in ``labels``)."""
        n = self.num_labels
        cells = np.bincount(self.labels * n + predicted, weights=self.areas, minlength=n * n)
        return mean_iou(cells.reshape(n, n))


def family_scores(data: GraphSet, net: RegionNet, frames_of: Mapping[str, int]) -> dict[str, RegionScores]:
    """Each family's regions of ``data`` with ``net``'s logits; ``data`` as
    :func:`~sb3_mavsn.perception.training.gather_graphs` returns it (the families' frames in name
    order, ``frames_of[family]`` of each).

    :raises ValueError: if ``frames_of`` does not add up to the frames of ``data``.
    """
    total = sum(frames_of.values())
    if total != data.num_frames:
        raise ValueError(f"frames_of {dict(frames_of)} adds up to {total}; expected the {data.num_frames} of data")
    logits = region_logits(data, net)
    scores, first = {}, 0
    for family in sorted(frames_of):
        last = first + frames_of[family]
        r0, r1 = data.region_start[first], data.region_start[last]
        scores[family] = RegionScores(logits[r0:r1], data.labels[r0:r1], data.areas[r0:r1])
        first = last
    return scores


def offset_miou(families: Sequence[RegionScores], offsets: np.ndarray) -> float:
    """Mean over ``families`` of the region-level mIoU of ``argmax(logits + offsets)``."""
    return float(np.mean([f.miou((f.logits + offsets).argmax(axis=1)) for f in families]))


def fit_offsets(
    families: Sequence[RegionScores], sweeps: int = 3, steps: np.ndarray = OFFSET_STEPS
) -> tuple[np.ndarray, list[float]]:
    """Offsets ``(L,)`` float32 and the objective (:func:`offset_miou`) at the start and after each sweep.

    A sweep visits every label in turn and moves its offset by the one of ``steps`` that raises the
    objective most (by at least :data:`MIN_GAIN`; otherwise it stays). A label's offset only decides
    between that label and each region's best other one, so every step is scored exactly from the
    regions' margins, without another argmax. Stops early after a sweep that moved nothing.

    :raises ValueError: for no families, families with different label counts, or ``sweeps`` below 1.
    """
    if not families:
        raise ValueError("families is empty; expected the regions of at least one family")
    if len({f.num_labels for f in families}) != 1:
        raise ValueError(f"families have {[f.num_labels for f in families]} labels; expected one count")
    if not is_int(sweeps) or sweeps < 1:
        raise ValueError(f"sweeps is {sweeps!r}; expected a positive integer")
    offsets = np.zeros(families[0].num_labels, dtype=np.float32)
    history = [offset_miou(families, offsets)]
    for _ in range(sweeps):
        current, moved = history[-1], False
        for label in range(len(offsets)):
            change, current = _best_change(families, offsets, label, steps, current)
            if change:
                offsets[label] += change
                moved = True
        history.append(offset_miou(families, offsets))
        if not moved:
            break
    return offsets, history


def _best_change(
    families: Sequence[RegionScores], offsets: np.ndarray, label: int, steps: np.ndarray, current: float
) -> tuple[float, float]:
    """The step of ``label``'s offset that raises the objective most above ``current``, and the
    objective then; ``(0.0, current)`` if none does."""
    margins, rivals = [], []
    for family in families:
        shifted = family.logits + offsets
        own = shifted[:, label].copy()
        shifted[:, label] = -np.inf
        rivals.append(shifted.argmax(axis=1))
        margins.append(own - shifted[np.arange(len(own)), rivals[-1]])
    best, best_value = 0.0, current
    for step in steps:
        if step == 0.0:
            continue
        value = float(
            np.mean(
                [f.miou(np.where(m + step > 0, label, r)) for f, m, r in zip(families, margins, rivals, strict=True)]
            )
        )
        if value > best_value + MIN_GAIN:
            best, best_value = float(step), value
    return best, best_value


def with_offsets(net: RegionNet, offsets: np.ndarray) -> RegionNet:
    """A copy of ``net`` (eval mode) whose logits are ``net``'s plus ``offsets``, added to its
    classifier's bias; ``net`` is left as it is.

    :raises ValueError: for offsets of another shape than ``(num_labels,)`` or not finite.
    """
    shape = (net.config.num_labels,)
    if np.shape(offsets) != shape:
        raise ValueError(f"offsets have shape {np.shape(offsets)}; expected finite values of shape {shape}")
    bad = np.flatnonzero(~np.isfinite(offsets))
    if len(bad):
        values = np.asarray(offsets)[bad].tolist()
        raise ValueError(f"offsets of labels {bad.tolist()} are {values}; expected finite values")
    out = copy.deepcopy(net).eval()
    with torch.no_grad():
        out.classifier.bias += torch.as_tensor(offsets, dtype=out.classifier.bias.dtype)
    return out

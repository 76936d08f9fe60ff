"""Segmentation scores: confusion matrix, per-class IoU and mIoU."""

from __future__ import annotations

import numpy as np


def confusion(truth: np.ndarray, predicted: np.ndarray, num_labels: int) -> np.ndarray:
    """``(num_labels, num_labels)`` pixel counts, rows = true label, columns = predicted.

    :raises ValueError: if the arrays differ in shape or hold a label outside ``0..num_labels-1``.
    """
    if truth.shape != predicted.shape:
        raise ValueError(f"label arrays differ in shape: {truth.shape} vs {predicted.shape}")
    t = truth.astype(np.int64).ravel()
    p = predicted.astype(np.int64).ravel()
    for name, arr in (("truth", t), ("predicted", p)):
        if arr.size and (arr.min() < 0 or arr.max() >= num_labels):
            raise ValueError(f"{name} holds labels {arr.min()}..{arr.max()}, expected 0..{num_labels - 1}")
    return np.bincount(t * num_labels + p, minlength=num_labels * num_labels).reshape(num_labels, num_labels)


def iou_per_class(matrix: np.ndarray) -> np.ndarray:
    """IoU of every label (NaN where the label appears in neither truth nor prediction)."""
    tp = np.diag(matrix).astype(np.float64)
    union = matrix.sum(axis=0) + matrix.sum(axis=1) - tp
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(union > 0, tp / union, np.nan)


def mean_iou(matrix: np.ndarray) -> float:
    """Mean IoU over the labels present in the ground truth (rows with pixels)."""
    present = matrix.sum(axis=1) > 0
    return float(np.nanmean(iou_per_class(matrix)[present]))

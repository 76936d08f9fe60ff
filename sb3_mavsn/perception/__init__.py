"""Perception: frame sampling, segmentation scores and segmenters."""

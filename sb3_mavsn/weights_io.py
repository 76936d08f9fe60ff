"""Loading the project's shipped weights files: plain tensors, ``torch.load(weights_only=True)``."""

from __future__ import annotations

import os

import torch


def load_payload(path: str | os.PathLike[str], what: str, weights_format: str) -> dict:
    """The dict stored at ``path`` by one of our training commands.

    :param what: what the file is, for messages (e.g. ``"segmenter"``).
    :param weights_format: the ``format`` tag the file must carry.
    :raises ValueError: naming the file if it is missing, corrupted or of another format.
    """
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise ValueError(f"{what} weights file {path!r} does not exist")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many types for a damaged file
        raise ValueError(f"{what} weights file {path!r} is corrupted or not a torch file: {exc}") from None
    if not isinstance(payload, dict) or payload.get("format") != weights_format:
        raise ValueError(f"{what} weights file {path!r} is not a {weights_format!r} weights file")
    return payload

"""One forward pass for several observations that gives each the values of its own batch-1 pass,
bit for bit.

Evaluation draws every agent's action from probabilities of a batch-1 forward pass (one agent at a
time), and the tables' episodes depend on those probabilities to the last bit: a sampled action
flips when a probability moves by 1e-6. A plain batched pass rounds differently, for two reasons
that :class:`SameAsBatchOne` removes:

- **Matrix products of one row** (``F.linear`` on a ``(1, n)`` input) take a matrix-vector path;
  two or more rows a matrix-matrix one. Inside the mode every ``F.linear`` of a batch runs one call
  per sample, as batch 1 does (the layers concerned are small: embeddings and heads).
- **Convolutions** of one sample take torch's own path (``slow_conv2d``, one im2col product per
  sample) or oneDNN's, by a rule of the input's shape and batch size. The mode finds, once per
  shape, which path batch 1 takes (by comparing its output with each path's on a probe input) and
  runs the whole batch through that path: torch's own loops over the samples, so each is computed
  as alone; oneDNN's batched result is checked against batch 1 on the probe, and where it differs
  the batch runs one call per sample.

Everything else the policies compute (activations, concatenations, reductions over a sample's own
cells, softmax) is element- or row-wise. ``tests/policies/test_batched.py`` checks the shipped
policies' probabilities against batch-1 passes on real observations.
"""

from __future__ import annotations

from typing import Any

import torch
from torch.nn import functional
from torch.overrides import TorchFunctionMode

ONE_BY_ONE = "one by one"
"""The conv path of a shape whose batched result differs from batch 1's under both settings."""

_CONV_PATHS: dict[tuple[object, ...], bool | str] = {}
"""Per convolution shape: whether batch 1 takes oneDNN (``True``), torch's own path (``False``),
or :data:`ONE_BY_ONE`."""


class SameAsBatchOne(TorchFunctionMode):
    """Inside this mode, ``F.linear`` and ``F.conv2d`` on a batch give every sample its batch-1 result
    (see the module docstring)."""

    def __torch_function__(self, func: Any, types: Any, args: tuple[Any, ...] = (), kwargs: Any = None) -> Any:
        kwargs = kwargs or {}
        if func is functional.linear and args[0].dim() >= 2 and len(args[0]) > 1:
            return torch.cat([func(row[None], *args[1:], **kwargs) for row in args[0]])
        if func is functional.conv2d and args[0].dim() == 4 and len(args[0]) > 1:
            return _conv_as_batch_one(func, args, kwargs)
        return func(*args, **kwargs)


def _conv_as_batch_one(conv: Any, args: tuple[Any, ...], kwargs: dict[str, Any]) -> torch.Tensor:
    """``conv`` on a batch, each sample through the path a batch of one takes."""
    x, weight = args[0], args[1]
    settings = tuple(_setting(a) for a in args[2:]) + tuple(sorted((k, _setting(v)) for k, v in kwargs.items()))
    key = (tuple(x.shape[1:]), x.dtype, tuple(weight.shape), settings, torch.get_num_threads())
    if key not in _CONV_PATHS:
        _CONV_PATHS[key] = _batch_one_path(conv, x, weight, args[2:], kwargs)
    path = _CONV_PATHS[key]
    if path == ONE_BY_ONE:
        return torch.cat([conv(sample[None], *args[1:], **kwargs) for sample in x])
    enabled = torch._C._get_mkldnn_enabled()
    torch._C._set_mkldnn_enabled(bool(path))
    try:
        return conv(*args, **kwargs)
    finally:
        torch._C._set_mkldnn_enabled(enabled)


def _setting(value: object) -> object:
    """A conv argument as part of a shape key (a bias tensor by its shape)."""
    return ("tensor", tuple(value.shape)) if isinstance(value, torch.Tensor) else repr(value)


def _batch_one_path(conv: Any, x: torch.Tensor, weight: torch.Tensor, rest: tuple[Any, ...], kwargs: Any) -> bool | str:
    """Which path a batch of one of ``x``'s shape takes, found on a seeded probe (see the module docstring)."""
    generator = torch.Generator().manual_seed(0)
    probe = torch.randn((2, *x.shape[1:]), generator=generator, dtype=x.dtype)
    kernel = torch.randn(weight.shape, generator=generator, dtype=weight.dtype)
    enabled = torch._C._get_mkldnn_enabled()
    try:
        alone = conv(probe[:1], kernel, *rest, **kwargs)
        torch._C._set_mkldnn_enabled(False)
        if torch.equal(conv(probe[:1], kernel, *rest, **kwargs), alone):
            return False
        torch._C._set_mkldnn_enabled(True)
        return True if torch.equal(conv(probe, kernel, *rest, **kwargs)[:1], alone) else ONE_BY_ONE
    finally:
        torch._C._set_mkldnn_enabled(enabled)

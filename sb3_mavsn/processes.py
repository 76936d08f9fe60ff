"""Worker processes share the cores with their parent: the one setting every worker starts with."""

from __future__ import annotations

import os


def one_torch_thread() -> None:
    """Start of a worker process: one thread for torch and OpenMP, so that workers do not fight
    over cores (the variable reaches libraries loaded later; torch is set directly)."""
    os.environ["OMP_NUM_THREADS"] = "1"
    import torch

    torch.set_num_threads(1)

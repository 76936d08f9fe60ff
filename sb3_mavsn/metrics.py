"""The paper's evaluation metrics: SR, SPL and EI (equations (3) and (4)).

Per task ``i``: ``R_i`` success (all targets found and all agents Done), ``L_i`` the optimal
team schedule length (:func:`sb3_mavsn.sim.optimal.optimal_steps`), ``D_i`` the primitive
step of the last agent's Done, and ``E_i`` the steps a single agent needed for the same task
(from agent 1's start). All functions return fractions in [0, 1] (EI may be negative when
the team is slower than one agent); multiply by 100 for the paper's percentages.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def _arrays(name_values: dict[str, Sequence[float]]) -> list[np.ndarray]:
    arrays = [np.asarray(v, dtype=np.float64) for v in name_values.values()]
    lengths = {name: len(a) for name, a in zip(name_values, arrays, strict=True)}
    if len(set(lengths.values())) != 1:
        raise ValueError(f"per-task sequences differ in length: {lengths}")
    return arrays


def success_rate(success: Sequence[bool]) -> float:
    """SR = mean of ``R_i``."""
    if len(success) == 0:
        raise ValueError("success is empty; expected one entry per task")
    return float(np.mean(np.asarray(success, dtype=np.float64)))


def spl(success: Sequence[bool], optimal: Sequence[float], actual: Sequence[float]) -> float:
    """SPL = mean of ``R_i * L_i / max(D_i, L_i)``.

    :raises ValueError: for sequences of different lengths, or a non-positive ``L_i``.
    """
    r, lengths, steps = _arrays({"success": success, "optimal": optimal, "actual": actual})
    if len(r) == 0:
        raise ValueError("no tasks given")
    if np.any(lengths <= 0):
        raise ValueError(f"optimal lengths must be positive, got {lengths[lengths <= 0].tolist()}")
    return float(np.mean(r * lengths / np.maximum(steps, lengths)))


def efficiency_ratios(
    multi_success: Sequence[bool],
    multi_steps: Sequence[float],
    single_success: Sequence[bool],
    single_steps: Sequence[float],
) -> np.ndarray:
    """The per-task terms ``(E_i - D_i) / E_i`` of EI, in task order, for the tasks that both the
    team and the single agent solved; EI is their mean. Each is at most 1 and unbounded below (a
    team 10x slower than the lone agent gives -9), so a few tasks can rule the mean: look at these
    terms, or their median, before reading EI.

    :raises ValueError: for sequences of different lengths.
    """
    rm, dm, rs, es = _arrays(
        {
            "multi_success": multi_success,
            "multi_steps": multi_steps,
            "single_success": single_success,
            "single_steps": single_steps,
        }
    )
    both = (rm > 0) & (rs > 0)
    return (es[both] - dm[both]) / es[both]


def efficiency_improvement(
    multi_success: Sequence[bool],
    multi_steps: Sequence[float],
    single_success: Sequence[bool],
    single_steps: Sequence[float],
) -> float:
    """EI = mean of ``(E_i - D_i) / E_i`` over tasks that both the team and the single agent solved
    (:func:`efficiency_ratios`).

    :returns: NaN when no task was solved by both (the paper prints "-").
    """
    ratios = efficiency_ratios(multi_success, multi_steps, single_success, single_steps)
    return float(np.mean(ratios)) if len(ratios) else float("nan")

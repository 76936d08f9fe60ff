"""An agent's pose on the navigation grid: below the simulator, because task files (start poses),
planners and mappers all speak it."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Pose:
    """Agent pose on the grid: grid point, yaw (0/90/180/270) and camera horizon (-30..60)."""

    gx: int
    gz: int
    yaw: int
    horizon: int = 0

"""``python -m sb3_mavsn.train``: the training command (see :mod:`sb3_mavsn.training.train`)."""

from __future__ import annotations

import sys

from sb3_mavsn.cli import run_cli
from sb3_mavsn.training.train import main

if __name__ == "__main__":
    sys.exit(run_cli(main))

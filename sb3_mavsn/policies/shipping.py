"""``python -m sb3_mavsn.policies.shipping``: the shipping command's first home, kept so that the
command works as documented. The code lives in :mod:`sb3_mavsn.training.shipping` (training sits
above the policies; this alias is the one exemption of ``tests/test_layers.py``)."""

from __future__ import annotations

import sys

from sb3_mavsn.cli import run_cli

if __name__ == "__main__":
    from sb3_mavsn.training.shipping import main

    sys.exit(run_cli(main))

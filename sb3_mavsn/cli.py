"""Shared plumbing of the ``python -m sb3_mavsn.<command>`` entry points."""

from __future__ import annotations

import sys
from collections.abc import Callable


def run_cli(main: Callable[[list[str] | None], int], argv: list[str] | None = None) -> int:
    """Run ``main``; a ``ValueError`` (bad input) becomes one line on stderr and exit code 2."""
    try:
        return main(argv)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2

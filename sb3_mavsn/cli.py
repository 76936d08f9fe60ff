"""Shared plumbing of the ``python -m sb3_mavsn.<command>`` entry points."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Mapping, Sequence


def run_cli(main: Callable[[list[str] | None], int], argv: list[str] | None = None) -> int:
    """Run ``main``; a ``ValueError`` (bad input) becomes one line on stderr and exit code 2."""
    try:
        return main(argv)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


def parse_options(pairs: Sequence[str]) -> dict[str, object]:
    """``KEY=VALUE`` command-line env options; values are read as JSON when they parse, else as text.

    :raises ValueError: for a pair without ``=`` or without a key.
    """
    options: dict[str, object] = {}
    for pair in pairs:
        key, sep, raw = pair.partition("=")
        if not sep or not key:
            raise ValueError(f"option {pair!r} is not KEY=VALUE")
        try:
            options[key] = json.loads(raw)
        except json.JSONDecodeError:
            options[key] = raw
    return options


def set_flags(options: Mapping[str, object]) -> str:
    """Env options as the commands' `` --set KEY=VALUE ...`` that :func:`parse_options` reads back
    (JSON for values other than text; empty without options)."""
    words = [f"{key}={v if isinstance(v, str) else json.dumps(v, separators=(',', ':'))}" for key, v in options.items()]
    return " --set " + " ".join(words) if words else ""


def integer(text: str, expected: str) -> int:
    """``text`` as an integer, else an argparse error naming it and ``expected``."""
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer; expected {expected}") from None


def positive_int(text: str) -> int:
    """An argparse ``type``: an integer of at least 1, else an error naming the text."""
    value = integer(text, "a positive integer")
    if value <= 0:
        raise argparse.ArgumentTypeError(f"{value} is not a positive integer")
    return value


def non_negative_int(text: str) -> int:
    """An argparse ``type``: an integer of at least 0, else an error naming the text."""
    value = integer(text, "an integer >= 0")
    if value < 0:
        raise argparse.ArgumentTypeError(f"{value} is negative; expected an integer >= 0")
    return value

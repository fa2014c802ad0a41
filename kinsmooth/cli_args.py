"""Value types of the command-line options: each checks one option's value when argparse reads it.

An ``argparse.ArgumentTypeError`` becomes one line naming the option (``--jobs: must be ...``) and exit
status 2; the library's own checks speak of parameters, not of flags.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable, Sequence


def int_at_least(low: int, what: str = "") -> Callable[[str], int]:
    """An integer >= ``low``; ``what`` says what it counts (in the message)."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = None
        if value is None or value < low:
            kind = "a positive integer" if low == 1 else f"an integer >= {low}"
            raise argparse.ArgumentTypeError(f"must be {kind}{f' ({what})' if what else ''}, got '{text}'")
        return value

    parse.__name__ = f"integer >= {low}"
    return parse


def positive_float(text: str) -> float:
    """A finite number > 0."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a positive number, got '{text}'")
    return value


def port(text: str) -> int:
    """A TCP port number."""
    value = int_at_least(1)(text)
    if value > 65535:
        raise argparse.ArgumentTypeError(f"must be a TCP port number (1-65535), got '{text}'")
    return value


def one_of(names: Sequence[str], what: str) -> Callable[[str], str]:
    """One of ``names`` (``what``: e.g. ``cost``)."""
    def parse(text: str) -> str:
        if text not in names:
            raise argparse.ArgumentTypeError(f"unknown {what} '{text}'; choose one of {', '.join(names)}")
        return text

    parse.__name__ = what
    return parse

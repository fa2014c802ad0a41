"""Building blocks of the command line: exit statuses, a parser whose errors are one line, and the value
types of the options (each checks one option's value when argparse reads it).

An ``argparse.ArgumentTypeError`` becomes one line naming the option (``--jobs: must be ...``) and exit
status 2; the library's own checks speak of parameters, not of flags.
"""

from __future__ import annotations

import argparse
import math
import re
from collections.abc import Callable, Sequence

from .errors import OptionError, shortened

EXIT_OK, EXIT_NOT_SMOOTH, EXIT_INPUT, EXIT_INTERNAL, EXIT_INTERRUPTED = 0, 1, 2, 3, 130


def int_at_least(low: int, what: str = "", high: int | None = None) -> Callable[[str], int]:
    """An integer >= ``low`` (and <= ``high``, if given); ``what`` says what it counts (in the message)."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = None
        if value is None or value < low or (high is not None and value > high):
            kind = (f"an integer from {low} to {high}" if high is not None
                    else "a positive integer" if low == 1 else f"an integer >= {low}")
            raise argparse.ArgumentTypeError(f"must be {kind}{f' ({what})' if what else ''}, "
                                             f"got '{shortened(text)}'")
        return value

    parse.__name__ = f"integer >= {low}"
    return parse


def _finite_number(text: str, ok: Callable[[float], bool], kind: str) -> float:
    """A finite number for which ``ok`` holds; ``kind`` says which (in the message)."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and ok(value)):
        raise argparse.ArgumentTypeError(f"must be {kind}, got '{text}'")
    return value


def positive_float(text: str) -> float:
    """A finite number > 0."""
    return _finite_number(text, lambda v: v > 0, "a positive number")


def non_negative_float(text: str) -> float:
    """A finite number >= 0."""
    return _finite_number(text, lambda v: v >= 0, "a number >= 0")


def port(text: str) -> int:
    """A TCP port number."""
    return int_at_least(1, "a TCP port number", 65535)(text)


def one_of(names: Sequence[str], what: str) -> Callable[[str], str]:
    """One of ``names`` (``what``: e.g. ``cost``)."""
    def parse(text: str) -> str:
        if text not in names:
            raise argparse.ArgumentTypeError(f"unknown {what} '{text}'; choose one of {', '.join(names)}")
        return text

    parse.__name__ = what
    return parse


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line and raise :class:`OptionError`, and that refuses an
    option given an empty value (``--out ""`` would otherwise mean no output, ``--frame ""`` the default)."""

    def error(self, message: str):
        raise OptionError(re.sub(r"^argument ([^:]+): ", r"\1: ", message))

    def parse_known_args(self, args=None, namespace=None):
        namespace, extras = super().parse_known_args(args, namespace)
        for action in self._actions:
            value = getattr(namespace, action.dest, None)
            given = value if isinstance(value, list) else [value]  # (an option given more than once)
            if action.option_strings and value is not action.default and any(
                    isinstance(v, str) and not v.strip() for v in given):
                self.error(f"{action.option_strings[0]}: empty value")
        return namespace, extras


def floats(text: str, option: str) -> list[float]:
    """The finite numbers of a comma-separated option value (``option`` names it in the message)."""
    items = text.replace(" ", "").split(",")
    if len(items) > 1 and items[-1] == "":  # a trailing comma
        items.pop()
    if "" in items and items != [""]:
        raise OptionError(f"{option} takes comma-separated numbers; value {items.index('') + 1} of "
                          f"'{text}' is empty")
    try:
        values = [float(v) for v in items if v != ""]
    except ValueError:
        raise OptionError(f"{option} takes comma-separated numbers, got '{text}'") from None
    if not values or not all(math.isfinite(v) for v in values):
        raise OptionError(f"{option} takes comma-separated finite numbers, got '{text}'")
    return values


def redundancy_spec(text: str) -> str:
    """A ``--redundancy`` spec, checked (:func:`kinsmooth.redundancy.parse_spec`)."""
    from .redundancy import parse_spec

    try:
        parse_spec(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None
    return text


def add_debug_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument("--debug", action="store_true", help="print the traceback of an internal error "
                   "(also with the environment variable KINSMOOTH_DEBUG=1)")

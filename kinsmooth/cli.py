"""The ``kinsmooth`` command line.

Without ``--start`` it searches for the start: IK candidates at the first path point are tracked, the
cheapest that reaches the end is refined and reported (:mod:`kinsmooth.search`).

With ``--reconfigure`` it plans, when no start is smooth, the fewest reconfigurations whose smooth segments
cover the path (:mod:`kinsmooth.reconfigure`).

Exit status: 0 when the path is tracked to its end (or covered, with ``--reconfigure``), 1 when the run
stops early or, in a search, when no candidate reaches the end (the verdict says why), 2 for bad input
(one line on stderr, no traceback, no output file written), 3 for an internal error (a bug: the
traceback with ``--debug`` or ``KINSMOOTH_DEBUG=1``), 130 when interrupted (Ctrl-C).
"""

from __future__ import annotations

import argparse
import os
import re
import sys
import traceback
import unicodedata
from collections.abc import Sequence

from . import __version__
from .cli_args import (
    EXIT_INPUT,
    EXIT_INTERNAL,
    EXIT_INTERRUPTED,
    EXIT_OK,
    Parser,
    add_debug_argument,
    int_at_least,
)
from .cli_barriers import build_barriers_parser, run_barriers
from .cli_collision import add_collision_arguments
from .cli_outputs import add_view_arguments
from .cli_redundancy import add_redundancy_arguments
from .cli_robot import add_robot_arguments
from .cli_run import add_track_arguments, prepare, run_track
from .cli_search import add_search_arguments, run_search, search_options_given
from .cli_timing import add_timing_arguments
from .defaults import DEFAULT_HOST, DEFAULT_RECONFIGURE_SAMPLES, TASK_KINDS, TOOL_AXES, TRACE_EVERY
from .errors import InputError, OptionError

# The numerics (NumPy, SciPy, Pinocchio) and the outputs are imported by the commands that use them, so
# that --help and 'kinsmooth robots' start fast; each command's body lives in a cli_* module by concept.


def build_parser() -> argparse.ArgumentParser:
    """The parser of the main command (track or search); each option group comes from its module."""
    p = Parser(prog="kinsmooth", description="Plan kinematically smooth end-effector path tracking for a "
               "serial arm: track the path from a start configuration without switching IK solution, or "
               "search the best start (without --start).",
               epilog="Other commands: 'kinsmooth robots' lists the example-robot-data arms; 'kinsmooth "
               "barriers --help' maps an arm's barriers. Exit status: 0 tracked to the end (or covered with "
               "--reconfigure), 1 not, 2 bad input, 3 internal error, 130 "
               "interrupted.")
    p.add_argument("--version", action="version", version=f"kinsmooth {__version__}")
    add_robot_arguments(p)
    p.add_argument("--path", required=True, help="CSV path file: header t,x,y[,z][,qx,qy,qz,qw | "
                   "roll,pitch,yaw | ax,ay,az]; t strictly monotonic")
    p.add_argument("--task", metavar="{" + ",".join(TASK_KINDS) + "}",
                   help="task kind (default: from the path's columns)")
    p.add_argument("--tool-axis", default="z", help=f"axis of the end-effector frame held by the axis task: "
                   f"{', '.join(TOOL_AXES)} (default z)")
    p.add_argument("--start", help="start joint coordinates, comma-separated [rad or m]; without it, "
                   "search for the best start")
    add_track_arguments(p)
    p.add_argument("--every", type=int_at_least(1), default=TRACE_EVERY,
                   help=f"with --trace, show every N-th step in the trace table (default {TRACE_EVERY}; 1: "
                   "every step)")
    p.add_argument("--out", help="folder for trajectory.csv and report.json (and timed.csv with a time law)")
    p.add_argument("--quiet", action="store_true", help="print only the verdict")
    p.add_argument("--trace", action="store_true", help="also print the trace table of the run (the "
                   "paper's Tables 1-2: steps 0-3, every --every-th and the last two) and, in a search, the "
                   "trials and the Table-6 comparison")
    add_collision_arguments(p.add_argument_group("collision (on with any of these options)"))
    add_search_arguments(p.add_argument_group("start search (without --start)"))
    add_redundancy_arguments(p.add_argument_group("redundancy resolution (redundant tasks)"))
    add_timing_arguments(p.add_argument_group("time law (timed.csv; any of these flags asks for it)"))
    add_view_arguments(p)
    add_debug_argument(p)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    argv = _attach_negative_values(list(sys.argv[1:] if argv is None else argv))
    try:
        if argv[:1] == ["robots"]:
            return _robots(argv[1:])
        if argv[:1] == ["barriers"]:
            return run_barriers(build_barriers_parser().parse_args(argv[1:]))
        return _run(build_parser().parse_args(argv))
    except InputError as exc:
        print(f"kinsmooth: error: {_one_line(str(exc))}", file=sys.stderr)
        return EXIT_INPUT
    except OSError as exc:  # reading an input or writing an output
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"kinsmooth: error: {_one_line(where + str(exc.strerror or exc))}", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        print("kinsmooth: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as exc:  # a bug, not a verdict: never exit 1 (NOT SMOOTH) for it
        debug = "--debug" in argv or os.environ.get("KINSMOOTH_DEBUG", "") not in ("", "0")
        return _internal_error(exc, debug)


#: Unicode categories escaped in messages: control, format, surrogate, private, unassigned, line and
#: paragraph separators.
_ESCAPED = {"Cc", "Cf", "Cs", "Co", "Cn", "Zl", "Zp"}


def _one_line(text: str) -> str:
    """``text`` with its control and format characters escaped (a name from the command line or an input
    file may hold a newline or a terminal escape sequence): the message stays one line, shown as typed."""
    return "".join(repr(c)[1:-1] if unicodedata.category(c) in _ESCAPED else c for c in text)


def _internal_error(exc: Exception, debug: bool) -> int:
    """Report an unexpected exception: one line and a hint, the traceback if ``debug``; exit 3."""
    if debug:
        traceback.print_exception(exc)
    first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
    hint = "" if debug else " (rerun with --debug or KINSMOOTH_DEBUG=1 for the traceback)"
    print(f"kinsmooth: internal error: {type(exc).__name__}: {first}\nthis is a bug in kinsmooth; please "
          f"report it with the command line and the input files{hint}", file=sys.stderr)
    return EXIT_INTERNAL


#: Options whose value is a list of numbers that may start with a minus sign.
_NUMBER_LIST_OPTIONS = ("--start", "--neutral", "--also-try", "--max-joint-acc")


def _attach_negative_values(argv: list[str]) -> list[str]:
    """``--start -0.5,1`` -> ``--start=-0.5,1``: argparse would read ``-0.5,1`` as an option."""
    out = []
    for arg in argv:
        if out and out[-1] in _NUMBER_LIST_OPTIONS and re.match(r"-[\d.]", arg):
            out[-1] = f"{out[-1]}={arg}"
        else:
            out.append(arg)
    return out


def _robots(argv: Sequence[str]) -> int:
    """``kinsmooth robots``: the registry arms with their DOF and default frame."""
    if list(argv) in (["-h"], ["--help"]):
        print("usage: kinsmooth robots\n\nList the example-robot-data arms of kinsmooth's registry (--robot "
              "NAME): name, degrees of freedom, default end-effector frame, description.")
        return EXIT_OK
    if argv:
        raise OptionError(f"'kinsmooth robots' takes no arguments, got {' '.join(argv)}")
    from .registry import registry

    print(f"{'name':<14} {'dof':>3}  {'frame':<24} description")
    for name, entry in registry().items():
        print(f"{name:<14} {entry.dof:>3}  {entry.frame:<24} {entry.description}")
    return EXIT_OK


def _needing(args: argparse.Namespace) -> list[tuple[str, str]]:
    """The options given whose effect needs another option that is not: ``(option, what it needs)``."""
    views = args.replay or args.html or args.plots
    given = [("--every", args.every != TRACE_EVERY, args.trace, "--trace"),
             ("--reconfigure-samples", args.reconfigure_samples != DEFAULT_RECONFIGURE_SAMPLES,
              args.reconfigure, "--reconfigure"),
             ("--port", args.port is not None, args.replay, "--replay"),
             ("--host", args.host != DEFAULT_HOST, args.replay, "--replay"),
             ("--replay-trials", args.replay_trials, views, "--replay, --html or --plots")]
    return [(option, needs) for option, set_, met, needs in given if set_ and not met]


def _run(args: argparse.Namespace) -> int:
    """The main command: track from ``--start``, else search for the start."""
    given = search_options_given(args) if args.start is not None else []
    if given:  # not left unused without a word
        raise OptionError(f"{', '.join(given)} {'is an option' if len(given) == 1 else 'are options'} of the "
                          "start search; with --start the run tracks from that start")
    needing = _needing(args)
    if needing:  # not left unused without a word either
        option, needs = needing[0]
        raise OptionError(f"{option} applies with {needs} only: give {needs} too, or leave {option} out")
    if args.replay_trials and args.start is not None:
        raise OptionError("--replay-trials shows a start search's failed trials; with --start there are none")
    robot, path, task = prepare(args)
    if args.start is None:
        return run_search(args, robot, path, task)
    return run_track(args, robot, path, task)


if __name__ == "__main__":
    sys.exit(main())

"""The time-law options of the command line (``--rate``, ``--tool-speed``, ``--max-joint-acc``): checked
before any work, applied to the planned run."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

from .cli_args import floats, positive_float
from .defaults import DEFAULT_RATE

if TYPE_CHECKING:
    from .path import Path
    from .robot import Robot
    from .timing import TimedTrajectory
    from .tracker import TrackResult


def add_timing_arguments(g: argparse._ArgumentGroup) -> None:
    g.add_argument("--rate", type=positive_float, metavar="HZ",
                   help=f"time the planned run from rest to rest and write timed.csv sampled at HZ (default "
                   f"{DEFAULT_RATE:g} with --tool-speed or --max-joint-acc)")
    g.add_argument("--tool-speed", type=positive_float, metavar="V",
                   help="speed of the tool (frame origin) along the path [m/s], held where the joint limits "
                   "allow it (default: time-optimal)")
    g.add_argument("--max-joint-acc", metavar="A", help="joint acceleration limits, one value or one per "
                   "joint, comma-separated [rad/s^2 or m/s^2] (default: the registry's, see README)")


def timing_asked(args: argparse.Namespace) -> bool:
    """Whether any time-law option is given."""
    return args.rate is not None or args.tool_speed is not None or args.max_joint_acc is not None


def _rate(args: argparse.Namespace) -> float:
    """The sample rate of timed.csv [Hz]."""
    return DEFAULT_RATE if args.rate is None else args.rate


def _max_joint_acc(args: argparse.Namespace) -> list[float] | None:
    """The ``--max-joint-acc`` values (``None``: the registry's)."""
    return None if args.max_joint_acc is None else floats(args.max_joint_acc, "--max-joint-acc")


def check_timing(args: argparse.Namespace, robot: Robot) -> None:
    """Refuse bad time-law options before any work: rate, speed, the limits of the arm."""
    if not timing_asked(args):
        return
    from .errors import OptionError
    from .timing import acceleration_limits, check_rate, check_tool_speed, velocity_limits

    check_rate(_rate(args))
    check_tool_speed(args.tool_speed)
    velocity_limits(robot)
    try:
        acceleration_limits(robot, _max_joint_acc(args))
    except OptionError as exc:  # the library names its parameter; here it is the flag
        raise OptionError(str(exc).replace("max_joint_acc", "--max-joint-acc")) from None


def time_run(args: argparse.Namespace, robot: Robot, path: Path,
             run: TrackResult | None) -> TimedTrajectory | None:
    """The time law of a run that reached the end, when asked for (printed unless ``--quiet``)."""
    if not timing_asked(args):
        return None
    if run is None or not run.reached:
        if not args.quiet:
            print("no time law: the planned run does not reach the end of the path")
        return None
    from .timing import time_law

    timed = time_law(robot, path, run, rate=_rate(args), tool_speed=args.tool_speed,
                     max_joint_acc=_max_joint_acc(args))
    if not args.quiet:
        print(timed.describe())
    return timed

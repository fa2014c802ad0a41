"""The redundancy option of the command line (``--redundancy``) and the one resolution of a run with
``--start``."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

from .cli_args import redundancy_spec
from .errors import OptionError

if TYPE_CHECKING:
    from .path import Path
    from .robot import Robot
    from .tasks import Task


def add_redundancy_arguments(g: argparse._ArgumentGroup) -> None:
    g.add_argument("--redundancy", action="append", metavar="SPEC", type=redundancy_spec,
                   help="self-motion added in the task's null space: min-norm (the paper's flow), limits, "
                        "barrier, manipulability, or a weighted sum such as limits=1,manipulability=0.5 "
                        "(weights multiply the default gains); repeat it to try every start with each "
                        "(default: min-norm, and limits from the same starts if no min-norm trial "
                        "reaches the end of a redundant task)")


def track_self_motion(args: argparse.Namespace, robot: Robot, path: Path, task: Task):
    """The one ``--redundancy`` resolution of a run with ``--start`` (``None``: min-norm)."""
    from .redundancy import make_self_motion

    specs = args.redundancy or [None]
    if len(specs) > 1:
        raise OptionError("--redundancy is given more than once; with --start a single resolution is tracked")
    return make_self_motion(specs[0], robot, task.kind, abs(path.t_end - path.t_start))

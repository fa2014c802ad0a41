"""The arm options of the command line (``--urdf``, ``--robot``, ``--frame``, ``--lock``) and the arm they
name."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

from .cli_args import floats
from .errors import OptionError

if TYPE_CHECKING:
    from .robot import Robot


def add_robot_arguments(p: argparse.ArgumentParser) -> None:
    arm = p.add_mutually_exclusive_group(required=True)
    arm.add_argument("--urdf", help="URDF file of the arm")
    arm.add_argument("--robot", help="an example-robot-data arm by name (list them: kinsmooth robots)")
    p.add_argument("--frame", help="end-effector frame (default: the registry's, or the tip of the chain)")
    p.add_argument("--lock", help="fix joints at values, e.g. right_s0=0.5,head_pan=0 [rad or m]: joints off "
                   "the chain (default: neutral), or on it (then fixed, like a URDF edit)")


def _locks(text: str) -> dict[str, float]:
    """Joint values from ``--lock NAME=VALUE,...``."""
    locks = {}
    for item in text.split(","):
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            raise OptionError(f"--lock takes NAME=VALUE pairs separated by commas, got '{item}'")
        if name.strip() in locks:
            raise OptionError(f"--lock gives joint '{name.strip()}' twice")
        locks[name.strip()] = floats(value, f"--lock {name.strip()}")[0]
    return locks


def load_robot(args: argparse.Namespace) -> Robot:
    """The arm named by ``--urdf`` or ``--robot``, with ``--frame`` and ``--lock``."""
    from .registry import load_robot, resolve_example
    from .robot import Robot

    locked = _locks(args.lock) if args.lock else None
    if args.robot is not None:
        return load_robot(args.robot, frame=args.frame, locked=locked)
    return Robot.from_urdf(resolve_example(args.urdf), frame=args.frame, locked=locked)

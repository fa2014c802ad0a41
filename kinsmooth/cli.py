"""The ``kinsmooth`` command line.

Exit status: 0 when the path is tracked to its end, 1 when the run stops early (the verdict says why),
2 for bad input (one line on stderr, no traceback, no output file written).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

import numpy as np

from . import __version__
from .errors import InputError, OptionError
from .path import Path
from .registry import load_robot, registry
from .report import to_json, trace_table, trajectory_csv, write_outputs
from .robot import Robot
from .tasks import TASK_KINDS, TOOL_AXES, make_task
from .tracker import DEFAULT_STEP, track

EXIT_OK, EXIT_NOT_SMOOTH, EXIT_INPUT = 0, 1, 2


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line and raise :class:`OptionError`."""

    def error(self, message: str):
        raise OptionError(message)


def _floats(text: str, option: str) -> list[float]:
    try:
        values = [float(v) for v in text.replace(" ", "").split(",") if v != ""]
    except ValueError:
        raise OptionError(f"{option} takes comma-separated numbers, got '{text}'") from None
    if not values or not all(np.isfinite(values)):
        raise OptionError(f"{option} takes comma-separated finite numbers, got '{text}'")
    return values


def _locks(text: str) -> dict[str, float]:
    """Joint values from ``--lock NAME=VALUE,...``."""
    locks = {}
    for item in text.split(","):
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            raise OptionError(f"--lock takes NAME=VALUE pairs separated by commas, got '{item}'")
        locks[name.strip()] = _floats(value, f"--lock {name.strip()}")[0]
    return locks


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="kinsmooth", description="Plan kinematically smooth end-effector path tracking for a "
                "serial arm: track the path from a start configuration without switching IK solution.")
    p.add_argument("--version", action="version", version=f"kinsmooth {__version__}")
    arm = p.add_mutually_exclusive_group(required=True)
    arm.add_argument("--urdf", help="URDF file of the arm")
    arm.add_argument("--robot", help="an example-robot-data arm by name (list them: kinsmooth robots)")
    p.add_argument("--frame", help="end-effector frame (default: the registry's, or the tip of the chain)")
    p.add_argument("--lock", help="values of joints off the chain, e.g. right_s0=0.5,head_pan=0 [rad or m] "
                   "(default: neutral)")
    p.add_argument("--path", required=True, help="CSV path file: header t,x,y[,z][,qx,qy,qz,qw | "
                   "roll,pitch,yaw | ax,ay,az]; t strictly monotonic")
    p.add_argument("--task", choices=TASK_KINDS, help="task kind (default: from the path's columns)")
    p.add_argument("--tool-axis", choices=TOOL_AXES, default="z",
                   help="axis of the end-effector frame held by the axis task (default z)")
    p.add_argument("--start", help="start joint coordinates, comma-separated [rad or m]")
    p.add_argument("--step", type=float, default=DEFAULT_STEP,
                   help=f"step |h| in path-parameter units (default {DEFAULT_STEP})")
    p.add_argument("--no-z-correction", action="store_true",
                   help="keep z = Z2 after each step instead of re-solving it from Eq. 7")
    p.add_argument("--every", type=int, default=50, help="show every N-th step in the trace table")
    p.add_argument("--out", help="folder for trajectory.csv and report.json")
    p.add_argument("--quiet", action="store_true", help="print only the verdict")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        if argv[:1] == ["robots"]:
            return _robots(argv[1:])
        return _run(build_parser().parse_args(argv))
    except InputError as exc:
        print(f"kinsmooth: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        print("kinsmooth: interrupted", file=sys.stderr)
        return 130


def _robots(argv: Sequence[str]) -> int:
    """``kinsmooth robots``: the registry arms with their DOF and default frame."""
    if argv:
        raise OptionError(f"'kinsmooth robots' takes no arguments, got {' '.join(argv)}")
    print(f"{'name':<14} {'dof':>3}  {'frame':<24} description")
    for name, entry in registry().items():
        print(f"{name:<14} {load_robot(name).nv:>3}  {entry.frame:<24} {entry.description}")
    return EXIT_OK


def _run(args: argparse.Namespace) -> int:
    if args.every < 1:
        raise OptionError(f"--every must be a positive integer, got {args.every}")
    locked = _locks(args.lock) if args.lock else None
    robot = (load_robot(args.robot, frame=args.frame, locked=locked) if args.robot
             else Robot.from_urdf(args.urdf, frame=args.frame, locked=locked))
    path = Path.from_csv(args.path)
    task = make_task(robot, path, args.task, tool_axis=args.tool_axis)
    if args.start is None:
        raise OptionError("--start is required: give the start joint coordinates, e.g. "
                          f"--start {','.join('0' for _ in range(robot.nv))}")
    start = _floats(args.start, "--start")
    result = track(robot, path, start, task=task, step=args.step,
                   z_correction=not args.no_z_correction)
    if not args.quiet:
        print(f"robot {robot.name} ({robot.nv} joints, frame '{robot.frame_name}'), path {path.source} "
              f"(t = {path.t_start:g} to {path.t_end:g}), task {'/'.join(result.components)}, "
              f"h = {args.step * path.direction:g}")
        print(trace_table(result, every=args.every))
        print(f"max constraint residual after a step: {result.max_residual:.3g}")
    print(("OK: " if result.reached else "NOT SMOOTH: ") + result.message)
    if args.out:
        report = {"robot": robot.name, "urdf": robot.source, "frame": robot.frame_name,
                  "path": path.source,
                  "step": args.step, "z_correction": not args.no_z_correction,
                  "joint_names": robot.joint_names, **result.to_dict()}
        written = write_outputs(args.out, {"trajectory.csv": trajectory_csv(result),
                                           "report.json": to_json(report)})
        if not args.quiet:
            print("wrote " + ", ".join(str(w) for w in written))
    return EXIT_OK if result.reached else EXIT_NOT_SMOOTH


if __name__ == "__main__":
    sys.exit(main())

"""The ``kinsmooth`` command line.

Exit status: 0 when the path is tracked to its end, 1 when the run stops early (the verdict says why),
2 for bad input (one line on stderr, no traceback, no output file written).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence

import numpy as np

from . import __version__
from .errors import InputError, OptionError
from .path import Path
from .report import to_json, trace_table, trajectory_csv, write_outputs
from .robot import Robot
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


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="kinsmooth", description="Plan kinematically smooth end-effector path tracking for a "
                "serial arm: track the path from a start configuration without switching IK solution.")
    p.add_argument("--version", action="version", version=f"kinsmooth {__version__}")
    p.add_argument("--urdf", required=True, help="URDF file of the arm")
    p.add_argument("--frame", help="end-effector frame (default: the tip of the kinematic chain)")
    p.add_argument("--path", required=True, help="CSV path file: header t,x,y[,z]; t strictly monotonic")
    p.add_argument("--task", help="task kind: xy or xyz (default: from the path's columns)")
    p.add_argument("--start", help="start joint coordinates, comma-separated [rad or m]")
    p.add_argument("--step", type=float, default=DEFAULT_STEP,
                   help=f"step |h| in path-parameter units (default {DEFAULT_STEP})")
    p.add_argument("--no-z-correction", action="store_true",
                   help="keep z = Z2 after each step instead of re-solving it from Eq. 7")
    p.add_argument("--every", type=int, default=50, help="show every N-th step in the trace table")
    p.add_argument("--out", help="folder for trajectory.csv and report.json")
    p.add_argument("--quiet", action="store_true", help="print only the verdict")
    p.add_argument("--plots", metavar="DIR", help="write joints.png, monitors.png, snapshots.png into DIR")
    p.add_argument("--html", metavar="FILE", help="write a self-contained HTML replay (opens offline)")
    p.add_argument("--replay", action="store_true",
                   help="serve a live MeshCat replay on 127.0.0.1 until Ctrl-C")
    p.add_argument("--replay-trials", action="store_true",
                   help="also show the failed trials of the start search in the replay and plots")
    p.add_argument("--port", type=int, help="HTTP port of the live replay (default: first free from 7000)")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    try:
        return _run(build_parser().parse_args(argv))
    except InputError as exc:
        print(f"kinsmooth: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        print("kinsmooth: interrupted", file=sys.stderr)
        return 130


def _run(args: argparse.Namespace) -> int:
    if args.every < 1:
        raise OptionError(f"--every must be a positive integer, got {args.every}")
    if args.port is not None and not 0 < args.port < 65536:
        raise OptionError(f"--port must be a TCP port number (1-65535), got {args.port}")
    if args.plots:
        from .plots import pyplot
        pyplot()  # a missing matplotlib is reported before the run, not after
    robot = Robot.from_urdf(args.urdf, frame=args.frame)
    path = Path.from_csv(args.path)
    if args.start is None:
        raise OptionError("--start is required: give the start joint coordinates, e.g. "
                          f"--start {','.join('0' for _ in range(robot.nv))}")
    start = _floats(args.start, "--start")
    result = track(robot, path, start, task=args.task, step=args.step,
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
    trials: list = []  # the failed trials of the start search, when it runs (--start absent)
    _show(args, robot, path, result, trials if args.replay_trials else [])
    return EXIT_OK if result.reached else EXIT_NOT_SMOOTH


def _show(args: argparse.Namespace, robot: Robot, path: Path, result, trials: list) -> None:
    """Write the plots and the HTML replay, then serve the live replay until Ctrl-C, as asked."""
    if args.plots:
        from .plots import plot
        written = plot(robot, result, args.plots, trials=trials, path=path)
        if not args.quiet:
            print("wrote " + ", ".join(str(w) for w in written))
    if args.html:
        from .replay import to_html
        written = to_html(robot, result, args.html, trials=trials, path=path)
        if not args.quiet:
            print(f"wrote {written}")
    if args.replay:
        from .replay import replay
        live = replay(robot, result, trials=trials, path=path, port=args.port)
        print(f"replay at {live.url} (Ctrl-C to stop)", flush=True)
        try:
            while True:
                time.sleep(3600)
        except KeyboardInterrupt:
            pass
        finally:
            live.close()


if __name__ == "__main__":
    sys.exit(main())

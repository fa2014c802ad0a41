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
from .report import barriers_csv, to_json, trace_table, trajectory_csv, write_outputs
from .robot import Robot
from .tasks import make_task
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
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        if argv[:1] == ["barriers"]:
            return _run_barriers(build_barriers_parser().parse_args(argv[1:]))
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
    return EXIT_OK if result.reached else EXIT_NOT_SMOOTH


def build_barriers_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="kinsmooth barriers", description="Compute the barrier map of an arm (Jacobian, "
                "joint-limit and coupled singularities), and where a path crosses it: barriers.png, "
                "barriers.csv, barriers.json.")
    p.add_argument("--urdf", required=True, help="URDF file of the arm")
    p.add_argument("--frame", help="end-effector frame (default: the tip of the kinematic chain)")
    p.add_argument("--path", help="CSV path file to intersect with the barriers (optional)")
    p.add_argument("--task", help="task kind: xy or xyz (default: from the path, else xy for a planar arm)")
    p.add_argument("--max-held", type=int, help="most joints held at limits at once (default: all for "
                   "up to 3 joints, else 1)")
    p.add_argument("--budget", type=int, default=20000, help="Jacobians evaluated per barrier set")
    p.add_argument("--out", required=True, help="folder for barriers.png, barriers.csv, barriers.json")
    return p


def _run_barriers(args: argparse.Namespace) -> int:
    from .barrier_plot import render_barrier_map
    from .barriers import barrier_map, path_intersections, stationary_task

    if args.budget < 100:
        raise OptionError(f"--budget must be at least 100, got {args.budget}")
    if args.max_held is not None and args.max_held < 0:
        raise OptionError(f"--max-held must be >= 0, got {args.max_held}")
    robot = Robot.from_urdf(args.urdf, frame=args.frame)
    if args.path:
        path = Path.from_csv(args.path)
        task = make_task(robot, path, args.task)
    else:
        task = stationary_task(robot, args.task)
    samples = barrier_map(task, max_held=args.max_held, budget=args.budget)
    intersections = path_intersections(task, samples) if args.path else []
    path_points = None
    if args.path:
        ts = np.linspace(task.path.t_start, task.path.t_end, 400)
        path_points = np.array([task.target(t)[0] for t in ts])
    for s in samples:
        print(f"{s.barrier.kind:12s} {s.barrier.label(robot):32s} {len(s.points):6d} points")
    for k, inter in enumerate(intersections):
        print(f"C{k + 1}: t = {inter.t:.6f}, point ({', '.join(f'{v:.4f}' for v in inter.point)}), "
              f"{inter.barrier.kind} barrier {inter.barrier.label(robot)}, q_s = "
              f"[{', '.join(f'{v:.4f}' for v in inter.q_s)}]: {inter.crossability.explanation} "
              f"Against the path: {inter.reverse.explanation}")
    report = {"robot": robot.name, "urdf": robot.source, "frame": robot.frame_name, "task": task.kind,
              "path": args.path, "barriers": [{**s.barrier.to_dict(robot), "points": len(s.points)}
                                               for s in samples],
              "intersections": [i.to_dict(robot) for i in intersections]}
    png = render_barrier_map(robot, f"Barriers of {robot.name} ({task.kind} task)", task.components, samples,
                             path_points, intersections)
    written = write_outputs(args.out, {"barriers.png": png, "barriers.csv": barriers_csv(robot, samples),
                                       "barriers.json": to_json(report)})
    print("wrote " + ", ".join(str(w) for w in written))
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())

"""A run on the command line: the arm, path and task it prepares from the options, the tracker's options
(``--step``, ``--interp``, tolerances), the run from ``--start`` and the console printout every run shares."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

from .bounds import check_step_count
from .cli_args import EXIT_NOT_SMOOTH, EXIT_OK, floats, non_negative_float, one_of, positive_float
from .cli_collision import collision_barriers, collision_settings
from .cli_outputs import PLOT_FILES, RUN_FILES, check_destinations, show, show_timing, write_run
from .cli_redundancy import track_self_motion
from .cli_robot import load_robot
from .cli_timing import check_timing, time_run
from .defaults import (
    DEFAULT_BLEND,
    DEFAULT_LIMIT_TOL,
    DEFAULT_MAX_DISPLACEMENT,
    DEFAULT_MAX_ROTATION_DEG,
    DEFAULT_MIN_MARGIN,
    DEFAULT_SINGULAR_TOL,
    INTERPOLATIONS,
)
from .errors import OptionError

if TYPE_CHECKING:
    import numpy as np

    from .options import TrackOptions
    from .path import Path
    from .robot import Robot
    from .tasks import Task
    from .tracker import TrackResult


def add_track_arguments(p: argparse.ArgumentParser) -> None:
    """The step, interpolation and barrier-tolerance options of the tracker."""
    p.add_argument("--step", type=positive_float,
                   help="step |h| in path-parameter units (default: from the path's speed, at most "
                   f"{DEFAULT_MAX_DISPLACEMENT * 1e3:g} mm and {DEFAULT_MAX_ROTATION_DEG:g} deg of "
                   "end-effector motion per step; the paper's tables use --step 0.0005)")
    p.add_argument("--interp", type=one_of(INTERPOLATIONS, "interpolation"), default="spline",
                   metavar="{" + ",".join(INTERPOLATIONS) + "}",
                   help="interpolation of the waypoints: spline (C2 cubic) or linear (straight segments with "
                   "parabolic C1 corner blends, see --blend; the orientation keeps its rotation spline) "
                   "(default spline)")
    p.add_argument("--blend", type=positive_float, default=None,
                   help="with --interp linear: each corner blend starts this far from the waypoint along "
                   "either segment (at most half way) [m]; a 90-degree corner passes blend/4 from the "
                   f"waypoint polyline (default {DEFAULT_BLEND:g})")
    p.add_argument("--no-z-correction", action="store_true",
                   help="keep z = Z2 after each step instead of re-solving it from Eq. 7")
    p.add_argument("--singular-tol", type=positive_float, default=DEFAULT_SINGULAR_TOL,
                   help="stop where the smallest singular value of the task Jacobian (or of the joints not "
                   f"held at a limit) drops below this (default {DEFAULT_SINGULAR_TOL:g})")
    p.add_argument("--min-margin", type=non_negative_float, default=DEFAULT_MIN_MARGIN, metavar="RAD",
                   help="clearance the refined start's trajectory keeps from every joint limit along the "
                   f"whole path [rad; prismatic joints: a tenth of it in m] (default "
                   f"{DEFAULT_MIN_MARGIN:g}; 0 reproduces the paper's Table 6); the verdict says when a run "
                   "comes closer")
    p.add_argument("--limit-tol", type=positive_float, default=DEFAULT_LIMIT_TOL,
                   help=f"joints this close to a limit count as held there [rad or m] (default "
                   f"{DEFAULT_LIMIT_TOL:g})")


def prepare(args: argparse.Namespace) -> tuple[Robot, Path, Task]:
    """Check the options and destinations, then load the arm, the path and the task; sets ``args.barriers``
    (the collision barrier), ``args.step`` (given or the path's default) and ``args.step_given``."""
    from .path import Path
    from .registry import resolve_example
    from .tasks import make_task

    check_destinations([("--out", args.out, RUN_FILES), ("--plots", args.plots, PLOT_FILES)],
                       [("--html", args.html)])
    if args.plots:
        from .show.plots import pyplot
        pyplot()  # a missing matplotlib is reported before the run, not after
    if args.replay:
        from .show.replay import check_listen
        check_listen(args.host, args.port)  # a server that cannot start is reported before the run
    args.path = resolve_example(args.path)
    robot = load_robot(args)
    path = Path.from_csv(args.path)
    if args.blend is not None and args.interp != "linear":
        raise OptionError("--blend sets the corner blends of --interp linear; it does not apply to "
                          f"--interp {args.interp}")
    if args.interp != "spline":
        path = path.with_interpolation(args.interp, DEFAULT_BLEND if args.blend is None else args.blend)
    if args.html or args.replay:
        from .show.replay_scene import check_meshes
        check_meshes(robot)  # a missing or escaping mesh is reported before the run, not after
    task = make_task(robot, path, args.task, tool_axis=args.tool_axis)
    check_timing(args, robot)
    args.barriers = collision_barriers(args, robot)
    args.step_given = args.step is not None
    args.step = args.step if args.step_given else path.default_step()
    check_step_count(path.t_start, path.t_end, args.step, path.source)
    return robot, path, task


def track_options(args: argparse.Namespace, self_motion=None) -> TrackOptions:
    """The tracker's options: step, z correction, collision barrier and the barrier tolerances from
    ``--singular-tol``, ``--limit-tol`` and ``--min-margin``."""
    from .options import TrackOptions

    return TrackOptions(step=args.step, z_correction=not args.no_z_correction, self_motion=self_motion,
                        barriers=args.barriers, singular_tol=args.singular_tol, limit_tol=args.limit_tol,
                        min_margin=args.min_margin, min_margin_prismatic=args.min_margin / 10)


def run_track(args: argparse.Namespace, robot: Robot, path: Path, task: Task) -> int:
    """Track the path from ``--start``: printout, verdict, outputs and views; the exit status."""
    from .redundancy import name_of
    from .show.json_report import run_report
    from .show.text import describe
    from .tracker import track

    start = floats(args.start, "--start")
    motion = track_self_motion(args, robot, path, task)
    result = track(robot, path, start, task=task, options=track_options(args, motion))
    if not args.quiet:
        print(header(args, robot, path, result.task))
        print_run(args, result)
    print(("OK: " if result.reached else "NOT SMOOTH: ") + describe(result, robot))
    timed = time_run(args, robot, path, result)
    if args.out:
        recorded = {**settings(args, path), "redundancy": name_of(motion)}
        write_run(args, result, run_report(robot, path, result, recorded), timed)
    show_timing(args, timed)
    show(args, robot, path, result)
    return EXIT_OK if result.reached else EXIT_NOT_SMOOTH


def print_run(args: argparse.Namespace, run: TrackResult) -> None:
    """The run's trace table (``--trace``) or summary, and its largest constraint residual."""
    from .show.report import run_summary, trace_table

    print(trace_table(run, every=args.every) if args.trace else run_summary(run))
    print(f"max constraint residual after a step: {run.max_residual:.3g}" if run.steps
          else "no step taken")


def rounded(values: np.ndarray, digits: int) -> list[float]:
    """Values rounded for printing, without negative zeros."""
    import numpy as np

    return (np.round(values, digits) + 0.0).tolist()


def header(args: argparse.Namespace, robot: Robot, path: Path, task_kind: str) -> str:
    """The first lines of a run's printout: arm, path, task (its kind), step (and how it was chosen),
    interpolation."""
    steps = check_step_count(path.t_start, path.t_end, args.step, path.source)
    how = "--step"
    if not args.step_given:
        linear, angular = path.speeds()
        turning = f" and {angular:.4g} rad" if angular else ""
        how = (f"default: at most {DEFAULT_MAX_DISPLACEMENT * 1e3:g} mm and {DEFAULT_MAX_ROTATION_DEG:g} deg "
               f"per step at the path's top speed{'s' if angular else ''} {linear:.4g} m{turning} "
               "per unit of t")
    return (f"robot {robot.name} ({robot.nv} joints, frame '{robot.frame_name}'), path {path.source} "
            f"(t = {path.t_start:g} to {path.t_end:g}, {len(path.t)} waypoints), task {task_kind}\n"
            f"step h = {args.step * path.direction:.6g} ({how}), {steps} steps per run\n"
            f"interpolation {path.interp}: largest deviation from the waypoint polyline "
            f"{path.polyline_deviation() * 1e3:.3f} mm")


def settings(args: argparse.Namespace, path: Path) -> dict:
    """The run settings ``report.json`` records."""
    return {"step": args.step, "interp": path.interp, "z_correction": not args.no_z_correction,
            **collision_settings(args)}

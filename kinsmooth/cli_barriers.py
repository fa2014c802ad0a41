"""``kinsmooth barriers``: the barrier map of an arm (Jacobian, joint-limit and coupled singularities)
and where a path crosses it, as barriers.png, barriers.csv and barriers.json."""

from __future__ import annotations

import argparse
import sys

from .bounds import MAX_BARRIER_BUDGET
from .cli_args import EXIT_OK, Parser, add_debug_argument, int_at_least
from .cli_outputs import BARRIER_FILES, check_destinations, print_intersections, print_written
from .cli_robot import add_robot_arguments, load_robot


def build_barriers_parser() -> argparse.ArgumentParser:
    p = Parser(prog="kinsmooth barriers", description="Compute the barrier map of an arm (Jacobian, "
               "joint-limit and coupled singularities), and where a path crosses it: barriers.png, "
               "barriers.csv, barriers.json.")
    add_robot_arguments(p)
    p.add_argument("--path", help="CSV path file to intersect with the barriers (optional)")
    p.add_argument("--task", help="task kind: xy or xyz (default: from the path, else xy for a planar arm)")
    p.add_argument("--max-held", type=int_at_least(0), help="most joints held at limits at once (default: "
                   "all for up to 3 joints, else 1)")
    p.add_argument("--budget", type=int_at_least(100, "Jacobians", MAX_BARRIER_BUDGET), default=20000,
                   help="Jacobians evaluated per barrier set (default 20000)")
    p.add_argument("--out", required=True, help="folder for barriers.png, barriers.csv, barriers.json")
    add_debug_argument(p)
    return p


def run_barriers(args: argparse.Namespace) -> int:
    """``kinsmooth barriers``: the barrier sets sampled, the path's intersections, the three files."""
    import numpy as np

    from .barrier_map import barrier_map, stationary_task
    from .intersections import path_intersections
    from .path import Path
    from .registry import resolve_example
    from .show.barrier_plot import render_barrier_map
    from .show.json_report import barriers_report
    from .show.outputs import write_outputs
    from .show.plots import pyplot
    from .show.report import barriers_csv, to_json
    from .tasks import make_task

    check_destinations([("--out", args.out, BARRIER_FILES)])
    pyplot()  # a missing matplotlib is reported before the map is computed, not after
    robot = load_robot(args)
    if args.path:
        args.path = resolve_example(args.path)
        path = Path.from_csv(args.path)
        task = make_task(robot, path, args.task)
    else:
        task = stationary_task(robot, args.task)
    print(f"computing the barrier map of {robot.name} ({robot.nv} joints, {task.kind} task) ...",
          file=sys.stderr, flush=True)
    samples = barrier_map(task, max_held=args.max_held, budget=args.budget)
    intersections = path_intersections(task, samples) if args.path else []
    path_points = None
    if args.path:
        ts = np.linspace(task.path.t_start, task.path.t_end, 400)
        path_points = np.array([task.target(t)[0] for t in ts])
    for s in samples:
        print(f"{s.barrier.kind:12s} {s.barrier.label(robot):32s} {len(s.points):6d} points")
    print_intersections(intersections, robot)
    report = barriers_report(robot, task, args.path, samples, intersections)
    png = render_barrier_map(robot, f"Barriers of {robot.name} ({task.kind} task)", task.components, samples,
                             path_points, intersections)
    files = dict(zip(BARRIER_FILES, (png, barriers_csv(robot, samples), to_json(report)), strict=True))
    written = write_outputs(args.out, files, option="--out")
    print_written(written)
    return EXIT_OK

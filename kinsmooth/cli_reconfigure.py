"""``--reconfigure`` on the command line: after the start search, the fewest reconfigurations whose smooth
segments cover the path, printed and written like a run."""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING

from .cli_args import EXIT_NOT_SMOOTH, EXIT_OK
from .cli_outputs import show, show_timing, write_run
from .cli_run import settings
from .cli_timing import time_run, timing_asked

if TYPE_CHECKING:
    from .path import Path
    from .robot import Robot
    from .tasks import Task


def run_reconfigure(args: argparse.Namespace, robot: Robot, path: Path, task: Task, cost, found) -> int:
    """``--reconfigure``: the fewest reconfigurations covering the path, after the start search (and
    its run header)."""
    from .reconfigure import plan_reconfigurations
    from .show.json_report import reconfigure_report

    plan = plan_reconfigurations(
        robot, path, task, cost, found, samples=args.reconfigure_samples, seed=args.seed,
        intersections=found.intersections, progress=None if args.quiet else to_stderr, step=args.step,
        z_correction=not args.no_z_correction, singular_tol=args.singular_tol, limit_tol=args.limit_tol)
    run = plan.trajectory or found.furthest.run
    if not args.quiet:
        print(f"{len(found.feasible)} of {len(found.trials)} candidate starts reached the end of the path; "
              f"reconfigure: {len(plan.intervals)} intervals from {len(plan.points)} sample points "
              f"({plan.tracked_runs} tracked runs)")
        print(plan.table())
    print(("OK: " if plan.covered else "NOT SMOOTH: ") + plan.verdict)
    timed = None
    if plan.covered and not plan.reconfigurations:  # one smooth run: timed as the search's would be
        timed = time_run(args, robot, path, run)
    elif timing_asked(args) and not args.quiet:
        print("no time law: a time law is made for one smooth run, and this plan "
              + (f"stops {_times(len(plan.reconfigurations))} to change posture" if plan.covered
                 else "does not cover the path"))
    if args.out:
        report = reconfigure_report(robot, path, found, plan, settings(args, path), args.seed)
        write_run(args, run, report, timed, segment=plan.segment_of_row if plan.segments else None)
    show_timing(args, timed)
    show(args, robot, path, run, segments=plan.segment_of_row if plan.segments else None)
    return EXIT_OK if plan.covered else EXIT_NOT_SMOOTH


def _times(n: int) -> str:
    return "once" if n == 1 else f"{n} times"


def to_stderr(message: str) -> None:
    """A progress line on stderr, flushed."""
    print(message, file=sys.stderr, flush=True)

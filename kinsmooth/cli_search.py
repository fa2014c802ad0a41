"""The start search on the command line (no ``--start``): its options, the reachability check, the
trials, the chosen run, and the search's printout and verdict."""

from __future__ import annotations

import argparse
import sys
from collections import Counter
from collections.abc import Callable
from typing import TYPE_CHECKING

from .bounds import MAX_CANDIDATES, MAX_CHECKPOINTS
from .cli_args import EXIT_NOT_SMOOTH, EXIT_OK, floats, int_at_least, one_of
from .cli_outputs import RUN_FILES, print_intersections, print_written, show, show_timing, write_run
from .cli_reconfigure import run_reconfigure
from .cli_run import header, print_run, rounded, settings, track_options
from .cli_timing import time_run
from .defaults import (
    COSTS,
    DEFAULT_CANDIDATES,
    DEFAULT_CHECKPOINTS,
    DEFAULT_COST,
    DEFAULT_RECONFIGURE_SAMPLES,
    DEFAULT_REFINE_EVALUATIONS,
)
from .errors import OptionError

if TYPE_CHECKING:
    from .path import Path
    from .robot import Robot
    from .tasks import Task


def search_options_given(args: argparse.Namespace) -> list[str]:
    """The start-search options ``args`` sets to other than their defaults (they do not apply with
    ``--start``), in the order of ``--help``; ``--jobs`` is not one of them (it never changes a result, and
    a run from a start takes one process)."""
    probe = argparse.ArgumentParser(add_help=False)
    add_search_arguments(probe)
    return [a.option_strings[0] for a in probe._actions
            if a.dest != "jobs" and getattr(args, a.dest, a.default) != a.default]


def add_search_arguments(g: argparse._ArgumentGroup | argparse.ArgumentParser) -> None:
    g.add_argument("--candidates", type=int_at_least(1, "candidate starts", MAX_CANDIDATES),
                   default=DEFAULT_CANDIDATES,
                   help=f"number of IK candidate starts (default {DEFAULT_CANDIDATES})")
    g.add_argument("--seed", type=int_at_least(0, "seed of the random IK seeds"), default=0,
                   help="seed of the random IK seeds (default 0)")
    g.add_argument("--cost", type=one_of(COSTS, "cost"), default=DEFAULT_COST,
                   metavar="{" + ",".join(COSTS) + "}", help=f"cost of a run (default {DEFAULT_COST})")
    g.add_argument("--checkpoints", type=int_at_least(2, "both path ends count", MAX_CHECKPOINTS),
                   default=DEFAULT_CHECKPOINTS,
                   help=f"K of the checkpoints cost (default {DEFAULT_CHECKPOINTS})")
    g.add_argument("--neutral", help="neutral posture q_N of the cost, comma-separated [rad or m] "
                   "(default: mid-range of the joint limits)")
    g.add_argument("--jobs", type=int_at_least(1, "processes"), default=None,
                   help="processes tracking the trials (and, on a redundant task, solving the IK seeds), "
                   "this one included (default: the number of cores when there is enough work to gain, else "
                   "1; the results do not depend on it)")
    g.add_argument("--refine-evaluations", type=int_at_least(0, "tracked runs"),
                   default=DEFAULT_REFINE_EVALUATIONS,
                   help="tracked runs at the run's step the refinement over the self-motion manifold may "
                   "spend, beyond its screening at a coarser step (0: do not "
                   f"refine; default {DEFAULT_REFINE_EVALUATIONS})")
    g.add_argument("--also-try", action="append", default=[], metavar="Q",
                   help="also track this start, comma-separated joint coordinates (repeatable)")
    g.add_argument("--compare-at", type=float, action="append", default=[], metavar="T",
                   help="also compare the configurations at path parameter T (repeatable)")
    g.add_argument("--reconfigure", nargs="?", const="auto", choices=("auto", "always"),
                   help="when no start is smooth (auto, the default of the flag) or always: plan the fewest "
                   "reconfigurations (stops to change posture) whose smooth segments cover the path")
    g.add_argument("--reconfigure-samples", type=int_at_least(1, "IK samples", MAX_CANDIDATES),
                   default=DEFAULT_RECONFIGURE_SAMPLES, metavar="N",
                   help=f"IK samples per sample point of --reconfigure (default "
                   f"{DEFAULT_RECONFIGURE_SAMPLES})")
    g.add_argument("--barrier-check", choices=("auto", "on", "off"), default="auto",
                   help="find where the path crosses non-crossable barriers and reject trials arriving there "
                   "in the barrier's singular configuration (paper Eq. 15); auto: on for planar (xy) tasks "
                   "where the barrier map is cheap: in closed form, or for up to 3 joints (default auto)")


def run_search(args: argparse.Namespace, robot: Robot, path: Path, task: Task) -> int:
    """Search for the start (no ``--start``): reachability, trials, chosen run (and with ``--trace`` the
    trials table, the trace and the Table-6 comparison)."""
    from .costs import make_cost
    from .reachability import check_reachability
    from .search import search
    from .show.json_report import search_report
    from .show.search_report import ProgressBar
    from .show.text import describe, trial_message

    neutral = floats(args.neutral, "--neutral") if args.neutral is not None else None
    if neutral is not None and len(neutral) != robot.nv:
        raise OptionError(f"--neutral takes {robot.nv} numbers, one per joint "
                          f"({', '.join(robot.joint_names)}), got {len(neutral)}")
    cost = make_cost(args.cost, robot, neutral, args.checkpoints)
    if args.cost == "clearance" and not args.barriers:
        raise OptionError("--cost clearance ranks runs by their distance to collisions: give --scene or "
                          "--self-collision (for an arm with collision geometry)")
    extra = [floats(q, "--also-try") for q in args.also_try]
    outside = [t for t in args.compare_at if not min(path.t_start, path.t_end) <= t <= max(path.t_start,
                                                                                             path.t_end)]
    if outside:
        raise OptionError(f"--compare-at {outside[0]:g} is outside the path's t = {path.t_start:g} to "
                          f"{path.t_end:g}")
    announce = _header_once(args, robot, path, task)
    if len(path.t) > ANNOUNCED_WAYPOINTS and not args.quiet:  # some 0.2 ms a waypoint
        announce()
        print(f"checking that each of the {len(path.t)} waypoints has an IK solution ...", file=sys.stderr,
              flush=True)
    waypoint = check_reachability(robot, path, task, seed=args.seed)
    if waypoint is not None and waypoint.index > 0:  # the first point: the search's UnreachableStart
        announce()
        return _unreachable(args, robot, path, waypoint)
    intersections = _barrier_intersections(task, args.barrier_check, args.quiet, announce)
    result = search(robot, path, task=task, cost=cost, candidates=args.candidates, seed=args.seed,
                    extra_starts=extra, jobs=args.jobs, refine_evaluations=args.refine_evaluations,
                    intersections=intersections, progress=ProgressBar(lines=not args.quiet),
                    redundancy=args.redundancy, options=track_options(args))
    announce()
    if args.reconfigure and (result.chosen is None or args.reconfigure == "always"):
        return run_reconfigure(args, robot, path, task, cost, result)
    chosen = result.chosen or result.furthest
    run = chosen.run
    if not args.quiet:
        _print_search(args, robot, path, result)
    if result.chosen is None:
        print(f"NOT SMOOTH: none of the {_starts(result)} candidate starts tracks the whole path; the "
              f"furthest, trial #{chosen.index} from {rounded(run.joints[0], 4)}, "
              f"{trial_message(chosen, robot)}{_tried(result)}")
    else:
        print(f"OK: start {rounded(run.joints[0], 6)} (cost {result.chosen.cost:.6g}) "
              f"{describe(run, robot)}")
    timed = time_run(args, robot, path, run if result.chosen is not None else None)
    if args.out:
        write_run(args, run, search_report(robot, path, result, settings(args, path), args.seed), timed)
    show_timing(args, timed)
    failed = [tr.run for tr in result.trials if not tr.reached] if args.replay_trials else []
    show(args, robot, path, run, failed, [i.point for i in result.intersections])
    return EXIT_OK if result.chosen is not None else EXIT_NOT_SMOOTH


def _unreachable(args: argparse.Namespace, robot: Robot, path: Path, waypoint) -> int:
    """The verdict for a path with a waypoint out of reach (exit 1), and ``report.json`` with ``--out``."""
    from .show.json_report import unreachable_report
    from .show.outputs import write_outputs
    from .show.report import to_json

    print(f"NOT SMOOTH: {waypoint.message}; closest configuration {rounded(waypoint.closest, 4)}")
    if args.out:
        report = unreachable_report(robot, path, waypoint, args.step)
        written = write_outputs(args.out, {"report.json": to_json(report)}, option="--out",
                                replaces=RUN_FILES)
        print_written(written, args.quiet)
    return EXIT_NOT_SMOOTH


def _print_search(args: argparse.Namespace, robot: Robot, path: Path, result) -> None:
    """The search's printout before its verdict: compact, or with ``--trace`` every table."""
    from .show.search_report import comparison_table, trials_table

    chosen = result.chosen or result.furthest
    run = chosen.run
    print(f"search: {_starts(result)} candidate starts at the first point "
          f"{'(' + ', '.join(f'{v:.4f}' for v in result.point) + ')'}, cost {result.cost.describe()}")
    if result.sampling is not None:
        print(result.sampling.describe())
    if args.trace:
        print(trials_table(result))
    outcomes = Counter(tr.status for tr in result.trials if not tr.reached)
    others = ", ".join(f"{n} {k}" for k, n in outcomes.most_common())
    print(f"{len(result.feasible)} of {len(result.trials)} trials reached the end of the path"
          + (f" (others: {others})" if others else ""))
    if result.chosen is None:
        print(f"furthest trial #{chosen.index}, start {rounded(run.joints[0], 4)}:")
    else:
        ref = result.refinement
        if ref is not None and ref.dim == 0:
            print("no refinement: the task is not redundant, so the IK branches are isolated points and the "
                  "best sampled start is kept")
        elif ref is not None:
            print(f"refinement over the {ref.dim}-D self-motion manifold ({ref.evaluations} tracked runs, "
                  f"{ref.screened} screened at a coarser step): "
                  f"cost {ref.initial_cost:.6f} -> {result.chosen.cost:.6f}"
                  + ("" if ref.improved else " (no cheaper feasible start found; keeping the best sampled)"))
        print(f"chosen start: {rounded(run.joints[0], 6)} ({result.chosen.origin}"
              + (f", redundancy {result.chosen.redundancy}" if result.chosen.redundancy != "min-norm" else "")
              + f"), cost {result.chosen.cost:.6f}")
    print_run(args, run)
    if args.trace and result.chosen is not None:
        print("comparison (paper Table 6):")
        print(comparison_table(result, getattr(result.cost, "neutral", robot.neutral_coordinates()),
                               at=args.compare_at))


def _starts(result) -> int:
    """Number of distinct starts of a search (each is tried once per redundancy resolution)."""
    return len({tuple(tr.q0) for tr in result.trials})


def _tried(result) -> str:
    """`` (starts tried with min-norm, limits)`` when other resolutions than the paper's flow were tried."""
    names = list(dict.fromkeys(tr.redundancy for tr in result.trials))
    return "" if names == ["min-norm"] else f" (starts tried with {', '.join(names)})"


def _header_once(args: argparse.Namespace, robot: Robot, path: Path, task: Task) -> Callable[[], None]:
    """A function printing the run header (unless ``--quiet``) the first time it is called, so that it
    comes before the search's first printout, and nothing after."""
    printed = []

    def once() -> None:
        if not printed and not args.quiet:
            print(header(args, robot, path, task.kind))
        printed.append(True)

    return once


#: A path of more waypoints than this has its reachability check announced (a second or more).
ANNOUNCED_WAYPOINTS = 5000

#: With ``--barrier-check auto``, a barrier map without a closed form is sampled for arms of up to this
#: many joints (about a second: 2 s for 4 joints, minutes for 20).
AUTO_SAMPLED_JOINTS = 3


def _barrier_intersections(task: Task, mode: str, quiet: bool,
                           announce: Callable[[], None]) -> Callable[[], list]:
    """Path-barrier intersections for the search's Eq. 15 test (``mode``: auto, on or off), computed when
    the search asks for them (once its candidates are found), after ``announce`` (the run header). With
    ``auto`` the map is computed where it is cheap: in closed form, or sampled for up to
    :data:`AUTO_SAMPLED_JOINTS` joints; else a note says the check is off."""
    def compute() -> list:
        announce()
        if mode == "off" or (mode == "auto" and task.kind != "xy"):
            return []
        from .barrier_map import barrier_map, closed_form_map

        samples = None if mode == "on" else closed_form_map(task)
        sampled = samples is None and (mode == "on" or task.robot.nv <= AUTO_SAMPLED_JOINTS)
        if samples is None and not sampled:  # the note even with --quiet: the verdicts below are without it
            print(f"kinsmooth: no Eq. 15 check: the barrier map of this {task.robot.nv}-joint arm has no "
                  "closed form, and sampling it can take minutes (--barrier-check on samples it)",
                  file=sys.stderr)
            return []
        from .intersections import path_intersections

        if not quiet:  # before the sampling, the slow part
            print("computing the barrier map and its intersections with the path ...", file=sys.stderr,
                  flush=True)
        if sampled:
            samples = barrier_map(task)
        intersections = path_intersections(task, samples)
        if not quiet:
            print_intersections(intersections, task.robot)
        return intersections

    return compute

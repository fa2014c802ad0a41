"""The ``kinsmooth`` command line.

Without ``--start`` it searches for the start: IK candidates at the first path point are tracked, the
cheapest that reaches the end is refined and reported (:mod:`kinsmooth.search`).

With ``--reconfigure`` it plans, when no start is smooth, the fewest reconfigurations whose smooth segments
cover the path (:mod:`kinsmooth.reconfigure`).

Exit status: 0 when the path is tracked to its end (or covered, with ``--reconfigure``), 1 when the run
stops early or, in a search, when no candidate reaches the end (the verdict says why), 2 for bad input
(one line on stderr, no traceback, no output file written), 3 for an internal error (a bug: the
traceback with ``--debug`` or ``KINSMOOTH_DEBUG=1``), 130 when interrupted (Ctrl-C).
"""

from __future__ import annotations

import argparse
import math
import os
import re
import sys
import time
import traceback
from collections import Counter
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

from . import __version__
from .bounds import check_step_count
from .cli_args import int_at_least, non_negative_float, one_of, port, positive_float
from .defaults import (
    COSTS,
    DEFAULT_BLEND,
    DEFAULT_CANDIDATES,
    DEFAULT_CHECKPOINTS,
    DEFAULT_COST,
    DEFAULT_LIMIT_TOL,
    DEFAULT_MAX_DISPLACEMENT,
    DEFAULT_MAX_ROTATION_DEG,
    DEFAULT_MIN_MARGIN,
    DEFAULT_RATE,
    DEFAULT_REFINE_EVALUATIONS,
    DEFAULT_SINGULAR_TOL,
    INTERPOLATIONS,
    TASK_KINDS,
    TOOL_AXES,
)
from .errors import InputError, OptionError

if TYPE_CHECKING:
    import numpy as np

    from .path import Path
    from .robot import Robot
    from .tasks import Task
    from .timing import TimedTrajectory
    from .tracker import TrackResult

# The numerics (NumPy, SciPy, Pinocchio) and the outputs are imported by the commands that use them, so
# that --help and 'kinsmooth robots' start fast.

#: The files of --out for a run, of --plots, and of --out for 'kinsmooth barriers'.
RUN_FILES = ("trajectory.csv", "report.json", "timed.csv")
PLOT_FILES = ("joints.png", "monitors.png", "snapshots.png", "timing.png")
BARRIER_FILES = ("barriers.png", "barriers.csv", "barriers.json")
EXIT_OK, EXIT_NOT_SMOOTH, EXIT_INPUT, EXIT_INTERNAL, EXIT_INTERRUPTED = 0, 1, 2, 3, 130


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line and raise :class:`OptionError`."""

    def error(self, message: str):
        raise OptionError(re.sub(r"^argument ([^:]+): ", r"\1: ", message))


def _floats(text: str, option: str) -> list[float]:
    try:
        values = [float(v) for v in text.replace(" ", "").split(",") if v != ""]
    except ValueError:
        raise OptionError(f"{option} takes comma-separated numbers, got '{text}'") from None
    if not values or not all(math.isfinite(v) for v in values):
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
                "serial arm: track the path from a start configuration without switching IK solution, or "
                "search the best start (without --start).",
                epilog="Other commands: 'kinsmooth robots' lists the example-robot-data arms; 'kinsmooth "
                "barriers --help' maps an arm's barriers. Exit status: 0 tracked to the end (or covered with "
                "--reconfigure), 1 not, 2 bad input, 3 internal error, 130 "
                "interrupted.")
    p.add_argument("--version", action="version", version=f"kinsmooth {__version__}")
    _add_robot_arguments(p)
    p.add_argument("--path", required=True, help="CSV path file: header t,x,y[,z][,qx,qy,qz,qw | "
                   "roll,pitch,yaw | ax,ay,az]; t strictly monotonic")
    p.add_argument("--task", metavar="{" + ",".join(TASK_KINDS) + "}",
                   help="task kind (default: from the path's columns)")
    p.add_argument("--tool-axis", default="z", help=f"axis of the end-effector frame held by the axis task: "
                   f"{', '.join(TOOL_AXES)} (default z)")
    p.add_argument("--start", help="start joint coordinates, comma-separated [rad or m]; without it, "
                   "search for the best start")
    p.add_argument("--step", type=positive_float,
                   help="step |h| in path-parameter units (default: from the path's speed, at most "
                   f"{DEFAULT_MAX_DISPLACEMENT * 1e3:g} mm and {DEFAULT_MAX_ROTATION_DEG:g} deg of "
                   "end-effector motion per step; the paper's tables use --step 0.0005)")
    p.add_argument("--interp", type=one_of(INTERPOLATIONS, "interpolation"), default="spline",
                   metavar="{" + ",".join(INTERPOLATIONS) + "}",
                   help="interpolation of the waypoints: spline (C2 cubic) or linear (straight segments with "
                   "parabolic C1 corner blends, see --blend; the orientation keeps its rotation spline) "
                   "(default spline)")
    p.add_argument("--blend", type=positive_float, default=DEFAULT_BLEND,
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
    p.add_argument("--every", type=int_at_least(1), default=50,
                   help="show every N-th step in the trace table")
    p.add_argument("--out", help="folder for trajectory.csv and report.json (and timed.csv with a time law)")
    p.add_argument("--quiet", action="store_true", help="print only the verdict")
    p.add_argument("--trace", action="store_true", help="also print the full trace table of the run (the "
                   "paper's Tables 1-2) and, in a search, the trials and the Table-6 comparison")
    _add_collision_arguments(p.add_argument_group("collision (on with any of these options)"))
    _add_search_arguments(p.add_argument_group("start search (without --start)"))
    _add_redundancy_arguments(p.add_argument_group("redundancy resolution (redundant tasks)"))
    _add_timing_arguments(p.add_argument_group("time law (timed.csv; any of these flags asks for it)"))
    p.add_argument("--plots", metavar="DIR", help="write joints.png, monitors.png, snapshots.png (and "
                   "timing.png with a time law) into DIR")
    p.add_argument("--html", metavar="FILE", help="write a self-contained HTML replay (opens offline)")
    p.add_argument("--replay", action="store_true",
                   help="serve a live MeshCat replay until Ctrl-C (on --host, default 127.0.0.1)")
    p.add_argument("--replay-trials", action="store_true",
                   help="also show the failed trials of the start search in the replay and plots")
    p.add_argument("--port", type=port, help="HTTP port of the live replay (default: first free from 7000)")
    p.add_argument("--host", default="127.0.0.1", help="address the live replay's servers listen on "
                   "(default 127.0.0.1, this machine only; 0.0.0.0 opens them to the network)")
    _add_debug_argument(p)
    return p


def _add_debug_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument("--debug", action="store_true", help="print the traceback of an internal error "
                   "(also with the environment variable KINSMOOTH_DEBUG=1)")


def _add_robot_arguments(p: argparse.ArgumentParser) -> None:
    arm = p.add_mutually_exclusive_group(required=True)
    arm.add_argument("--urdf", help="URDF file of the arm")
    arm.add_argument("--robot", help="an example-robot-data arm by name (list them: kinsmooth robots)")
    p.add_argument("--frame", help="end-effector frame (default: the registry's, or the tip of the chain)")
    p.add_argument("--lock", help="fix joints at values, e.g. right_s0=0.5,head_pan=0 [rad or m]: joints off "
                   "the chain (default: neutral), or on it (then fixed, like a URDF edit)")


# -- collision (issue 14) ---------------------------------------------------------------------------
def _add_collision_arguments(g: argparse._ArgumentGroup) -> None:
    g.add_argument("--scene", metavar="FILE", help="YAML file of obstacles (obstacles: a list of box, "
                   "sphere, cylinder or mesh with x, y, z [m], roll, pitch, yaw [rad]); stop where the arm "
                   "meets one")
    g.add_argument("--srdf", metavar="FILE", help="SRDF whose disable_collisions link pairs are not checked "
                   "(default: the registry's for a --robot arm)")
    g.add_argument("--clearance", type=non_negative_float, metavar="D",
                   help="stop where the smallest distance between checked bodies drops to D [m] (default 0: "
                   "contact)")
    g.add_argument("--self-collision", action="store_true",
                   help="check the arm against itself (also on with --scene, --srdf or --clearance)")


def _collision_barriers(args: argparse.Namespace, robot: Robot) -> tuple:
    """The collision barrier asked for by ``--scene``, ``--srdf``, ``--clearance``, ``--self-collision``
    (empty when none is given or nothing can collide); its notes go to stderr."""
    if not (args.scene or args.srdf or args.clearance is not None or args.self_collision):
        return ()
    clearance = 0.0 if args.clearance is None else args.clearance
    from .collision import CollisionBarrier
    from .scene import load_scene

    scene = load_scene(args.scene) if args.scene else None
    barrier = CollisionBarrier(robot, scene, srdf=args.srdf, clearance=clearance)  # default: registry's
    for note in barrier.notes:
        print(f"kinsmooth: {note}", file=sys.stderr)
    if not args.quiet and barrier.active:
        print(f"collision: {_count(len(barrier.pairs), 'body pair')} checked"
              + (f" ({_count(len(scene.obstacles), 'obstacle')} from {scene.source})" if scene else "")
              + (f", SRDF {barrier.srdf}" if barrier.srdf else "") + f", clearance {clearance:g} m")
    return (barrier,) if barrier.active else ()


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}" + ("" if n == 1 else "s")


def _collision_settings(args: argparse.Namespace) -> dict:
    """``collision`` in report.json: the scene, SRDF, clearance and pairs checked (``None``: off)."""
    barrier = next((b for b in args.barriers if b.kind == "collision"), None)
    if barrier is None:
        return {"collision": None}
    return {"collision": {"scene": barrier.scene.source if barrier.scene else None, "srdf": barrier.srdf,
                          "clearance": barrier.clearance, "pairs": [list(p) for p in barrier.pairs]}}


def _rounded(values: np.ndarray, digits: int) -> list[float]:
    """Values rounded for printing, without negative zeros."""
    import numpy as np

    return (np.round(values, digits) + 0.0).tolist()


def _tolerances(args: argparse.Namespace) -> dict:
    """The tracker's barrier tolerances from ``--singular-tol`` and ``--limit-tol``."""
    return {"singular_tol": args.singular_tol, "limit_tol": args.limit_tol, "min_margin": args.min_margin,
            "min_margin_prismatic": args.min_margin / 10}


def _load_robot(args: argparse.Namespace) -> Robot:
    """The arm named by ``--urdf`` or ``--robot``, with ``--frame`` and ``--lock``."""
    from .registry import load_robot, resolve_example
    from .robot import Robot

    locked = _locks(args.lock) if args.lock else None
    if args.robot:
        return load_robot(args.robot, frame=args.frame, locked=locked)
    return Robot.from_urdf(resolve_example(args.urdf), frame=args.frame, locked=locked)


def _add_search_arguments(g: argparse._ArgumentGroup) -> None:
    g.add_argument("--candidates", type=int_at_least(1, "candidate starts"), default=DEFAULT_CANDIDATES,
                   help=f"number of IK candidate starts (default {DEFAULT_CANDIDATES})")
    g.add_argument("--seed", type=int, default=0, help="seed of the random IK seeds (default 0)")
    g.add_argument("--cost", type=one_of(COSTS, "cost"), default=DEFAULT_COST,
                   metavar="{" + ",".join(COSTS) + "}", help=f"cost of a run (default {DEFAULT_COST})")
    g.add_argument("--checkpoints", type=int_at_least(2, "both path ends count"), default=DEFAULT_CHECKPOINTS,
                   help=f"K of the checkpoints cost (default {DEFAULT_CHECKPOINTS})")
    g.add_argument("--neutral", help="neutral posture q_N of the cost, comma-separated [rad or m] "
                   "(default: mid-range of the joint limits)")
    g.add_argument("--jobs", type=int_at_least(1, "worker processes"), default=None,
                   help="worker processes for the trials (default: the number of cores when there are enough "
                   "distinct runs to gain, else 1; the results do not depend on it)")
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
    g.add_argument("--reconfigure-samples", type=int_at_least(1, "IK samples"), default=8, metavar="N",
                   help="IK samples per sample point of --reconfigure (default 8)")
    g.add_argument("--barrier-check", choices=("auto", "on", "off"), default="auto",
                   help="find where the path crosses non-crossable barriers and reject trials arriving there "
                   "in the barrier's singular configuration (paper Eq. 15); auto: on for planar (xy) tasks, "
                   "whose barrier map is cheap and complete (default auto)")


def _add_redundancy_arguments(g: argparse._ArgumentGroup) -> None:
    g.add_argument("--redundancy", action="append", metavar="SPEC", type=_redundancy_spec,
                   help="self-motion added in the task's null space: min-norm (the paper's flow), limits, "
                        "barrier, manipulability, or a weighted sum such as limits=1,manipulability=0.5 "
                        "(weights multiply the default gains); repeat it to try every start with each "
                        "(default: min-norm, and limits from the same starts if no min-norm trial "
                        "reaches the end of a redundant task)")


def _redundancy_spec(text: str) -> str:
    """A ``--redundancy`` spec, checked (:func:`kinsmooth.redundancy.parse_spec`)."""
    from .redundancy import parse_spec

    try:
        parse_spec(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None
    return text


def _self_motion(args: argparse.Namespace, robot: Robot, path: Path, task: Task):
    """The one ``--redundancy`` resolution of a run with ``--start`` (``None``: min-norm)."""
    from .redundancy import make_self_motion

    specs = args.redundancy or [None]
    if len(specs) > 1:
        raise OptionError("--redundancy is given more than once; with --start a single resolution is tracked")
    return make_self_motion(specs[0], robot, task.kind, abs(path.t_end - path.t_start))


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    argv = _attach_negative_values(list(sys.argv[1:] if argv is None else argv))
    try:
        if argv[:1] == ["robots"]:
            return _robots(argv[1:])
        if argv[:1] == ["barriers"]:
            return _run_barriers(build_barriers_parser().parse_args(argv[1:]))
        return _run(build_parser().parse_args(argv))
    except InputError as exc:
        print(f"kinsmooth: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except OSError as exc:
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"kinsmooth: error: cannot write {where}{exc.strerror or exc}", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        print("kinsmooth: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as exc:  # a bug, not a verdict: never exit 1 (NOT SMOOTH) for it
        debug = "--debug" in argv or os.environ.get("KINSMOOTH_DEBUG", "") not in ("", "0")
        return _internal_error(exc, debug)


def _internal_error(exc: Exception, debug: bool) -> int:
    """Report an unexpected exception: one line and a hint, the traceback if ``debug``; exit 3."""
    if debug:
        traceback.print_exception(exc)
    first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
    hint = "" if debug else " (rerun with --debug or KINSMOOTH_DEBUG=1 for the traceback)"
    print(f"kinsmooth: internal error: {type(exc).__name__}: {first}\nthis is a bug in kinsmooth; please "
          f"report it with the command line and the input files{hint}", file=sys.stderr)
    return EXIT_INTERNAL


#: Options whose value is a list of numbers that may start with a minus sign.
_NUMBER_LIST_OPTIONS = ("--start", "--neutral", "--also-try", "--max-joint-acc")


def _attach_negative_values(argv: list[str]) -> list[str]:
    """``--start -0.5,1`` -> ``--start=-0.5,1``: argparse would read ``-0.5,1`` as an option."""
    out = []
    for arg in argv:
        if out and out[-1] in _NUMBER_LIST_OPTIONS and re.match(r"-[\d.]", arg):
            out[-1] = f"{out[-1]}={arg}"
        else:
            out.append(arg)
    return out


def _robots(argv: Sequence[str]) -> int:
    """``kinsmooth robots``: the registry arms with their DOF and default frame."""
    if argv:
        raise OptionError(f"'kinsmooth robots' takes no arguments, got {' '.join(argv)}")
    from .registry import registry

    print(f"{'name':<14} {'dof':>3}  {'frame':<24} description")
    for name, entry in registry().items():
        print(f"{name:<14} {entry.dof:>3}  {entry.frame:<24} {entry.description}")
    return EXIT_OK


def _check_destinations(folders: Sequence[tuple[str, str | None, Sequence[str]]] = (),
                        files: Sequence[tuple[str, str | None]] = ()) -> None:
    """Refuse output destinations that cannot be written (or would replace a non-regular file), before any
    work is done; ``folders``: (option, folder, names of the files written there)."""
    from .show.outputs import check_file, check_folder

    for option, folder, names in folders:
        if folder:
            check_folder(option, folder, names)
    for option, file in files:
        if file:
            check_file(option, file)


def _run(args: argparse.Namespace) -> int:
    from .path import Path
    from .redundancy import name_of
    from .registry import resolve_example
    from .show.json_report import run_report
    from .show.report import run_summary, trace_table
    from .show.text import describe
    from .tasks import make_task
    from .tracker import track

    _check_destinations([("--out", args.out, RUN_FILES), ("--plots", args.plots, PLOT_FILES)],
                        [("--html", args.html)])
    if args.reconfigure and args.start is not None:
        raise OptionError("--reconfigure plans from the start search; it does not apply with --start")
    if args.plots:
        from .show.plots import pyplot
        pyplot()  # a missing matplotlib is reported before the run, not after
    args.path = resolve_example(args.path)
    robot = _load_robot(args)
    path = Path.from_csv(args.path)
    if args.interp != "spline":
        path = path.with_interpolation(args.interp, args.blend)
    if args.html or args.replay:
        from .show.replay import check_meshes
        check_meshes(robot)  # a missing or escaping mesh is reported before the run, not after
    task = make_task(robot, path, args.task, tool_axis=args.tool_axis)
    _check_timing(args, robot)
    args.barriers = _collision_barriers(args, robot)
    args.step_given = args.step is not None
    args.step = args.step if args.step_given else path.default_step()
    check_step_count(path.t_start, path.t_end, args.step)
    if args.start is None:
        return _run_search(args, robot, path, task)
    start = _floats(args.start, "--start")
    from .options import TrackOptions

    motion = _self_motion(args, robot, path, task)
    result = track(robot, path, start, task=task, options=TrackOptions(
        step=args.step, z_correction=not args.no_z_correction, self_motion=motion, barriers=args.barriers,
        **_tolerances(args)))
    if not args.quiet:
        print(_header(args, robot, path, result))
        print(trace_table(result, every=args.every) if args.trace else run_summary(result))
        print(f"max constraint residual after a step: {result.max_residual:.3g}")
    print(("OK: " if result.reached else "NOT SMOOTH: ") + describe(result, robot))
    timed = _time_run(args, robot, path, result)
    if args.out:
        settings = {**_settings(args, path), "redundancy": name_of(motion)}
        _write_run(args, result, run_report(robot, path, result, settings), timed)
    _show_timing(args, timed)
    _show(args, robot, path, result)
    return EXIT_OK if result.reached else EXIT_NOT_SMOOTH


def _header(args: argparse.Namespace, robot: Robot, path: Path, run: TrackResult) -> str:
    """The first lines of a run's printout: arm, path, task, step (and how it was chosen), interpolation."""
    import numpy as np

    steps = int(np.ceil(abs(path.t_end - path.t_start) / args.step - 1e-9))
    how = "--step"
    if not args.step_given:
        linear, angular = path.speeds()
        how = (f"default: at most {DEFAULT_MAX_DISPLACEMENT * 1e3:g} mm and "
               f"{DEFAULT_MAX_ROTATION_DEG:g} deg per step at the path's top speeds {linear:.4g} m "
               f"and {angular:.4g} rad per unit of t")
    return (f"robot {robot.name} ({robot.nv} joints, frame '{robot.frame_name}'), path {path.source} "
            f"(t = {path.t_start:g} to {path.t_end:g}, {len(path.t)} waypoints), task {run.task}\n"
            f"step h = {args.step * path.direction:.6g} ({how}), {steps} steps per run\n"
            f"interpolation {path.interp}: largest deviation from the waypoint polyline "
            f"{path.polyline_deviation() * 1e3:.3f} mm")


def _settings(args: argparse.Namespace, path: Path) -> dict:
    """The run settings ``report.json`` records."""
    return {"step": args.step, "interp": path.interp, "z_correction": not args.no_z_correction,
            **_collision_settings(args)}


def _write_run(args: argparse.Namespace, run: TrackResult, report: dict,
               timed: TimedTrajectory | None = None, segment: np.ndarray | None = None) -> None:
    """Write ``trajectory.csv`` (the run) and ``report.json`` to ``--out``, and with a time law
    ``timed.csv`` (and the report's ``timing`` block)."""
    from .show.outputs import write_outputs
    from .show.report import to_json, trajectory_csv

    files = {"trajectory.csv": trajectory_csv(run, segment)}
    if _timing_asked(args):
        report["timing"] = timed.to_dict() if timed is not None else None
    if timed is not None:
        files["timed.csv"] = timed.csv()
    written = write_outputs(args.out, {**files, "report.json": to_json(report)}, option="--out",
                            replaces=RUN_FILES)
    if not args.quiet:
        print("wrote " + ", ".join(str(w) for w in written))


def _run_search(args: argparse.Namespace, robot: Robot, path: Path, task: Task) -> int:
    """Search for the start (no ``--start``): reachability, trials, chosen run (and with ``--trace`` the
    trials table, the trace and the Table-6 comparison)."""
    from .costs import make_cost
    from .options import TrackOptions
    from .reachability import check_reachability
    from .search import search
    from .show.json_report import search_report
    from .show.search_report import ProgressBar
    from .show.text import describe, trial_message

    neutral = _floats(args.neutral, "--neutral") if args.neutral is not None else None
    if neutral is not None and len(neutral) != robot.nv:
        raise OptionError(f"--neutral takes {robot.nv} numbers, one per joint "
                          f"({', '.join(robot.joint_names)}), got {len(neutral)}")
    cost = make_cost(args.cost, robot, neutral, args.checkpoints)
    if args.cost == "clearance" and not args.barriers:
        raise OptionError("--cost clearance ranks runs by their distance to collisions: give --scene or "
                          "--self-collision (for an arm with collision geometry)")
    extra = [_floats(q, "--also-try") for q in args.also_try]
    waypoint = check_reachability(robot, path, task, seed=args.seed)
    if waypoint is not None and waypoint.index > 0:  # the first point: the search's UnreachableStart
        return _unreachable(args, robot, path, waypoint)
    intersections = _barrier_intersections(task, args.barrier_check, args.quiet)
    result = search(robot, path, task=task, cost=cost, candidates=args.candidates, seed=args.seed,
                    extra_starts=extra, jobs=args.jobs, refine_evaluations=args.refine_evaluations,
                    intersections=intersections, progress=ProgressBar(), redundancy=args.redundancy,
                    options=TrackOptions(step=args.step, z_correction=not args.no_z_correction,
                                         barriers=args.barriers, **_tolerances(args)))
    if args.reconfigure and (result.chosen is None or args.reconfigure == "always"):
        return _run_reconfigure(args, robot, path, task, cost, result)
    chosen = result.chosen or result.furthest
    run = chosen.run
    if not args.quiet:
        _print_search(args, robot, path, result)
    if result.chosen is None:
        print(f"NOT SMOOTH: none of the {_starts(result)} candidate starts tracks the whole path; the "
              f"furthest, #{chosen.index} from {_rounded(run.joints[0], 4)}, {trial_message(chosen, robot)}"
              f"{_tried(result)}")
    else:
        print(f"OK: start {_rounded(run.joints[0], 6)} (cost {result.chosen.cost:.6g}) "
              f"{describe(run, robot)}")
    timed = _time_run(args, robot, path, run if result.chosen is not None else None)
    if args.out:
        _write_run(args, run, search_report(robot, path, result, _settings(args, path), args.seed), timed)
    _show_timing(args, timed)
    failed = [tr.run for tr in result.trials if not tr.reached] if args.replay_trials else []
    _show(args, robot, path, run, failed, [i.point for i in result.intersections])
    return EXIT_OK if result.chosen is not None else EXIT_NOT_SMOOTH


def _unreachable(args: argparse.Namespace, robot: Robot, path: Path, waypoint) -> int:
    """The verdict for a path with a waypoint out of reach (exit 1), and ``report.json`` with ``--out``."""
    from .show.outputs import write_outputs
    from .show.report import to_json

    print(f"NOT SMOOTH: {waypoint.message}; closest configuration {_rounded(waypoint.closest, 4)}")
    if args.out:
        report = {"robot": robot.name, "urdf": robot.source, "frame": robot.frame_name, "path": path.source,
                  "step": args.step, "joint_names": robot.joint_names, "status": "unreachable",
                  "message": waypoint.message, "waypoint": waypoint.to_dict()}
        written = write_outputs(args.out, {"report.json": to_json(report)}, option="--out",
                                replaces=RUN_FILES)
        if not args.quiet:
            print("wrote " + ", ".join(str(w) for w in written))
    return EXIT_NOT_SMOOTH


def _print_search(args: argparse.Namespace, robot: Robot, path: Path, result) -> None:
    """The search's printout before its verdict: compact, or with ``--trace`` every table."""

    from .show.report import run_summary, trace_table
    from .show.search_report import comparison_table, trials_table

    chosen = result.chosen or result.furthest
    run = chosen.run
    print(_header(args, robot, path, run))
    print(f"search: {_starts(result)} candidate starts at the first point "
          f"{'(' + ', '.join(f'{v:.4f}' for v in result.point) + ')'}, cost {result.cost.describe()}"
          + (f" ({_count(result.rejected, 'IK start')} in collision left out)" if result.rejected else ""))
    if result.sampling is not None:
        print(result.sampling.describe())
    if args.trace:
        print(trials_table(result))
    outcomes = Counter(tr.status for tr in result.trials if not tr.reached)
    others = ", ".join(f"{n} {k}" for k, n in outcomes.most_common())
    print(f"{len(result.feasible)} of {len(result.trials)} trials reached the end of the path"
          + (f" (others: {others})" if others else ""))
    if result.chosen is None:
        print(f"furthest trial #{chosen.index}, start {_rounded(run.joints[0], 4)}:")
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
        print(f"chosen start: {_rounded(run.joints[0], 6)} ({result.chosen.origin}"
              + (f", redundancy {result.chosen.redundancy}" if result.chosen.redundancy != "min-norm" else "")
              + f"), cost {result.chosen.cost:.6f}")
    print(trace_table(run, every=args.every) if args.trace else run_summary(run))
    print(f"max constraint residual after a step: {run.max_residual:.3g}")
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


def _add_timing_arguments(g: argparse._ArgumentGroup) -> None:
    g.add_argument("--rate", type=positive_float, metavar="HZ",
                   help=f"time the planned run from rest to rest and write timed.csv sampled at HZ (default "
                   f"{DEFAULT_RATE:g} with --tool-speed or --max-joint-acc)")
    g.add_argument("--tool-speed", type=positive_float, metavar="V",
                   help="speed of the tool (frame origin) along the path [m/s], held where the joint limits "
                   "allow it (default: time-optimal)")
    g.add_argument("--max-joint-acc", metavar="A", help="joint acceleration limits, one value or one per "
                   "joint, comma-separated [rad/s^2 or m/s^2] (default: the registry's, see README)")


def _timing_asked(args: argparse.Namespace) -> bool:
    return args.rate is not None or args.tool_speed is not None or args.max_joint_acc is not None


def _check_timing(args: argparse.Namespace, robot: Robot) -> None:
    """Refuse bad time-law options before any work: rate, speed, the limits of the arm."""
    if not _timing_asked(args):
        return
    from .timing import acceleration_limits, check_rate, check_tool_speed, velocity_limits

    check_rate(DEFAULT_RATE if args.rate is None else args.rate)
    check_tool_speed(args.tool_speed)
    velocity_limits(robot)
    acceleration_limits(robot, None if args.max_joint_acc is None
                        else _floats(args.max_joint_acc, "--max-joint-acc"))


def _time_run(args: argparse.Namespace, robot: Robot, path: Path,
              run: TrackResult | None) -> TimedTrajectory | None:
    """The time law of a run that reached the end, when asked for (printed unless ``--quiet``)."""
    if not _timing_asked(args):
        return None
    if run is None or not run.reached:
        if not args.quiet:
            print("no time law: the planned run does not reach the end of the path")
        return None
    from .timing import time_law

    timed = time_law(robot, path, run, rate=DEFAULT_RATE if args.rate is None else args.rate,
                     tool_speed=args.tool_speed, max_joint_acc=None if args.max_joint_acc is None
                     else _floats(args.max_joint_acc, "--max-joint-acc"))
    if not args.quiet:
        print(timed.describe())
    return timed


def _show_timing(args: argparse.Namespace, timed: TimedTrajectory | None) -> None:
    """``timing.png`` (joint velocities and accelerations against time, with the limits) into ``--plots``."""
    if args.plots and timed is not None:
        from .show.plots import save, timing_figure
        written = save(timing_figure(timed), os.path.join(args.plots, "timing.png"))
        if not args.quiet:
            print(f"wrote {written}")


def _run_reconfigure(args: argparse.Namespace, robot: Robot, path: Path, task: Task, cost, found) -> int:
    """``--reconfigure``: the fewest reconfigurations covering the path, after the start search."""
    from .reconfigure import plan_reconfigurations
    from .show.json_report import reconfigure_report

    plan = plan_reconfigurations(
        robot, path, task, cost, found, samples=args.reconfigure_samples, seed=args.seed,
        intersections=found.intersections, progress=None if args.quiet else _stderr, step=args.step,
        z_correction=not args.no_z_correction, singular_tol=args.singular_tol, limit_tol=args.limit_tol)
    run = plan.trajectory or found.furthest.run
    if not args.quiet:
        print(_header(args, robot, path, run))
        print(f"{len(found.feasible)} of {len(found.trials)} candidate starts reached the end of the path; "
              f"reconfigure: {len(plan.intervals)} intervals from {len(plan.points)} sample points "
              f"({plan.tracked_runs} tracked runs)")
        print(plan.table())
    print(("OK: " if plan.covered else "NOT SMOOTH: ") + plan.verdict)
    if args.out:
        report = reconfigure_report(robot, path, found, plan, _settings(args, path), args.seed)
        _write_run(args, run, report, segment=plan.segment_of_row if plan.segments else None)
    _show(args, robot, path, run, segments=plan.segment_of_row if plan.segments else None)
    return EXIT_OK if plan.covered else EXIT_NOT_SMOOTH


def _stderr(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def _barrier_intersections(task: Task, mode: str, quiet: bool) -> Callable[[], list]:
    """Path-barrier intersections for the search's Eq. 15 test (``mode``: auto, on or off), computed when
    the search asks for them."""
    def compute() -> list:
        if mode == "off" or (mode == "auto" and task.kind != "xy"):
            return []
        from .barrier_map import barrier_map
        from .intersections import path_intersections

        if not quiet:
            print("computing the barrier map and its intersections with the path ...", file=sys.stderr,
                  flush=True)
        intersections = path_intersections(task, barrier_map(task))
        if not quiet:
            for k, inter in enumerate(intersections, start=1):
                print(f"C{k}: {inter.describe(task.robot)}")
        return intersections

    return compute


def build_barriers_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="kinsmooth barriers", description="Compute the barrier map of an arm (Jacobian, "
                "joint-limit and coupled singularities), and where a path crosses it: barriers.png, "
                "barriers.csv, barriers.json.")
    _add_robot_arguments(p)
    p.add_argument("--path", help="CSV path file to intersect with the barriers (optional)")
    p.add_argument("--task", help="task kind: xy or xyz (default: from the path, else xy for a planar arm)")
    p.add_argument("--max-held", type=int_at_least(0), help="most joints held at limits at once (default: "
                   "all for up to 3 joints, else 1)")
    p.add_argument("--budget", type=int_at_least(100), default=20000,
                   help="Jacobians evaluated per barrier set")
    p.add_argument("--out", required=True, help="folder for barriers.png, barriers.csv, barriers.json")
    _add_debug_argument(p)
    return p


def _run_barriers(args: argparse.Namespace) -> int:
    import numpy as np

    from .barrier_map import barrier_map, stationary_task
    from .intersections import path_intersections
    from .path import Path
    from .show.barrier_plot import render_barrier_map
    from .show.json_report import barriers_report
    from .show.outputs import write_outputs
    from .show.report import barriers_csv, to_json
    from .tasks import make_task

    _check_destinations([("--out", args.out, BARRIER_FILES)])
    robot = _load_robot(args)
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
    for k, inter in enumerate(intersections, start=1):
        print(f"C{k}: {inter.describe(robot)}")
    report = barriers_report(robot, task, args.path, samples, intersections)
    png = render_barrier_map(robot, f"Barriers of {robot.name} ({task.kind} task)", task.components, samples,
                             path_points, intersections)
    files = dict(zip(BARRIER_FILES, (png, barriers_csv(robot, samples), to_json(report)), strict=True))
    written = write_outputs(args.out, files, option="--out")
    print("wrote " + ", ".join(str(w) for w in written))
    return EXIT_OK


def _show(args: argparse.Namespace, robot: Robot, path: Path, result: TrackResult,
          trials: Sequence[TrackResult] = (), intersections: Sequence[Sequence[float]] = (),
          segments: np.ndarray | None = None) -> None:
    """Write the plots and the HTML replay, then serve the live replay until Ctrl-C, as asked."""
    if args.plots:
        from .show.plots import plot
        obstacles = [o for b in args.barriers if getattr(b, "scene", None) for o in b.scene.obstacles]
        e = result.event
        met = [b for b in args.barriers if e is not None and e.kind == b.kind and e.q_star is not None]
        contact = met[0].closest_points(robot.to_q(e.q_star)) if met else ()
        written = plot(robot, result, args.plots, trials=trials, path=path, segments=segments,
                       obstacles=obstacles, contact=contact)
        if not args.quiet:
            print("wrote " + ", ".join(str(w) for w in written))
    if args.html:
        from .show.replay import to_html
        written = to_html(robot, result, args.html, trials=trials, path=path, intersections=intersections,
                          segments=segments, barriers=args.barriers)
        if not args.quiet:
            print(f"wrote {written}")
    if args.replay:
        from .show.replay import replay
        live = replay(robot, result, trials=trials, path=path, intersections=intersections, port=args.port,
                      host=args.host, segments=segments, barriers=args.barriers)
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

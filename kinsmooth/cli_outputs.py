"""The outputs and views of a run on the command line: the files of ``--out`` (trajectory.csv,
report.json, timed.csv), the plots of ``--plots``, the HTML replay of ``--html`` and the live ``--replay``."""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Iterable, Sequence
from pathlib import Path as FilePath
from typing import TYPE_CHECKING

from .cli_args import port
from .cli_timing import timing_asked
from .defaults import DEFAULT_HOST

if TYPE_CHECKING:
    import numpy as np

    from .path import Path
    from .robot import Robot
    from .timing import TimedTrajectory
    from .tracker import TrackResult

#: The files of --out for a run, of --plots, and of --out for 'kinsmooth barriers'.
RUN_FILES = ("trajectory.csv", "report.json", "timed.csv")
PLOT_FILES = ("joints.png", "monitors.png", "snapshots.png", "timing.png")
BARRIER_FILES = ("barriers.png", "barriers.csv", "barriers.json")


def add_view_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--plots", metavar="DIR", help="write joints.png, monitors.png, snapshots.png (planar "
                   "arms; and timing.png with a time law) into DIR")
    p.add_argument("--html", metavar="FILE", help="write a self-contained HTML replay (opens offline)")
    p.add_argument("--replay", action="store_true",
                   help="serve a live MeshCat replay until Ctrl-C (on --host, default 127.0.0.1)")
    p.add_argument("--replay-trials", action="store_true",
                   help="also show the failed trials of the start search in the replay and plots")
    p.add_argument("--port", type=port, help="HTTP port of the live replay (default: first free from 7000)")
    p.add_argument("--host", default=DEFAULT_HOST, help="address the live replay's servers listen on "
                   "(default 127.0.0.1, this machine only; 0.0.0.0 opens them to the network)")


def print_written(files: Iterable, quiet: bool = False) -> None:
    """``wrote FILE, FILE, ...`` (nothing when ``quiet``)."""
    if not quiet:
        print("wrote " + ", ".join(str(w) for w in files))


def print_intersections(intersections: Sequence, robot: Robot) -> None:
    """The path-barrier intersections, one line each: ``C1: ...``."""
    for k, inter in enumerate(intersections, start=1):
        print(f"C{k}: {inter.describe(robot)}")


def check_destinations(folders: Sequence[tuple[str, str | None, Sequence[str]]] = (),
                        files: Sequence[tuple[str, str | None]] = ()) -> None:
    """Refuse output destinations that cannot be written (or would replace a non-regular file), before any
    work is done; ``folders``: (option, folder, names of the files written there)."""
    from .errors import OutputError
    from .show.outputs import check_file, check_folder

    written: dict[FilePath, str] = {}  # each destination file, and the option that writes it
    for option, folder, names in folders:
        if folder:
            check_folder(option, folder, names)
            written.update((FilePath(folder, name).resolve(), option) for name in names)
    for option, file in files:
        if file:
            check_file(option, file)
            other = written.setdefault(FilePath(file).resolve(), option)
            if other != option:
                raise OutputError(f"{option} {file}: {other} writes that file too")


def write_run(args: argparse.Namespace, run: TrackResult, report: dict,
              timed: TimedTrajectory | None = None, segment: np.ndarray | None = None) -> None:
    """Write ``trajectory.csv`` (the run) and ``report.json`` to ``--out``, and with a time law
    ``timed.csv`` (and the report's ``timing`` block)."""
    from .show.outputs import write_outputs
    from .show.report import to_json, trajectory_csv

    files = {"trajectory.csv": trajectory_csv(run, segment)}
    if timing_asked(args):
        report["timing"] = timed.to_dict() if timed is not None else None
    if timed is not None:
        files["timed.csv"] = timed.csv()
    written = write_outputs(args.out, {**files, "report.json": to_json(report)}, option="--out",
                            replaces=RUN_FILES)
    print_written(written, args.quiet)


def show_timing(args: argparse.Namespace, timed: TimedTrajectory | None) -> None:
    """``timing.png`` (joint velocities and accelerations against time, with the limits) into ``--plots``."""
    if args.plots and timed is not None:
        from .show.plots import save, timing_figure
        written = save(timing_figure(timed), os.path.join(args.plots, "timing.png"))
        print_written([written], args.quiet)


def show(args: argparse.Namespace, robot: Robot, path: Path, result: TrackResult,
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
        print_written(written, args.quiet)
    if args.html:
        from .show.replay import to_html
        written = to_html(robot, result, args.html, trials=trials, path=path, intersections=intersections,
                          segments=segments, barriers=args.barriers)
        print_written([written], args.quiet)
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

"""PNG plots of tracked runs (matplotlib, an optional extra: ``pip install 'kinsmooth[plots]'``).

- :func:`joints_figure`: each joint against the path parameter, its limits as bands, the events marked;
- :func:`monitors_figure`: the barrier monitors (``sigma_min``, limit margin) against the path parameter,
  when the run carries them;
- :func:`snapshots_figure`: for a planar arm, the arm drawn at several points of the path over the
  workspace (path, barrier curves, events), in the manner of the paper's Figs. 4, 5 and 7;
- :func:`timing_figure`: a time law's joint velocities and accelerations against time, with the limits.

:func:`plot` writes them all into a folder. The x axis runs along the path from A to B, whichever way the
path parameter goes.
"""

from __future__ import annotations

import io
import os
import textwrap
from collections.abc import Sequence
from pathlib import Path as FilePath

import numpy as np

from ..errors import InputError, MissingDependency
from ..path import Path
from ..robot import Robot
from ..timing import TimedTrajectory
from ..tracker import TrackResult
from .outputs import write_file
from .text import describe

#: Monitor arrays a run may carry (one value per row), with their axis labels.
MONITORS = {"sigma_min": "smallest singular value of the task Jacobian",
            "limit_margin": "distance to the nearest joint limit [rad or m]"}
#: Titles of the extra barriers' columns.
EXTRA_TITLES = {"min_distance": "smallest distance between checked bodies, minus the clearance [m]"}
#: Number of arm snapshots drawn along a run.
SNAPSHOTS = 9
RUN_COLOR, EVENT_COLOR, LIMIT_COLOR = "#1e9e3a", "#d62728", "#d62728"
TRIAL_COLORS = ("#1f77b4", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf", "#bcbd22")
#: Trials named one by one in a figure's legend; the others share one entry.
LEGEND_TRIALS = 8


def pyplot():
    """matplotlib's pyplot on the non-interactive Agg backend, or a one-line install hint."""
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise MissingDependency("plots need matplotlib: pip install 'kinsmooth[plots]' "
                                "(or pip install matplotlib)") from None
    return plt


def run_events(result: TrackResult) -> list:
    """The run's barrier events (the event that stopped it, if any)."""
    return [result.event] if result.event is not None else []


def _along_path(ax, result: TrackResult) -> None:
    """Orient the x axis from A (path start) to B (path end) and label it."""
    ax.set_xlim(result.t_start, result.t_end_path)
    ax.set_xlabel(f"path parameter t (A = {result.t_start:g}, B = {result.t_end_path:g})")


def _trial_label(k: int, count: int) -> str:
    """The legend entry of trial ``k`` of ``count``: the first :data:`LEGEND_TRIALS` by number, then one
    for the rest (a legend of hundreds of trials outgrows the figure)."""
    if k < LEGEND_TRIALS:
        return f"trial {k + 1}"
    more = count - LEGEND_TRIALS
    return f"{more} more trial{'s' * (more > 1)}" if k == LEGEND_TRIALS else "_nolegend_"


def joints_figure(robot: Robot, result: TrackResult, trials: Sequence[TrackResult] = (), title: str = "",
                  segments: np.ndarray | None = None):
    """Each joint [rad or m] against the path parameter, limit bands shaded, events marked; with
    ``segments`` (the segment number of each row of a reconfiguration plan) each segment in its own
    colour and each reconfiguration as a dashed vertical move at its ``t``.

    Returns:
        A matplotlib figure, one axes per joint (top to bottom).
    """
    plt = pyplot()
    n = robot.nv
    fig, axes = plt.subplots(n, 1, sharex=True, figsize=(7.5, 1.7 * n + 1.0), squeeze=False)
    axes = axes[:, 0]
    runs = [(result, RUN_COLOR, "run")] + [(t, TRIAL_COLORS[k % len(TRIAL_COLORS)],
                                            _trial_label(k, len(trials))) for k, t in enumerate(trials)]
    for i, ax in enumerate(axes):
        j = robot.joints[i]
        for run, color, label in runs[1 if segments is not None else 0:]:
            ax.plot(run.t, run.joints[:, i], color=color, lw=1.8 if run is result else 1.0, label=label)
        if segments is not None:
            _segments(ax, result, segments, i)
        values = np.concatenate([run.joints[:, i] for run, _, _ in runs])
        if np.isfinite(j.lower):
            span = max(j.upper - j.lower, 1e-9)
            lo = min(values.min(), j.lower) - 0.15 * span
            hi = max(values.max(), j.upper) + 0.15 * span
            ax.axhspan(lo, j.lower, color=LIMIT_COLOR, alpha=0.12, lw=0)
            ax.axhspan(j.upper, hi, color=LIMIT_COLOR, alpha=0.12, lw=0)
            ax.axhline(j.lower, color=LIMIT_COLOR, lw=0.8, ls="--")
            ax.axhline(j.upper, color=LIMIT_COLOR, lw=0.8, ls="--")
            ax.set_ylim(lo, hi)
        for run, color, _ in runs[:LEGEND_TRIALS + 1]:  # the run and the trials named
            for e in run_events(run):
                ax.axvline(e.t, color=EVENT_COLOR if run is result else color, lw=0.8, ls=":")
                if e.joint_index == i:
                    ax.plot([e.t], [e.q[i]], "o", color=EVENT_COLOR, ms=6, zorder=5)
                    ax.annotate(f"{e.kind.replace('_', ' ')}\nt = {e.t:.4f}", (e.t, e.q[i]),
                                textcoords="offset points", xytext=(8, -18), fontsize=8, color=EVENT_COLOR)
        ax.set_ylabel(f"q{i + 1} ({j.name})", fontsize=8)
        ax.grid(alpha=0.3)
    axes[0].set_title(textwrap.fill(title or f"{robot.name}: {describe(result, robot)}", 100), fontsize=8)
    if trials or segments is not None:
        axes[0].legend(fontsize=7, loc="best")
    _along_path(axes[-1], result)
    fig.tight_layout()
    return fig


def _segments(ax, result: TrackResult, segments: np.ndarray, i: int) -> None:
    """Joint ``i`` of each segment in its own colour, and the reconfiguration moves between them."""
    for k in range(int(segments.max()) + 1):
        rows = np.flatnonzero(segments == k)
        ax.plot(result.t[rows], result.joints[rows, i], color=TRIAL_COLORS[k % len(TRIAL_COLORS)], lw=1.8,
                label=f"segment {k}")
        if rows[-1] + 1 < len(segments):
            ax.plot(result.t[[rows[-1], rows[-1] + 1]], result.joints[[rows[-1], rows[-1] + 1], i],
                    color=EVENT_COLOR, lw=1.0, ls="--", label="reconfiguration" if k == 0 else None)


def _monitors(result: TrackResult) -> dict[str, np.ndarray]:
    """The run's monitors by name, then its extra barriers' columns (e.g. ``min_distance``)."""
    found = {name: np.asarray(getattr(result, name)) for name in MONITORS
             if getattr(result, name, None) is not None}
    return {**found, **{name: np.asarray(v) for name, v in result.barrier_gaps.items()}}


def monitors_figure(result: TrackResult, title: str = ""):
    """The barrier monitors against the path parameter, or ``None`` if the run carries none."""
    monitors = _monitors(result)
    if not monitors:
        return None
    plt = pyplot()
    fig, axes = plt.subplots(len(monitors), 1, sharex=True, figsize=(7.5, 2.2 * len(monitors) + 0.8),
                             squeeze=False)
    for ax, (name, values) in zip(axes[:, 0], monitors.items(), strict=True):
        values = values.reshape(len(result.t), -1)
        ax.plot(result.t, values, color=RUN_COLOR)
        for e in run_events(result):
            ax.axvline(e.t, color=EVENT_COLOR, lw=0.8, ls=":")
        ax.axhline(0.0, color="k", lw=0.6)
        ax.set_ylabel(name, fontsize=8)
        ax.set_title(MONITORS.get(name, EXTRA_TITLES.get(name, name)), fontsize=8)
        ax.grid(alpha=0.3)
    fig.suptitle(title or "barrier monitors", fontsize=9)
    _along_path(axes[-1, 0], result)
    fig.tight_layout()
    return fig


def _draw_obstacles(ax, obstacles: Sequence) -> None:
    """Scene obstacles (:class:`kinsmooth.scene.Obstacle`) as their outlines in the xy plane."""
    for k, o in enumerate(obstacles):
        M = o.placement()
        if o.type == "box":
            half = np.array(o.size) / 2
            corners = np.array([[sx, sy, 0.0] for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))]) * half
            xy = (corners @ M.rotation.T + M.translation)[:, :2]
            ax.fill(xy[:, 0], xy[:, 1], color="tan", alpha=0.6, label="obstacle" if k == 0 else None)
        elif o.type in ("sphere", "cylinder"):
            ax.add_patch(pyplot().Circle(M.translation[:2], o.size[0], color="tan", alpha=0.6,
                                         label="obstacle" if k == 0 else None))
        ax.annotate(o.name, M.translation[:2], fontsize=7, ha="center")


def arm_points(robot: Robot, q: np.ndarray) -> np.ndarray:
    """World positions [m] of the base, the joint origins and the end-effector frame (rows)."""
    return np.vstack([np.zeros(3), robot.joint_origins(q)])


def snapshots_figure(robot: Robot, result: TrackResult, trials: Sequence[TrackResult] = (),
                     path: Path | None = None, snapshots: int = SNAPSHOTS, title: str = "",
                     obstacles: Sequence = (), contact: Sequence[np.ndarray] = ()):
    """A planar arm drawn at ``snapshots`` points of the run, over the path (and the scene's obstacles).

    Args:
        robot: a planar arm (see :meth:`Robot.is_planar`).
        result: the run; its stop event, if any, is drawn in red.
        trials: further runs whose end-effector traces are drawn in their own colours.
        path: the desired path, drawn whole from A to B; ``None`` draws the run's targets.
        snapshots: how many configurations to draw.
        obstacles: scene obstacles, drawn by their xy outlines (meshes are not drawn).
        contact: the two closest points [m] of the pair met at a collision event, joined by a line.

    Raises:
        InputError: the arm is not planar.
    """
    if not robot.is_planar():
        raise InputError(f"robot {robot.name!r} is not a planar arm; snapshots are drawn for planar arms")
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7.0, 7.0))
    _draw_obstacles(ax, obstacles)
    desired = path.value(np.linspace(path.t_start, path.t_end, 200)) if path is not None else result.target
    ax.plot(desired[:, 0], desired[:, 1], color="k", lw=1.3, ls=(0, (4, 2)), zorder=6, label="desired path")
    ax.plot(desired[[0, -1], 0], desired[[0, -1], 1], "ko", ms=4, zorder=6)
    ax.annotate("A", desired[0, :2], textcoords="offset points", xytext=(6, 4), fontsize=10)
    ax.annotate("B", desired[-1, :2], textcoords="offset points", xytext=(6, -10), fontsize=10)
    rows = np.unique(np.linspace(0, len(result.t) - 1, snapshots).round().astype(int))
    shades = plt.get_cmap("Greens")(np.linspace(0.35, 0.95, len(rows)))
    for row, shade in zip(rows, shades, strict=True):
        pts = arm_points(robot, result.q[row])
        ax.plot(pts[:, 0], pts[:, 1], "-o", color=shade, lw=2.0, ms=3.5)
    ax.plot(result.achieved[:, 0], result.achieved[:, 1], color=RUN_COLOR, lw=2.5, alpha=0.7, zorder=5,
            label="achieved")
    for k, trial in enumerate(trials):
        color = TRIAL_COLORS[k % len(TRIAL_COLORS)]
        ax.plot(trial.achieved[:, 0], trial.achieved[:, 1], color=color, lw=2.0, zorder=5,
                label=_trial_label(k, len(trials)))
    for e in run_events(result):
        pts = arm_points(robot, robot.to_q(e.q))
        ax.plot(pts[:, 0], pts[:, 1], "-o", color=EVENT_COLOR, lw=2.0, ms=3.5,
                label=f"{e.kind.replace('_', ' ')} at t = {e.t:.4f}")
    if len(contact):
        pts = np.asarray(contact, dtype=float)
        ax.plot(pts[:, 0], pts[:, 1], "-o", color="m", ms=4, zorder=7, label="closest points")
    ax.plot([0], [0], "ks", ms=8)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    ax.set_title(textwrap.fill(title or f"{robot.name}: {describe(result, robot)}", 90), fontsize=8)
    fig.tight_layout()
    return fig


def timing_figure(timed: TimedTrajectory, title: str = ""):
    """Joint velocities (top) and accelerations (bottom) of a time law against time, each joint's limits
    as dashed lines of its colour, the intervals where the tool was slowed down shaded."""
    plt = pyplot()
    fig, axes = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True)
    rows = ((timed.qd, timed.velocity_limit, "joint velocity [rad/s or m/s]"),
            (timed.qdd, timed.acceleration_limit, "joint acceleration [rad/s² or m/s²]"))
    for ax, (values, limits, label) in zip(axes, rows, strict=True):
        for j, name in enumerate(timed.joint_names):
            color = plt.cm.tab10(j % 10)
            ax.plot(timed.time, values[:, j], color=color, lw=1.2, label=name)
            for sign in (-1, 1):
                ax.axhline(sign * limits[j], color=color, lw=0.8, ls="--")
        for r in timed.reductions:
            ax.axvspan(*r.time, color="#999999", alpha=0.15, lw=0)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, ncol=4, loc="upper right")
    axes[1].set_xlabel("time [s]")
    law = f"tool at {timed.tool_speed:g} m/s (shaded: slower)" if timed.tool_speed else "time-optimal"
    axes[0].set_title(title or f"time law, {law}: {timed.duration:.4g} s", fontsize=9)
    fig.tight_layout()
    return fig


def save(fig, file: str | os.PathLike) -> FilePath:
    """Write a figure as PNG atomically (temporary file, then rename) and close it."""
    buffer = io.BytesIO()
    try:
        fig.savefig(buffer, format="png", dpi=110)
    finally:
        pyplot().close(fig)
    return write_file(file, buffer.getvalue())


def plot(robot: Robot, result: TrackResult, folder: str | os.PathLike, trials: Sequence[TrackResult] = (),
         path: Path | None = None, segments: np.ndarray | None = None, obstacles: Sequence = (),
         contact: Sequence[np.ndarray] = ()) -> list[FilePath]:
    """Write ``joints.png``, ``monitors.png`` (if the run has monitors), ``snapshots.png`` (planar arms);
    ``segments``: the segment number of each row of a reconfiguration plan (see :func:`joints_figure`).

    Returns:
        The files written.
    """
    folder = FilePath(folder)
    written = [save(joints_figure(robot, result, trials, segments=segments), folder / "joints.png")]
    monitors = monitors_figure(result)
    if monitors is not None:
        written.append(save(monitors, folder / "monitors.png"))
    if robot.is_planar():
        snapshots = snapshots_figure(robot, result, trials, path, obstacles=obstacles, contact=contact)
        written.append(save(snapshots, folder / "snapshots.png"))
    return written

"""Trials of the start search: every start tracked along the path, each posture once, in batches.

Starts that differ by multiples of 2 pi on revolute joints wider than 2 pi make the same motion: one run
serves them all (:func:`posture_groups`, :func:`kinsmooth.tracker.track_shifted`). The distinct postures
are tracked :data:`BATCH_LANES` at a time as the lanes of one batched run
(:func:`kinsmooth.batch_tracker.track_batch`), the batches spread over the search's processes
(:class:`kinsmooth.workers.Workers`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from .batch_tracker import track_batch
from .options import TrackOptions
from .path import Path
from .records import TrackResult
from .robot import Robot
from .tasks import Task, make_task
from .workers import Context, Workers

#: Two starts whose difference is this close to multiples of 2 pi make the same motion [rad or m].
POSTURE_TOL = 1e-8
#: Postures tracked together as the lanes of one batched run (fixed, so that the runs do not depend on
#: ``jobs``: a lane's run is the same in any batch, except where it went on alone and its batch ended before
#: it could come back; the default 64 candidates make one batch per core of a 2-core machine).
BATCH_LANES = 32

Progress = Callable[[int, int, int], None]
"""Called as ``progress(done, total, reached)`` while trials run; one with a ``note(text)`` method is also
told why another set of trials begins (a search's fallback resolution)."""


def posture_groups(robot: Robot, starts: Sequence[np.ndarray], tol: float = POSTURE_TOL
                   ) -> list[tuple[int, list[tuple[int, np.ndarray]]]]:
    """Group starts that are the same posture: equal up to multiples of 2 pi on revolute joints whose
    range is wider than 2 pi (they make the same motion), within ``tol`` [rad or m] elsewhere, and the
    representative's shifted copy inside the joint limits.

    Returns:
        ``(representative, [(index, shift), ...])`` per group, in the order of ``starts``; the shift
        (exact multiples of 2 pi) takes the representative to that start, 0 for the representative.
    """
    wide = np.array([j.angular and not j.continuous and j.upper - j.lower > 2 * np.pi for j in robot.joints])
    X = np.array([np.asarray(s, dtype=float) for s in starts]).reshape(len(starts), robot.nv)
    groups: list[tuple[int, list[tuple[int, np.ndarray]]]] = []
    for i, x in enumerate(X):  # against every representative so far at once; the first that matches
        base = X[[rep for rep, _ in groups]]
        d = x - base
        turns = np.where(wide, np.round(d / (2 * np.pi)), 0.0)
        # a start at a limit: the representative's copy may lie outside it by the shift's rounding, and
        # would stop at once where the start does not
        copy = base + 2 * np.pi * turns
        inside = np.all((copy >= robot.lower) & (copy <= robot.upper), axis=1)
        match = np.flatnonzero(inside & (np.max(np.abs(d - 2 * np.pi * turns), axis=1, initial=0.0) <= tol))
        if len(match):
            groups[match[0]][1].append((i, 2 * np.pi * turns[match[0]]))
        else:
            groups.append((i, [(i, np.zeros(robot.nv))]))
    return groups


def _track_chunk(context: Context, piece: tuple[TrackOptions, list[tuple[np.ndarray, np.ndarray]]]
                 ) -> list[list[TrackResult]]:
    """The runs of a chunk of posture groups (representative start, shifts of its members), batched."""
    options, chunk = piece
    return track_batch(context.robot, context.path, [start for start, _ in chunk],
                       [shifts for _, shifts in chunk], context.task, options)


def run_trials(robot: Robot, path: Path, starts: Sequence[np.ndarray], task: Task | str | None = None,
               step: float | None = None, z_correction: bool | None = None, jobs: int | None = 1,
               progress: Progress | None = None, *, options: TrackOptions | None = None,
               workers: Workers | None = None, **track_options) -> list[TrackResult]:
    """Track ``path`` from every start, each posture once (:func:`posture_groups`: a start 2 pi away on a
    wide revolute joint is derived exactly from its representative's run), :data:`BATCH_LANES` postures at a
    time as the lanes of one batched run (:func:`kinsmooth.tracker.track_batch`); ``jobs`` > 1 spreads the
    batches over that many processes (this one included), ``None`` picks
    :func:`kinsmooth.workers.default_jobs`. The runs do not depend on ``jobs``.

    ``step``, ``z_correction`` and ``track_options`` (e.g. ``singular_tol``) override ``options``.
    ``workers``: a search's :class:`~kinsmooth.workers.Workers` to use (whose robot, path and task these
    are) instead of starting some for this call (``jobs`` then does not apply).

    Returns:
        The runs, in the order of ``starts``.

    Raises:
        OptionError: ``jobs`` < 1.
        ValueError: ``workers`` of another robot, path or task.
    """
    options = TrackOptions.build(options, step=step, z_correction=z_correction, **track_options)
    options = options.for_path(path)
    if workers is not None:
        task = workers.task_for("run_trials", robot, path, task)
    if not isinstance(task, Task):
        task = make_task(robot, path, task)
    if workers is None:
        with Workers(robot, path, task, jobs) as own:
            return _tracked(robot, starts, options, own, progress)
    return _tracked(robot, starts, options, workers, progress)


def _tracked(robot: Robot, starts: Sequence[np.ndarray], options: TrackOptions, workers: Workers,
             progress: Progress | None) -> list[TrackResult]:
    """:func:`run_trials` by ``workers``."""
    groups = posture_groups(robot, starts)
    work = [(np.asarray(starts[rep], dtype=float), np.array([shift for _, shift in members]))
            for rep, members in groups]
    runs: list[TrackResult | None] = [None] * len(starts)
    counts = {"done": 0, "reached": 0}

    def store(k: int, chunk_runs: list[list[TrackResult]]) -> None:
        for g, group_runs in enumerate(chunk_runs, start=k * BATCH_LANES):
            for (i, _), run in zip(groups[g][1], group_runs, strict=True):
                runs[i] = run
                counts["done"] += 1
                counts["reached"] += run.reached
        if progress:
            progress(counts["done"], len(starts), counts["reached"])

    chunks = [(options, work[k:k + BATCH_LANES]) for k in range(0, len(work), BATCH_LANES)]
    workers.map(_track_chunk, chunks, store)
    return runs

"""Intervals from the DAE: the part of a path one configuration tracks smoothly, forward and backward.

From a configuration on the path at ``t_c``, a forward run (:func:`kinsmooth.tracker.track` on
``path.between(t_c, t_end)``) and a backward run (on ``path.between(t_c, t_start)``) give the largest
part ``[t_a, t_b]`` of the path that configuration tracks smoothly; each side ends at a path end or at a
barrier (the run's event, with its kind, joints and located ``t*``). A run keeps its steps strictly
before ``t*`` (and, for a forward run, before an Eq. 15 interruption at a path-barrier intersection not
crossable in the path's direction), so every kept step is inside the limits. Only the
public fields of :class:`~kinsmooth.tracker.TrackResult` are read.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from .bounds import check_step_count
from .path import Path
from .robot import Robot
from .search import interruption
from .tracker import TrackResult

#: Interval-end kinds of the path's own ends.
PATH_START, PATH_END = "path_start", "path_end"


@dataclass
class Interval:
    """The part of the path one solution curve tracks smoothly, in path order.

    Attributes:
        k: step-grid index of each row (increasing; ``a``, ``b``: its first and last); ``rows``: per-step
            arrays of the runs (``t``, ``joints``, ``q``, ``residual``, ...), in path order.
        ends: what ends it before and after (an event's ``to_dict``, ``kind`` first), ``None`` at a path end.
        origin: ``(t, joint coordinates)`` of the sample it was tracked from.
        run: one of its runs (the forward one if any), a template for the plan's trajectory.
    """

    k: np.ndarray
    rows: dict
    ends: tuple[dict | None, dict | None]
    origin: tuple[float, np.ndarray]
    run: TrackResult
    a: int = field(init=False)
    b: int = field(init=False)

    def __post_init__(self):
        self.a, self.b = int(self.k[0]), int(self.k[-1])

    def at(self, k: int) -> int:
        """Row of grid index ``k``."""
        return int(np.searchsorted(self.k, k))

    def end_kind(self, side: int) -> str:
        event = self.ends[side]
        return (PATH_START, PATH_END)[side] if event is None else event["kind"]

    def to_dict(self) -> dict:
        t = self.rows["t"]
        return {"t_start": float(t[0]), "t_end": float(t[-1]), "t_sample": self.origin[0],
                "q_sample": self.origin[1].tolist(), "status": [self.end_kind(0), self.end_kind(1)]}


class Grid:
    """The tracker's step grid from the path's start: ``t_k = t_start + k h`` (last point ``t_end``)."""

    def __init__(self, path: Path, step: float):
        self.path, self.h = path, step * path.direction
        self.n = check_step_count(path.t_start, path.t_end, step, path.source)

    def t(self, k: int) -> float:
        return self.path.t_end if k >= self.n else self.path.t_start + self.h * k

    @property
    def last_full(self) -> int:
        """The last grid index a backward run from it keeps on this grid: ``n``, or ``n - 1`` when the
        last step is shorter than ``h``."""
        return self.n if np.isclose(self.path.t_start + self.h * self.n, self.path.t_end) else self.n - 1

    def index(self, t: np.ndarray) -> np.ndarray:
        return np.minimum(np.rint((np.asarray(t) - self.path.t_start) / self.h).astype(int), self.n)


def _before(run: TrackResult, t: float) -> int:
    """Number of steps of a run strictly before ``t`` in its direction (at least the start)."""
    return max(1, int(np.count_nonzero((run.t - t) * np.sign(run.t[-1] - run.t[0] or 1.0) < 0)))


def _kept(robot: Robot, run: TrackResult, run_intersections: Sequence) -> tuple[dict, dict | None]:
    """The per-step arrays of a run before its barrier (or an Eq. 15 interruption), and what ended it."""
    n, end = len(run.t), run.event.to_dict() if run.event is not None else None
    if end is not None and end.get("t_star") is not None:
        n = _before(run, end["t_star"])
    cut = interruption(robot, run, run_intersections) if run_intersections else None
    if cut is not None and _before(run, cut["t"]) < n:
        n, end = _before(run, cut["t"]), {**cut, "kind": "interrupted", "t_star": cut["t"]}
    rows = {f.name: getattr(run, f.name)[:n] for f in dataclasses.fields(run)
            if isinstance(getattr(run, f.name), np.ndarray) and len(getattr(run, f.name)) == len(run.t)}
    return rows, end


def interval_from_runs(robot: Robot, grid: Grid, origin: tuple[float, np.ndarray],
                       forward: TrackResult | None, backward: TrackResult | None,
                       run_intersections: Sequence = ()) -> Interval:
    """Join a backward and a forward run from the same configuration into one interval, in path order."""
    parts, ends = [], [None, None]
    if backward is not None:
        rows, ends[0] = _kept(robot, backward, ())  # the intersections' verdicts are for the path's way
        parts.append({k: v[::-1] for k, v in rows.items()})
    if forward is not None:
        rows, ends[1] = _kept(robot, forward, run_intersections)
        parts.append({k: v[1:] for k, v in rows.items()} if parts else rows)
    rows = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    return Interval(grid.index(rows["t"]), rows, tuple(ends), origin, forward or backward)

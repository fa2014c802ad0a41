"""When no start is smooth: the fewest reconfigurations that cover the whole path.

1. **Intervals** (:mod:`kinsmooth.intervals`): a forward and a backward run from a configuration on the
   path give the largest part of the path it tracks smoothly, ending at path ends or barriers.
2. **Samples.** Configurations are sampled (:func:`kinsmooth.search.sample_starts`: every IK branch, or
   spread over the self-motion manifold) at the path's start (the start search's trials are reused),
   at checkpoints evenly spaced along the path, at its end, and at the barrier stops of the intervals
   the cover uses, until those stops have all been sampled. Samples on an interval already known are
   not tracked again. Every sample point is on the tracker's step grid from the path's start, so two
   intervals have steps at the same path points and a switch is exact.
3. **Cover** (:mod:`kinsmooth.cover`). Greedy interval cover gives the fewest intervals covering the
   path from the sampled set (it is optimal for that set); a dynamic programme over pairs of
   consecutive intervals then picks, among the covers with that count, the one of lowest cost (the
   length-weighted mean of its segments' costs, each the search's ``--cost`` over the segment), then
   of shortest transitions.
4. **Reconfigurations.** Two consecutive segments switch at the common step where their postures are
   nearest; the arm stops there and moves linearly in joint space from one to the other (the tool
   leaves the path), which is checked inside the joint limits.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from .costs import Cost
from .cover import best_cover, greedy_cover
from .errors import OptionError, UnreachableStart
from .intervals import PATH_START, Grid, Interval, interval_from_runs
from .path import Path
from .robot import Robot
from .search import DEDUP_TOL, SearchResult, sample_starts
from .tasks import Task, make_task
from .tracker import TrackResult, TrackStatus, track

#: Default IK samples per sample point.
DEFAULT_SAMPLES = 8
#: Default checkpoints along the path (besides its start and end).
DEFAULT_CHECKPOINTS = 4
#: Most sample points (start, checkpoints, end and barrier stops).
MAX_POINTS = 40
#: Configurations checked along each transition.
TRANSITION_CHECKS = 64


@dataclass
class Segment:
    """The part of a plan tracked by one interval, between grid indices ``k0`` and ``k1``."""

    interval: Interval
    k0: int
    k1: int

    def column(self, name: str) -> np.ndarray:
        return self.interval.rows[name][self.interval.at(self.k0):self.interval.at(self.k1) + 1]

    def to_dict(self, first: bool, last: bool) -> dict:
        t, x = self.column("t"), self.column("joints")
        barrier = self.interval.ends[1]
        return {"t_start": float(t[0]), "t_end": float(t[-1]), "q_start": x[0].tolist(),
                "q_end": x[-1].tolist(),
                "status": {"start": PATH_START if first else "reconfiguration",
                           "end": self.interval.end_kind(1) if last else "reconfiguration"},
                "barrier": barrier, "interval": self.interval.to_dict(),
                "max_residual": float(np.max(self.column("residual"))), "steps": len(t) - 1}


@dataclass
class Reconfiguration:
    """A stop at path parameter ``t``: joint-space motion from ``q_from`` to ``q_to`` [rad or m]."""

    t: float
    q_from: np.ndarray
    q_to: np.ndarray
    joint_distance: float

    def to_dict(self) -> dict:
        return {"t": self.t, "q_from": self.q_from.tolist(), "q_to": self.q_to.tolist(),
                "joint_distance": self.joint_distance}


@dataclass
class ReconfigurationPlan:
    """Segments that cover the path (all of it when ``covered``) and the reconfigurations between them.

    Attributes:
        cost: the plan's cost (length-weighted mean of its segments' costs); ``intervals``: the whole
            sampled set; ``tracked_runs``: runs tracked for the plan (the search's trials not counted);
        points: path parameters sampled; ``t_covered``: how far along the path the cover reaches.
        trajectory: the segments' steps as one run (``None`` if no interval starts at the path's start).
    """

    segments: list[Segment]
    reconfigurations: list[Reconfiguration]
    intervals: list[Interval]
    cost: float
    tracked_runs: int
    points: list[float]
    covered: bool
    t_covered: float
    trajectory: TrackResult | None

    @property
    def segment_of_row(self) -> np.ndarray:
        """Segment number (0-based) of each row of ``trajectory``."""
        return np.concatenate([np.full(len(s.column("t")), i) for i, s in enumerate(self.segments)])

    @property
    def verdict(self) -> str:
        n = len(self.reconfigurations)
        if self.covered:
            return (f"covered with {n} reconfiguration{'' if n == 1 else 's'} ({len(self.segments)} smooth "
                    f"segment{'' if n == 0 else 's'}, plan cost {self.cost:.6g})")
        return (f"the {len(self.intervals)} sampled intervals cover the path only up to t = "
                f"{self.t_covered:.4f}; no sampled configuration tracks on from there")

    def table(self) -> str:
        """The segments and the reconfigurations between them, one line each."""
        lines = []
        for i, seg in enumerate(self.segments):
            t, x = seg.column("t"), seg.column("joints")
            end = seg.interval.end_kind(1) if i == len(self.segments) - 1 else "reconfiguration"
            lines.append(f"segment {i}: t = {t[0]:.4f} to {t[-1]:.4f} ({len(t) - 1} steps), q "
                         f"{np.round(x[0], 4).tolist()} -> {np.round(x[-1], 4).tolist()}, ends at {end} "
                         f"(its interval: {seg.interval.end_kind(1)})")
            if i < len(self.reconfigurations):
                r = self.reconfigurations[i]
                lines.append(f"  reconfiguration at t = {r.t:.4f}: joint-space move of "
                             f"{r.joint_distance:.4f} rad to {np.round(r.q_to, 4).tolist()}")
        return "\n".join(lines)

    def to_dict(self) -> dict:
        last = len(self.segments) - 1
        return {"segments": [s.to_dict(i == 0, i == last) for i, s in enumerate(self.segments)],
                "reconfigurations": [r.to_dict() for r in self.reconfigurations],
                "reconfigure": {"covered": self.covered, "t_covered": self.t_covered, "cost": self.cost,
                                "intervals": [iv.to_dict() for iv in self.intervals],
                                "tracked_runs": self.tracked_runs, "sample_points": self.points}}


class _Planner:
    """The sampled intervals of one path and the cover built from them."""

    def __init__(self, robot: Robot, path: Path, task: Task, cost: Cost, samples: int, seed: int,
                 intersections: Sequence, progress: Callable[[str], None] | None, track_options: dict):
        self.robot, self.path, self.task, self.cost = robot, path, task, cost
        self.samples, self.seed, self.intersections, self.progress = samples, seed, intersections, progress
        self.options = track_options
        self.grid = Grid(path, track_options["step"])
        self.intervals: list[Interval] = []
        self.tracked_runs = 0

    def _subtask(self, sub: Path) -> Task:
        return make_task(self.robot, sub, self.task.kind, tool_axis=getattr(self.task, "tool_axis", "z"))

    def _track(self, x: np.ndarray, t_from: float, t_to: float) -> TrackResult:
        sub = self.path.between(t_from, t_to)
        self.tracked_runs += 1
        return track(self.robot, sub, x, task=self._subtask(sub), **self.options)

    def add(self, interval: Interval) -> None:
        if interval.b > interval.a:
            self.intervals.append(interval)

    def known(self, k: int, x: np.ndarray) -> bool:
        """Whether ``x`` at grid index ``k`` lies on an interval already tracked."""
        return any(iv.a <= k <= iv.b and np.max(np.abs(iv.rows["joints"][iv.at(k)] - x)) <= DEDUP_TOL
                   for iv in self.intervals)

    def sample(self, k: int) -> None:
        """Sample IK solutions at grid index ``k`` and track the new ones both ways."""
        t, (t0, t1) = self.grid.t(k), (self.path.t_start, self.path.t_end)
        sub = self.path.between(t, t1 if k < self.grid.n else t0)
        task = self._subtask(sub)
        task.prepare(np.array([t]))  # the IK evaluates the target at t thousands of times
        try:
            starts = sample_starts(self.robot, sub, task, self.samples, self.seed)
        except UnreachableStart:
            return
        for x in starts:
            if self.known(k, x):
                continue
            forward = self._track(x, t, t1) if k < self.grid.n else None
            backward = self._track(x, t, t0) if k > 0 else None
            self.add(interval_from_runs(self.robot, self.grid, (t, x), forward, backward, self.intersections))

    def greedy(self) -> tuple[list[Interval], int]:
        """The fewest intervals covering the path from its start, and how far they reach (grid index)."""
        chain, reach = greedy_cover([(iv.a, iv.b) for iv in self.intervals], self.grid.n)
        return [self.intervals[i] for i in chain], reach

    def build(self, points: Sequence[int], max_points: int) -> None:
        """Sample ``points``, then the barrier stops the greedy cover meets, until none is new."""
        done: list[int] = []
        queue = list(points)
        while queue and len(done) < max_points:
            k = queue.pop(0)
            if k in done:
                continue
            done.append(k)
            self.sample(k)
            if self.progress:
                self.progress(f"reconfigure: sampled t = {self.grid.t(k):.4f} ({len(done)} points, "
                              f"{len(self.intervals)} intervals, {self.tracked_runs} tracked runs)")
            if not queue:
                chain, _ = self.greedy()
                queue = [iv.b for iv in chain if iv.b < self.grid.n and iv.b not in done]
        self.points = [self.grid.t(k) for k in done]

    # -- the tie-break among the fewest -------------------------------------------------------------
    def switch(self, first: Interval, second: Interval) -> tuple[int, float]:
        """Common grid index in both intervals where their postures are nearest, and the distance."""
        ks = np.intersect1d(first.k, second.k)
        ks = ks[(ks >= second.a) & (ks <= first.b)]
        if ks.size == 0:
            return -1, np.inf
        d = np.linalg.norm(self.robot.wrapped(second.rows["joints"][np.searchsorted(second.k, ks)]
                                              - first.rows["joints"][np.searchsorted(first.k, ks)]), axis=1)
        i = int(np.argmin(d))
        return int(ks[i]), float(d[i])

    def segment_cost(self, interval: Interval, k0: int, k1: int) -> float:
        """The search's cost over the segment, weighted by its share of the path."""
        if k1 <= k0:
            return 0.0
        seg = Segment(interval, k0, k1)
        t = seg.column("t")
        share = (k1 - k0) / self.grid.n
        return self.cost.evaluate(t, seg.column("joints"), float(t[0]), float(t[-1])) * share

    def best_chain(self) -> tuple[list[Interval], list[int], float]:
        """Among covers with the fewest intervals: lowest cost, then shortest transitions. Returns the
        intervals, the switch indices and the cost."""
        ivs = self.intervals
        chain, switches, cost = best_cover(
            [(iv.a, iv.b) for iv in ivs], self.grid.n, lambda i, j: self.switch(ivs[i], ivs[j]),
            lambda i, k0, k1: self.segment_cost(ivs[i], k0, k1))
        return [ivs[i] for i in chain], switches, cost


def transition(robot: Robot, q_from: np.ndarray, q_to: np.ndarray, t: float) -> Reconfiguration:
    """The linear joint-space motion from ``q_from`` to ``q_to`` at path parameter ``t``, checked inside
    the joint limits at :data:`TRANSITION_CHECKS` configurations.

    Raises:
        RuntimeError: a configuration of the motion is outside the limits (the ends are inside and the
            limits are a box, so this is an internal error).
    """
    d = robot.wrapped(np.asarray(q_to, dtype=float) - q_from)
    for s in np.linspace(0.0, 1.0, TRANSITION_CHECKS):
        if robot.limit_violation(robot.to_q(q_from + s * d)) is not None:
            raise RuntimeError(f"reconfiguration at t = {t:g} leaves the joint limits")
    return Reconfiguration(float(t), np.asarray(q_from, dtype=float), np.asarray(q_to, dtype=float),
                           float(np.linalg.norm(d)))


def _trajectory(path: Path, segments: list[Segment], covered: bool, message: str) -> TrackResult:
    """The segments' steps as one run (two rows at each switch: the postures before and after)."""
    template = segments[-1].interval.run
    names = segments[0].interval.rows.keys()
    arrays = {name: np.concatenate([s.column(name) for s in segments]) for name in names}
    status, event = (TrackStatus.REACHED, None) if covered else (template.status, template.event)
    return dataclasses.replace(template, **arrays, status=status, event=event, solver_message=message,
                               t_start=path.t_start, t_end_path=path.t_end)


def _assemble(planner: _Planner, chain: list[Interval], switches: list[int], cost: float,
              covered: bool) -> ReconfigurationPlan:
    bounds = [0, *switches, chain[-1].b] if chain else [0]  # no chain: no run from the start moves
    segments = [Segment(iv, k0, k1) for iv, k0, k1 in zip(chain, bounds[:-1], bounds[1:], strict=True)]
    pairs = zip(segments[:-1], segments[1:], strict=True)
    reconfigurations = [transition(planner.robot, a.column("joints")[-1], b.column("joints")[0],
                                   float(a.column("t")[-1])) for a, b in pairs]
    reach = planner.grid.t(bounds[-1])
    plan = ReconfigurationPlan(segments, reconfigurations, planner.intervals, cost, planner.tracked_runs,
                               getattr(planner, "points", []), covered, reach, None)
    plan.trajectory = _trajectory(planner.path, segments, covered, plan.verdict) if segments else None
    return plan


def plan_reconfigurations(robot: Robot, path: Path, task: Task, cost: Cost,
                          search: SearchResult | None = None, samples: int = DEFAULT_SAMPLES,
                          checkpoints: int = DEFAULT_CHECKPOINTS, seed: int = 0,
                          max_points: int = MAX_POINTS, intersections: Sequence = (),
                          progress: Callable[[str], None] | None = None, step: float | None = None,
                          **track_options) -> ReconfigurationPlan:
    """The fewest smooth segments covering ``path`` (over the sampled set), and the switches between them.

    Args:
        robot, path, task: the arm, the path and its task.
        cost: the search's cost; among covers with the fewest segments the cheapest is chosen.
        search: the start search already run on this path: its trials are the intervals from the start,
            and if it found a smooth start, the plan is that run alone (0 reconfigurations).
        samples: IK samples per sample point; ``checkpoints``: sample points evenly inside the path.
        seed: seed of the IK sampling; ``max_points``: most sample points.
        intersections: path-barrier intersections where Eq. 15 ends an interval (as in the search).
        progress: called with a line of text after each sample point.
        step, **track_options: options of :func:`kinsmooth.tracker.track` (``singular_tol``, ...);
            ``step=None``: the path's default (:meth:`Path.default_step`).

    Raises:
        OptionError: ``samples`` < 1, ``checkpoints`` < 0 or ``max_points`` < 1.
    """
    if samples < 1 or checkpoints < 0 or max_points < 1:
        raise OptionError(f"reconfigure needs samples >= 1, checkpoints >= 0 and max_points >= 1, got "
                          f"{samples}, {checkpoints}, {max_points}")
    step = path.default_step() if step is None else step
    planner = _Planner(robot, path, task, cost, samples, seed, intersections, progress,
                       {"step": step, **track_options})
    points = [0]
    if search is not None:
        trials = [search.chosen] if search.chosen is not None else search.trials
        for trial in trials:
            origin = (path.t_start, np.asarray(trial.q0))
            planner.add(interval_from_runs(robot, planner.grid, origin, trial.run, None, intersections))
        points = [] if search.chosen is not None else points[1:]
    if search is None or search.chosen is None:
        n = planner.grid.n
        points += [int(round(n * i / (checkpoints + 1))) for i in range(1, checkpoints + 1)]
        points.append(planner.grid.last_full)
    planner.build(points, max_points)
    chain, reach = planner.greedy()
    if reach < planner.grid.n:
        switches = [planner.switch(a, b)[0] for a, b in zip(chain[:-1], chain[1:], strict=True)]
        return _assemble(planner, chain, switches, np.inf, covered=False)
    best, switches, value = planner.best_chain()
    if len(best) != len(chain):  # the programme minimises the count first: it must agree with greedy
        raise RuntimeError(f"cover programme found {len(best)} segments, greedy {len(chain)}")
    return _assemble(planner, best, switches, value, covered=True)

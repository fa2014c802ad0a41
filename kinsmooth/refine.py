"""Refinement of the chosen start over the self-motion manifold at the path's first point, in batched rounds.

A point ``u`` of the null space of the task Jacobian at the start maps to the start that
:func:`~kinsmooth.sampling.inverse_kinematics_batch` finds from ``q0 + N u``. A batched pattern search
looks for the cheapest feasible ``u``: each round tracks a pattern of candidates around the best point so
far (along every null-space direction, at ``L`` fractions of the pattern's size on either side) as the lanes
of one batched run (:func:`kinsmooth.batch_tracker.track_batch`); the centre moves to the cheapest candidate,
the size doubles when that one is at the pattern's edge and shrinks by ``L`` when the centre stays the
cheapest (in one dimension also when the cheapest lies between two dearer points). In one dimension (a
redundant arm with one degree of redundancy, the shipped examples' case) the rounds aim at the minimum:

- the first round's offsets double from one to the next (:data:`EXPANSION`), so that one round brackets
  a minimum at any scale from a sixteenth to eight times :data:`REFINE_SIZE` (the Panda circle's lies 0.24
  away: one round where doubling the pattern took two more);
- where the cheapest candidate keeps the joint-limit margin and its neighbour falls short of that only,
  the minimum is usually where the margin is met (the paper's example): the next round's candidates close
  in on where the margin slack interpolates to zero (:data:`MARGIN_SPREAD`);
- elsewhere the next round is centred on the vertex of the parabola through the cheapest candidate and its
  neighbours, ``L`` times smaller again (the Panda circle's: 3 rounds where shrinking took 5), until a
  vertex misses.

The rounds end when the size falls below :data:`REFINE_XTOL` or the objective is flat to
:data:`REFINE_FTOL` around the centre.

The rounds screen at a coarse step (:data:`SCREEN_FACTOR` times the run's, its Newton iteration to
:data:`SCREEN_NEWTON_TOL`: a coarse run's cost differs from the run's step by an offset that hardly
changes between neighbouring starts, 4e-9 on the paper's example and 2e-4 on the Panda circle, so the
minimiser hardly moves), then the screened winner is
confirmed at the run's own step; only where it falls short there (a margin met between coarse steps) do
rounds at the run's step go on from it. A run that does not reach the end, is interrupted at an
intersection (Eq. 15), or comes closer to a joint limit than ``min_margin`` is infeasible (penalised by how
far it falls short); only runs at the run's own step can be chosen, so the result is never worse than the
start.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.linalg import null_space

from .batch_tracker import track_batch
from .costs import Cost, StartCost
from .defaults import DEFAULT_REFINE_EVALUATIONS
from .intersections import Intersection
from .options import TrackOptions
from .path import Path
from .records import TrackResult
from .robot import Robot
from .sampling import IK_ACCEPT, inverse_kinematics_batch
from .tasks import Task
from .tracker import step_grid
from .verdicts import Trial, interruption
from .workers import Context, Workers

#: Candidates tracked together in one round (the lanes of one batched run).
REFINE_LANES = 16
#: Initial size of the pattern along each null-space direction [rad or m].
REFINE_SIZE = 0.05
#: A round that closes in on the joint-limit margin's boundary spreads its candidates around where the
#: slack interpolates to zero, over the distance between the cheapest point and its neighbour past the
#: boundary divided by this (on either side): the slack is smooth, so the interpolation is close (the
#: paper's example: 1e-3 of that distance in the first such round).
MARGIN_SPREAD = 32.0
#: In one dimension, the first round's offsets grow by this factor from one to the next (around
#: :data:`REFINE_SIZE`); at most 2, so that the offset of the cheapest one is the size of its bracket.
EXPANSION = 2.0
#: The pattern search stops when its size falls below this [rad or m] ...
REFINE_XTOL = 1e-7
#: ... or when the objective is flat around the cheapest point (:func:`_flat`) to this times
#: ``max(1, |cost|)``: relative for costs above 1, absolute below.
REFINE_FTOL = 1e-7
#: The screening rounds track at this multiple of the run's step.
SCREEN_FACTOR = 16
#: ... to this Newton tolerance [units of q]: far below the coarse run's own error (its cost differs by
#: 4e-9 to 2e-4 from the run's step), and a third fewer Newton iterations than the run's at that step.
SCREEN_NEWTON_TOL = 1e-8
#: Largest number of screening rounds (they stop early, see :data:`REFINE_XTOL` and :data:`REFINE_FTOL`).
SCREEN_ROUNDS = 10
#: Size of the pattern at the run's step where the screened winner falls short there [rad or m].
CONFIRM_SIZE = 1e-4
#: Screening needs at least this many coarse steps along the path (else the rounds all confirm).
SCREEN_MIN_STEPS = 50


@dataclass
class Refinement:
    """What the local optimisation over the self-motion manifold did.

    Attributes:
        dim: dimension of the self-motion manifold at the start (0: nothing to refine).
        evaluations: tracked runs spent at the run's step.
        initial_cost: cost of the start it began from; ``cost``: cost of the best feasible start found.
        improved: whether it found a cheaper feasible start.
        screened: tracked runs spent screening at the coarse step.
        ahead: of the runs at the run's step, those a worker had tracked ahead (not in :meth:`to_dict`:
            it depends on the jobs, the results do not).
    """

    dim: int
    evaluations: int
    initial_cost: float
    cost: float
    improved: bool
    screened: int = 0
    ahead: int = 0

    def to_dict(self) -> dict:
        return {"dim": self.dim, "evaluations": self.evaluations, "initial_cost": self.initial_cost,
                "cost": self.cost, "improved": self.improved, "screened": self.screened}


class _Objective:
    """Costs of candidate null-space points, each batch of them tracked as the lanes of one run; keeps the
    best feasible trial at the run's step."""

    def __init__(self, robot: Robot, path: Path, task: Task, cost: Cost, start: Trial, N: np.ndarray,
                 intersections: Sequence[Intersection], options: TrackOptions, workers: Workers | None):
        self.robot, self.path, self.task, self.cost, self.start, self.N = robot, path, task, cost, start, N
        self.intersections, self.options, self.workers = intersections, options, workers
        self.tracking: tuple | None = None  # (start, Ahead): a run at the run's step a worker tracks ahead
        self.ahead = 0  # such runs taken
        self.penalty = start.cost + abs(start.cost) + 1.0
        self.wanted = np.array(options.margins([j.angular for j in robot.joints]))
        self.best_cost, self.best = start.cost, None
        self.screen_bound = start.cost  # the cheapest start feasible at the coarse step (a start-only cost)
        self.runs = {True: 0, False: 0}  # tracked runs at the run's step (True) and screening (False)
        self.slack = np.empty(0)  # per candidate of the last call: its run's margin slack (NaN: unknown)

    def starts(self, U: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The starts of the null-space points ``U`` (rows) and their IK residuals."""
        t0 = self.path.t_start
        return inverse_kinematics_batch(self.robot, self.task, t0, self.start.q0 + U @ self.N.T)

    def track_ahead(self, u: np.ndarray) -> None:
        """Have an idle worker track the start of ``u`` at the run's step, in case it is the one confirmed
        (:meth:`kinsmooth.workers.Workers.ahead`): the same run, bitwise, as this process would track."""
        if self.workers is None:
            return
        X, residuals = self.starts(u[None, :])
        if residuals[0] > IK_ACCEPT:
            return
        ahead = self.workers.ahead(_track_start, (X[0], self.options))
        if ahead is not None:
            self.tracking = X[0], ahead

    def _runs(self, starts: list[np.ndarray], options: TrackOptions, confirm: bool
              ) -> list[list[TrackResult]]:
        """The runs of ``starts``; a worker's, tracked ahead, where it is the one start confirmed."""
        ahead = self.tracking
        if confirm and len(starts) == 1 and ahead is not None and np.array_equal(ahead[0], starts[0]):
            run, self.tracking = ahead[1].result(), None
            self.ahead += 1
            return [[run]]
        return track_batch(self.robot, self.path, starts, [np.zeros((1, self.robot.nv))] * len(starts),
                           self.task, options)

    def __call__(self, U: np.ndarray, confirm: bool) -> np.ndarray:
        """The objective at the rows of ``U``, tracked at the run's step (``confirm``) or the coarse one."""
        t0, t_end = self.path.t_start, self.path.t_end
        X, residuals = self.starts(U)
        values = np.full(len(U), self.penalty + 1.0)
        self.slack = np.full(len(U), np.nan)
        todo = []
        for k, (x, residual) in enumerate(zip(X, residuals, strict=True)):
            if residual > IK_ACCEPT or any(b.gap(self.robot.to_q(x)) <= 0 for b in self.options.barriers):
                continue  # off the path, or in collision: not a start
            if isinstance(self.cost, StartCost):  # a start no cheaper than the best cannot be chosen
                values[k] = self.cost.evaluate(np.array([t0]), x[None, :], t0, t_end)
                if values[k] >= (self.best_cost if confirm else self.screen_bound):
                    continue
            todo.append(k)
        if not todo:
            return values
        options = self.options
        if not confirm:
            options = dataclasses.replace(options, step=options.step * SCREEN_FACTOR,
                                          newton_tol=max(options.newton_tol, SCREEN_NEWTON_TOL))
        runs = self._runs([X[k] for k in todo], options, confirm)
        self.runs[confirm] += len(todo)
        for k, (run,) in zip(todo, runs, strict=True):
            values[k] = self._value(k, X[k], run, confirm)
        return values

    def _value(self, k: int, x: np.ndarray, run: TrackResult, confirm: bool) -> float:
        if not run.reached or interruption(self.robot, run, self.intersections):
            return self.penalty + (1.0 - run.fraction)
        self.slack[k] = _margin_slack(run, self.wanted)
        shortfall = max(0.0, -self.slack[k])  # NaN (no margin wanted): 0
        if shortfall > 0:
            return self.penalty + shortfall
        c = self.cost(run)
        if not confirm and isinstance(self.cost, StartCost):
            self.screen_bound = min(self.screen_bound, c)
        if confirm and c < self.best_cost:
            self.best_cost = c
            self.best = Trial(-1, x, "refined", run, c, redundancy=self.start.redundancy)
        return c


@dataclass
class _Focus:
    """A round around a point instead of the centre, in one dimension: the point (where the margin is met,
    or a parabola's vertex), the size of the plain pattern the round stands in for [rad or m], and the
    point past the margin's boundary as ``(u, value, slack)`` (``None`` for a vertex)."""

    point: np.ndarray
    plain: float
    beyond: tuple | None = None


def _pattern_search(objective: _Objective, centre: np.ndarray, value: float, size: float, confirm: bool,
                    rounds: int, budget: int, xtol: float, expand: bool = False
                    ) -> tuple[np.ndarray, float, float]:
    """Rounds of the batched pattern search from ``centre`` (objective ``value``) with pattern ``size``,
    at most ``rounds`` of them and ``budget`` tracked runs, until the size falls below ``xtol`` or the
    objective is flat (:func:`_flat`); returns the final centre, value and size. In one dimension, with
    ``expand`` the first round's offsets grow geometrically (:func:`_fractions`) and the next size is the
    scale at which the cheapest candidate lies, and the next round may be around a point
    (:func:`_line_focus`); in more, every round is the plain pattern."""
    d, slack, focus = len(centre), math.nan, None  # slack: the centre's margin slack
    parabolic = d == 1  # vertices tried: until one misses (the objective is no parabola there)
    for round_ in range(rounds):
        lanes = min(REFINE_LANES, budget - objective.runs[confirm]) - (focus is not None)
        L = lanes // (2 * d)
        if L < 1 or (size if focus is None else focus.plain) < xtol:  # (a round around a point: try it)
            break
        geometric = expand and round_ == 0 and d == 1
        fractions = _fractions(L, geometric)
        offsets = np.concatenate([s * np.outer(fractions, axis) for axis in np.eye(d) for s in (-1.0, 1.0)])
        at = centre if focus is None else focus.point
        U = at + size * offsets if focus is None else np.vstack([at + size * offsets, at])
        if not confirm and focus is not None and focus.beyond is None:  # a vertex: often the cheapest
            objective.track_ahead(at)  # of its round, and then of the last (the Panda circle's)
        values = objective(U, confirm)
        k = int(np.argmin(values))
        better = values[k] < value
        scale = size * fractions[k % L] if k < len(offsets) else 0.0  # the cheapest one's offset (or 0)
        if better and k < len(offsets) and k % L == L - 1:  # at the pattern's edge: look further (from a
            # round around a point: with the plain pattern it stood in for, no more vertices)
            centre, value, slack = U[k], float(values[k]), objective.slack[k]
            size = 2.0 * scale if focus is None else focus.plain
            parabolic, focus = parabolic and (focus is None or focus.beyond is not None), None
            continue
        if focus is None and better and d > 1:  # inside: the other directions may still improve
            centre, value, slack = U[k], float(values[k]), objective.slack[k]
            continue
        # the centre, or on a line a point between two dearer ones: the minimum is within size / L
        samples, sampled, slacks = _samples(centre, value, slack, U, values, objective.slack, focus)
        # a round around a point that found nothing cheaper: lying to one side of the centre, it gives way to
        # the plain pattern it stood in for (unless a round around the margin's boundary follows, which then
        # spreads over the whole bracket); one around a vertex ends the vertex rounds
        missed = focus is not None and not better
        retreat = missed and not U[:, 0].min() < centre[0] < U[:, 0].max()
        spread = missed and focus.beyond is not None
        parabolic = parabolic and not (missed and focus.beyond is None)
        if better:
            centre, value, slack = U[k], float(values[k]), objective.slack[k]
        # between the neighbours of the cheapest: a geometric round's bracket is its offset (the next
        # offset out is twice as far), the centre's its smallest offset
        size = (focus.plain if retreat else (scale if better else size * fractions[0]) if geometric
                else size / L)
        if d == 1:
            focus, size = _line_focus(samples, sampled, slacks, objective.penalty, size, L,
                                      parabolic and not geometric, spread)
        if _flat(samples, sampled, objective.penalty):
            break
    return centre, value, size


def _samples(centre: np.ndarray, value: float, slack: float, U: np.ndarray, values: np.ndarray,
             slacks: np.ndarray, focus: _Focus | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The points a round's decisions read (rows), their values and margin slacks: the centre first (so
    that a tie keeps it), the round's candidates, and the point past the margin's boundary if the round
    was around it."""
    points, sampled, slacked = np.vstack([centre, U]), np.append(value, values), np.append(slack, slacks)
    if focus is not None and focus.beyond is not None:
        u, v, s = focus.beyond
        points, sampled, slacked = np.vstack([points, u]), np.append(sampled, v), np.append(slacked, s)
    return points, sampled, slacked


def _line_focus(U: np.ndarray, values: np.ndarray, slacks: np.ndarray, penalty: float, size: float, L: int,
                parabolic: bool, spread: bool = False) -> tuple[_Focus | None, float]:
    """In one dimension, after a round (its points ``U``, ``values`` and margin ``slacks``), the next round
    around a point and its size, where there is one: where the margin is met (:func:`_margin_bracket`,
    :data:`MARGIN_SPREAD`; with ``spread``, after such a round whose candidates all fell short, the middle
    of the bracket and all of it), or (``parabolic``) the vertex of the parabola through the cheapest point
    and its neighbours (:func:`_vertex`), its pattern ``L`` times smaller than the plain one (``size``);
    else ``(None, size)``."""
    bracket = _margin_bracket(U, values, slacks)
    if bracket is not None:
        point, n, width = bracket
        beyond = (U[n], values[n], slacks[n])
        if spread:  # the interpolation overshot: evenly over the bracket, inside its ends
            return _Focus(0.5 * (U[int(np.argmin(values))] + U[n]), size, beyond), 0.5 * width * L / (L + 1)
        return _Focus(point, size, beyond), width / MARGIN_SPREAD
    vertex = _vertex(U, values, penalty) if parabolic else None
    return (None, size) if vertex is None else (_Focus(vertex, size), size / L)


def _margin_bracket(U: np.ndarray, values: np.ndarray, slacks: np.ndarray
                    ) -> tuple[np.ndarray, int, float] | None:
    """In one dimension, when the cheapest of the points ``U`` (rows) keeps more than the joint-limit margin
    and its nearest neighbour on one side falls short of it (a run that reached the end, uninterrupted):
    where the margin is met between the two (their ``slacks``, :func:`_margin_slack`, interpolated
    linearly), that neighbour's row and how far it is [rad or m]; else ``None``."""
    best = int(np.argmin(values))
    offset = U[:, 0] - U[best, 0]
    if not slacks[best] > 0:
        return None
    for n in _nearest(offset, np.arange(len(U))):
        if n is not None and slacks[n] < 0:
            share = slacks[best] / (slacks[best] - slacks[n])
            return U[best] + share * (U[n] - U[best]), n, float(abs(offset[n]))
    return None


def _vertex(U: np.ndarray, values: np.ndarray, penalty: float) -> np.ndarray | None:
    """In one dimension: the vertex of the parabola through the cheapest of the points ``U`` (rows) and its
    nearest neighbours on either side, when both are feasible (``values`` below ``penalty``); else ``None``.
    It lies between the neighbours (the cheapest is in the middle, so the parabola opens upwards)."""
    best = int(np.argmin(values))
    offset = U[:, 0] - U[best, 0]
    near = _nearest(offset, np.flatnonzero(values < penalty))
    if None in near:
        return None
    (a, c), fb = offset[near], values[best]
    fa, fc = values[near]
    denominator = c * (fb - fa) - a * (fb - fc)
    if denominator == 0:  # all three equal: no parabola
        return None
    return U[best] - 0.5 * (a * a * (fb - fc) - c * c * (fb - fa)) / denominator


def _fractions(L: int, geometric: bool) -> np.ndarray:
    """Offsets of a pattern's ``L`` candidates on either side, as fractions of its size: evenly spaced up to
    1, or (``geometric``) growing by :data:`EXPANSION` from one to the next around 1 (L = 8: 1/16 to 8)."""
    if geometric:
        return EXPANSION ** (np.arange(L) - (L - 1) // 2 - (L > 1))
    return np.arange(1, L + 1) / L


def _flat(U: np.ndarray, values: np.ndarray, penalty: float) -> bool:
    """Whether the objective is flat to :data:`REFINE_FTOL` around the cheapest of the points ``U`` (rows)
    of a round (the first of equally cheap ones): along every axis it has a neighbour on either side (among
    the points that differ from it along that axis only), and the nearest ones are dearer by at most that
    much where feasible (``< penalty``; an infeasible one is left out), one at least feasible per axis. For
    an objective convex along each axis no point between them on those axes is cheaper by more than that."""
    best = int(np.argmin(values))
    offset = U - U[best]
    tol = REFINE_FTOL * max(1.0, abs(values[best]))
    for axis in range(U.shape[1]):
        line = np.flatnonzero((np.count_nonzero(offset, axis=1) == 1) & (offset[:, axis] != 0))
        near = _nearest(offset[:, axis], line)
        feasible = [values[i] for i in near if i is not None and values[i] < penalty]
        if None in near or not feasible or max(feasible) - values[best] > tol:
            return False
    return True


def _nearest(offset: np.ndarray, rows: np.ndarray) -> list[int | None]:
    """Of the ``rows`` (indices), the one with the smallest negative ``offset`` and the one with the
    smallest positive one (``None``: none on that side)."""
    sides = (rows[offset[rows] < 0], rows[offset[rows] > 0])
    return [int(side[np.argmin(np.abs(offset[side]))]) if len(side) else None for side in sides]


def refine(robot: Robot, path: Path, task: Task, cost: Cost, start: Trial, step: float | None = None,
           z_correction: bool | None = None, evaluations: int = DEFAULT_REFINE_EVALUATIONS,
           intersections: Sequence[Intersection] = (), *, options: TrackOptions | None = None,
           workers: Workers | None = None, **track_options) -> tuple[Trial | None, Refinement]:
    """The batched pattern search over the self-motion manifold at the first point, from a feasible trial.

    Screening rounds at :data:`SCREEN_FACTOR` times the step (where the path has at least
    :data:`SCREEN_MIN_STEPS` such steps), the winner confirmed at the run's step; rounds at the run's step
    (all of them without screening) spend at most ``evaluations`` tracked runs there. For a cost that
    depends on the start only, a start no cheaper than the best so far is not tracked (it cannot be chosen).
    ``step``, ``z_correction`` and ``track_options`` override ``options``; its ``min_margin`` is the
    clearance kept from every joint limit along the trajectory. ``workers`` (of the same robot, path and
    task) may track a likely winner at the run's step ahead, while this process screens: the same result.

    Returns:
        The best feasible refined trial if it is cheaper than ``start`` (else ``None``), and a summary.

    Raises:
        ValueError: ``workers`` of another robot, path or task.
    """
    options = TrackOptions.build(options, step=step, z_correction=z_correction, **track_options)
    options = options.for_path(path)
    if workers is not None and not workers.serves(robot, path, task):
        raise ValueError("refine: the workers were started for another robot, path or task")
    N = null_space(task.evaluate(robot.to_q(start.q0), path.t_start)[1])
    summary = Refinement(N.shape[1], 0, start.cost, start.cost, False)
    if N.shape[1] == 0 or evaluations < 1:
        return None, summary
    objective = _Objective(robot, path, task, cost, start, N, intersections, options, workers)
    centre, value, size = np.zeros(N.shape[1]), start.cost, REFINE_SIZE
    screened = len(step_grid(path, options.step * SCREEN_FACTOR)) > SCREEN_MIN_STEPS
    if screened:
        centre, _, _ = _pattern_search(objective, centre, value, size, False, SCREEN_ROUNDS,
                                       SCREEN_ROUNDS * REFINE_LANES, REFINE_XTOL, expand=True)
        if np.any(centre != 0):
            value, size = float(objective(centre[None, :], True)[0]), CONFIRM_SIZE
        if value <= start.cost:  # confirmed (or nothing better screened)
            size = 0.0
    _pattern_search(objective, centre, value, size, True, evaluations, evaluations, REFINE_XTOL,
                    expand=not screened)
    summary.evaluations, summary.screened, summary.ahead = objective.runs[True], objective.runs[False], \
        objective.ahead
    summary.cost, summary.improved = objective.best_cost, objective.best is not None
    return objective.best, summary


def _margin_slack(run: TrackResult, wanted: np.ndarray) -> float:
    """How much farther from the joint limits than ``wanted`` (per joint) the run stays, at its closest
    [rad or m]: negative where it comes closer; NaN when no margin is wanted or none was recorded."""
    if run.limit_distance is None or not np.any(wanted > 0):
        return math.nan
    return float(np.min(run.limit_distance - wanted))


def _track_start(context: Context, piece: tuple[np.ndarray, TrackOptions]) -> TrackResult:
    """The run of one start (a piece of :meth:`_Objective.track_ahead`)."""
    start, options = piece
    return track_batch(context.robot, context.path, [start], [np.zeros((1, context.robot.nv))], context.task,
                       options)[0][0]

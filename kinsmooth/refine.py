"""Refinement of the chosen start over the self-motion manifold at the path's first point, in batched rounds.

A point ``u`` of the null space of the task Jacobian at the start maps to the start that
:func:`~kinsmooth.sampling.inverse_kinematics_batch` finds from ``q0 + N u``. The batched pattern search
(:mod:`kinsmooth.pattern_search`, from :data:`REFINE_SIZE`) looks for the cheapest feasible ``u``, each
round's candidates tracked as the lanes of one batched run (:func:`kinsmooth.batch_tracker.track_batch`).

The rounds screen at a coarse step (:data:`SCREEN_FACTOR` times the run's, its Newton iteration to
:data:`SCREEN_NEWTON_TOL`: a coarse run's cost differs from the run's step by an offset that hardly
changes between neighbouring starts, 4e-9 on the paper's example and 2e-4 on the Panda circle, so the
minimiser hardly moves), then the screened winner is
confirmed at the run's own step; only where it falls short there (a margin met between coarse steps) do
rounds at the run's step go on from it. A run that does not reach the end, is interrupted at an
intersection (Eq. 15), or comes closer to a joint limit than ``min_margin`` is infeasible (penalised by how
far it falls short); only runs at the run's own step can be chosen, so the result is never worse than the
start. With workers (the search's), a round around a parabola's vertex has one track the vertex's start
at the run's step meanwhile, the likely winner to confirm.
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
from .pattern_search import REFINE_LANES, REFINE_XTOL, pattern_search
from .records import TrackResult
from .robot import Robot
from .sampling import IK_ACCEPT, inverse_kinematics_batch
from .tasks import Task
from .tracker import step_grid
from .verdicts import Trial, interruption
from .workers import Context, Workers

#: Initial size of the pattern along each null-space direction [rad or m].
REFINE_SIZE = 0.05
#: The screening rounds track at this multiple of the run's step.
SCREEN_FACTOR = 16
#: ... to this Newton tolerance [units of q]: far below the coarse run's own error (its cost differs by
#: 4e-9 to 2e-4 from the run's step), and a third fewer Newton iterations than the run's at that step.
SCREEN_NEWTON_TOL = 1e-8
#: Largest number of screening rounds (they stop early: :data:`kinsmooth.pattern_search.REFINE_XTOL`,
#: :data:`~kinsmooth.pattern_search.REFINE_FTOL`).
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
        """The runs of ``starts``; a worker's, tracked ahead, where it is the one start confirmed (and the
        worker delivers it: where it was lost, or failed, this process tracks the start itself)."""
        ahead = self.tracking
        if confirm and len(starts) == 1 and ahead is not None and np.array_equal(ahead[0], starts[0]):
            self.tracking = None
            try:
                run = ahead[1].result()
            except Exception:  # noqa: BLE001 (a lost worker; an error of the run itself recurs below)
                pass
            else:
                self.ahead += 1
                return [[run]]
        return _tracked(self.robot, self.path, self.task, starts, options)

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
    if workers is not None:
        workers.task_for("refine", robot, path, task)
    N = null_space(task.evaluate(robot.to_q(start.q0), path.t_start)[1])
    summary = Refinement(N.shape[1], 0, start.cost, start.cost, False)
    if N.shape[1] == 0 or evaluations < 1:
        return None, summary
    objective = _Objective(robot, path, task, cost, start, N, intersections, options, workers)
    centre, value, size = np.zeros(N.shape[1]), start.cost, REFINE_SIZE
    screened = len(step_grid(path, options.step * SCREEN_FACTOR)) > SCREEN_MIN_STEPS
    if screened:
        centre, _, _ = pattern_search(objective, centre, value, size, False, SCREEN_ROUNDS,
                                       SCREEN_ROUNDS * REFINE_LANES, REFINE_XTOL, expand=True)
        if np.any(centre != 0):
            value, size = float(objective(centre[None, :], True)[0]), CONFIRM_SIZE
        if value <= start.cost:  # confirmed (or nothing better screened)
            size = 0.0
    pattern_search(objective, centre, value, size, True, evaluations, evaluations, REFINE_XTOL,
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


def _tracked(robot: Robot, path: Path, task: Task, starts: list[np.ndarray], options: TrackOptions
             ) -> list[list[TrackResult]]:
    """The runs of ``starts`` (each alone, no 2 pi copies), the lanes of one batched run."""
    return track_batch(robot, path, starts, [np.zeros((1, robot.nv))] * len(starts), task, options)


def _track_start(context: Context, piece: tuple[np.ndarray, TrackOptions]) -> TrackResult:
    """The run of one start (a piece of :meth:`_Objective.track_ahead`)."""
    start, options = piece
    return _tracked(context.robot, context.path, context.task, [start], options)[0][0]

"""Track a path with the minimum-norm joint motion ``q' = G(q)^T z``, ``0 = g(q, t)`` (paper Eqs. 6-7).

:func:`track` builds the index-2 DAE from a robot, a task and a path, integrates it with the Lobatto IIIA
solver from a start configuration, records the barrier monitors of :mod:`kinsmooth.monitors` at every
step, stops at the first barrier met (a joint leaving its limits, the task Jacobian or the Jacobian of the
joints not held at a limit becoming singular, an extra barrier's gap reaching 0), locates where the
barrier was crossed within that step, and returns a :class:`TrackResult` holding the whole trace.

:func:`track_shifted` tracks several starts that differ by multiples of 2 pi on revolute joints in one
run: they make the same motion (the kinematics is 2 pi-periodic), so one solve serves them all and only
their limits, held joints and extra barriers are watched lane by lane (:class:`kinsmooth.lanes.Lanes`).
:func:`track_on` continues a batched row alone from its solver state (where its batched step failed).

Extra barriers (``TrackOptions.barriers``) are objects with ``kind`` (a :class:`BarrierKind` value),
``column`` (its ``trajectory.csv`` column), ``gap(q) -> float`` (> 0 free) and ``bodies(q) -> (str, str)``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from .bounds import check_step_count
from .dae import LobattoIIIA, SolverState, StepStatus
from .errors import OptionError, StartConfigurationError
from .flow import TrackingDAE
from .lanes import Lanes, StepView, record_step
from .options import DEFAULT_STEP, START_TOLERANCE, TrackOptions
from .path import Path
from .records import Event, TrackResult, TrackStatus
from .robot import Robot
from .tasks import Task, make_task
from .trace import RunTrace

__all__ = ["DEFAULT_STEP", "START_TOLERANCE", "TrackStatus", "Event", "TrackResult", "TrackingDAE",
           "check_start", "track", "track_shifted", "track_on", "step_grid"]


#: A row gone on alone comes back into its batch after this many steps without a halved one (a shorter
#: stay alone would come back into the hard part of the path and leave again).
REJOIN_STEPS = 20


def check_start(robot: Robot, task: Task, t0: float, start: Sequence[float],
                tolerance: float = START_TOLERANCE, extra: Sequence = ()) -> np.ndarray:
    """The Pinocchio configuration of a start given in joint coordinates, checked.

    Raises:
        StartConfigurationError: wrong length, not finite, outside the limits, farther than
            ``tolerance`` (norm of the task residual [m, rad]) from the path's point at ``t0``, or on or past
            one of the ``extra`` barriers (gap <= 0).
    """
    q0 = robot.to_q(start)
    robot.check_within_limits(q0)
    residual = float(np.linalg.norm(task.evaluate(q0, t0)[0]))
    if residual > tolerance:
        raise StartConfigurationError(
            f"start {np.round(robot.coordinates(q0), 6).tolist()} puts the end-effector "
            f"{residual:.4g} [m, rad] from the path's first point (accepted: {tolerance:g})")
    for barrier in extra:
        gap = float(barrier.gap(q0))
        if not gap > 0:
            raise StartConfigurationError(
                f"start {np.round(robot.coordinates(q0), 6).tolist()} is in {barrier.kind}: "
                f"{' and '.join(repr(b) for b in barrier.bodies(q0))} ({barrier.column} = {gap:.4g})")
    return q0


def step_grid(path: Path, step: float) -> np.ndarray:
    """The path parameters of the steps from ``path.t_start`` to ``path.t_end`` (the last one shortened).

    The one place where a run's step grid is made (a bound on its size belongs here).

    Raises:
        OptionError: a step that is not a positive number.
    """
    if not (np.isfinite(step) and step > 0):
        raise OptionError(f"step must be a positive number, got {step}")
    n = check_step_count(path.t_start, path.t_end, step, path.source)
    grid = path.t_start + step * path.direction * np.arange(n + 1)
    grid[-1] = path.t_end
    return grid


def track(robot: Robot, path: Path, start: Sequence[float], task: Task | str | None = None,
          step: float | None = None, z_correction: bool | None = None, newton_tol: float | None = None,
          start_tolerance: float | None = None, progress: Callable[[float], None] | None = None,
          monitors: bool | None = None, singular_tol: float | None = None, limit_tol: float | None = None,
          *, options: TrackOptions | None = None) -> TrackResult:
    """Track ``path`` from the joint coordinates ``start`` until its end or the first barrier.

    Args:
        robot: the arm.
        path: the desired end-effector path; it is traversed in the order of its rows.
        start: joint coordinates at the first path point [rad or m].
        task: a :class:`Task`, a task kind (``xy``, ``xyz``, ``pose``, ``axis``), or ``None`` for the
            path's default.
        step, z_correction, newton_tol, start_tolerance, monitors, singular_tol, limit_tol: override the
            fields of ``options`` of the same names (see :class:`kinsmooth.options.TrackOptions`).
        progress: called with the fraction of the path covered, now and then.
        options: the run's options (default: :class:`TrackOptions` defaults).

    Raises:
        StartConfigurationError: wrong length, not finite, outside the limits, or not on the path.
        OptionError: a step that is not a positive number.
    """
    options = TrackOptions.build(options, step=step, z_correction=z_correction, newton_tol=newton_tol,
                                 start_tolerance=start_tolerance, monitors=monitors,
                                 singular_tol=singular_tol, limit_tol=limit_tol)
    return track_shifted(robot, path, start, np.zeros((1, robot.nv)), task, options, progress)[0]


def track_shifted(robot: Robot, path: Path, start: Sequence[float], shifts: np.ndarray,
                  task: Task | str | None = None, options: TrackOptions | None = None,
                  progress: Callable[[float], None] | None = None) -> list[TrackResult]:
    """Track ``path`` from ``start + shift`` for every row of ``shifts`` in one solve.

    ``shifts`` (K x nv) are multiples of 2 pi on revolute joints and 0 elsewhere: every lane makes the same
    motion (computed once, from ``start``); each lane meets its own joint limits, held joints and extra
    barriers and stops there, the others go on. The run of a lane is the shared trace shifted.

    Raises:
        StartConfigurationError, OptionError: as :func:`track`, for any lane's start.
    """
    options = (options or TrackOptions()).for_path(path)
    if not isinstance(task, Task):
        task = make_task(robot, path, task)
    grid = step_grid(path, options.step)
    task.prepare(grid)  # the targets of the grid, the start's too
    q0 = check_start(robot, task, path.t_start, start, options.start_tolerance, options.barriers)
    shifts = np.atleast_2d(np.asarray(shifts, dtype=float))
    x0 = robot.coordinates(q0)
    for shift in shifts[1:]:
        check_start(robot, task, path.t_start, x0 + shift, options.start_tolerance, options.barriers)
    return _run(robot, path, task, options, Lanes(robot, task, options, [0] * len(shifts), shifts), q0,
                None, progress)[0]


def track_on(robot: Robot, path: Path, task: Task, options: TrackOptions, lanes: Lanes, state: SolverState,
             until_steady: bool = False) -> tuple[list[TrackResult], SolverState | None]:
    """Track on alone from a solver state on the run's step grid (a batched row's, see
    :meth:`kinsmooth.dae.BatchLobattoIIIA.row_state`), for ``lanes`` (one row, their monitors so far
    carried: :meth:`Lanes.split`). The runs start with the state's point (row 0).

    With ``until_steady``, stop once past that state's step and steady again
    (:attr:`kinsmooth.dae.LobattoIIIA.steady`, the solver's state then returned: a batch can take it back).
    """
    return _run(robot, path, task, options, lanes, state.y, state, None, until_steady)


def _run(robot: Robot, path: Path, task: Task, options: TrackOptions, lanes: Lanes, q0: np.ndarray,
         state: SolverState | None, progress: Callable[[float], None] | None, until_steady: bool = False
         ) -> tuple[list[TrackResult], SolverState | None]:
    """The single-lane solve from ``q0`` (or from ``state``) to the path's end or the lanes' barriers (or,
    ``until_steady``, to a steady point past ``state``: its state returned, else ``None``)."""
    dae = TrackingDAE(task, options.self_motion, path.direction)
    solver = LobattoIIIA(dae, path.t_start, q0, path.t_end, options.step * path.direction,
                         z_correction=options.z_correction, newton_tol=options.newton_tol,
                         max_halvings=options.max_halvings)
    if state is not None:
        solver.restore(state)
    trace, row = RunTrace(), np.zeros(1, dtype=int)
    every = max(1, round(abs(path.t_end - path.t_start) / options.step) // 100)

    def record() -> None:
        record_step(trace, lanes, solver.t, row, dae.point(solver.t, solver.y), solver.z[None],
                    None if solver.stage_z is None else solver.stage_z[None], np.array([solver.residual]),
                    np.array([solver.newton_iterations]), solver.newton_matrix[None],
                    solver.newton_inverse[None])

    def view() -> StepView:
        return StepView(solver.t, np.array([solver.n_steps]), solver.y[None], lambda _: solver.dense_output())

    record()
    steady, halvings, calm = None, 0, 0  # calm: steps since the last halved one
    while solver.status is StepStatus.RUNNING and len(lanes.active):
        solver.step()
        if solver.status is StepStatus.FAILED:
            lanes.fail(view(), solver.message, len(trace.t))
            break
        record()
        lanes.cross(view, len(trace.t))
        if progress is not None and solver.n_steps % every == 0:
            progress(path.fraction(solver.t))
        if solver.n_halvings > halvings:
            halvings, calm = solver.n_halvings, 0
        calm += 1
        if (until_steady and calm > REJOIN_STEPS and solver.status is StepStatus.RUNNING and len(lanes.active)
                and solver.steady):
            steady = solver.state()
            break
    shared = trace.arrays(0, task, task.targets_along(trace.t))
    counters = {"nfev": solver.nfev, "njev": solver.njev, "nlu": solver.nlu, "halvings": solver.n_halvings}
    return [lanes.result(lane, shared, counters, path) for lane in range(len(lanes.row))], steady

"""Track a path with the minimum-norm joint motion ``q' = G(q)^T z``, ``0 = g(q, t)`` (paper Eqs. 6-7).

:func:`track` builds the index-2 DAE from a robot, a task and a path, integrates it with the Lobatto IIIA
solver from a start configuration, records the barrier monitors of :mod:`kinsmooth.monitors` at every
step, stops at the first barrier met (a joint leaving its limits, the task Jacobian or the Jacobian of the
joints not held at a limit becoming singular, an extra barrier's gap reaching 0), locates where the
barrier was crossed within that step, and returns a :class:`TrackResult` holding the whole trace.

:func:`track_shifted` tracks several starts that differ by multiples of 2 pi on revolute joints in one
run: they make the same motion (the kinematics is 2 pi-periodic), so one solve serves them all and only
their limits, held joints and extra barriers are watched lane by lane.

Extra barriers (``TrackOptions.barriers``) are objects with ``kind`` (a :class:`BarrierKind` value),
``column`` (its ``trajectory.csv`` column), ``gap(q) -> float`` (> 0 free) and ``bodies(q) -> (str, str)``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from .bounds import check_step_count
from .dae import LobattoIIIA, StepInterpolant, StepStatus, locate
from .errors import OptionError, StartConfigurationError
from .flow import Trace, TrackingDAE
from .monitors import coupled_sigma_min, crossability, limit_distances, path_motion, sigma_min
from .options import DEFAULT_STEP, START_TOLERANCE, BarrierKind, TrackOptions
from .path import Path
from .records import Event, TrackResult, TrackStatus
from .robot import Robot
from .tasks import Task, make_task

__all__ = ["DEFAULT_STEP", "START_TOLERANCE", "TrackStatus", "Event", "TrackResult", "TrackingDAE",
           "check_start", "track", "track_shifted", "step_grid"]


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
    n = check_step_count(path.t_start, path.t_end, step)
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
    lanes = [_Lane(robot, task, options, s) for s in shifts]
    for lane in lanes[1:]:
        check_start(robot, task, path.t_start, x0 + lane.shift, options.start_tolerance, options.barriers)
    dae = TrackingDAE(task, options.self_motion, path.direction)
    solver = LobattoIIIA(dae, path.t_start, q0, path.t_end, options.step * path.direction,
                         z_correction=options.z_correction, newton_tol=options.newton_tol,
                         max_halvings=options.max_halvings)
    trace = Trace(solver)
    sigma = _sigma(dae, solver, options)
    for lane in lanes:
        lane.record(dae.jacobian(solver.t, solver.y), x0, sigma, solver.y)
    active, every = list(lanes), max(1, (len(grid) - 1) // 100)
    while solver.status is StepStatus.RUNNING and active:
        solver.step()
        if solver.status is StepStatus.FAILED:
            for lane in active:
                lane.fail(solver, trace.rows)
            break
        trace.append(solver)
        G, x = dae.jacobian(solver.t, solver.y), robot.coordinates(solver.y)
        sigma = _sigma(dae, solver, options)
        for lane in list(active):
            lane.record(G, x, sigma, solver.y)
            if lane.crossing(solver, trace.rows):
                active.remove(lane)
        if progress is not None and solver.n_steps % every == 0:
            progress(path.fraction(solver.t))
    shared = trace.arrays(task)
    return [lane.result(shared, solver, path) for lane in lanes]


def _sigma(dae: TrackingDAE, solver: LobattoIIIA, options: TrackOptions) -> float | None:
    return sigma_min(dae.jacobian(solver.t, solver.y)) if options.monitors else None


class _Lane:
    """One start of a shifted run: its monitors, its barrier crossing and its result."""

    def __init__(self, robot: Robot, task: Task, options: TrackOptions, shift: np.ndarray):
        self.robot, self.task, self.options, self.shift = robot, task, options, shift
        self.zero = not np.any(shift)
        self.sigma: list[float] = []
        self.distance: list[np.ndarray] = []
        self.coupled: list[float] = []
        self.held: list[np.ndarray] = []  # the last two steps' held joints only
        self.gaps: list[list[float]] = [[] for _ in options.barriers]
        self.stop: int | None = None  # number of rows when the lane stopped
        self.event: Event | None = None
        self.message = ""

    def q(self, y: np.ndarray) -> np.ndarray:
        """The lane's configuration where the shared run is at ``y``."""
        return y if self.zero else self.robot.integrate(y, self.shift)

    def record(self, G: np.ndarray, x: np.ndarray, sigma: float | None, y: np.ndarray) -> None:
        """Store the monitors of an accepted step (``x``: the shared joint coordinates there)."""
        distance = limit_distances(self.robot, x if self.zero else x + self.shift)
        self.distance.append(distance)
        if sigma is not None:
            held = np.flatnonzero(distance <= self.options.limit_tol)
            self.sigma.append(sigma)
            self.held = [*self.held[-1:], held]
            self.coupled.append(coupled_sigma_min(G, held))
        for barrier, column in zip(self.options.barriers, self.gaps, strict=True):
            column.append(float(barrier.gap(self.q(y))))

    def fail(self, solver: LobattoIIIA, rows: int) -> None:
        self.stop, self.message = rows, solver.message
        if self.sigma:
            self.message += (f"; there the task Jacobian's smallest singular value is {self.sigma[-1]:.3g} "
                             f"(singular below {self.options.singular_tol:g}, {self.sigma[0]:.3g} at the "
                             "start)")
        self.event = Event(BarrierKind.NEWTON_FAILURE, None, None, solver.n_steps, solver.t,
                           tuple(self.robot.coordinates(self.q(solver.y))))

    # -- the barriers crossed in the last step ------------------------------------------------------------
    def _singular_entered(self) -> bool:
        return self.sigma[-1] < self.options.singular_tol <= self.sigma[-2]

    def _coupled_entered(self) -> bool:
        """A set of held joints whose complement is singular appeared in the last step."""
        if not self.coupled[-1] < self.options.singular_tol:          # also False for NaN: nothing held
            return False
        same = np.array_equal(self.held[-1], self.held[-2])
        return not (same and self.coupled[-2] < self.options.singular_tol)

    def _sigma_gap(self, q: np.ndarray, t: float) -> float:
        return sigma_min(self.task.evaluate(q, t)[1]) - self.options.singular_tol

    def _coupled_gap(self, q: np.ndarray, t: float) -> float:
        """<= 0 where every joint held now is within the tolerance and its complement is singular."""
        held = self.held[-1]
        distance = limit_distances(self.robot, self.robot.coordinates(q))[held]
        sigma = coupled_sigma_min(self.task.evaluate(q, t)[1], held)
        return max(float(distance.max()) - self.options.limit_tol, sigma - self.options.singular_tol)

    def _crossable_here(self, solver: LobattoIIIA) -> bool:
        """Whether the arm, at the solver's point, can move on along the path (first/second-order test)."""
        y = self.q(solver.y)
        velocity, acceleration = path_motion(self.task, y, solver.t)
        x = self.robot.coordinates(y)
        return crossability(self.task, x, velocity, acceleration, t=solver.t).crossable

    def crossing(self, solver: LobattoIIIA, rows: int) -> bool:
        """Whether the lane met a barrier in the solver's last step; if so its event is located and the
        lane stops."""
        distance, robot = self.distance[-1], self.robot
        gaps: list[tuple[BarrierKind, list[int], Callable[[np.ndarray, float], float], object]] = []
        if distance.min() < 0:  # cheaper than flatnonzero on every step
            for i in np.flatnonzero(distance < 0):
                gaps.append((BarrierKind.JOINT_LIMIT, [int(i)], lambda q, t, i=i: limit_distances(
                    robot, robot.coordinates(q))[i], None))
        if self.sigma and self._singular_entered():
            gaps.append((BarrierKind.SINGULARITY, [], self._sigma_gap, None))
        if self.sigma and self._coupled_entered() and not self._crossable_here(solver):
            gaps.append((BarrierKind.COUPLED_SINGULARITY, self.held[-1].tolist(), self._coupled_gap, None))
        for barrier, column in zip(self.options.barriers, self.gaps, strict=True):
            if column[-1] <= 0:
                gaps.append((BarrierKind(barrier.kind), [], lambda q, t, b=barrier: float(b.gap(q)), barrier))
        if not gaps:
            return False
        interp = solver.dense_output()
        located = []
        for kind, joints, gap, barrier in gaps:
            t_star = locate(lambda t, gap=gap: gap(self.q(interp(t)), t), interp.t_old, interp.t_new)
            located.append((abs(t_star - interp.t_old), t_star, kind.value, joints, kind, barrier))
        _, t_star, _, joints, kind, barrier = min(located, key=lambda item: item[:4])
        self.event = self._event(solver, interp, kind, joints, t_star, barrier)
        self.stop = rows
        return True

    def _event(self, solver: LobattoIIIA, interp: StepInterpolant, kind: BarrierKind, joints: list[int],
               t_star: float, barrier) -> Event:
        robot, q_star = self.robot, self.q(interp(t_star))
        first = joints[0] if joints else None
        return Event(kind, None if first is None else robot.joint_names[first], first, solver.n_steps,
                     solver.t, tuple(robot.coordinates(self.q(solver.y))),
                     joints=tuple(robot.joint_names[i] for i in joints), t_star=float(t_star),
                     q_star=tuple(float(v) for v in robot.coordinates(q_star)),
                     point=tuple(float(v) for v in self.task.achieved(q_star)),
                     bodies=None if barrier is None else tuple(barrier.bodies(q_star)))

    # -- the result ---------------------------------------------------------------------------------------
    def result(self, shared: dict, solver: LobattoIIIA, path: Path) -> TrackResult:
        """The lane's run: the shared trace up to where it stopped, shifted."""
        rows = slice(0, self.stop)
        arrays = {k: v[rows] for k, v in shared.items()}
        if not self.zero:
            arrays["joints"] = arrays["joints"] + self.shift
            arrays["q"] = np.array([self.q(y) for y in arrays["q"]])
        monitors = {}
        if self.sigma:
            monitors = {"sigma_min": np.array(self.sigma), "limit_distance": np.array(self.distance),
                        "coupled_sigma_min": np.array(self.coupled)}
        status = BarrierKind.REACHED if self.event is None else BarrierKind(self.event.kind)
        return TrackResult(
            status=status, solver_message=self.message, task=self.task.kind,
            joint_names=list(self.robot.joint_names),
            components=list(self.task.components), **arrays, event=self.event, t_start=path.t_start,
            t_end_path=path.t_end,
            counters={"nfev": solver.nfev, "njev": solver.njev, "nlu": solver.nlu,
                      "halvings": solver.n_halvings},
            options=self.options, **monitors,
            barrier_gaps={b.column: np.array(g)
                          for b, g in zip(self.options.barriers, self.gaps, strict=True)})

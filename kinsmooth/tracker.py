"""Track a path with the minimum-norm joint motion ``q' = G(q)^T z``, ``0 = g(q, t)`` (paper Eqs. 6-7).

:func:`track` builds the index-2 DAE from a robot, a task and a path, integrates it with the Lobatto IIIA
solver from a start configuration, records the barrier monitors of :mod:`kinsmooth.monitors` at every
step, stops at the first barrier met (a joint leaving its limits, the task Jacobian or the Jacobian of the
joints not held at a limit becoming singular), locates where the barrier was crossed within that step, and
returns a :class:`TrackResult` holding the whole trace.
"""

from __future__ import annotations

import enum
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from .bounds import check_step_count
from .dae import NEWTON_TOL, IndexTwoDAE, LobattoIIIA, StepInterpolant, StepStatus, locate
from .errors import OptionError, StartConfigurationError
from .monitors import (
    DEFAULT_LIMIT_TOL,
    DEFAULT_SINGULAR_TOL,
    coupled_sigma_min,
    crossability,
    limit_distances,
    path_motion,
    sigma_min,
)
from .path import Path, covered_fraction
from .redundancy import project  # TEMP hook, replaced by core's
from .robot import Robot
from .tasks import Task, make_task

#: A start farther than this from the first path point (norm of the task residual [m, rad]) is rejected.
START_TOLERANCE = 1e-2


class TrackStatus(str, enum.Enum):
    """How a tracked run ended."""

    REACHED = "reached"
    JOINT_LIMIT = "joint_limit"
    SINGULARITY = "singularity"
    COUPLED_SINGULARITY = "coupled_singularity"
    NEWTON_FAILURE = "newton_failure"


@dataclass(frozen=True)
class Event:
    """Where and why a run stopped.

    Attributes:
        kind: ``joint_limit``, ``singularity``, ``coupled_singularity`` or ``newton_failure``.
        joint: name of the joint involved (``None`` if none; for a coupled singularity the first held one).
        joint_index: its index in the joint coordinates (``None`` if none).
        step: step number at which it was detected.
        t: path parameter there.
        q: joint coordinates there [rad or m].
        joints: names of every joint involved (the held joints of a coupled singularity).
        t_star: path parameter where the barrier was crossed, located within the step (``None`` if not
            located, e.g. a Newton failure).
        q_star: joint coordinates at ``t_star`` [rad or m].
        point: task coordinates the arm realises at ``t_star``.
    """

    kind: str
    joint: str | None
    joint_index: int | None
    step: int
    t: float
    q: tuple[float, ...]
    joints: tuple[str, ...] = ()
    t_star: float | None = None
    q_star: tuple[float, ...] | None = None
    point: tuple[float, ...] | None = None

    def to_dict(self) -> dict:
        return {"kind": self.kind, "joint": self.joint, "joint_index": self.joint_index,
                "step": self.step, "t": self.t, "q": list(self.q), "joints": list(self.joints),
                "t_star": self.t_star, "q_star": None if self.q_star is None else list(self.q_star),
                "point": None if self.point is None else list(self.point)}


@dataclass
class TrackResult:
    """The trace of one tracked run, one row per accepted step (row 0 is the start).

    Attributes:
        status: how the run ended (:func:`kinsmooth.show.text.describe` says it in words).
        solver_message: the solver's own account of a failed step (empty otherwise).
        task: the task kind (``xy``, ``xyz``, ...).
        joint_names: names of the joint coordinates; ``components``: names of the task coordinates.
        t: path parameter of each step.
        q: Pinocchio configurations (rows of size nq).
        joints: joint coordinates [rad or m], continuous joints unwrapped (rows of size nv).
        z: multipliers after each step (corrected, or the last stage); ``stage_z``: the stage ``Z_s``
            (NaN in row 0).
        achieved: task coordinates realised by the arm; ``target``: the path's point at ``t``.
        residual: ``||g(q, t)||`` after each step (row 0: at the start).
        newton_iterations: per step (0 in row 0).
        event: why it stopped early, or ``None`` if it reached the end.
        t_start, t_end_path: the path's parameter range.
        counters: solver work (``nfev``, ``njev``, ``nlu``); ``tolerances``: the thresholds of the run.
        sigma_min: smallest singular value of the task Jacobian per step (``None`` without monitors).
        limit_distance: signed distance of each joint to its nearer limit per step [rad or m].
        coupled_sigma_min: smallest singular value of the Jacobian of the joints not held at a limit
            (NaN where no joint is held).
        robot, path: the arm and the path of the run (for :meth:`replay`, :meth:`to_html`, :meth:`plot`).
    """

    status: TrackStatus
    solver_message: str
    task: str
    joint_names: list[str]
    components: list[str]
    t: np.ndarray
    q: np.ndarray
    joints: np.ndarray
    z: np.ndarray
    stage_z: np.ndarray
    achieved: np.ndarray
    target: np.ndarray
    residual: np.ndarray
    newton_iterations: np.ndarray
    event: Event | None
    t_start: float
    t_end_path: float
    counters: dict = field(default_factory=dict)
    tolerances: dict = field(default_factory=dict)
    sigma_min: np.ndarray | None = None
    limit_distance: np.ndarray | None = None
    coupled_sigma_min: np.ndarray | None = None

    @property
    def limit_margin(self) -> np.ndarray | None:
        """Smallest distance of any joint to its limits per step [rad or m]."""
        return None if self.limit_distance is None else self.limit_distance.min(axis=1)
    robot: Robot | None = field(default=None, repr=False, compare=False)
    path: Path | None = field(default=None, repr=False, compare=False)

    @property
    def reached(self) -> bool:
        """Whether the run tracked the whole path."""
        return self.status is TrackStatus.REACHED

    @property
    def steps(self) -> int:
        """Number of accepted steps."""
        return len(self.t) - 1

    @property
    def t_stop(self) -> float:
        """Path parameter of the last step."""
        return float(self.t[-1])

    @property
    def fraction(self) -> float:
        """Fraction of the path parameter range covered (1.0 when the end was reached)."""
        return self.fraction_at(self.t[-1])

    def fraction_at(self, t: float | np.ndarray) -> float | np.ndarray:
        """Fraction of the path parameter range covered from the path's start to ``t`` (0 to 1)."""
        return covered_fraction(t, self.t_start, self.t_end_path)

    @property
    def max_residual(self) -> float:
        """Largest constraint residual after an accepted step (0 if no step was taken)."""
        return float(np.max(self.residual[1:])) if self.steps else 0.0


class TrackingDAE(IndexTwoDAE):
    """``q' = G(q)^T z``, ``0 = g(q, t)`` for a task; caches the kinematics of the last ``q`` evaluated."""

    linear_in_z = True

    def __init__(self, task: Task, self_motion=None):
        self.task, self.robot = task, task.robot
        self.n_v, self.n_z = task.robot.nv, task.dim
        self._key: tuple | None = None
        self.self_motion = self_motion  # TEMP hook, replaced by core's (TrackOptions.self_motion)

    def _kinematics(self, t: float, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if self._key is None or self._key[0] is not q or self._key[1] != t:
            self._key = (q, t)
            self._g, self._G = self.task.evaluate(q, t)
        return self._g, self._G

    def jacobian(self, t: float, y: np.ndarray) -> np.ndarray:
        """Task Jacobian at ``(t, y)``, from the cache when ``y`` was the last point evaluated."""
        return self._kinematics(t, y)[1]

    def evaluate(self, t, y, z):
        g, G = self._kinematics(t, y)
        # TEMP hook, replaced by core's: q' = J^T z + P w (P = 0 when the task is not redundant)
        if self.self_motion is not None and self.n_z < self.n_v:
            return G.T @ z + project(G, self.self_motion(y, G)), g
        return G.T @ z, g

    def jacobians(self, t, y, z):
        G = self._kinematics(t, y)[1]
        return G.T, G

    def g_t(self, t, y):
        return self.task.g_t(y, t)

    def integrate(self, y, dy):
        return self.robot.integrate(y, dy)

    def difference(self, y0, y1):
        return self.robot.difference(y0, y1)


def check_start(robot: Robot, task: Task, t0: float, start: Sequence[float],
                tolerance: float = START_TOLERANCE) -> np.ndarray:
    """The Pinocchio configuration of a start given in joint coordinates, checked.

    Raises:
        StartConfigurationError: wrong length, not finite, outside the limits, or farther than
            ``tolerance`` (norm of the task residual [m, rad]) from the path's point at ``t0``.
    """
    q0 = robot.to_q(start)
    robot.check_within_limits(q0)
    residual = float(np.linalg.norm(task.evaluate(q0, t0)[0]))
    if residual > tolerance:
        raise StartConfigurationError(
            f"start {np.round(robot.coordinates(q0), 6).tolist()} puts the end-effector "
            f"{residual:.4g} from the path's first point (accepted: {tolerance:g})")
    return q0


def track(robot: Robot, path: Path, start: Sequence[float], task: Task | str | None = None,
          step: float | None = None, z_correction: bool = True, newton_tol: float = NEWTON_TOL,
          start_tolerance: float = START_TOLERANCE,
          progress: Callable[[float], None] | None = None, monitors: bool = True,
          singular_tol: float = DEFAULT_SINGULAR_TOL, limit_tol: float = DEFAULT_LIMIT_TOL,
          self_motion=None) -> TrackResult:
    """Track ``path`` from the joint coordinates ``start`` until its end or the first barrier.

    Args:
        robot: the arm.
        path: the desired end-effector path; it is traversed in the order of its rows.
        start: joint coordinates at the first path point [rad or m].
        task: a :class:`Task`, a task kind (``xy``, ``xyz``, ``pose``, ``axis``), or ``None`` for the
            path's default.
        step: |h| in path-parameter units; the sign follows the path direction (``None``:
            :meth:`Path.default_step`, 0.5 mm and 0.2 degrees per step).
        z_correction: re-solve ``z`` from paper Eq. 7 after each step.
        newton_tol: Newton tolerance of the DAE solver.
        start_tolerance: largest accepted ``||g(q0, t0)||`` of the start.
        progress: called with the fraction of the path covered, now and then.
        monitors: record the barrier monitors and stop on Jacobian singularities and on coupled
            singularities the arm cannot cross in the path's direction (joint limits are watched either
            way).
        singular_tol: stop when the smallest singular value of the task Jacobian, or of the Jacobian of
            the joints held at a limit removed, drops below this [task units per rad or m].
        limit_tol: joints this close to a limit count as held there [rad or m].
        self_motion: TEMP hook, replaced by core's ``TrackOptions.self_motion``: ``None`` (the paper's
            minimum-norm flow) or a :mod:`kinsmooth.redundancy` resolution ``w(q, J)``, tracked as
            ``q' = J^T z + P w``.

    Raises:
        StartConfigurationError: wrong length, not finite, outside the limits, or not on the path.
        OptionError: a step that is not a positive number.
    """
    step = path.default_step() if step is None else step
    if not (np.isfinite(step) and step > 0):
        raise OptionError(f"step must be a positive number, got {step}")
    if not isinstance(task, Task):
        task = make_task(robot, path, task)
    q0 = check_start(robot, task, path.t_start, start, start_tolerance)
    h = step * path.direction
    n = check_step_count(path.t_start, path.t_end, step)
    grid = path.t_start + h * np.arange(n + 1)
    grid[-1] = path.t_end
    task.prepare(grid)
    dae = TrackingDAE(task, self_motion)  # TEMP hook, replaced by core's
    solver = LobattoIIIA(dae, path.t_start, q0, path.t_end, h, z_correction=z_correction,
                         newton_tol=newton_tol)
    watch = _Watch(robot, task, singular_tol, limit_tol) if monitors else None
    if watch:
        watch.record(dae.jacobian(solver.t, solver.y), limit_distances(robot, robot.coordinates(q0)))
    rows_q, rows_z, rows_Z = [solver.y], [solver.z], [np.full(task.dim, np.nan)]
    rows_t, rows_res, rows_it = [solver.t], [solver.residual], [0]
    status, event = TrackStatus.REACHED, None
    every = max(1, n // 100)
    while solver.status is StepStatus.RUNNING:
        solver.step()
        if solver.status is StepStatus.FAILED:
            status = TrackStatus.NEWTON_FAILURE
            event = Event("newton_failure", None, None, solver.n_steps, solver.t,
                          tuple(robot.coordinates(solver.y)))
            break
        rows_q.append(solver.y)
        rows_z.append(solver.z)
        rows_Z.append(solver.stage_z)
        rows_t.append(solver.t)
        rows_res.append(solver.residual)
        rows_it.append(solver.newton_iterations)
        distance = limit_distances(robot, robot.coordinates(solver.y))
        if watch:
            watch.record(dae.jacobian(solver.t, solver.y), distance)
        event = _crossing(robot, task, solver, watch, distance)
        if event is not None:
            status = TrackStatus(event.kind)
            break
        if progress is not None and solver.n_steps % every == 0:
            progress(path.fraction(solver.t))
    q = np.array(rows_q)
    result = TrackResult(
        status=status, solver_message=solver.message, task=task.kind, joint_names=list(robot.joint_names),
        components=list(task.components),
        t=np.array(rows_t), q=q, joints=robot.coordinates_along(q), z=np.array(rows_z),
        stage_z=np.array(rows_Z),
        achieved=np.array([task.achieved(x, t) for x, t in zip(q, rows_t, strict=True)]),
        target=np.array([task.target(t)[0] for t in rows_t]), residual=np.array(rows_res),
        newton_iterations=np.array(rows_it), event=event, t_start=path.t_start, t_end_path=path.t_end,
        counters={"nfev": solver.nfev, "njev": solver.njev, "nlu": solver.nlu},
        tolerances={"newton_tol": newton_tol, "start_tolerance": start_tolerance,
                    "singular_tol": singular_tol if monitors else None,
                    "limit_tol": limit_tol if monitors else None},
        robot=robot, path=path, **(watch.arrays() if watch else {}))
    return result


class _Watch:
    """The barrier monitors along a run, and the functions of ``t`` whose roots locate a crossing."""

    def __init__(self, robot: Robot, task: Task, singular_tol: float, limit_tol: float):
        self.robot, self.task, self.singular_tol, self.limit_tol = robot, task, singular_tol, limit_tol
        self.sigma: list[float] = []
        self.distance: list[np.ndarray] = []
        self.coupled: list[float] = []
        self.held: list[np.ndarray] = []

    def record(self, G: np.ndarray, distance: np.ndarray) -> None:
        """Store the monitors of an accepted step from its Jacobian and joint-limit distances."""
        held = np.flatnonzero(distance <= self.limit_tol)
        self.sigma.append(sigma_min(G))
        self.distance.append(distance)
        self.held.append(held)
        self.coupled.append(coupled_sigma_min(G, held))

    def arrays(self) -> dict:
        return {"sigma_min": np.array(self.sigma), "limit_distance": np.array(self.distance),
                "coupled_sigma_min": np.array(self.coupled)}

    def singular_entered(self) -> bool:
        """The task Jacobian's smallest singular value dropped below the tolerance in the last step."""
        return self.sigma[-1] < self.singular_tol <= self.sigma[-2]

    def coupled_entered(self) -> bool:
        """A set of held joints whose complement is singular appeared in the last step."""
        if not self.coupled[-1] < self.singular_tol:          # also False for NaN: nothing held
            return False
        same = np.array_equal(self.held[-1], self.held[-2])
        return not (same and self.coupled[-2] < self.singular_tol)

    def sigma_gap(self, q: np.ndarray, t: float) -> float:
        return sigma_min(self.task.evaluate(q, t)[1]) - self.singular_tol

    def coupled_gap(self, q: np.ndarray, t: float) -> float:
        """<= 0 where every joint held now is within the tolerance and its complement is singular."""
        held = self.held[-1]
        distance = limit_distances(self.robot, self.robot.coordinates(q))[held]
        sigma = coupled_sigma_min(self.task.evaluate(q, t)[1], held)
        return max(float(distance.max()) - self.limit_tol, sigma - self.singular_tol)


def _crossing(robot: Robot, task: Task, solver: LobattoIIIA, watch: _Watch | None,
              distance: np.ndarray) -> Event | None:
    """The first barrier crossed in the solver's last step, located on its interpolant, or ``None``.

    ``distance``: the joints' distances to their limits at the step's end [rad or m].
    """
    gaps: list[tuple[str, list[int], Callable[[np.ndarray, float], float]]] = []
    if distance.min() < 0:  # cheaper than flatnonzero on every step
        for i in np.flatnonzero(distance < 0):
            gaps.append(("joint_limit", [int(i)], lambda q, t, i=i: limit_distances(
                robot, robot.coordinates(q))[i]))
    if watch and watch.singular_entered():
        gaps.append(("singularity", [], watch.sigma_gap))
    if watch and watch.coupled_entered() and not _crossable_here(task, solver):
        gaps.append(("coupled_singularity", watch.held[-1].tolist(), watch.coupled_gap))
    if not gaps:
        return None
    interp = solver.dense_output()
    located = []
    for kind, joints, gap in gaps:
        t_star = locate(lambda t, gap=gap: gap(interp(t), t), interp.t_old, interp.t_new)
        located.append((abs(t_star - interp.t_old), t_star, kind, joints))
    _, t_star, kind, joints = min(located)
    return _event(robot, task, solver, interp, kind, joints, t_star)


def _crossable_here(task: Task, solver: LobattoIIIA) -> bool:
    """Whether the arm, at the solver's point, can move on along the path (first/second-order test)."""
    x = task.robot.coordinates(solver.y)
    velocity, acceleration = path_motion(task, solver.y, solver.t)
    return crossability(task, x, velocity, acceleration, t=solver.t).crossable


def _event(robot: Robot, task: Task, solver: LobattoIIIA, interp: StepInterpolant, kind: str,
           joints: list[int], t_star: float) -> Event:
    q_star = interp(t_star)
    first = joints[0] if joints else None
    return Event(kind, None if first is None else robot.joint_names[first], first, solver.n_steps, solver.t,
                 tuple(robot.coordinates(solver.y)), joints=tuple(robot.joint_names[i] for i in joints),
                 t_star=float(t_star), q_star=tuple(float(v) for v in robot.coordinates(q_star)),
                 point=tuple(float(v) for v in task.achieved(q_star)))

"""Track a path with the minimum-norm joint motion ``q' = G(q)^T z``, ``0 = g(q, t)`` (paper Eqs. 6-7).

:func:`track` builds the index-2 DAE from a robot, a task and a path, integrates it with the Lobatto IIIA
solver from a start configuration, stops at the first step where a joint leaves its limits, and returns a
:class:`TrackResult` holding the whole trace.
"""

from __future__ import annotations

import enum
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from .dae import NEWTON_TOL, IndexTwoDAE, LobattoIIIA, StepStatus
from .errors import OptionError, StartConfigurationError
from .path import Path
from .robot import Robot
from .tasks import Task, make_task

#: Default step in path-parameter units (the paper's |h|).
DEFAULT_STEP = 0.0005
#: A start farther than this from the first path point (norm of the task residual) is rejected.
START_TOLERANCE = 1e-2


class TrackStatus(str, enum.Enum):
    """How a tracked run ended."""

    REACHED = "reached"
    JOINT_LIMIT = "joint_limit"
    NEWTON_FAILURE = "newton_failure"


@dataclass(frozen=True)
class Event:
    """Where and why a run stopped.

    Attributes:
        kind: ``joint_limit`` or ``newton_failure``.
        joint: name of the joint involved (``None`` if none).
        joint_index: its index in the joint coordinates (``None`` if none).
        step: step number at which it was detected.
        t: path parameter there.
        q: joint coordinates there [rad or m].
    """

    kind: str
    joint: str | None
    joint_index: int | None
    step: int
    t: float
    q: tuple[float, ...]

    def to_dict(self) -> dict:
        return {"kind": self.kind, "joint": self.joint, "joint_index": self.joint_index,
                "step": self.step, "t": self.t, "q": list(self.q)}


@dataclass
class TrackResult:
    """The trace of one tracked run, one row per accepted step (row 0 is the start).

    Attributes:
        status: how the run ended; ``message`` says it in words.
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
        robot, path: the arm and the path of the run (for :meth:`replay`, :meth:`to_html`, :meth:`plot`).
    """

    status: TrackStatus
    message: str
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
        return float((self.t[-1] - self.t_start) / (self.t_end_path - self.t_start))

    @property
    def max_residual(self) -> float:
        """Largest constraint residual after an accepted step (0 if no step was taken)."""
        return float(np.max(self.residual[1:])) if self.steps else 0.0

    # -- views: kinsmooth.replay and kinsmooth.plots, imported when used ------------------------------
    def replay(self, **kw):
        """Serve a live MeshCat replay of this run; see :func:`kinsmooth.replay.replay`."""
        from .replay import replay
        return replay(self.robot, self, **{"path": self.path, **kw})

    def to_html(self, file, **kw):
        """Write a self-contained HTML replay of this run; see :func:`kinsmooth.replay.to_html`."""
        from .replay import to_html
        return to_html(self.robot, self, file, **{"path": self.path, **kw})

    def plot(self, folder, **kw):
        """Write the PNG plots of this run into ``folder``; see :func:`kinsmooth.plots.plot`."""
        from .plots import plot
        return plot(self.robot, self, folder, **{"path": self.path, **kw})

    def to_dict(self) -> dict:
        """The run summary written to ``report.json``."""
        return {"status": self.status.value, "message": self.message, "task": self.task, "steps": self.steps,
                "t_start": self.t_start, "t_end": self.t_stop, "fraction": self.fraction,
                "event": self.event.to_dict() if self.event else None,
                "max_residual": self.max_residual, "start_residual": float(self.residual[0]),
                "q_start": self.joints[0].tolist(), "q_end": self.joints[-1].tolist(),
                "counters": dict(self.counters)}


class TrackingDAE(IndexTwoDAE):
    """``q' = G(q)^T z``, ``0 = g(q, t)`` for a task; caches the kinematics of the last ``q`` evaluated."""

    linear_in_z = True

    def __init__(self, task: Task):
        self.task, self.robot = task, task.robot
        self.n_v, self.n_z = task.robot.nv, task.dim
        self._key: tuple | None = None

    def _kinematics(self, t: float, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if self._key is None or self._key[0] is not q or self._key[1] != t:
            self._key = (q, t)
            self._g, self._G = self.task.evaluate(q, t)
        return self._g, self._G

    def evaluate(self, t, y, z):
        g, G = self._kinematics(t, y)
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


def track(robot: Robot, path: Path, start: Sequence[float], task: Task | str | None = None,
          step: float = DEFAULT_STEP, z_correction: bool = True, newton_tol: float = NEWTON_TOL,
          start_tolerance: float = START_TOLERANCE,
          progress: Callable[[float], None] | None = None) -> TrackResult:
    """Track ``path`` from the joint coordinates ``start`` until its end or the first barrier.

    Args:
        robot: the arm.
        path: the desired end-effector path; it is traversed in the order of its rows.
        start: joint coordinates at the first path point [rad or m].
        task: a :class:`Task`, a task kind (``"xy"``, ``"xyz"``), or ``None`` for the path's default.
        step: |h| in path-parameter units; the sign follows the path direction.
        z_correction: re-solve ``z`` from paper Eq. 7 after each step.
        newton_tol: Newton tolerance of the DAE solver.
        start_tolerance: largest accepted ``||g(q0, t0)||`` of the start.
        progress: called with the fraction of the path covered, now and then.

    Raises:
        StartConfigurationError: wrong length, not finite, outside the limits, or not on the path.
        OptionError: a step that is not a positive number.
    """
    if not (np.isfinite(step) and step > 0):
        raise OptionError(f"step must be a positive number, got {step}")
    if not isinstance(task, Task):
        task = make_task(robot, path, task)
    q0 = robot.to_q(start)
    robot.check_within_limits(q0)
    h = step * path.direction
    n = int(np.ceil(abs(path.t_end - path.t_start) / step - 1e-9))
    grid = path.t_start + h * np.arange(n + 1)
    grid[-1] = path.t_end
    task.prepare(grid)
    start_residual = float(np.linalg.norm(task.evaluate(q0, path.t_start)[0]))
    if start_residual > start_tolerance:
        raise StartConfigurationError(
            f"start {np.round(robot.coordinates(q0), 6).tolist()} puts the end-effector "
            f"{start_residual:.4g} from the path's first point (accepted: {start_tolerance:g})")
    solver = LobattoIIIA(TrackingDAE(task), path.t_start, q0, path.t_end, h,
                         z_correction=z_correction, newton_tol=newton_tol)
    rows_q, rows_z, rows_Z = [solver.y], [solver.z], [np.full(task.dim, np.nan)]
    rows_t, rows_res, rows_it = [solver.t], [solver.residual], [0]
    status, event = TrackStatus.REACHED, None
    every = max(1, n // 100)
    while solver.status is StepStatus.RUNNING:
        solver.step()
        if solver.status is StepStatus.FAILED:
            status = TrackStatus.NEWTON_FAILURE
            event = Event("newton_failure", None, None, solver.n_steps + 1, solver.t,
                          tuple(robot.coordinates(solver.y)))
            break
        rows_q.append(solver.y)
        rows_z.append(solver.z)
        rows_Z.append(solver.stage_z)
        rows_t.append(solver.t)
        rows_res.append(solver.residual)
        rows_it.append(solver.newton_iterations)
        joint = robot.limit_violation(solver.y)
        if joint is not None:
            status = TrackStatus.JOINT_LIMIT
            event = Event("joint_limit", robot.joint_names[joint], joint, solver.n_steps, solver.t,
                          tuple(robot.coordinates(solver.y)))
            break
        if progress is not None and solver.n_steps % every == 0:
            progress(path.fraction(solver.t))
    q = np.array(rows_q)
    result = TrackResult(
        status=status, message="", task=task.kind, joint_names=list(robot.joint_names),
        components=list(task.components),
        t=np.array(rows_t), q=q, joints=robot.coordinates_along(q), z=np.array(rows_z),
        stage_z=np.array(rows_Z), achieved=np.array([task.achieved(x) for x in q]),
        target=np.array([task.target(t)[0] for t in rows_t]), residual=np.array(rows_res),
        newton_iterations=np.array(rows_it), event=event, t_start=path.t_start, t_end_path=path.t_end,
        counters={"nfev": solver.nfev, "njev": solver.njev, "nlu": solver.nlu}, robot=robot, path=path)
    result.message = describe(result, robot, solver.message)
    return result


def describe(result: TrackResult, robot: Robot, solver_message: str = "") -> str:
    """One sentence saying how a run ended."""
    e = result.event
    if result.status is TrackStatus.REACHED:
        return (f"reached the end of the path (t = {result.t_stop:.4f}) in {result.steps} steps, "
                f"every joint inside its limits")
    covered = f"{100 * result.fraction:.1f}% of the path"
    if result.status is TrackStatus.JOINT_LIMIT:
        j = robot.joints[e.joint_index]
        value = e.q[e.joint_index]
        side, bound = ("upper", j.upper) if value > j.upper else ("lower", j.lower)
        return (f"stopped at step {e.step}, t = {e.t:.4f}: joint {e.joint_index + 1} ('{e.joint}') = "
                f"{value:.4f} passed its {side} limit {bound:.4f} after {covered}")
    return f"stopped at step {e.step}, t = {e.t:.4f}: {solver_message} after {covered}"

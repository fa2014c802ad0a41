"""Tasks: which components of the end-effector motion a path constrains.

A task turns a configuration ``q`` and a path parameter ``t`` into the residual ``g(q, t)`` of the path
constraint (paper Eq. 6b) and its Jacobian ``G = dg/dq`` along Pinocchio tangent vectors, and supplies
``g_t``, the partial derivative of ``g`` with respect to ``t`` (paper Eq. 7 then reads
``G G^T z = -g_t``).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence

import numpy as np

from .errors import OptionError, PathFileError
from .path import Path
from .robot import Robot


class Task(ABC):
    """A set of end-effector components held on a path.

    Attributes:
        kind: short name (``xy``, ``xyz``, ...).
        components: names of the task coordinates, as in path files and outputs.
        dim: number of constraints m.
    """

    kind: str
    components: tuple[str, ...]

    def __init__(self, robot: Robot, path: Path):
        missing = [c for c in self.required_columns() if c not in path.columns]
        if missing:
            raise PathFileError(f"{path.source}: task '{self.kind}' needs path columns "
                                f"{','.join(self.required_columns())}; missing {','.join(missing)}")
        self.robot, self.path = robot, path
        self._targets: dict[float, tuple[np.ndarray, np.ndarray]] = {}

    @property
    def dim(self) -> int:
        """Number of constraints m."""
        return len(self.components)

    def required_columns(self) -> Sequence[str]:
        """Path columns the task reads."""
        return self.components

    def prepare(self, ts: np.ndarray) -> None:
        """Precompute the path targets at the parameters ``ts`` (the step grid), for speed."""
        values, rates = self._target_arrays(np.asarray(ts, dtype=float))
        self._targets = {float(t): (v, r) for t, v, r in zip(ts, values, rates, strict=True)}

    def target(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Desired task coordinates at ``t`` and their derivative with respect to ``t``."""
        hit = self._targets.get(t)
        if hit is None:
            values, rates = self._target_arrays(np.array([t]))
            hit = values[0], rates[0]
        return hit

    def _target_arrays(self, ts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        cols = self.path.index(self.required_columns())
        return self.path.value(ts)[:, cols], self.path.derivative(ts)[:, cols]

    @abstractmethod
    def evaluate(self, q: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Residual ``g(q, t)`` (m,) and Jacobian ``G`` (m, nv)."""

    @abstractmethod
    def g_t(self, q: np.ndarray, t: float) -> np.ndarray:
        """Partial derivative of the residual with respect to ``t`` (m,)."""

    @abstractmethod
    def achieved(self, q: np.ndarray) -> np.ndarray:
        """Task coordinates the arm realises at ``q`` (m,), comparable with :meth:`target`."""


class PositionTask(Task):
    """Position of the end-effector frame origin: planar (``xy``) or 3-D (``xyz``) [m]."""

    _AXES = {"xy": slice(0, 2), "xyz": slice(0, 3)}

    def __init__(self, robot: Robot, path: Path, kind: str = "xyz"):
        self.kind = kind
        self.components = tuple(kind)
        self._rows = self._AXES[kind]
        super().__init__(robot, path)

    def evaluate(self, q: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
        placement, J = self.robot.placement_and_jacobian(q)
        return placement.translation[self._rows] - self.target(t)[0], J[self._rows]

    def g_t(self, q: np.ndarray, t: float) -> np.ndarray:
        return -self.target(t)[1]

    def achieved(self, q: np.ndarray) -> np.ndarray:
        return self.robot.placement(q).translation[self._rows].copy()


TASK_KINDS = ("xy", "xyz")


def default_task_kind(path: Path) -> str:
    """The task a path file implies through its columns."""
    if path.has("x", "y", "z"):
        return "xyz"
    if path.has("x", "y"):
        return "xy"
    raise PathFileError(f"{path.source}: cannot tell the task from columns {','.join(path.columns)}; "
                        "expected x,y (planar) or x,y,z (position)")


def make_task(robot: Robot, path: Path, kind: str | None = None) -> Task:
    """Build the task ``kind`` (default: implied by the path's columns) for ``robot`` on ``path``.

    Raises:
        OptionError: unknown task kind.
        PathFileError: the path lacks the columns the task needs.
    """
    kind = kind or default_task_kind(path)
    if kind in PositionTask._AXES:
        return PositionTask(robot, path, kind)
    raise OptionError(f"unknown task '{kind}'; choose one of {', '.join(TASK_KINDS)}")

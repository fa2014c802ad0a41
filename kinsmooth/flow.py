"""The tracking DAE ``q' = G(q)^T z + P(q) w(q)``, ``0 = g(q, t)`` of a task, for one configuration or a
stack of them, computed from one kinematics snapshot per point (a step's accepted point: carried from its
last Newton iterate's, :meth:`TaskPoint.carried`)."""

from __future__ import annotations

import numpy as np

from .dae import BatchDAE, IndexTwoDAE
from .kinematics import FrameKinematics
from .redundancy import project
from .tasks import Task


class TaskPoint:
    """The tracking DAE's terms at K configurations (rows) and one path parameter: the kinematics snapshot
    and the task's ``g``, ``G`` and ``g_t`` computed from it (``stacked``: by the task's
    :meth:`~kinsmooth.tasks.Task.tracking_terms`, whose row values do not depend on the other rows; else its
    :meth:`~kinsmooth.tasks.Task.terms`), and the projected self-motion term (lazily).
    """

    __slots__ = ("t", "Y", "kin", "g", "G", "g_t", "_Pw")

    def __init__(self, task: Task, t: float, Y: np.ndarray, stacked: bool):
        self.t, self.Y = t, Y
        self.kin = FrameKinematics.of(task.robot, Y)
        self.g, self.G, self.g_t = (task.tracking_terms if stacked else task.terms)(self.kin, task.target(t))
        self._Pw: np.ndarray | None = None

    @classmethod
    def carried(cls, t: float, Y: np.ndarray, dY: np.ndarray, evaluations: list[tuple]) -> TaskPoint:
        """The terms at the configurations ``Y`` (rows, or one) carried to first order by the small
        displacements ``dY`` (rows) from the points ``evaluations`` (as
        :meth:`kinsmooth.dae.DAEProblem.carry` gives them):
        ``g + G dY`` and the poses moved by ``J dY`` (error O(|dY|^2)), ``G``, ``g_t`` and ``J`` kept (error
        O(|dY|))."""
        (point, rows, at), *more = evaluations
        if more or rows is not None or at is not None:
            kin, g, G, g_t = _gathered(len(dY), evaluations)
        else:
            kin, g, G, g_t = point.kin, point.g, point.G, point.g_t
        new = object.__new__(cls)
        new.t, new.Y, new._Pw = t, Y, None
        new.kin = kin.carried(np.atleast_2d(Y), dY)
        new.g, new.G, new.g_t = g + (G @ dY[:, :, None])[:, :, 0], G, g_t
        return new

    def null_motion(self, self_motion, direction: float) -> np.ndarray:
        """``s P w`` per row (K, nv): the self-motion term ``w(q, G)`` projected onto the null space of
        ``G``, per unit of path progress (its sign ``s`` follows the path's direction in ``t``)."""
        if self._Pw is None:
            self._Pw = np.array([direction * project(G, np.asarray(self_motion(y, G), dtype=float))
                                 for y, G in zip(np.atleast_2d(self.Y), self.G, strict=True)])
        return self._Pw


def _gathered(K: int, evaluations: list[tuple]) -> tuple:
    """The kinematics and the terms ``g``, ``G``, ``g_t`` of K rows, each row's from the last of the
    ``evaluations`` (``(point, rows, at)``) it is in."""
    def fields(point: TaskPoint) -> tuple:
        return point.kin.p, point.kin.R, point.kin.J, point.g, point.G, point.g_t

    out = [np.empty((K, *a.shape[1:])) for a in fields(evaluations[0][0])]
    for point, rows, at in evaluations:
        rows, at = (slice(None) if r is None else r for r in (rows, at))
        for gathered, values in zip(out, fields(point), strict=True):
            gathered[rows] = values[at]
    return FrameKinematics(None, *out[:3]), *out[3:]


class _TaskFlow:
    """What both tracking DAEs share: the task, the self-motion term, and the :class:`TaskPoint` of the
    last configurations evaluated (the solver asks for ``f``, the Jacobians and ``g_t`` at one point)."""

    def __init__(self, task: Task, self_motion=None, direction: float = 1.0):
        self.task, self.robot, self.self_motion, self.direction = task, task.robot, self_motion, direction
        self.n_v, self.n_z = task.robot.nv, task.dim
        self._point: TaskPoint | None = None

    def point(self, t: float, Y: np.ndarray) -> TaskPoint:
        """The terms at ``(t, Y)``; computed once for the array ``Y`` at ``t``."""
        point = self._point
        if point is None or point.Y is not Y or point.t != t:
            point = self._point = TaskPoint(self.task, t, Y, self.stacked)
        return point

    def evaluated(self) -> TaskPoint | None:
        """The point of the last evaluation (a token for :meth:`carry`)."""
        return self._point

    def carry(self, t: float, y: np.ndarray, dy: np.ndarray, evaluations: list[tuple]) -> bool:
        """The terms at the accepted ``y`` (a point, or rows) carried from the Newton iteration's last
        evaluations (:meth:`TaskPoint.carried`): a step's error is O(h |dy|), some 1e-14 at the default
        tolerance, for one snapshot fewer per step."""
        if any(point.t != t for point, _, _ in evaluations):
            return False
        self._point = TaskPoint.carried(t, y, dy, evaluations)
        return True

    def _offset(self, point: TaskPoint) -> np.ndarray | None:
        return None if self.self_motion is None else point.null_motion(self.self_motion, self.direction)


class TrackingDAE(_TaskFlow, IndexTwoDAE):
    """``q' = G(q)^T z + s P(q) w(q)``, ``0 = g(q, t)`` for a task; ``w`` is the optional self-motion term
    (``P`` projects onto the null space of ``G``, so ``z`` is that of the minimum-norm flow; ``s`` = +-1 is
    the path's direction in ``t``)."""

    linear_in_z = True
    stacked = False

    def evaluate(self, t, y, z):
        point = self.point(t, y)
        f = point.G[0].T.dot(z)  # ndarray.dot: about half the per-call cost of @ on small arrays
        offset = self._offset(point)
        return (f if offset is None else f + offset[0]), point.g[0]

    def offset(self, t, y):
        offset = self._offset(self.point(t, y))
        return None if offset is None else offset[0]

    def jacobians(self, t, y, z):
        G = self.point(t, y).G[0]
        return G.T, G

    def g_t(self, t, y):
        return self.point(t, y).g_t[0]

    def integrate(self, y, dy):
        return self.robot.integrate(y, dy)

    def difference(self, y0, y1):
        return self.robot.difference(y0, y1)


class BatchTrackingDAE(_TaskFlow, BatchDAE):
    """The tracking DAE for a stack of configurations (rows): one kinematics snapshot per point, the task's
    tracking terms computed for every row at once (a row's values the same in any stack, so a lane's steps
    do not depend on the other lanes of its batch)."""

    stacked = True

    def __init__(self, task: Task, self_motion=None, direction: float = 1.0):
        super().__init__(task, self_motion, direction)
        self.lane = TrackingDAE(task, self_motion, direction)

    def evaluate(self, t, Y, Z):
        point = self.point(t, Y)
        # stacked products, row by row bitwise the single-lane DAE's ndarray.dot (einsum rounds apart)
        F = (Z[:, None, :] @ point.G)[:, 0]
        offset = self._offset(point)
        return (F if offset is None else F + offset), point.g

    def offset(self, t, Y):
        return self._offset(self.point(t, Y))

    def jacobians(self, t, Y):
        G = self.point(t, Y).G
        return np.swapaxes(G, 1, 2), G

    def g_t(self, t, Y):
        return self.point(t, Y).g_t

    def integrate(self, Y, dY):
        return self.robot.integrate_rows(Y, dY)

"""The tracking DAE ``q' = G(q)^T z + P(q) w(q)``, ``0 = g(q, t)`` of a task, and the trace of a run."""

from __future__ import annotations

import numpy as np

from .dae import BatchDAE, IndexTwoDAE, LobattoIIIA
from .redundancy import project
from .tasks import Task


class TrackingDAE(IndexTwoDAE):
    """``q' = G(q)^T z + s P(q) w(q)``, ``0 = g(q, t)`` for a task; ``w`` is the optional self-motion term
    (``P`` projects onto the null space of ``G``, so ``z`` is that of the minimum-norm flow; ``s`` = +-1 is
    the path's direction in ``t``). Caches the kinematics of the last ``q`` evaluated."""

    linear_in_z = True

    def __init__(self, task: Task, self_motion=None, direction: float = 1.0):
        self.task, self.robot, self.self_motion, self.direction = task, task.robot, self_motion, direction
        self.n_v, self.n_z = task.robot.nv, task.dim
        self._key: tuple | None = None

    def _kinematics(self, t: float, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if self._key is None or self._key[0] is not q or self._key[1] != t:
            self._key = (q, t)
            self._g, self._G = self.task.evaluate(q, t)
            self._Pw = None
        return self._g, self._G

    def jacobian(self, t: float, y: np.ndarray) -> np.ndarray:
        """Task Jacobian at ``(t, y)``, from the cache when ``y`` was the last point evaluated."""
        return self._kinematics(t, y)[1]

    def null_motion(self, t: float, y: np.ndarray) -> np.ndarray:
        """``P w`` at ``(t, y)``: the self-motion term projected onto the null space of ``G``, per unit of
        path progress (its sign follows the path's direction, so that ``w`` acts the same way along a path
        whose ``t`` decreases)."""
        G = self._kinematics(t, y)[1]
        if self._Pw is None:
            self._Pw = self.null_motion_of(y, G)
        return self._Pw

    def null_motion_of(self, y: np.ndarray, G: np.ndarray) -> np.ndarray:
        """``s P w`` at ``y`` with the task Jacobian ``G`` there."""
        w = np.asarray(self.self_motion(y, G), dtype=float)
        return self.direction * project(G, w)

    def evaluate(self, t, y, z):
        g, G = self._kinematics(t, y)
        if self.self_motion is None:
            return G.T @ z, g
        return G.T @ z + self.null_motion(t, y), g

    def offset(self, t, y):
        return None if self.self_motion is None else self.null_motion(t, y)

    def jacobians(self, t, y, z):
        G = self._kinematics(t, y)[1]
        return G.T, G

    def g_t(self, t, y):
        return self.task.g_t(y, t)

    def integrate(self, y, dy):
        return self.robot.integrate(y, dy)

    def difference(self, y0, y1):
        return self.robot.difference(y0, y1)


class Trace:
    """The part of a run all lanes share: the solver's accepted steps."""

    def __init__(self, solver: LobattoIIIA):
        self.q, self.z, self.Z = [solver.y], [solver.z], [np.full(solver.problem.n_z, np.nan)]
        self.t, self.res, self.it = [solver.t], [solver.residual], [0]

    @property
    def rows(self) -> int:
        return len(self.t)

    def append(self, solver: LobattoIIIA) -> None:
        self.q.append(solver.y)
        self.z.append(solver.z)
        self.Z.append(solver.stage_z)
        self.t.append(solver.t)
        self.res.append(solver.residual)
        self.it.append(solver.newton_iterations)

    def arrays(self, task: Task) -> dict:
        q, t = np.array(self.q), np.array(self.t)
        return {"t": t, "q": q, "joints": task.robot.coordinates_along(q), "z": np.array(self.z),
                "stage_z": np.array(self.Z), "residual": np.array(self.res),
                "newton_iterations": np.array(self.it),
                "achieved": np.array([task.achieved(x, s) for x, s in zip(q, self.t, strict=True)]),
                "target": np.array([task.target(s)[0] for s in self.t])}




class BatchTrackingDAE(BatchDAE):
    """The tracking DAE for a stack of configurations (rows): one task evaluation (one Pinocchio call)
    per row and point, kept for the Jacobians and ``g_t`` at the same rows."""

    def __init__(self, lane: TrackingDAE):
        self.lane, self.task, self.robot = lane, lane.task, lane.robot
        self.n_v, self.n_z = lane.n_v, lane.n_z
        self._key: tuple | None = None

    def _kinematics(self, t: float, Y: np.ndarray, rate: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """``g`` and ``G`` of the rows of ``Y`` (with ``rate``: ``g_t`` too, from the same evaluation)."""
        if self._key is None or self._key[0] is not Y or self._key[1] != t or (rate and self._gt is None):
            self._key = (Y, t)
            self._g, self._G, self._gt = self.task.evaluate_rows(Y, t, rate)
            self._Pw = None
        return self._g, self._G

    def jacobian_rows(self, t: float, Y: np.ndarray) -> np.ndarray:
        """Task Jacobians of the rows of ``Y`` (K, m, nv)."""
        return self._kinematics(t, Y)[1]

    def _null_motion(self, t: float, Y: np.ndarray) -> np.ndarray:
        G = self._kinematics(t, Y)[1]
        if self._Pw is None:
            self._Pw = np.array([self.lane.null_motion_of(y, Gk) for y, Gk in zip(Y, G, strict=True)])
        return self._Pw

    def evaluate(self, t, Y, Z):
        g, G = self._kinematics(t, Y)
        F = np.einsum("kmn,km->kn", G, Z)
        if self.lane.self_motion is not None:
            F = F + self._null_motion(t, Y)
        return F, g

    def offset(self, t, Y):
        return None if self.lane.self_motion is None else self._null_motion(t, Y)

    def jacobians(self, t, Y):
        G = self._kinematics(t, Y, rate=True)[1]  # at an accepted point, where g_t follows
        return np.swapaxes(G, 1, 2), G

    def g_t(self, t, Y):
        self._kinematics(t, Y, rate=True)
        return self._gt

    def integrate(self, Y, dY):
        if self.robot.nq == self.robot.nv:  # revolute and prismatic joints only: a vector space
            return Y + dY
        return np.array([self.robot.integrate(y, d) for y, d in zip(Y, dY, strict=True)])

"""One kinematics snapshot per configuration: :class:`FrameKinematics`.

The end-effector placement and its world-aligned Jacobian are computed once per configuration (one
Pinocchio call) and handed, as this value object, to a task's residual, Jacobian, ``g_t`` and achieved
coordinates (as pink's ``Configuration`` does). A snapshot holds K configurations (rows) at once, so the
tasks' arithmetic runs on arrays for every lane of a batched run; a single configuration is K = 1.
"""

from __future__ import annotations

import numpy as np

from .robot import Robot

#: The cross-product matrices of the unit vectors, flattened (row j: ``[e_j]x``): ``w @ _CROSS`` is ``[w]x``.
_CROSS = np.array([[0, 0, 0, 0, 0, -1, 0, 1, 0], [0, 0, 1, 0, 0, 0, -1, 0, 0], [0, -1, 0, 1, 0, 0, 0, 0, 0]],
                  dtype=float)


class FrameKinematics:
    """End-effector kinematics at K configurations (a value: never changed once made).

    Attributes:
        q: the configurations (K, nq).
        p: frame origins in the world (K, 3) [m].
        R: frame rotations in the world (K, 3, 3).
        J: world-aligned frame Jacobians (K, 6, nv): linear rows [m/rad], angular rows [-].
    """

    __slots__ = ("q", "p", "R", "J")

    def __init__(self, q: np.ndarray, p: np.ndarray, R: np.ndarray, J: np.ndarray):
        self.q, self.p, self.R, self.J = q, p, R, J

    @classmethod
    def of(cls, robot: Robot, Q: np.ndarray) -> FrameKinematics:
        """The snapshot of ``robot`` at the rows of ``Q`` (one configuration: a 1-D ``Q``, K = 1)."""
        Q = np.asarray(Q, dtype=float)
        Q = Q[None] if Q.ndim == 1 else Q
        return cls(Q, *robot.placements_and_jacobians(Q))

    def __len__(self) -> int:
        return len(self.q)

    def carried(self, q: np.ndarray, dq: np.ndarray) -> FrameKinematics:
        """The snapshot at ``q`` (rows), reached from this one's configurations by small tangent
        displacements ``dq`` (rows) [rad or m]: the poses moved to first order, by ``J dq`` (error
        O(|dq|^2)), the Jacobians kept (error O(|dq|))."""
        v = (self.J @ dq[:, :, None])[:, :, 0]  # the frame's displacement: linear [m], angular [rad]
        cross = (v[:, 3:] @ _CROSS).reshape(len(v), 3, 3)  # [w]x, w the rotation vector
        return FrameKinematics(q, self.p + v[:, :3], self.R + cross @ self.R, self.J)


def quaternions(R: np.ndarray) -> np.ndarray:
    """Unit quaternions (x, y, z, w) of rotation matrices (K, 3, 3): the arithmetic of SciPy's
    ``Rotation.from_matrix(R).as_quat()`` (the same values), without its checks of the matrices, which cost
    twice the conversion (Pinocchio's rotations are orthonormal to rounding)."""
    K = len(R)
    d = np.empty((K, 4))  # the diagonal and the trace: the largest picks the best-conditioned formula
    d[:, :3] = np.diagonal(R, axis1=1, axis2=2)
    d[:, 3] = d[:, :3].sum(axis=1)
    choice = d.argmax(axis=1)
    q = np.empty((K, 4))
    rows = np.flatnonzero(choice != 3)
    i = choice[rows]
    j, k = (i + 1) % 3, (i + 2) % 3
    q[rows, i] = 1 - d[rows, 3] + 2 * R[rows, i, i]
    q[rows, j] = R[rows, j, i] + R[rows, i, j]
    q[rows, k] = R[rows, k, i] + R[rows, i, k]
    q[rows, 3] = R[rows, k, j] - R[rows, j, k]
    rows = np.flatnonzero(choice == 3)
    q[rows, 0] = R[rows, 2, 1] - R[rows, 1, 2]
    q[rows, 1] = R[rows, 0, 2] - R[rows, 2, 0]
    q[rows, 2] = R[rows, 1, 0] - R[rows, 0, 1]
    q[rows, 3] = 1 + d[rows, 3]
    return q / np.linalg.norm(q, axis=1)[:, None]

"""Tasks: which components of the end-effector motion a path constrains.

A task turns a configuration ``q`` and a path parameter ``t`` into the residual ``g(q, t)`` of the path
constraint (paper Eq. 6b) and its Jacobian ``G = dg/dq`` along Pinocchio tangent vectors, and supplies
``g_t``, the partial derivative of ``g`` with respect to ``t`` (paper Eq. 7 then reads
``G G^T z = -g_t``).

Kinds: ``xy`` and ``xyz`` (position of the end-effector frame origin), ``pose`` (position and the
orientation error ``log3(R_d(t)^T R(q))``, 6 constraints) and ``axis`` (position and the direction of one
axis of the end-effector frame, 5 constraints: the spin about the tool axis is free). The redundancy is
``nv - dim``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence

import numpy as np
import pinocchio as pin
from scipy.spatial.transform import Rotation

from .defaults import TASK_KINDS, TOOL_AXES
from .errors import OptionError, PathFileError
from .path import AXIS, EULER, QUATERNION, Path, continuous_quaternions
from .robot import Robot

POSITION = ("x", "y", "z")


class Task(ABC):
    """A set of end-effector components held on a path.

    Attributes:
        kind: short name (``xy``, ``xyz``, ``pose``, ``axis``).
        components: names of the task coordinates reported by :meth:`achieved` and :meth:`target`.
        dim: number of constraints m (the size of ``g``; may differ from ``len(components)``).
    """

    kind: str
    components: tuple[str, ...]
    dim: int
    #: How the accepted path columns are described in error messages (default: the required ones).
    accepted_columns: str = ""

    def __init__(self, robot: Robot, path: Path):
        required = self.required_columns(path)
        missing = [c for c in required if c not in path.columns]
        if missing:
            raise PathFileError(f"{path.source}: task '{self.kind}' needs path columns "
                                f"{self.accepted_columns or ','.join(required)}; the path has "
                                f"{','.join(path.columns)} (missing {','.join(missing)})")
        self.robot, self.path = robot, path
        self._targets: dict[float, tuple[np.ndarray, ...]] = {}
        self._last_q: np.ndarray | None = None
        self._last_frame: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def required_columns(self, path: Path) -> Sequence[str]:
        """Path columns the task reads (given the columns ``path`` has)."""
        return self.components

    def prepare(self, ts: np.ndarray) -> None:
        """Precompute the path targets at the parameters ``ts`` (the step grid), for speed."""
        arrays = self._target_arrays(np.asarray(ts, dtype=float))
        self._targets = {float(t): row for t, *row in zip(ts, *arrays, strict=True)}

    def target(self, t: float) -> tuple[np.ndarray, ...]:
        """What the path asks at ``t``: the task coordinates (comparable with :meth:`achieved`), their
        rate with respect to ``t``, then whatever else the task needs (rotation, axis basis, ...)."""
        hit = self._targets.get(t)
        if hit is None:  # off the prepared grid (the first point before a run, an event's root finding)
            hit = self._targets[t] = tuple(a[0] for a in self._target_arrays(np.array([t])))
        return hit

    def _target_arrays(self, ts: np.ndarray) -> tuple[np.ndarray, ...]:
        cols = self.path.index(self.components)
        return self.path.value(ts)[:, cols], self.path.derivative(ts)[:, cols]

    def _frame(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position [m], rotation and world-aligned 6 x nv Jacobian of the end-effector at ``q``, cached for
        the ``g_t`` that follows an ``evaluate`` at the same ``q``."""
        if self._last_q is None or not np.array_equal(q, self._last_q):
            placement, J = self.robot.placement_and_jacobian(q)
            self._last_q = np.array(q, copy=True)
            self._last_frame = placement.translation.copy(), placement.rotation.copy(), J
        return self._last_frame

    @abstractmethod
    def evaluate(self, q: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Residual ``g(q, t)`` (m,) and Jacobian ``G`` (m, nv) along tangent vectors."""

    @abstractmethod
    def g_t(self, q: np.ndarray, t: float) -> np.ndarray:
        """Partial derivative of the residual with respect to ``t`` (m,)."""

    def evaluate_with_rate(self, q: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``g``, ``G`` and ``g_t`` at ``(q, t)`` from one kinematics evaluation."""
        g, G = self.evaluate(q, t)
        return g, G, self.g_t(q, t)

    def evaluate_rows(self, Y: np.ndarray, t: float, rate: bool = False
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """``g`` (K, m), ``G`` (K, m, nv) and, with ``rate``, ``g_t`` (K, m) at the rows of ``Y`` (one
        kinematics evaluation per row), as :meth:`evaluate` and :meth:`g_t` give them row by row."""
        rows = [self.evaluate_with_rate(y, t) if rate else self.evaluate(y, t) for y in Y]
        g = np.array([r[0] for r in rows]).reshape(len(Y), self.dim)
        G = np.array([r[1] for r in rows]).reshape(len(Y), self.dim, self.robot.nv)
        return g, G, np.array([r[2] for r in rows]).reshape(len(Y), self.dim) if rate else None

    @abstractmethod
    def achieved(self, q: np.ndarray, t: float | None = None) -> np.ndarray:
        """Task coordinates the arm realises at ``q``, comparable with ``target(t)[0]`` (``t`` picks the
        representation where it is not unique, e.g. a quaternion's sign)."""


class PositionTask(Task):
    """Position of the end-effector frame origin: planar (``xy``) or 3-D (``xyz``) [m]."""

    _AXES = {"xy": slice(0, 2), "xyz": slice(0, 3)}

    def __init__(self, robot: Robot, path: Path, kind: str = "xyz"):
        self.kind = kind
        self.components = tuple(kind)
        self.dim = len(kind)
        self._rows = self._AXES[kind]
        super().__init__(robot, path)

    def evaluate(self, q: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
        placement, J = self.robot.placement_and_jacobian(q)
        return placement.translation[self._rows] - self.target(t)[0], J[self._rows]

    def g_t(self, q: np.ndarray, t: float) -> np.ndarray:
        return -self.target(t)[1]

    def evaluate_rows(self, Y: np.ndarray, t: float, rate: bool = False
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        P, G = np.empty((len(Y), 3)), np.empty((len(Y), self.dim, self.robot.nv))
        for k, y in enumerate(Y):
            placement, J = self.robot.placement_and_jacobian(y)
            P[k], G[k] = placement.translation, J[self._rows]
        target, target_rate = self.target(t)[:2]
        return P[:, self._rows] - target, G, np.tile(-target_rate, (len(Y), 1)) if rate else None

    def achieved(self, q: np.ndarray, t: float | None = None) -> np.ndarray:
        return self.robot.placement(q).translation[self._rows]


class PoseTask(Task):
    """Full 6-D pose: ``g = (p(q) - p_d(t), log3(R_d(t)^T R(q)))`` [m, rad].

    The orientation error ``e = log3(E)``, ``E = R_d^T R``, has the Jacobian ``Jlog3(E) R^T J_w`` (``J_w``:
    angular rows of the world-aligned frame Jacobian) and ``e_t = -Jlog3(E) R^T w_d``, ``w_d`` the path's
    angular velocity in world axes. Task coordinates: position and the quaternion ``qx,qy,qz,qw``; the
    targets' quaternions are continuous along the step grid, and the arm's take the sign of the target's.
    """

    kind = "pose"
    components = (*POSITION, *QUATERNION)
    dim = 6
    accepted_columns = "x,y,z with qx,qy,qz,qw or roll,pitch,yaw"

    def __init__(self, robot: Robot, path: Path):
        super().__init__(robot, path)
        self._q_ref = Rotation.from_matrix(path.rotation(path.t_start)).as_quat()
        self._last_error: tuple | None = None

    def required_columns(self, path: Path) -> Sequence[str]:
        return (*POSITION, *(EULER if path.has(*EULER) else QUATERNION))

    def _target_arrays(self, ts: np.ndarray) -> tuple[np.ndarray, ...]:
        cols = self.path.index(POSITION)
        rotations, omega = self.path.rotation(ts), self.path.angular_velocity(ts)
        quats = Rotation.from_matrix(rotations).as_quat()
        # continuous along ts (no sign flip between neighbours), on the side of the first orientation
        quats = continuous_quaternions(quats)
        quats *= 1.0 if quats[0] @ self._q_ref >= 0 else -1.0
        return (np.hstack([self.path.value(ts)[:, cols], quats]),
                np.hstack([self.path.derivative(ts)[:, cols], omega]), rotations)

    def _error(self, q: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Position [m], Jacobian, ``log3(E)`` [rad] and ``Jlog3(E) R^T`` at ``(q, t)``; the last result
        is kept for the ``g_t`` that follows an ``evaluate`` at the same point."""
        p, R, J = self._frame(q)
        if self._last_error is None or self._last_error[0] != t or self._last_error[1] is not J:
            E = self.target(t)[2].T @ R
            self._last_error = t, J, (p, J, pin.log3(E), pin.Jlog3(E) @ R.T)
        return self._last_error[2]

    def evaluate(self, q: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
        p, J, e, M = self._error(q, t)
        return np.concatenate([p - self.target(t)[0][:3], e]), np.vstack([J[:3], M @ J[3:]])

    def g_t(self, q: np.ndarray, t: float) -> np.ndarray:
        M = self._error(q, t)[3]
        rate = self.target(t)[1]
        return np.concatenate([-rate[:3], -M @ rate[3:]])

    def achieved(self, q: np.ndarray, t: float | None = None) -> np.ndarray:
        placement = self.robot.placement(q)
        quat = pin.Quaternion(placement.rotation).coeffs()  # (x, y, z, w)
        ref = self._q_ref if t is None else self.target(t)[0][3:]
        return np.concatenate([placement.translation, quat if quat @ ref >= 0 else -quat])


class AxisTask(Task):
    """Position and the direction of one axis of the end-effector frame: 5 constraints [m, -].

    With ``a(q)`` the tool axis and ``a_d(t)`` the desired one (world axes), and ``b1(t), b2(t)`` an
    orthonormal basis of the plane normal to ``a_d``, the direction error is the stereographic projection
    ``2 (b1.a, b2.a) / (1 + a_d.a)`` = ``2 tan(theta/2)`` (cos, sin of the error's direction): zero only for
    ``a = a_d`` (not for ``-a_d``, where it is infinite), and equal to the angle ``theta`` [rad] to first
    order. ``b1`` is a world
    axis projected on that plane, the one farthest from every waypoint's axis, so the basis is smooth
    along the path. Task coordinates: position and the axis ``ax,ay,az``.
    """

    kind = "axis"
    components = (*POSITION, *AXIS)
    dim = 5

    def __init__(self, robot: Robot, path: Path, tool_axis: str = "z"):
        check_tool_axis(tool_axis)
        super().__init__(robot, path)
        self.tool_axis = tool_axis
        self._k = TOOL_AXES.index(tool_axis)
        closeness = np.max(np.abs(path.axis(path.t)[0]), axis=0)  # per world axis, over the waypoints
        if closeness.min() > MAX_BASIS_ALIGNMENT:
            raise PathFileError(f"{path.source}: the tool axis sweeps too widely for one path (it comes "
                                f"within {np.degrees(np.arccos(closeness.min())):.1f} deg of every world "
                                "axis); split the path into pieces")
        self._c = np.eye(3)[int(np.argmin(closeness))]

    def _target_arrays(self, ts: np.ndarray) -> tuple[np.ndarray, ...]:
        cols = self.path.index(POSITION)
        a, da = self.path.axis(ts)
        c = self._c
        u = c - (a @ c)[:, None] * a
        du = -(da @ c)[:, None] * a - (a @ c)[:, None] * da
        nu = np.linalg.norm(u, axis=1)[:, None]
        b1 = u / nu
        db1 = (du - b1 * np.sum(b1 * du, axis=1, keepdims=True)) / nu
        b2, db2 = np.cross(a, b1), np.cross(da, b1) + np.cross(a, db1)
        return (np.hstack([self.path.value(ts)[:, cols], a]),
                np.hstack([self.path.derivative(ts)[:, cols], da]),
                np.stack([b1, b2], axis=1), np.stack([db1, db2], axis=1))

    def _terms(self, q: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]:
        p, R, J = self._frame(q)
        a = R[:, self._k]
        B = self.target(t)[2]
        return p, J, a, B @ a, 1.0 + self.target(t)[0][3:] @ a

    def evaluate(self, q: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
        p, J, a, s, c1 = self._terms(q, t)
        target, _, B, _ = self.target(t)
        if c1 < REVERSED_AXIS:
            return np.r_[p - target[:3], np.inf, np.inf], np.vstack([J[:3], np.full((2, J.shape[1]), np.nan)])
        Da = -pin.skew(a) @ J[3:]
        Gs = 2.0 / c1 * (B @ Da) - np.outer(2.0 * s / c1**2, target[3:] @ Da)
        return np.concatenate([p - target[:3], 2.0 * s / c1]), np.vstack([J[:3], Gs])

    def g_t(self, q: np.ndarray, t: float) -> np.ndarray:
        _, _, a, s, c1 = self._terms(q, t)
        _, rate, _, dB = self.target(t)
        return np.concatenate([-rate[:3], 2.0 / c1 * (dB @ a) - 2.0 * s / c1**2 * (rate[3:] @ a)])

    def achieved(self, q: np.ndarray, t: float | None = None) -> np.ndarray:
        placement = self.robot.placement(q)
        return np.concatenate([placement.translation, placement.rotation[:, self._k]])


#: The axis task's basis needs a world axis that no desired tool axis comes closer to than acos(this).
MAX_BASIS_ALIGNMENT = 0.99
#: ``1 + a_d.a`` below this: the tool axis is reversed and the axis error is infinite.
REVERSED_AXIS = 1e-12


def default_task_kind(path: Path) -> str:
    """The task a path file implies through its columns."""
    if path.has(*POSITION) and path.has_rotation:
        return "pose"
    if path.has(*POSITION, *AXIS):
        return "axis"
    if path.has(*POSITION):
        return "xyz"
    if path.has("x", "y"):
        return "xy"
    raise PathFileError(f"{path.source}: cannot tell the task from columns {','.join(path.columns)}; "
                        "expected x,y (planar), x,y,z (position), x,y,z with qx,qy,qz,qw or roll,pitch,yaw "
                        "(pose), or x,y,z,ax,ay,az (axis)")


def check_tool_axis(tool_axis: str) -> None:
    """Raise :class:`OptionError` unless ``tool_axis`` names an axis of the end-effector frame."""
    if tool_axis not in TOOL_AXES:
        raise OptionError(f"unknown tool axis '{tool_axis}'; choose one of {', '.join(TOOL_AXES)}")


def make_task(robot: Robot, path: Path, kind: str | None = None, tool_axis: str = "z") -> Task:
    """Build the task ``kind`` (default: implied by the path's columns) for ``robot`` on ``path``.

    Args:
        robot: the arm.
        path: the desired path.
        kind: ``xy``, ``xyz``, ``pose`` or ``axis``; ``None`` for the path's default.
        tool_axis: for ``axis``: which axis of the end-effector frame (``x``, ``y`` or ``z``).

    Raises:
        OptionError: unknown task kind or tool axis.
        PathFileError: the path lacks the columns the task needs.
    """
    check_tool_axis(tool_axis)
    kind = kind or default_task_kind(path)
    if kind in PositionTask._AXES:
        return PositionTask(robot, path, kind)
    if kind == "pose":
        return PoseTask(robot, path)
    if kind == "axis":
        return AxisTask(robot, path, tool_axis)
    raise OptionError(f"unknown task '{kind}'; choose one of {', '.join(TASK_KINDS)}")

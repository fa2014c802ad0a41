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

import math
from abc import ABC, abstractmethod
from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from .defaults import TASK_KINDS, TOOL_AXES
from .errors import OptionError, PathFileError
from .kinematics import FrameKinematics, quaternions
from .path import AXIS, EULER, QUATERNION, Path, continuous_quaternions
from .robot import Robot
from .targets import TargetTable

POSITION = ("x", "y", "z")
#: A target asked at a point where halved steps go (a multiple of 2**-k of a grid step, k up to this) is
#: computed together with every such point of that step: the halved steps ask them in turn.
SUBSTEP_LEVELS = 4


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
    #: The rows of the frame Jacobian (linear, then angular) the task's Jacobian is made of.
    frame_rows: slice = slice(0, 6)

    def __init__(self, robot: Robot, path: Path):
        required = self.required_columns(path)
        missing = [c for c in required if c not in path.columns]
        if missing:
            raise PathFileError(f"{path.source}: task '{self.kind}' needs path columns "
                                f"{self.accepted_columns or ','.join(required)}; the path has "
                                f"{','.join(path.columns)} (missing {','.join(missing)})")
        rank = robot.largest_jacobian_rank(self.frame_rows)
        if rank < self.dim:  # every configuration is singular for the task; why, where it is plain:
            if self.dim > robot.nv:
                raise OptionError(f"task '{self.kind}' holds {self.dim} coordinates but the arm has "
                                  f"{robot.nv} joints ({', '.join(robot.joint_names)}): every configuration "
                                  f"is singular for it; choose a task of at most {robot.nv} coordinates")
            if self.kind != "xy" and robot.is_planar():  # so is it for z, and for a tilt of the tool
                raise OptionError(f"task '{self.kind}' needs motion out of the xy plane, and robot "
                                  f"'{robot.name}' moves in it only: every configuration is singular for it; "
                                  "use the xy task (a path of columns t,x,y)")
            # e.g. a planar arm whose plane is not the xy plane, on an x,y path
            raise OptionError(f"task '{self.kind}' holds {self.dim} coordinates, and robot '{robot.name}' "
                              f"moves its end-effector in only {rank} of them independently (its task "
                              f"Jacobian has rank {rank} at most at every configuration tried): every "
                              "configuration is singular for it; choose a task the arm can follow")
        self.robot, self.path = robot, path
        self._table: TargetTable | None = None
        self._near: TargetTable | None = None  # the last targets computed off the table

    def required_columns(self, path: Path) -> Sequence[str]:
        """Path columns the task reads (given the columns ``path`` has)."""
        return self.components

    def prepare(self, ts: np.ndarray) -> None:
        """Precompute the path targets at the parameters ``ts`` (a run's step grid), found by index."""
        ts = np.asarray(ts, dtype=float)
        self._table, self._near = TargetTable(ts, self.target_arrays(ts)), None

    def target(self, t: float) -> tuple[np.ndarray, ...]:
        """What the path asks at ``t``: the task coordinates (comparable with :meth:`achieved`), their
        rate with respect to ``t``, then whatever else the task needs (rotation, axis basis, ...).
        From the prepared table where ``t`` is one of its parameters, computed otherwise."""
        for table in (self._table, self._near):  # a step's Newton iterations ask the same point repeatedly
            hit = None if table is None else table.at(t)
            if hit is not None:
                return hit
        if not math.isfinite(t):
            return tuple(a[0] for a in self.target_arrays(np.array([t])))
        step = None if self._table is None else self._table.step_of(t)
        block = None if step is None else self._table.substeps(step, t, SUBSTEP_LEVELS)
        ts = np.array([t]) if block is None else np.append(block, t)
        self._near = TargetTable(ts, self.targets_in_step(ts, step))
        return self._near.at(t)

    def targets_in_step(self, ts: np.ndarray, step: int | None) -> tuple[np.ndarray, ...]:
        """:meth:`target_arrays` at parameters ``ts`` within the prepared grid's step ``step`` (``None``: off
        the grid), consistent with the grid's targets there (a task whose coordinates have a sign to choose
        takes the grid's)."""
        return self.target_arrays(ts)

    def targets_along(self, ts: np.ndarray) -> np.ndarray:
        """The task coordinates the path asks at each of ``ts`` (rows): the prepared table's rows where
        ``ts`` are its parameters, computed (:meth:`target`) elsewhere."""
        ts = np.asarray(ts, dtype=float)
        out = np.empty((len(ts), len(self.components)))
        index = np.full(len(ts), -1) if self._table is None else self._table.indices(ts)
        found = index >= 0
        if found.any():
            out[found] = self._table.coordinates[index[found]]
        for k in np.flatnonzero(~found):
            out[k] = self.target(ts[k])[0]
        return out

    def target_arrays(self, ts: np.ndarray) -> tuple[np.ndarray, ...]:
        """The targets at each of ``ts``, as :meth:`target` gives them, stacked (leading axis: ``ts``)."""
        cols = self.path.index(self.components)
        return self.path.value(ts)[:, cols], self.path.derivative(ts)[:, cols]

    @abstractmethod
    def terms(self, kin: FrameKinematics, target: tuple[np.ndarray, ...]
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """At the rows of the snapshot ``kin``, for one target (:meth:`target`): the residuals ``g``
        (K, m), their Jacobians ``G`` (K, m, nv) along tangent vectors and ``g_t`` (K, m)."""

    def tracking_terms(self, kin: FrameKinematics, target: tuple[np.ndarray, ...]
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`terms` where a batched tracking run evaluates them: within its Newton tolerance of the path
        (a task may compute them there another way that agrees to rounding, and costs less for a stack). A
        row's values must not depend on the other rows of the stack."""
        return self.terms(kin, target)

    def evaluate(self, q: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Residual ``g(q, t)`` (m,) and Jacobian ``G`` (m, nv) along tangent vectors."""
        g, G, _ = self.terms(FrameKinematics.of(self.robot, q), self.target(t))
        return g[0], G[0]

    def g_t(self, q: np.ndarray, t: float) -> np.ndarray:
        """Partial derivative of the residual with respect to ``t`` (m,)."""
        return self.terms(FrameKinematics.of(self.robot, q), self.target(t))[2][0]

    def achieved(self, q: np.ndarray, t: float | None = None) -> np.ndarray:
        """Task coordinates the arm realises at ``q``, comparable with ``target(t)[0]`` (``t`` picks the
        representation where it is not unique, e.g. a quaternion's sign)."""
        ref = None if t is None else self.target(t)[0][None]
        kin = FrameKinematics.of(self.robot, q)
        return self.achieved_rows(kin.p, kin.R, ref)[0]

    @abstractmethod
    def achieved_rows(self, p: np.ndarray, R: np.ndarray, targets: np.ndarray | None = None) -> np.ndarray:
        """Task coordinates (K, len(components)) of the end-effector placements ``p`` (K, 3) [m], ``R``
        (K, 3, 3), each comparable with the row of ``targets`` (the task coordinates asked there, or
        ``None``)."""


class PositionTask(Task):
    """Position of the end-effector frame origin: planar (``xy``) or 3-D (``xyz``) [m]."""

    _AXES = {"xy": slice(0, 2), "xyz": slice(0, 3)}

    def __init__(self, robot: Robot, path: Path, kind: str = "xyz"):
        self.kind = kind
        self.components = tuple(kind)
        self.dim = len(kind)
        self._rows = self.frame_rows = self._AXES[kind]
        super().__init__(robot, path)

    def terms(self, kin, target):
        K, (point, rate) = len(kin), target[:2]
        return (kin.p[:, self._rows] - point, kin.J[:, self._rows], (-rate)[None].repeat(K, 0))

    def achieved_rows(self, p, R, targets=None):
        return p[:, self._rows].copy()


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
        self._q_ref = quaternions(np.asarray(path.rotation(path.t_start)).reshape(1, 3, 3))[0]

    def required_columns(self, path: Path) -> Sequence[str]:
        return (*POSITION, *(EULER if path.has(*EULER) else QUATERNION))

    def target_arrays(self, ts: np.ndarray) -> tuple[np.ndarray, ...]:
        cols = self.path.index(POSITION)
        rotations, omega, quats = self.path.orientation(ts)
        # continuous along ts (no sign flip between neighbours), on the side of the first orientation
        quats = continuous_quaternions(quats)
        quats *= 1.0 if quats[0] @ self._q_ref >= 0 else -1.0
        return (np.hstack([self.path.value(ts)[:, cols], quats]),
                np.hstack([self.path.derivative(ts)[:, cols], omega]), rotations)

    def targets_in_step(self, ts, step):
        arrays = self.target_arrays(ts)
        if step is not None:  # each quaternion on the side of the grid's at the step's start
            quats = arrays[0][:, 3:]
            quats[quats @ self._table.coordinates[step, 3:] < 0] *= -1.0
        return arrays

    def terms(self, kin, target):
        if len(kin) == 1:
            return self._terms_of_one(kin, target)
        R = kin.R
        e, Jlog = _log3_rows(target[2].T @ R)  # the orientation error log3(E), E = R_d^T R [rad]
        return self._terms(kin, target, e, Jlog @ np.swapaxes(R, 1, 2))  # Jlog3(E) R^T

    @staticmethod
    def _terms_of_one(kin, target):
        """:meth:`terms` of a snapshot of one row, on its 2-D arrays (the same values; NumPy's cost per call
        is most of a row's: 9 against 17 us)."""
        point, rate, R_d = target
        R, J = kin.R[0], kin.J[0]
        E = R_d.T.dot(R)
        M = pin.Jlog3(E).dot(R.T)
        g, G, g_t = np.empty((1, 6)), np.empty((1, 6, J.shape[1])), np.empty((1, 6))
        g[0, :3], g[0, 3:] = kin.p[0] - point[:3], pin.log3(E)
        G[0, :3], G[0, 3:] = J[:3], M.dot(J[3:])
        g_t[0, :3], g_t[0, 3:] = -rate[:3], (-M).dot(rate[3:])
        return g, G, g_t

    def tracking_terms(self, kin, target):
        """The orientation error ``sin(theta) u = vee(E - E^T) / 2`` with the Jacobian
        ``(tr(E) I - E^T) R^T J_w / 2`` in place of ``theta u = log3(E)`` and ``Jlog3(E) R^T J_w``: both pairs
        agree to second order in ``theta``, which a tracking run keeps below its Newton tolerance (to
        rounding, then), and NumPy computes them for every row at once where ``log3`` and ``Jlog3`` cost two
        Pinocchio calls a row; for any number of rows the same way, so that a row's values do not depend on
        the others of its stack. (Far from the path ``sin(theta) u`` measures no error: it vanishes at
        ``theta = pi``.)"""
        R, R_d = kin.R, target[2]
        E = R_d.T @ R
        E_T, R_T = np.swapaxes(E, 1, 2), np.swapaxes(R, 1, 2)
        e = 0.5 * np.take((E - E_T).reshape(len(E), 9), _VEE, axis=1)  # entries (2, 1), (0, 2), (1, 0)
        trace = E[:, 0, 0] + E[:, 1, 1] + E[:, 2, 2]
        return self._terms(kin, target, e, 0.5 * (trace[:, None, None] * R_T - E_T @ R_T))

    @staticmethod
    def _terms(kin, target, e, M):
        """``g``, ``G``, ``g_t`` from the orientation error ``e`` (K, 3) and its Jacobian along the world
        angular velocity ``M`` (K, 3, 3)."""
        point, rate, _ = target
        J = kin.J
        g = np.concatenate([kin.p - point[:3], e], axis=1)
        G = np.concatenate([J[:, :3], M @ J[:, 3:]], axis=1)
        g_t = np.concatenate([(-rate[:3])[None].repeat(len(kin), 0), -M @ rate[3:]], axis=1)
        return g, G, g_t

    def achieved_rows(self, p, R, targets=None):
        quats = quaternions(R)  # (x, y, z, w)
        ref = self._q_ref if targets is None else targets[:, 3:]
        sign = np.where(np.sum(quats * ref, axis=-1) >= 0, 1.0, -1.0)
        return np.concatenate([p, quats * sign[:, None]], axis=1)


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

    def target_arrays(self, ts: np.ndarray) -> tuple[np.ndarray, ...]:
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

    def terms(self, kin, target):
        point, rate, B, dB = target
        K, a, Jw = len(kin), kin.R[:, :, self._k], kin.J[:, 3:]
        rows = a[:, None, :]  # stacked products: a row's the same in a stack of any size (a @ B.T is not)
        s, c1 = (rows @ B.T)[:, 0], 1.0 + (rows @ point[3:, None])[:, 0, 0]  # (K, 2) and (K,)
        reversed_ = c1 < REVERSED_AXIS
        c1 = np.where(reversed_, 1.0, c1)[:, None]
        Da = np.cross(Jw, a[:, :, None], axis=1)  # d a / d q = -skew(a) J_w, (K, 3, nv)
        Gs = 2.0 / c1[:, :, None] * (B @ Da) - (2.0 * s / c1**2)[:, :, None] * (point[3:] @ Da)[:, None, :]
        g = np.concatenate([kin.p - point[:3], 2.0 * s / c1], axis=1)
        G = np.concatenate([kin.J[:, :3], Gs], axis=1)
        s_t = 2.0 / c1 * (rows @ dB.T)[:, 0] - 2.0 * s / c1**2 * (rows @ rate[3:, None])[:, 0]
        g_t = np.concatenate([(-rate[:3])[None].repeat(K, 0), s_t], axis=1)
        g[reversed_, 3:], G[reversed_, 3:], g_t[reversed_, 3:] = np.inf, np.nan, np.nan
        return g, G, g_t

    def achieved_rows(self, p, R, targets=None):
        return np.concatenate([p, R[:, :, self._k]], axis=1)


def _log3_rows(E: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pinocchio's ``log3`` (K, 3) [rad] and ``Jlog3`` (K, 3, 3) of each rotation of a stack (K, 3, 3), row
    by row (about 1.5 us a row: faster than NumPy's per-call overhead for the lane counts of a batch)."""
    r, J = np.empty((len(E), 3)), np.empty((len(E), 3, 3))
    for k, Ek in enumerate(E):
        r[k], J[k] = pin.log3(Ek), pin.Jlog3(Ek)
    return r, J


#: The entries of a flattened 3 x 3 skew-symmetric matrix that make its axial vector.
_VEE = np.array([7, 2, 3])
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
    if path.has("x", "y") and (path.has_rotation or path.has(*AXIS)):  # not dropped without a word
        given, kind = ("an orientation", "pose") if path.has_rotation else ("a tool axis (ax,ay,az)", "axis")
        raise PathFileError(f"{path.source}: the path gives {given} but no z: the {kind} task needs x,y,z; "
                            "add a z column, or drop those columns (or ask for the xy task) for a planar one")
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

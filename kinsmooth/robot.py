"""A serial arm on Pinocchio: forward kinematics, frame Jacobians, limits and the configuration manifold.

Joint *coordinates* are what a user reads and writes: one number per degree of freedom, an angle [rad] for
revolute and continuous joints, a length [m] for prismatic ones. Pinocchio's configuration vector ``q``
stores a continuous joint as (cos, sin), so ``nq`` may exceed ``nv``; :meth:`Robot.to_q` and
:meth:`Robot.coordinates` convert between the two, and :meth:`Robot.integrate` / :meth:`Robot.difference`
move on the manifold.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path as FilePath

import numpy as np
import pinocchio as pin

from .bounds import not_a_file
from .errors import (
    FrameNotFound,
    NotWithinConfigurationLimits,
    OptionError,
    StartConfigurationError,
    URDFError,
    cpp_reason,
)
from .urdf_check import parse_urdf, parser_reason, quiet_stderr

#: Pinocchio joint models with one coordinate and one velocity (revolute or prismatic, with limits).
_BOUNDED = {"JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned",
            "JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned"}
#: Continuous joints: stored as (cos, sin), one velocity, no limits.
_CONTINUOUS = {"JointModelRUBX", "JointModelRUBY", "JointModelRUBZ", "JointModelRevoluteUnboundedUnaligned"}
#: Turns either way from their centre that IK seeds of a revolute joint of a wider range are sampled within
#: (every shipped and registry arm's range is narrower: the UR arms' +-2 pi is one turn either way).
SAMPLING_TURNS = 4


@dataclass(frozen=True)
class JointInfo:
    """One degree of freedom of the arm.

    Attributes:
        name: joint name as in the URDF.
        idx_q: index of its first entry in Pinocchio's configuration vector.
        idx_v: index in the velocity vector (and in the joint coordinates).
        continuous: stored as (cos, sin) with no limits.
        angular: an angle (revolute or continuous joint), not a length (prismatic joint).
        lower: lower limit [rad or m] (-inf for continuous joints).
        upper: upper limit [rad or m] (+inf for continuous joints).
    """

    name: str
    idx_q: int
    idx_v: int
    continuous: bool
    angular: bool
    lower: float
    upper: float


class Robot:
    """A fixed-base serial arm with one end-effector frame.

    Args:
        model: a Pinocchio model of a serial chain (revolute, prismatic, continuous joints).
        frame: name of the end-effector frame; ``None`` picks the last body of the chain's tip.
        name: a label for reports.
        source: the file the model came from, if any.
        package_dirs: folders where ``package://`` mesh paths resolve (used for visual geometry).
        locked: values [rad or m] of joints to fix: off the chain to the frame (the others off the chain
            at their neutral value), or on it (fixed there, like a URDF edit).

    Raises:
        URDFError: the model has a joint type kinsmooth cannot track.
        FrameNotFound: ``frame`` is not a frame of the model.
    """

    def __init__(self, model: pin.Model, frame: str | None = None, name: str = "",
                 source: str | None = None, package_dirs: Sequence[str] = (),
                 locked: Mapping[str, float] | None = None):
        self.name = name or model.name
        self.source = source
        self.package_dirs = list(package_dirs)
        frame = frame or _default_frame(model)
        if not model.existFrame(frame):
            raise FrameNotFound(frame, [f.name for f in model.frames if f.name != "universe"])
        self.locked = dict(locked or {})
        model = _reduce_to_chain(model, frame_id_of(model, frame), self.locked)
        if model.nv == 0:
            raise FrameNotFound(frame, [f.name for f in model.frames if f.name != "universe"],
                                reason="is not moved by any joint")
        self.model = model
        self.data = model.createData()
        self.frame_name = frame
        self.frame_id = frame_id_of(model, frame)
        self._live: tuple | None = None  # (data, its oMf[frame_id], views of its translation and rotation)
        self.joints = _joint_infos(model)
        self.nq, self.nv = model.nq, model.nv
        self._euclidean = model.nq == model.nv
        self.joint_names = [j.name for j in self.joints]
        self.lower = np.array([j.lower for j in self.joints])
        self.upper = np.array([j.upper for j in self.joints])
        self._bounded_q = np.array([j.idx_q for j in self.joints if not j.continuous], dtype=int)
        self._bounded_v = np.array([j.idx_v for j in self.joints if not j.continuous], dtype=int)
        self._continuous = [j for j in self.joints if j.continuous]
        self._lower_b, self._upper_b = self.lower[self._bounded_v], self.upper[self._bounded_v]

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_live"] = None  # a reference into ``data``: made anew from the unpickled one
        return state

    # -- loading -------------------------------------------------------------------------------------
    @classmethod
    def from_urdf(cls, urdf: str | FilePath, frame: str | None = None, package_dirs: Sequence[str] = (),
                  locked: Mapping[str, float] | None = None) -> Robot:
        """Load a fixed-base arm from a URDF file.

        Raises:
            URDFError: the file is missing, is not well-formed XML, or Pinocchio rejects it.
        """
        path = FilePath(urdf)
        problem = not_a_file(path, "URDF")
        if problem:
            raise URDFError(problem)
        root = parse_urdf(path)
        mimic = {joint.get("name") for joint in root.iter("joint") if joint.find("mimic") is not None}
        floating = [joint.get("name") for joint in root.iter("joint")
                    if joint.get("type") in ("floating", "planar")]
        if floating:
            raise URDFError(f"{path}: joint '{floating[0]}' is a floating or planar joint; kinsmooth tracks "
                            "fixed-base arms (revolute, continuous, prismatic and fixed joints)")
        model = load_model(path)
        if model.nv == 0:
            raise URDFError(f"{path}: the robot has no movable joint")
        try:
            robot = cls(model, frame=frame, name=root.get("name", path.stem), source=str(path),
                        package_dirs=package_dirs, locked=locked)
        except URDFError as exc:  # the model's own checks (limits, branches): the message names the file
            raise URDFError(f"{path}: {exc}") from None
        on_chain = mimic.intersection(robot.joint_names)
        if on_chain:
            raise URDFError(f"{path}: joint '{sorted(on_chain)[0]}' on the chain to frame "
                            f"'{robot.frame_name}' is a mimic joint; mimic joints are not supported "
                            "(mimic joints off the chain are locked)")
        return robot

    # -- configurations ------------------------------------------------------------------------------
    def to_q(self, coordinates: Sequence[float]) -> np.ndarray:
        """Pinocchio configuration from joint coordinates [rad or m], one per degree of freedom.

        Raises:
            StartConfigurationError: wrong length or a value that is not finite.
        """
        x = np.asarray(coordinates, dtype=float).ravel()
        if x.size != self.nv:
            raise StartConfigurationError(
                f"configuration has {x.size} values, the arm has {self.nv} joints "
                f"({', '.join(self.joint_names)})")
        if not np.all(np.isfinite(x)):
            raise StartConfigurationError(f"configuration {x.tolist()} has a value that is not finite")
        return self.to_q_rows(x)[0]

    def to_q_rows(self, X: np.ndarray) -> np.ndarray:
        """:meth:`to_q` of each row of joint coordinates ``X`` (finite, one value per joint) [rad or m]."""
        X = np.asarray(X, dtype=float).reshape(-1, self.nv)
        Q = np.empty((len(X), self.nq))
        Q[:, self._bounded_q] = X[:, self._bounded_v]
        for j in self._continuous:
            Q[:, j.idx_q], Q[:, j.idx_q + 1] = np.cos(X[:, j.idx_v]), np.sin(X[:, j.idx_v])
        return Q

    def coordinates(self, q: np.ndarray) -> np.ndarray:
        """Joint coordinates [rad or m] of a configuration; continuous joints in (-pi, pi]."""
        return self.coordinates_rows(q)[0]

    def coordinates_rows(self, qs: np.ndarray) -> np.ndarray:
        """Joint coordinates of configurations (rows), as :meth:`coordinates` gives them row by row."""
        qs = np.asarray(qs, dtype=float).reshape(-1, self.nq)
        if self._euclidean:  # revolute and prismatic joints only: q is the coordinates
            return qs.copy()
        x = np.empty((len(qs), self.nv))
        x[:, self._bounded_v] = qs[:, self._bounded_q]
        for j in self._continuous:
            x[:, j.idx_v] = np.arctan2(qs[:, j.idx_q + 1], qs[:, j.idx_q])
        return x

    def coordinates_along(self, qs: np.ndarray) -> np.ndarray:
        """Joint coordinates of a sequence of configurations (rows), continuous joints unwrapped."""
        x = self.coordinates_rows(qs)
        for j in self._continuous:
            x[:, j.idx_v] = np.unwrap(x[:, j.idx_v])
        return x

    def integrate(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Configuration reached from ``q`` by the tangent displacement ``v`` [rad or m]."""
        return q + v if self._euclidean else pin.integrate(self.model, q, v)

    def integrate_rows(self, Q: np.ndarray, V: np.ndarray) -> np.ndarray:
        """:meth:`integrate` row by row (``V`` may be one displacement for every row)."""
        if self._euclidean:
            return Q + V
        V = np.broadcast_to(V, (len(Q), self.nv))
        return np.array([pin.integrate(self.model, q, v) for q, v in zip(Q, V, strict=True)])

    def difference(self, q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
        """Tangent displacement from ``q0`` to ``q1`` [rad or m]."""
        return q1 - q0 if self._euclidean else pin.difference(self.model, q0, q1)

    def neutral_coordinates(self) -> np.ndarray:
        """Mid-range of the joint limits [rad or m] (0 for continuous joints)."""
        mid = np.zeros(self.nv)
        mid[self._bounded_v] = 0.5 * (self.lower[self._bounded_v] + self.upper[self._bounded_v])
        return mid

    def sampling_box(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper joint coordinates to sample from [rad or m]: the limits, [-pi, pi] for continuous
        joints, and for a revolute joint whose range is wider than 2 :data:`SAMPLING_TURNS` turns, that many
        turns inside it, centred as near 0 as the limits allow (every posture is there modulo 2 pi; at 1e9
        rad an angle keeps only 1e-7 rad of precision, too little for the IK's tolerance)."""
        bounded = np.isfinite(self.lower) & np.isfinite(self.upper)
        lo, up = np.where(bounded, self.lower, -np.pi), np.where(bounded, self.upper, np.pi)
        half = 2 * np.pi * SAMPLING_TURNS
        wide = np.array([j.angular for j in self.joints]) & (up - lo > 2 * half)
        with np.errstate(invalid="ignore"):  # lo + half > up - half only where the range is not wide
            centre = np.clip(0.0, lo + half, up - half)
        return np.where(wide, centre - half, lo), np.where(wide, centre + half, up)

    def limit_violation(self, q: np.ndarray, tol: float = 0.0) -> int | None:
        """Index (in joint coordinates) of the first joint outside its limits by more than ``tol``."""
        x = q[self._bounded_q]
        outside = (x < self._lower_b - tol) | (x > self._upper_b + tol)
        if not outside.any():
            return None
        return int(self._bounded_v[np.flatnonzero(outside)[0]])

    def check_within_limits(self, q: np.ndarray) -> None:
        """Raise :class:`NotWithinConfigurationLimits` if a joint is outside its limits."""
        i = self.limit_violation(q, tol=1e-12)
        if i is not None:
            j = self.joints[i]
            raise NotWithinConfigurationLimits(j.name, float(q[j.idx_q]), j.lower, j.upper)

    # -- kinematics ----------------------------------------------------------------------------------
    def placement(self, q: np.ndarray) -> pin.SE3:
        """Pose of the end-effector frame in the world (translation [m]); a copy, safe to keep."""
        pin.framesForwardKinematics(self.model, self.data, q)
        return pin.SE3(self.data.oMf[self.frame_id])

    def placement_and_jacobian(self, q: np.ndarray,
                               reference: pin.ReferenceFrame = pin.LOCAL_WORLD_ALIGNED
                               ) -> tuple[pin.SE3, np.ndarray]:
        """End-effector pose and its 6 x nv frame Jacobian (rows: linear [m/rad], angular [-]).

        ``reference`` is Pinocchio's reference frame for the Jacobian (``LOCAL_WORLD_ALIGNED``: linear
        velocity of the frame origin and angular velocity, both in world axes).
        """
        J = pin.computeFrameJacobian(self.model, self.data, q, self.frame_id, reference)
        return self.data.oMf[self.frame_id], J

    def placements_and_jacobians(self, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`placement_and_jacobian` of each row of ``Q``: the end-effector positions (K, 3) [m] and
        rotations (K, 3, 3) in the world and the world-aligned Jacobians (K, 6, nv), in one tight loop."""
        model, data, frame, world = self.model, self.data, self.frame_id, pin.LOCAL_WORLD_ALIGNED
        if self._live is None or self._live[0] is not data:  # data.oMf[frame] costs 0.5 us a call
            placement = data.oMf[frame]
            self._live = data, placement, placement.translation, placement.rotation
        _, _, position, rotation = self._live  # views of the frame's placement in the data: copied
        jacobian = pin.computeFrameJacobian
        if len(Q) == 1:
            J = jacobian(model, data, Q[0], frame, world)
            return position[None].copy(), rotation[None].copy(), J[None]
        P, R, J = np.empty((len(Q), 3)), np.empty((len(Q), 3, 3)), np.empty((len(Q), 6, self.nv))
        for k, q in enumerate(Q):
            J[k] = jacobian(model, data, q, frame, world)
            P[k], R[k] = position, rotation
        return P, R, J

    def joint_origins(self, q: np.ndarray) -> np.ndarray:
        """World positions [m] of the joint origins along the chain, then of the end-effector frame (rows)."""
        pin.framesForwardKinematics(self.model, self.data, q)
        joints = [self.data.oMi[j].translation for j in range(1, self.model.njoints)]
        return np.array([*joints, self.data.oMf[self.frame_id].translation])

    def largest_jacobian_rank(self, rows: slice, samples: int = 8) -> int:
        """The largest rank of the ``rows`` of the world-aligned frame Jacobian (linear, then angular) at
        ``samples`` configurations drawn in the sampling box (seeded: the same draw each time): below a
        task's dimension, the end-effector cannot move along some of the task's directions anywhere."""
        X = np.random.default_rng(0).uniform(*self.sampling_box(), size=(samples, self.nv))
        jacobians = self.placements_and_jacobians(self.to_q_rows(X))[2]
        return max(int(np.linalg.matrix_rank(J[rows])) for J in jacobians)

    def is_planar(self) -> bool:
        """Whether every joint moves the arm in the world xy plane (revolute about z, prismatic in xy), so
        the end-effector never leaves its plane."""
        J = pin.computeJointJacobians(self.model, self.model.createData(), pin.neutral(self.model))
        return bool(np.allclose(J[[2, 3, 4], :], 0.0, atol=1e-9))

    def __repr__(self) -> str:
        return f"Robot({self.name!r}, dof={self.nv}, frame={self.frame_name!r})"

    def wrapped(self, dx: np.ndarray, joints: np.ndarray | None = None) -> np.ndarray:
        """Joint-coordinate differences ``dx`` [rad or m] (one, or rows) with the continuous joints (or
        the joints the boolean mask ``joints`` selects, e.g. every angle) reduced modulo 2 pi to
        [-pi, pi): the short way round. A new array."""
        d = np.array(dx, dtype=float)
        mask = np.array([j.continuous for j in self.joints]) if joints is None else joints
        d[..., mask] = (d[..., mask] + np.pi) % (2 * np.pi) - np.pi
        return d


def load_model(urdf: str | FilePath) -> pin.Model:
    """Pinocchio's model of a URDF file, urdfdom's own diagnostics silenced.

    Raises:
        URDFError: urdfdom rejects the file; the message gives its reason in one line.
    """
    try:
        with quiet_stderr() as captured:
            return pin.buildModelFromUrdf(str(urdf))
    except (RuntimeError, ValueError) as exc:
        raise URDFError(f"{urdf}: malformed URDF: {parser_reason(captured[0], cpp_reason(exc))}") from None


def _joint_infos(model: pin.Model) -> list[JointInfo]:
    infos = []
    for jid in range(1, model.njoints):
        joint, name = model.joints[jid], model.names[jid]
        kind = joint.shortname()
        if kind in _BOUNDED:
            lo, up = model.lowerPositionLimit[joint.idx_q], model.upperPositionLimit[joint.idx_q]
            if not lo <= up:
                raise URDFError(f"joint '{name}' has lower limit {lo:g} above its upper limit {up:g}")
            if lo == up:  # e.g. a <limit> without lower and upper: both 0 by the URDF's defaults
                raise URDFError(f"joint '{name}' on the chain has equal lower and upper limits ({lo:g}): it "
                                "cannot move; make it a fixed joint, or lock it")
            infos.append(JointInfo(name, joint.idx_q, joint.idx_v, False, not kind.startswith("JointModelP"),
                                   float(lo), float(up)))
        elif kind in _CONTINUOUS:
            infos.append(JointInfo(name, joint.idx_q, joint.idx_v, True, True, -np.inf, np.inf))
        else:
            raise URDFError(f"joint '{name}' is of type {kind}; kinsmooth tracks revolute, continuous "
                            "and prismatic joints of a fixed-base arm")
    return infos


def frame_id_of(model: pin.Model, name: str) -> int:
    """Index of the frame ``name``; a body frame wins when a joint frame has the same name."""
    ids = [i for i, f in enumerate(model.frames) if f.name == name]
    bodies = [i for i in ids if model.frames[i].type == pin.FrameType.BODY]
    return (bodies or ids)[0]


def _default_frame(model: pin.Model) -> str:
    """The last body frame attached to the tip joint of the chain."""
    parents = set(model.parents[1:])
    leaves = [j for j in range(1, model.njoints) if j not in parents]
    if not leaves:
        raise URDFError("the robot has no movable joint")
    tips = {}
    for f in model.frames:
        if f.parentJoint in leaves and f.type == pin.FrameType.BODY:
            tips[f.parentJoint] = f.name
    if len(leaves) > 1:
        raise URDFError("the robot's kinematic tree has several branches; choose the end-effector "
                        f"frame (tip frames: {', '.join(tips[j] for j in leaves if j in tips)})")
    return tips.get(leaves[0], model.frames[-1].name)


def chain_lock(model: pin.Model, frame_id: int, values: Mapping[str, float]) -> tuple[list[int], np.ndarray]:
    """The joints to lock: those that do not move ``frame_id`` and those named in ``values``, and the
    configuration locking them at ``values[name]`` [rad or m] (neutral for the others).

    A joint of the chain named in ``values`` is fixed at that value, as if the URDF made it a fixed joint.

    Raises:
        OptionError: a name in ``values`` is not a joint, or its value is outside the joint's limits.
    """
    support = set(model.supports[model.frames[frame_id].parentJoint])
    locked = [j for j in range(1, model.njoints) if j not in support or model.names[j] in values]
    reference = pin.neutral(model)
    for name, value in values.items():
        if not model.existJointName(name):
            raise OptionError(f"cannot lock joint '{name}': no such joint; the model has "
                              f"{', '.join(model.names[1:])}")
        joint = model.joints[model.getJointId(name)]
        if joint.nq == 2:
            coords = [np.cos(value), np.sin(value)]
        else:
            lo, up = model.lowerPositionLimit[joint.idx_q], model.upperPositionLimit[joint.idx_q]
            if not lo <= value <= up:
                raise OptionError(f"cannot lock joint '{name}' at {value:g}: outside its limits "
                                  f"[{lo:g}, {up:g}]")
            coords = [value]
        reference[joint.idx_q:joint.idx_q + joint.nq] = coords
    return locked, reference


def _reduce_to_chain(model: pin.Model, frame_id: int, values: Mapping[str, float]) -> pin.Model:
    """The model with every joint that does not move ``frame_id``, and every joint in ``values``, locked
    (see :func:`chain_lock`)."""
    locked, reference = chain_lock(model, frame_id, values)
    if not locked:
        return model
    try:
        return pin.buildReducedModel(model, locked, reference)
    except ValueError as exc:
        raise URDFError(f"cannot lock the joints off the chain to frame '{model.frames[frame_id].name}': "
                        f"{str(exc).strip()}") from None

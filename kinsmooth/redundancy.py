"""Redundancy resolutions: the self-motion ``w`` added to the paper's flow as ``q' = J^T z + P w``.

``P = I - J^T (J J^T)^-1 J`` projects onto the null space of the task Jacobian ``J``; since ``J P = 0``
the hidden constraint (paper Eq. 7) and hence ``z`` are those of the minimum-norm flow, and the DAE keeps
its structure (index 2, semi-explicit, affine in ``z``). A resolution is an object with ``name`` and
``__call__(q, J) -> w`` (a tangent vector of size nv, in joint units per unit of the path parameter);
``None`` is the paper's minimum-norm flow (``w = 0``).

Resolutions (the ``--redundancy`` spec, :func:`make_self_motion`):

- ``min-norm``: ``w = 0``, the paper's flow.
- ``limits``: ``w = -k grad H`` with the classic joint-limit potential ``H = 1/2 sum s_i^2``,
  ``s_i = (x_i - mid_i) / half_range_i`` (revolute and prismatic joints scaled by their ranges,
  continuous joints left free).
- ``barrier``: the same with ``H = 1/2 sum s_i^2 / (1 - s_i^2)``: equal to ``limits`` near the mid-range,
  growing without bound at the limits.
- ``manipulability``: ``w = k grad log m``, ``m = sqrt(det(J_m J_m^T))`` with ``J_m`` the rows of the
  end-effector's world-aligned frame Jacobian the task constrains (its position rows, and all three
  angular rows for ``pose`` and ``axis`` tasks); ascending ``log m`` ascends ``m`` with a gain that does
  not depend on the arm's size. The gradient is exact (Pinocchio's Jacobian time variation along each
  joint direction).
- a weighted sum ``limits=1,manipulability=0.5``: each weight multiplies the term's default gain.

Gains are given per traversal of the path: :func:`make_self_motion` divides them by the path's parameter
span, so ``limits`` relaxes the scaled joint coordinates at the same rate over a path whatever its
parametrisation.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from .bounds import MAX_REDUNDANCY_WEIGHT
from .errors import OptionError
from .robot import Robot

#: The spec of the paper's minimum-norm flow.
MIN_NORM = "min-norm"
#: The resolution the start search falls back to on a redundant task when no minimum-norm trial reaches
#: the end (measured: it tracks the most starts on every shipped redundant example; README "Redundant arms").
DEFAULT_FALLBACK = "limits"
#: Default gain of the joint-limit terms [(rad or m)^2 per traversal of the path].
LIMITS_GAIN = 30.0
#: Default gain of the manipulability term [rad^2 per traversal of the path].
MANIPULABILITY_GAIN = 0.1
#: The barrier potential is evaluated at most this close to a limit (fraction of the half range).
BARRIER_EDGE = 1e-6
#: Task kinds whose manipulability includes the angular rows of the frame Jacobian.
_ROTATIONAL = ("pose", "axis")


def project(J: np.ndarray, w: np.ndarray) -> np.ndarray:
    """``P w = w - J^T (J J^T)^-1 J w``, the part of ``w`` in the null space of ``J`` (via a QR of ``J^T``,
    so ``|J P w|`` stays at round-off even when ``J J^T`` is ill-conditioned)."""
    Q = np.linalg.qr(J.T)[0]
    return w - Q @ (Q.T @ w)


class JointLimits:
    """``w = -k grad H(x)`` keeping the bounded joints away from their limits.

    Args:
        robot: the arm (its limits; continuous joints get ``w_i = 0``).
        gain: ``k`` [(rad or m)^2 per unit of the path parameter].
        barrier: use ``H = 1/2 sum s^2 / (1 - s^2)`` instead of ``1/2 sum s^2``.
    """

    def __init__(self, robot: Robot, gain: float = LIMITS_GAIN, barrier: bool = False):
        self.robot, self.gain, self.barrier = robot, float(gain), barrier
        self.name = "barrier" if barrier else "limits"
        bounded = [i for i, j in enumerate(robot.joints) if not j.continuous]
        self._coords = np.array(bounded, dtype=int)
        self._v = np.array([robot.joints[i].idx_v for i in bounded], dtype=int)
        lo, up = robot.lower[self._coords], robot.upper[self._coords]
        self._mid, self._half = (lo + up) / 2, (up - lo) / 2

    def scaled(self, q: np.ndarray) -> np.ndarray:
        """``s_i = (x_i - mid_i) / half_range_i`` of the bounded joints (-1 and 1 at the limits)."""
        return (self.robot.coordinates(q)[self._coords] - self._mid) / self._half

    def potential(self, q: np.ndarray) -> float:
        """``H(q)`` (dimensionless)."""
        s2 = self.scaled(q) ** 2
        if self.barrier:
            s2 = np.minimum(s2, (1 - BARRIER_EDGE) ** 2)
            return float(0.5 * np.sum(s2 / (1 - s2)))
        return float(0.5 * np.sum(s2))

    def gradient(self, q: np.ndarray) -> np.ndarray:
        """``grad H`` along the tangent directions [1 / (rad or m)]."""
        s = self.scaled(q)
        if self.barrier:
            s = np.clip(s, BARRIER_EDGE - 1, 1 - BARRIER_EDGE)
            s = s / (1 - s * s) ** 2
        grad = np.zeros(self.robot.nv)
        grad[self._v] = s / self._half
        return grad

    def __call__(self, q: np.ndarray, J: np.ndarray) -> np.ndarray:
        return -self.gain * self.gradient(q)


class Manipulability:
    """``w = k grad log sqrt(det(J_m J_m^T))`` steering away from singularities of the task directions.

    Args:
        robot: the arm.
        task_kind: ``xy``, ``xyz``, ``pose`` or ``axis`` (which frame Jacobian rows ``J_m`` has).
        gain: ``k`` [rad^2 per unit of the path parameter].
    """

    name = "manipulability"

    def __init__(self, robot: Robot, task_kind: str, gain: float = MANIPULABILITY_GAIN):
        self.robot, self.gain = robot, float(gain)
        rows = ["xyz".index(c) for c in task_kind if c in "xyz"]
        if task_kind in _ROTATIONAL:
            rows = [0, 1, 2, 3, 4, 5]
        self.rows = np.array(rows, dtype=int)
        self._data: pin.Data | None = None

    def __getstate__(self) -> dict:
        return {**self.__dict__, "_data": None}  # pin.Data is rebuilt where it is used

    def _jacobian(self, q: np.ndarray) -> np.ndarray:
        if self._data is None:
            self._data = self.robot.model.createData()
        J = pin.computeFrameJacobian(self.robot.model, self._data, q, self.robot.frame_id,
                                     pin.LOCAL_WORLD_ALIGNED)
        return J[self.rows]

    def measure(self, q: np.ndarray) -> float:
        """``m(q) = sqrt(det(J_m J_m^T))`` [task units per rad or m, to the power of the rows]."""
        Jm = self._jacobian(q)
        return float(np.sqrt(max(np.linalg.det(Jm @ Jm.T), 0.0)))

    def gradient(self, q: np.ndarray) -> np.ndarray:
        """``grad log m`` along the tangent directions: ``tr((J_m J_m^T)^-1 J_m dJ_m/dq_k^T)`` (0 where
        ``m = 0``: there the tracker's singularity barrier decides)."""
        model, robot = self.robot.model, self.robot
        Jm = self._jacobian(q)
        grad = np.zeros(robot.nv)
        try:
            B = np.linalg.solve(Jm @ Jm.T, Jm)
        except np.linalg.LinAlgError:
            return grad
        e = np.zeros(robot.nv)
        for k in range(robot.nv):
            e[k] = 1.0
            pin.computeJointJacobiansTimeVariation(model, self._data, q, e)
            dJ = pin.getFrameJacobianTimeVariation(model, self._data, robot.frame_id, pin.LOCAL_WORLD_ALIGNED)
            grad[k] = np.sum(B * dJ[self.rows])
            e[k] = 0.0
        return grad

    def __call__(self, q: np.ndarray, J: np.ndarray) -> np.ndarray:
        return self.gain * self.gradient(q)


class WeightedSum:
    """``w = sum_i weight_i w_i(q, J)``; ``name`` is the spec (``limits=1,manipulability=0.5``)."""

    def __init__(self, terms: Sequence[tuple[float, object]]):
        self.terms = list(terms)
        self.name = ",".join(f"{term.name}={weight:g}" for weight, term in self.terms)

    def __call__(self, q: np.ndarray, J: np.ndarray) -> np.ndarray:
        return sum(weight * term(q, J) for weight, term in self.terms)


TERMS = ("limits", "barrier", "manipulability")


def parse_spec(spec: str | None) -> list[tuple[float, str]]:
    """The ``(weight, term)`` pairs of a spec (empty for ``min-norm`` or ``None``).

    ``spec`` is ``min-norm`` or comma-separated ``TERM[=WEIGHT]`` with TERM in :data:`TERMS`.

    Raises:
        ValueError: an unknown term, a weight that is not a positive number up to
            :data:`~kinsmooth.bounds.MAX_REDUNDANCY_WEIGHT`, a repeated term.
    """
    text = (spec or MIN_NORM).strip()
    if text == MIN_NORM:
        return []
    terms, seen = [], set()
    for part in text.split(","):
        name, _, value = part.strip().partition("=")
        if name == MIN_NORM:
            raise ValueError(f"{MIN_NORM} is alone and takes no weight (no self-motion term), got {text!r}")
        if name not in TERMS:
            raise ValueError(f"unknown term {name!r} in {text!r}; choose {MIN_NORM} or a comma-separated "
                             f"list of {', '.join(TERMS)} (each optionally =WEIGHT)")
        if name in seen:
            raise ValueError(f"term {name!r} given twice in {text!r}")
        seen.add(name)
        try:
            weight = float(value) if value else 1.0
        except ValueError:
            weight = float("nan")
        if not 0 < weight <= MAX_REDUNDANCY_WEIGHT:
            raise ValueError(f"the weight of {name!r} in {text!r} must be a positive number up to "
                             f"{MAX_REDUNDANCY_WEIGHT:g}, got {value!r}")
        terms.append((weight, name))
    return terms


def make_self_motion(spec: str | None, robot: Robot, task_kind: str, span: float = 1.0):
    """The resolution of a ``--redundancy`` spec (:func:`parse_spec`): ``None`` for ``min-norm`` (or
    ``None``), else an object with ``name`` and ``__call__(q, J) -> w``.

    A weight multiplies the term's default gain (a single term with weight 1 is the term itself).
    ``span``: the path's parameter range ``|t_end - t_start|``; the gains are divided by it (they are per
    traversal).

    Raises:
        OptionError: a bad spec (see :func:`parse_spec`) or a span that is not positive.
    """
    try:
        terms = parse_spec(spec)
    except ValueError as error:
        raise OptionError(f"redundancy: {error}") from None
    if not terms:
        return None
    if not span > 0:
        raise OptionError(f"redundancy needs a path of positive parameter span, got {span}")
    if len(terms) == 1 and terms[0][0] == 1.0:
        return _term(terms[0][1], robot, task_kind, 1.0 / span)
    return WeightedSum([(w, _term(name, robot, task_kind, 1.0 / span)) for w, name in terms])


def _term(name: str, robot: Robot, task_kind: str, scale: float):
    if name == "manipulability":
        return Manipulability(robot, task_kind, MANIPULABILITY_GAIN * scale)
    return JointLimits(robot, LIMITS_GAIN * scale, barrier=name == "barrier")


def name_of(self_motion) -> str:
    """The spec naming a resolution (``min-norm`` for ``None``)."""
    return MIN_NORM if self_motion is None else self_motion.name

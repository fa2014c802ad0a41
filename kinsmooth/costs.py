"""Cost functions that rank tracked runs (lower is better).

A cost looks at the joint trajectory of a run: the path parameter ``t`` of each step and the joint
coordinates there. The paper's Eq. 16 is the squared distance from a neutral posture,
``||q - q_N||^2`` [rad^2]; it can be evaluated at the start only (the paper's choice), at K checkpoints
spread evenly over the path's parameter range (the default, as the paper's discussion recommends), or
integrated along the whole run. The margin cost prefers runs that stay far from the joint limits, the
clearance cost runs that stay far from collisions (with a collision barrier).

For a run that stopped early every cost only sees the part of the path it covered, so costs are
comparable between runs that reached the end (the search only ranks those).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence

import numpy as np
from scipy.integrate import trapezoid

from .bounds import MAX_CHECKPOINTS
from .defaults import COSTS, DEFAULT_CHECKPOINTS
from .defaults import DEFAULT_COST as DEFAULT_COST  # re-exported: the default of make_cost and search
from .errors import OptionError
from .robot import Robot
from .tracker import TrackResult


class Cost(ABC):
    """A cost of a joint trajectory.

    Attributes:
        name: the name used on the command line (``--cost``).
    """

    name: str

    @abstractmethod
    def evaluate(self, t: np.ndarray, joints: np.ndarray, t_start: float, t_end: float) -> float:
        """Cost of the trajectory ``joints`` (rows of joint coordinates [rad or m]) at the steps ``t``.

        ``t_start`` and ``t_end`` are the path's parameter range (the run may stop before ``t_end``).
        """

    def __call__(self, result: TrackResult) -> float:
        """Cost of a tracked run."""
        return self.evaluate(result.t, result.joints, result.t_start, result.t_end_path)

    def describe(self) -> str:
        """What the cost measures, in words."""
        return self.name


class _NeutralDistance(Cost):
    """Base of the Eq. 16 costs: squared distance from the neutral posture ``q_N``."""

    def __init__(self, neutral: Sequence[float]):
        self.neutral = np.asarray(neutral, dtype=float)

    def pointwise(self, joints: np.ndarray) -> np.ndarray:
        """``||q - q_N||^2`` [rad^2] of each row of ``joints``."""
        d = np.atleast_2d(joints) - self.neutral
        return np.einsum("ij,ij->i", d, d)


class StartCost(_NeutralDistance):
    """Eq. 16 at the start configuration only (the paper's choice) [rad^2]."""

    name = "start"

    def evaluate(self, t, joints, t_start, t_end):
        return float(self.pointwise(joints[:1])[0])

    def describe(self):
        return "||q - q_N||^2 at the start (paper Eq. 16)"


class CheckpointCost(_NeutralDistance):
    """Mean of Eq. 16 over K checkpoints ``t_k = t_start + k (t_end - t_start) / (K - 1)``, k = 0..K-1.

    The configuration at a checkpoint is interpolated linearly between the steps around it; checkpoints
    beyond where a run stopped are left out of the mean [rad^2].
    """

    name = "checkpoints"

    def __init__(self, neutral: Sequence[float], count: int = DEFAULT_CHECKPOINTS):
        if not 2 <= count <= MAX_CHECKPOINTS:
            raise OptionError(f"checkpoints must be an integer from 2 (both path ends count) to "
                              f"{MAX_CHECKPOINTS}, got {count}")
        super().__init__(neutral)
        self.count = count

    def evaluate(self, t, joints, t_start, t_end):
        marks = np.linspace(t_start, t_end, self.count)
        marks = marks[np.sign(t_end - t_start) * (marks - t[-1]) <= 1e-12]
        order = np.argsort(t)
        rows = np.column_stack([np.interp(marks, t[order], joints[order, i]) for i in range(joints.shape[1])])
        return float(np.mean(self.pointwise(rows)))

    def describe(self):
        return f"mean of ||q - q_N||^2 over {self.count} checkpoints evenly spaced in t"


class PathCost(_NeutralDistance):
    """Eq. 16 integrated along the run by the trapezoidal rule in ``t``, divided by the length of ``t``
    covered: the mean of ``||q - q_N||^2`` along the path [rad^2]."""

    name = "path"

    def evaluate(self, t, joints, t_start, t_end):
        values = self.pointwise(joints)
        span = abs(t[-1] - t[0])
        if span == 0.0:
            return float(values[0])
        return float(abs(trapezoid(values, t)) / span)

    def describe(self):
        return "mean of ||q - q_N||^2 along the path (trapezoidal rule in t)"


class MarginCost(Cost):
    """Minus the smallest distance from a joint to one of its limits over the whole run [rad or m].

    Minimising it maximises the margin; joints without limits (continuous) are ignored, and an arm without
    any limited joint costs 0.
    """

    name = "margin"

    def __init__(self, lower: Sequence[float], upper: Sequence[float]):
        self.lower, self.upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
        self._bounded = np.isfinite(self.lower) & np.isfinite(self.upper)

    def evaluate(self, t, joints, t_start, t_end):
        if not np.any(self._bounded):
            return 0.0
        x = np.atleast_2d(joints)[:, self._bounded]
        margin = np.minimum(x - self.lower[self._bounded], self.upper[self._bounded] - x)
        return float(-np.min(margin))

    def describe(self):
        return "minus the smallest distance to a joint limit along the run"


class ClearanceCost(Cost):
    """Minus the smallest distance between checked bodies over the whole run [m] (the ``min_distance``
    column of a run with a collision barrier; the clearance already subtracted): prefers the runs that
    keep farthest from collisions. A run without that column costs 0."""

    name = "clearance"
    column = "min_distance"

    def __call__(self, result: TrackResult) -> float:
        values = result.barrier_gaps.get(self.column)
        return 0.0 if values is None or len(values) == 0 else float(-np.min(values))

    def evaluate(self, t, joints, t_start, t_end):
        return 0.0  # the joints alone do not tell the distances: see __call__

    def describe(self):
        return "minus the smallest distance between checked bodies along the run"



def make_cost(name: str, robot: Robot, neutral: Sequence[float] | None = None,
              checkpoints: int = DEFAULT_CHECKPOINTS) -> Cost:
    """Build the cost ``name`` for ``robot``.

    Args:
        name: one of :data:`COSTS`.
        robot: the arm (its limits give the default neutral posture and the margin cost's limits).
        neutral: the neutral posture ``q_N`` [rad or m], one value per joint; default: mid-range of the
            limits (:meth:`Robot.neutral_coordinates`).
        checkpoints: K of the ``checkpoints`` cost.

    Raises:
        OptionError: unknown name, a neutral posture of the wrong length or not finite, or K < 2.
    """
    if name not in COSTS:
        raise OptionError(f"unknown cost '{name}'; choose one of {', '.join(COSTS)}")
    if neutral is None:
        neutral = robot.neutral_coordinates()
    neutral = np.asarray(neutral, dtype=float).ravel()
    if neutral.size != robot.nv or not np.all(np.isfinite(neutral)):
        raise OptionError(f"neutral takes {robot.nv} finite numbers, one per joint "
                          f"({', '.join(robot.joint_names)}), got {neutral.size}: {neutral.tolist()}")
    if name == "start":
        return StartCost(neutral)
    if name == "checkpoints":
        return CheckpointCost(neutral, checkpoints)
    if name == "path":
        return PathCost(neutral)
    if name == "clearance":
        return ClearanceCost()
    return MarginCost(robot.lower, robot.upper)

"""Reachability before the search: does every waypoint of the path have an IK solution inside the limits?

A start search tracks every candidate along the whole path; a waypoint the arm cannot reach costs the
whole search and shows as a joint-limit stop of every trial. :func:`check_reachability` solves the
inverse kinematics at each waypoint (each row of the path file) first: a few damped-Newton
(Levenberg-Marquardt) iterations warm-started from the previous waypoint's solution, and only where that
fails, from several random seeds inside the limits. It costs a few Jacobians per waypoint.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import UnreachableWaypoint
from .path import Path
from .robot import Robot
from .sampling import check_seed
from .search import inverse_kinematics
from .tasks import POSITION, Task

#: A waypoint counts as reachable when the task residual of an IK solution is at most this [m, rad].
REACH_TOL = 1e-6
#: Newton iterations from the previous waypoint's solution.
WARM_ITERATIONS = 10
#: Random seeds tried at a waypoint the warm start does not solve, and iterations from each.
SEEDS = 16
SEED_ITERATIONS = 60


@dataclass(frozen=True)
class Unreachable:
    """A waypoint with no IK solution inside the joint limits.

    Attributes:
        index: row of the waypoint in the path (0-based, traversal order); ``line``: its file line.
        t: its path parameter.
        closest: the joint coordinates that came closest [rad or m].
        position_error: their position error [m]; ``orientation_error``: their orientation error [rad]
            (0 for a position task); ``oriented``: whether the task holds an orientation.
    """

    index: int
    line: int
    t: float
    closest: np.ndarray
    position_error: float
    orientation_error: float
    oriented: bool = True

    @property
    def message(self) -> str:
        error = (f"closest pose error {self.position_error:.3g} m / {self.orientation_error:.3g} rad"
                 if self.oriented else f"closest position error {self.position_error:.3g} m")
        return (f"waypoint {self.index} (line {self.line}, t = {self.t:g}) has no inverse kinematics "
                f"solution inside the joint limits ({error})")

    def to_dict(self) -> dict:
        return {"index": self.index, "line": self.line, "t": self.t, "closest": self.closest.tolist(),
                "position_error": self.position_error, "orientation_error": self.orientation_error}


def check_reachability(robot: Robot, path: Path, task: Task, seed: int = 0) -> Unreachable | None:
    """The first waypoint with no IK solution inside the limits, or ``None`` if every one has one.

    Raises:
        OptionError: a bad ``seed`` (:func:`kinsmooth.sampling.check_seed`).
    """
    check_seed(seed)
    task.prepare(path.t)  # the targets at the waypoints, computed once
    rng = np.random.default_rng(seed)
    lo, hi = robot.sampling_box()
    seeds = np.vstack([robot.neutral_coordinates(), rng.uniform(lo, hi, size=(SEEDS, robot.nv))])
    previous = None
    for k, t in enumerate(path.t):
        t = float(t)
        best = (np.inf, None)
        if previous is not None:
            best = inverse_kinematics(robot, task, t, previous, maxiter=WARM_ITERATIONS)[::-1]
        for s in seeds:
            if best[0] <= REACH_TOL:
                break
            x, residual = inverse_kinematics(robot, task, t, s, maxiter=SEED_ITERATIONS)
            best = min(best, (residual, x), key=lambda b: b[0])
        if best[0] > REACH_TOL:
            return _unreachable(robot, path, task, k, t, best[1])
        previous = best[1]
    return None


def _unreachable(robot: Robot, path: Path, task: Task, k: int, t: float, x: np.ndarray) -> Unreachable:
    g = task.evaluate(robot.to_q(x), t)[0]
    npos = sum(c in POSITION for c in task.components)
    lines = getattr(path, "_lines", range(1, len(path.t) + 1))
    return Unreachable(k, lines[k], t, robot.coordinates(robot.to_q(x)), float(np.linalg.norm(g[:npos])),
                       float(np.linalg.norm(g[npos:])), oriented=npos < task.dim)


def require_reachable(robot: Robot, path: Path, task: Task, seed: int = 0) -> None:
    """Raise :class:`UnreachableWaypoint` if a waypoint after the first has no IK solution inside the
    limits (the first point is the start search's: its ``UnreachableStart`` is bad input and names the
    arm's reach)."""
    waypoint = check_reachability(robot, path, task, seed)
    if waypoint is not None and waypoint.index > 0:
        raise UnreachableWaypoint(waypoint)

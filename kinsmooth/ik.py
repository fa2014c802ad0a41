"""Inverse kinematics onto a task's first point by damped least squares on the task Jacobian.

Works for every task kind and joint type (steps are taken with :meth:`Robot.integrate`), and returns the
joint coordinates of in-limit solutions; :func:`branches` collects the distinct ones reached from random
seeds (the IK branches of a non-redundant task, samples of the self-motion manifold of a redundant one).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .robot import Robot
from .tasks import Task

#: Newton iterations per seed.
IK_MAXITER = 100
#: Converged when ``||g(q, t)||`` is below this.
IK_TOL = 1e-12
#: Largest joint step per iteration [rad or m] (keeps far seeds from overshooting).
IK_MAX_STEP = 0.5
#: Two solutions closer than this (norm of their tangent difference [rad or m]) are the same branch.
BRANCH_DISTANCE = 1e-3


@dataclass(frozen=True)
class IKResult:
    """Outcome of one IK solve.

    Attributes:
        q: final Pinocchio configuration; ``coordinates``: the same as joint coordinates [rad or m].
        success: converged below the tolerance with every joint inside its limits.
        residual: final ``||g(q, t)||``.
        iterations: Newton iterations used.
    """

    q: np.ndarray
    coordinates: np.ndarray
    success: bool
    residual: float
    iterations: int


def random_coordinates(robot: Robot, rng: np.random.Generator) -> np.ndarray:
    """Joint coordinates drawn uniformly inside the limits; continuous joints in [-pi, pi) [rad or m]."""
    lower = np.where(np.isfinite(robot.lower), robot.lower, -np.pi)
    upper = np.where(np.isfinite(robot.upper), robot.upper, np.pi)
    return rng.uniform(lower, upper)


def solve(task: Task, t: float, seed: np.ndarray, tol: float = IK_TOL,
          max_iter: int = IK_MAXITER) -> IKResult:
    """Drive ``g(q, t)`` to zero from the joint coordinates ``seed`` [rad or m].

    Levenberg-damped Gauss-Newton, ``dq = -G^T (G G^T + lambda I)^-1 g`` with ``lambda = min(||g||^2,
    1e-2)``: robust far from a solution, quadratic near one.
    """
    robot = task.robot
    q = robot.to_q(seed)
    residual, it = np.inf, 0
    for it in range(max_iter + 1):
        g, G = task.evaluate(q, t)
        residual = float(np.linalg.norm(g))
        if residual < tol or it == max_iter or not np.isfinite(residual):
            break
        lam = min(residual**2, 1e-2)
        dq = -G.T @ np.linalg.solve(G @ G.T + lam * np.eye(len(g)), g)
        step = np.linalg.norm(dq)
        q = robot.integrate(q, dq if step <= IK_MAX_STEP else dq * (IK_MAX_STEP / step))
    success = residual < tol and robot.limit_violation(q) is None
    return IKResult(q, robot.coordinates(q), success, residual, it)


def branches(task: Task, t: float, n_seeds: int = 64, rng: np.random.Generator | None = None,
             tol: float = IK_TOL) -> list[np.ndarray]:
    """Distinct in-limit IK solutions at ``t`` from ``n_seeds`` random seeds, as joint coordinates."""
    rng = rng if rng is not None else np.random.default_rng(0)
    robot = task.robot
    found: list[IKResult] = []
    for _ in range(n_seeds):
        result = solve(task, t, random_coordinates(robot, rng), tol=tol)
        if result.success and all(np.linalg.norm(robot.difference(f.q, result.q)) > BRANCH_DISTANCE
                                  for f in found):
            found.append(result)
    return [f.coordinates for f in found]

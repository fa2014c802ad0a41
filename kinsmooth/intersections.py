"""Where a path meets the barriers, and the paper's rejection test (Eq. 15) for tracked runs.

Each intersection is solved exactly from the sampled map (:mod:`kinsmooth.barrier_map`) and classified
by crossability (:func:`kinsmooth.monitors.crossability`) along the path and against it. A trial that
arrives in the singular configuration of a non-crossable intersection is rejected (Eq. 15). This module
sits above the tracker: it reads tracked runs.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.optimize import least_squares
from scipy.spatial import cKDTree

from .barrier_map import BarrierSample, BarrierSet, free_box
from .monitors import (
    DEFAULT_LIMIT_TOL,
    DEFAULT_SINGULAR_TOL,
    Crossability,
    crossability,
    path_motion,
    sigma_min,
)
from .robot import Robot
from .tasks import Task
from .tracker import TrackResult

#: Eq. 15's epsilon: a trial arriving closer than this (squared norm) to ``q_s`` is interrupted [rad^2].
DEFAULT_EPS = 1e-3
#: Samples tried as seeds of the path-barrier intersection solve, per barrier set.
MAX_SEEDS = 50
#: A seed whose solve to SciPy's default tolerances ends with a larger residual norm is given up.
LOOSE = 1e-6
#: A seed this close (max norm) to a solution found a few path steps away is not solved again [rad or m].
SAME_SEED = 0.1


@dataclass
class Intersection:
    """A point where the path meets a barrier, with the barrier's singular configuration there.

    Attributes:
        barrier: the barrier set.
        t: path parameter.
        point: the path's point there (task coordinates).
        q_s: the singular configuration (joint coordinates) [rad or m].
        crossability: whether an arm in ``q_s`` can move on along the path.
        reverse: whether it could move back against the path's direction (the paper's Fig. 3: a
            non-crossable curve may be crossable the other way).
    """

    barrier: BarrierSet
    t: float
    point: np.ndarray
    q_s: np.ndarray
    crossability: Crossability
    reverse: Crossability

    def describe(self, robot: Robot) -> str:
        """One line: where, which barrier, its singular configuration and the crossability verdicts."""
        return (f"t = {self.t:.6f}, point ({', '.join(f'{v:.4f}' for v in self.point)}), "
                f"{self.barrier.kind} barrier {self.barrier.label(robot)}, q_s = "
                f"[{', '.join(f'{v:.4f}' for v in self.q_s)}]: {self.crossability.explanation} "
                f"Against the path: {self.reverse.explanation}")

    def to_dict(self, robot: Robot) -> dict:
        return {**self.barrier.to_dict(robot), "t": self.t, "point": self.point.tolist(),
                "q_s": self.q_s.tolist(), **self.crossability.to_dict(),
                "reverse": self.reverse.to_dict()}


def _singular_residual(G_free: np.ndarray, m: int) -> np.ndarray:
    """Zero on the singular set: none when every configuration is singular, ``det`` for a square
    ``G_F``, the smallest singular value for a wide one."""
    k = G_free.shape[1]
    if k < m:
        return np.zeros(0)
    if k == m:
        return np.array([np.linalg.det(G_free)])
    return np.array([sigma_min(G_free)])


def path_intersections(task: Task, samples: Sequence[BarrierSample], n_path: int = 2000,
                       limit_tol: float = DEFAULT_LIMIT_TOL, singular_tol: float = DEFAULT_SINGULAR_TOL
                       ) -> list[Intersection]:
    """Where the task's path crosses each sampled barrier, solved exactly from the nearest samples.

    For each barrier, the sampled points near the path seed a least-squares solve for ``(t, q_F)`` with
    the arm on the path (``achieved(q) = target(t)``) and ``q`` on the singular set (for arcs in closed
    form, ``BarrierSample.swept``, only ``t`` and the swept joint are unknown: the other free joints keep
    the seed's singular values). Each distinct solution (a barrier set may have several singular
    configurations at one point of the path) is classified by :func:`crossability` with the path's
    velocity and acceleration there, in the path's direction and against it.

    Args:
        task: the task and its path.
        samples: from :func:`barrier_map`.
        n_path: path points used to find the seeds.
        limit_tol, singular_tol: passed to :func:`crossability`.
    """
    robot, path = task.robot, task.path
    ts = np.linspace(path.t_start, path.t_end, n_path)
    task.prepare(ts)
    targets = np.array([task.target(t)[0] for t in ts])
    spacing = float(np.max(np.linalg.norm(np.diff(targets, axis=0), axis=1)))
    path_tree = cKDTree(targets)
    out: list[Intersection] = []
    for sample in samples:
        if not len(sample.points):
            continue
        reach = max(2 * _sample_gap(sample.points), 2 * spacing)
        d, nearest = path_tree.query(sample.points, distance_upper_bound=np.nextafter(reach, np.inf))
        near = np.flatnonzero(d <= reach)  # the bound only spares the search for the far samples
        seeds = [(ts[nearest[j]], sample.joints[j]) for j in near[np.argsort(d[near])][:MAX_SEEDS]]
        for t, x in _solutions(task, sample, seeds, 3 * abs(ts[1] - ts[0])):
            velocity, acceleration = path_motion(task, robot.to_q(x), t)
            verdict = crossability(task, x, velocity, acceleration, limit_tol, singular_tol, t)
            reverse = crossability(task, x, -velocity, acceleration, limit_tol, singular_tol, t)
            out.append(Intersection(sample.barrier, t, task.target(t)[0].copy(), x, verdict, reverse))
    out.sort(key=lambda i: path.fraction(i.t))
    return out


def _solutions(task: Task, sample: BarrierSample, seeds: Sequence[tuple[float, np.ndarray]], dt: float
               ) -> list[tuple[float, np.ndarray]]:
    """The distinct ``(t, joint coordinates)`` on the path and the barrier reached from ``seeds`` (path
    parameter, sampled singular configuration); a seed within ``dt`` and :data:`SAME_SEED` of a solution
    already found is skipped."""
    robot, path, m = task.robot, task.path, task.dim
    free = list(sample.barrier.free)
    unknown = free if sample.swept is None else [sample.swept]
    lo, up = free_box(robot, unknown)
    tmin, tmax = min(path.t_start, path.t_end), max(path.t_start, path.t_end)
    found: list[tuple[float, np.ndarray]] = []
    for t0, x0 in seeds:
        if any(abs(t0 - t) < dt and np.max(np.abs(x0 - x)) < SAME_SEED for t, x in found):
            continue

        def residual(u, x0=x0):
            x = x0.copy()
            x[unknown] = u[1:]
            g, G = task.evaluate(robot.to_q(x), u[0])
            return g if sample.swept is not None else np.r_[g, _singular_residual(G[:, free], m)]

        res = _solve(residual, np.r_[t0, x0[unknown]], (np.r_[tmin, lo], np.r_[tmax, up]))
        if res is None or np.linalg.norm(res.fun) > 1e-8:
            continue
        x = x0.copy()
        x[unknown] = res.x[1:]
        t = float(res.x[0])
        if not any(abs(t - t1) < 1e-6 and np.max(np.abs(x - x1)) < 1e-6 for t1, x1 in found):
            found.append((t, x))
    return found


def _solve(residual, u0: np.ndarray, bounds: tuple[np.ndarray, np.ndarray]):
    """Bounded least squares from ``u0``: to SciPy's default tolerances first, so that a seed that does not
    lead onto the barrier is given up early (residual above ``LOOSE``), then to machine precision."""
    res = least_squares(residual, u0, bounds=bounds)
    if np.linalg.norm(res.fun) > LOOSE:
        return None
    return least_squares(residual, res.x, bounds=bounds, xtol=1e-15, ftol=1e-15, gtol=1e-15)


def _sample_gap(points: np.ndarray) -> float:
    """Typical distance between neighbouring sampled points of a barrier."""
    if len(points) < 2:
        return 0.0
    return float(np.median(cKDTree(points).query(points, k=2)[0][:, 1]))


@dataclass(frozen=True)
class ArrivalVerdict:
    """The paper's test (Eq. 15) at one intersection for one tracked run.

    Attributes:
        intersection: where.
        reached: the run got as far as the intersection.
        q_c: the run's configuration there (``None`` if not reached) [rad or m].
        distance2: ``||q_c - q_s||^2`` [rad^2] (``None`` if not reached).
        interrupted: ``distance2 < eps`` at a non-crossable barrier: the trial is rejected.
    """

    intersection: Intersection
    reached: bool
    q_c: np.ndarray | None
    distance2: float | None
    interrupted: bool

    def to_dict(self, robot: Robot) -> dict:
        return {"barrier": self.intersection.barrier.label(robot), "t": self.intersection.t,
                "q_s": self.intersection.q_s.tolist(),
                "reached": self.reached, "q_c": None if self.q_c is None else self.q_c.tolist(),
                "distance2": self.distance2, "interrupted": self.interrupted}


def arrives_in(q_c: np.ndarray, q_s: np.ndarray, eps: float = DEFAULT_EPS) -> bool:
    """Paper Eq. 15: ``||q_c - q_s||^2 < eps``."""
    return float(np.sum((np.asarray(q_c) - np.asarray(q_s)) ** 2)) < eps


def check_intersections(result: TrackResult, intersections: Sequence[Intersection], eps: float = DEFAULT_EPS
                        ) -> list[ArrivalVerdict]:
    """Apply Eq. 15 to a tracked run at every intersection with a non-crossable barrier.

    Args:
        result: a :class:`~kinsmooth.tracker.TrackResult`; its joint coordinates are interpolated at the
            intersection's ``t`` by a cubic spline through the steps, extrapolated by at most two steps
            when the run stopped just short of it (the tracker stops as a held joint comes within
            ``limit_tol`` of a coupled barrier, a step or two before the barrier itself).
        intersections: from :func:`path_intersections`.
        eps: Eq. 15's epsilon [rad^2].

    Returns:
        One verdict per non-crossable intersection; a trial is rejected if any has ``interrupted``.
    """
    intersections = [i for i in intersections if not i.crossability.crossable]
    if not intersections:
        return []
    ts, xs = np.asarray(result.t), np.asarray(result.joints)
    order = np.argsort(ts)
    spline = CubicSpline(ts[order], xs[order], axis=0) if len(ts) > 1 else None
    h = float(np.median(np.abs(np.diff(ts)))) if len(ts) > 1 else 0.0
    verdicts = []
    for inter in intersections:
        reached = spline is not None and min(ts) - 2 * h <= inter.t <= max(ts) + 2 * h
        if not reached:
            verdicts.append(ArrivalVerdict(inter, False, None, None, False))
            continue
        q_c = spline(inter.t)
        d2 = float(np.sum((q_c - inter.q_s) ** 2))
        verdicts.append(ArrivalVerdict(inter, True, q_c, d2, arrives_in(q_c, inter.q_s, eps)))
    return verdicts

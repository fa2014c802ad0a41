"""Barrier maps: the singular sets of an arm's barrier sets, sampled (paper Fig. 2).

A *barrier set* holds a set ``S`` of joints at a lower or upper limit and lets the other joints ``F`` move
within their limits; its singular configurations are those where the task Jacobian restricted to ``F``
loses rank (all of them when ``|F| < m``, the task dimension). ``S`` empty gives the Jacobian
singularities, one held joint the joint-limit singularities, two or more the coupled singularities. Their
images in the task space are the singular curves of the paper's Fig. 2 for a planar arm.

This module samples barrier sets into maps, in closed form for an xy task on a planar arm of revolute
joints (:mod:`kinsmooth.planar_arcs`: arcs, a few milliseconds for the paper's arm), numerically otherwise;
:mod:`kinsmooth.intersections` solves where a path meets them and applies Eq. 15 to tracked runs. The
per-step measures live in :mod:`kinsmooth.monitors`.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq, least_squares

from .errors import OptionError
from .monitors import (
    LOWER,
    UPPER,
)
from .path import Path
from .planar_arcs import revolute_axis_signs, singular_arcs
from .robot import Robot
from .tasks import Task, make_task

#: Tasks whose barriers are mapped: sets in the position workspace of the end-effector.
MAP_TASKS = ("xy", "xyz")
#: A wide Jacobian counts as rank deficient when lambda_min / lambda_max of ``G G^T`` is below this.
RANK_DROP = 1e-10

# -- barrier sets and maps -----------------------------------------------------------------------------
@dataclass(frozen=True)
class BarrierSet:
    """Joints held at limits and the joints left free.

    Attributes:
        held: ``(joint index, LOWER or UPPER)`` pairs.
        free: indices of the joints that move.
    """

    held: tuple[tuple[int, int], ...]
    free: tuple[int, ...]

    @property
    def kind(self) -> str:
        """``jacobian`` (nothing held), ``joint_limit`` (one joint held) or ``coupled`` (several)."""
        return ("jacobian", "joint_limit")[len(self.held)] if len(self.held) < 2 else "coupled"

    def held_values(self, robot: Robot) -> dict[int, float]:
        """The held joints' values [rad or m]."""
        return {i: float(robot.upper[i] if side == UPPER else robot.lower[i]) for i, side in self.held}

    def label(self, robot: Robot) -> str:
        """E.g. ``q2 = pi/3, q3 = -pi/3`` (``singular Jacobian`` when nothing is held)."""
        if not self.held:
            return "singular Jacobian"
        return ", ".join(f"q{i + 1} = {_angle(v)}" for i, v in self.held_values(robot).items())

    def configuration(self, robot: Robot, free_values: np.ndarray) -> np.ndarray:
        """Joint coordinates with the held joints at their limits and the free ones at ``free_values``."""
        x = np.zeros(robot.nv)
        for i, v in self.held_values(robot).items():
            x[i] = v
        x[list(self.free)] = free_values
        return x

    def to_dict(self, robot: Robot) -> dict:
        return {"kind": self.kind, "label": self.label(robot),
                "held": [{"joint": robot.joint_names[i], "index": i,
                          "side": "upper" if side == UPPER else "lower"} for i, side in self.held],
                "free": [robot.joint_names[i] for i in self.free]}


def _angle(v: float) -> str:
    """A limit value, as a multiple pi/k when it is one."""
    for k in (1, 2, 3, 4, 6, 8, 12):
        n = v * k / np.pi
        if abs(n - round(n)) < 1e-9 and round(n) != 0:
            n = int(round(n))
            num = {1: "pi", -1: "-pi"}.get(n, f"{n}pi")
            return num if k == 1 else f"{num}/{k}"
    return f"{v:.6g}"


def barrier_sets(robot: Robot, max_held: int | None = None) -> list[BarrierSet]:
    """Every way of holding up to ``max_held`` limited joints at a limit, leaving at least one free.

    ``max_held`` defaults to all joints for arms of up to 3 joints and to 1 otherwise (the number of sets
    grows as 3^n).
    """
    limited = [i for i in range(robot.nv) if np.isfinite(robot.lower[i]) and np.isfinite(robot.upper[i])]
    if max_held is None:
        max_held = robot.nv if robot.nv <= 3 else 1
    sets = []
    for size in range(0, min(max_held, robot.nv - 1) + 1):
        for joints in itertools.combinations(limited, size):
            for sides in itertools.product((LOWER, UPPER), repeat=size):
                free = tuple(i for i in range(robot.nv) if i not in joints)
                sets.append(BarrierSet(tuple(zip(joints, sides, strict=True)), free))
    return sets


@dataclass
class BarrierSample:
    """Singular configurations of one barrier set and their task-space images.

    Attributes:
        barrier: the set.
        joints: joint coordinates (k x nv) [rad or m]; ordered along the curve when ``ordered``.
        points: task coordinates the arm realises there (k x m).
        ordered: the rows follow one free joint (a curve to draw as a line).
        swept: for arcs in closed form, the free joint that moves along each arc (every other free joint
            is fixed along it, so each row is exactly singular); ``None`` for numerically sampled sets.
    """

    barrier: BarrierSet
    joints: np.ndarray
    points: np.ndarray
    ordered: bool
    swept: int | None = None


def free_box(robot: Robot, free: Sequence[int]) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper bounds of the joints ``free`` in the sampling box [rad or m]."""
    lo, up = robot.sampling_box()
    return lo[list(free)], up[list(free)]


def _candidates(lo: np.ndarray, up: np.ndarray, budget: int, rng: np.random.Generator
                ) -> tuple[np.ndarray, int | None]:
    """A grid over the box when it fits in ``budget`` points (returns its size per axis), else random."""
    n = int(np.floor(budget ** (1 / len(lo))))
    if n >= 8:
        axes = [np.linspace(a, b, n) for a, b in zip(lo, up, strict=True)]
        return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, len(lo)), n
    return lo + (up - lo) * rng.random((budget, len(lo))), None


def sample_barrier(task: Task, barrier: BarrierSet, budget: int = 20000, seed: int = 0,
                   closed_form: bool = True) -> BarrierSample:
    """Singular configurations of ``barrier`` and their images.

    For an xy task on a planar arm of revolute joints the singular set is a few arcs, computed in closed
    form (:mod:`kinsmooth.planar_arcs`), ``min(budget, 400)`` points each. Otherwise:
    with fewer free joints than task dimensions every configuration is singular: the free joints are
    sampled on a grid. With as many, the zero set of ``det G_F`` is located by sign changes along the grid
    lines and Brent's method. With more, candidates where ``G_F`` is nearly singular are driven onto the
    singular set by minimising the smallest eigenvalue of ``G_F G_F^T``.

    Args:
        task: the task (its Jacobian and the realised task coordinates).
        barrier: which joints are held and which move.
        budget: about how many Jacobians to evaluate for the search.
        seed: seed of the random candidates used when a grid would be too coarse.
        closed_form: use the closed form where it applies (``False``: always sample, e.g. to check it).
    """
    robot, m = task.robot, task.dim
    free = list(barrier.free)
    lo, up = free_box(robot, free)
    sample = closed_form_barrier(task, barrier, budget) if closed_form else None
    if sample is not None:
        return sample
    task.prepare(np.array([task.path.t_start]))
    rng = np.random.default_rng(seed)

    G_free = _FreeJacobian(task, barrier)
    if len(free) < m:
        n = max(2, int(np.floor(min(budget, 400 ** len(free)) ** (1 / len(free)))))
        found = _candidates(lo, up, n ** len(free), rng)[0] if len(free) > 1 else np.linspace(lo, up, n)
    elif len(free) == m:
        found = _det_zeros(G_free, lo, up, budget, rng)
    else:
        found = _rank_drops(G_free, lo, up, budget, rng)
    joints = np.array([barrier.configuration(robot, u) for u in found]).reshape(-1, robot.nv)
    points = np.array([task.achieved(robot.to_q(x)) for x in joints]).reshape(-1, m)
    return BarrierSample(barrier, joints, points, ordered=len(free) == 1)


def closed_form_barrier(task: Task, barrier: BarrierSet, budget: int = 20000) -> BarrierSample | None:
    """The barrier's singular arcs in closed form for an xy task on a planar arm of revolute joints
    (:mod:`kinsmooth.planar_arcs`), ``min(budget, 400)`` points per arc; ``None`` where that does not
    apply."""
    if task.kind != "xy" or (signs := revolute_axis_signs(task.robot)) is None:
        return None
    free = list(barrier.free)
    lo, up = free_box(task.robot, free)
    held = barrier.configuration(task.robot, lo)
    arcs = singular_arcs(task.robot, signs, held, free, lo, up, max(2, min(budget, 400)))
    return None if arcs is None else BarrierSample(barrier, *arcs, ordered=len(free) == 1, swept=free[0])


def closed_form_map(task: Task, max_held: int | None = None, budget: int = 20000
                    ) -> list[BarrierSample] | None:
    """:func:`barrier_map` where every barrier set has its closed form (:func:`closed_form_barrier`: cheap
    and complete), else ``None``."""
    samples = []
    for barrier in barrier_sets(task.robot, max_held):
        sample = closed_form_barrier(task, barrier, budget)
        if sample is None:
            return None
        samples.append(sample)
    return samples


class _FreeJacobian:
    """The task Jacobian's columns of a barrier set's free joints, at values ``u`` of those joints."""

    def __init__(self, task: Task, barrier: BarrierSet):
        self.task, self.barrier, self.free = task, barrier, list(barrier.free)

    def __call__(self, u: np.ndarray) -> np.ndarray:
        """``G_F`` (m x k) at one point ``u``."""
        return self.batch(np.asarray(u, dtype=float)[None])[0]

    def batch(self, us: np.ndarray) -> np.ndarray:
        """``G_F`` at every row of ``us`` (N x m x k), the grid's sampling in one pass: the configurations
        are built as one array (an arm without continuous joints has q = x), only Pinocchio is called per
        point, and a position task's rows (the first ``m`` of the frame Jacobian) are cut out at once."""
        task, robot = self.task, self.task.robot
        x = np.tile(self.barrier.configuration(robot, us[0]), (len(us), 1))
        x[:, self.free] = us
        qs = x if robot.nq == robot.nv else [robot.to_q(row) for row in x]
        if task.kind in MAP_TASKS:
            J = np.array([robot.placement_and_jacobian(q)[1] for q in qs])[:, :task.dim]
        else:
            J = np.array([task.evaluate(q, task.path.t_start)[1] for q in qs])
        return J.reshape(len(us), task.dim, robot.nv)[:, :, self.free]


def _det_zeros(G_free: _FreeJacobian, lo: np.ndarray, up: np.ndarray, budget: int,
               rng: np.random.Generator) -> np.ndarray:
    """Points where ``det G_F`` changes sign along the grid lines (square ``G_F``)."""
    grid, n = _candidates(lo, up, budget, rng)
    if n is None:
        return _rank_drops(G_free, lo, up, budget, rng)
    det = np.linalg.det(G_free.batch(grid)).reshape((n,) * len(lo))
    grid = grid.reshape((n,) * len(lo) + (len(lo),))
    found = []
    for axis in range(len(lo)):
        a = np.moveaxis(det, axis, -1)
        g = np.moveaxis(grid, axis, -2)
        for idx in zip(*np.nonzero(a[..., :-1] * a[..., 1:] < 0), strict=True):
            u0, u1 = g[idx[:-1]][idx[-1]], g[idx[:-1]][idx[-1] + 1]
            step = u1 - u0
            s = brentq(lambda s, u0=u0, step=step: np.linalg.det(G_free(u0 + s * step)), 0.0, 1.0, xtol=1e-12)
            found.append(u0 + s * step)
    return np.array(found).reshape(-1, len(lo))


def _rank_drops(G_free: _FreeJacobian, lo: np.ndarray, up: np.ndarray, budget: int,
                rng: np.random.Generator, keep: int = 80) -> np.ndarray:
    """Configurations where a wide ``G_F`` loses rank, refined from the most nearly singular candidates.

    The refinement drives ``w^T G_F / s_max`` to zero by bounded least squares, ``w`` the left singular
    vector of the smallest singular value (its norm is ``s_min / s_max``). The grid takes ``budget``
    Jacobians and the refinements as many at most in all (their finite differences included): each is
    allowed what is left, and none starts once too little is left for one iteration.
    """
    grid = _candidates(lo, up, budget, rng)[0]
    calls = [0]

    def residual(u: np.ndarray) -> np.ndarray:
        calls[0] += 1
        G = G_free(u)
        W, s, _ = np.linalg.svd(G)
        return W[:, -1] @ G / max(s[0], 1e-300)

    G = G_free.batch(grid)
    ev = np.linalg.eigvalsh(G @ np.swapaxes(G, 1, 2))
    r = np.maximum(ev[:, 0], 0.0) / np.maximum(ev[:, -1], 1e-300)
    found, per_iteration = [], len(lo) + 1  # a residual and its finite-difference Jacobian
    for u0 in grid[np.argsort(r)[:keep]]:
        left = budget - calls[0]
        if left < per_iteration:
            break
        res = least_squares(residual, u0, bounds=(lo, up), max_nfev=max(1, left // per_iteration))
        if float(res.fun @ res.fun) < RANK_DROP:
            found.append(res.x)
    return np.array(found).reshape(-1, len(lo))


def stationary_task(robot: Robot, kind: str | None = None) -> Task:
    """A task on a one-point path at the arm's neutral pose, for maps drawn without a path.

    ``kind`` defaults to ``xy`` for a planar arm (:meth:`Robot.is_planar`) and to ``xyz`` otherwise.
    """
    if kind is None:
        kind = "xy" if robot.is_planar() else "xyz"
    if kind not in MAP_TASKS:
        raise OptionError(f"barrier maps are drawn for position tasks ({', '.join(MAP_TASKS)}), not for "
                          f"task '{kind}'")
    columns = ("x", "y") if kind == "xy" else ("x", "y", "z")
    p0 = robot.placement(robot.to_q(robot.neutral_coordinates())).translation[:len(columns)].copy()
    return make_task(robot, Path([0.0, 1.0], np.array([p0, p0]), columns, source="<neutral pose>"), kind)


def barrier_map(task: Task, max_held: int | None = None, budget: int = 20000, seed: int = 0
                ) -> list[BarrierSample]:
    """The sampled singular sets of every barrier set of the task's arm (see :func:`barrier_sets`).

    Raises:
        OptionError: the task is not a position task (barrier maps live in the position workspace).
    """
    if task.kind not in MAP_TASKS:
        raise OptionError(f"barrier maps are drawn for position tasks ({', '.join(MAP_TASKS)}), not for "
                          f"task '{task.kind}'; map the position barriers with an xyz task")
    return [sample_barrier(task, b, budget, seed) for b in barrier_sets(task.robot, max_held)]

"""Barriers to smooth motion: Jacobian, joint-limit and coupled singularities (paper EXAMPLE, after Yeh).

A *barrier set* holds a set ``S`` of joints at a lower or upper limit and lets the other joints ``F`` move
within their limits; its singular configurations are those where the task Jacobian restricted to ``F``
loses rank (all of them when ``|F| < m``, the task dimension). ``S`` empty gives the Jacobian
singularities, one held joint the joint-limit singularities, two or more the coupled singularities. Their
images in the task space are the singular curves of the paper's Fig. 2 for a planar arm.

This module holds the per-step monitors the tracker records, the crossability test of a configuration
on a barrier, the sampling of barrier sets into maps, the path-barrier intersections and the paper's
rejection test (Eq. 15).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.optimize import brentq, least_squares, linprog, lsq_linear, minimize
from scipy.spatial import cKDTree

from .errors import OptionError
from .options import DEFAULT_LIMIT_TOL, DEFAULT_SINGULAR_TOL  # noqa: F401 (re-exported)
from .path import Path
from .robot import Robot
from .tasks import Task, make_task

if TYPE_CHECKING:
    from .tracker import TrackResult

#: Tasks whose barriers are mapped: sets in the position workspace of the end-effector.
MAP_TASKS = ("xy", "xyz")
#: Tolerance of the located event parameter ``t*`` [path-parameter units].
EVENT_XTOL = 1e-13
#: Eq. 15's epsilon: a trial arriving closer than this (squared norm) to ``q_s`` is interrupted [rad^2].
DEFAULT_EPS = 1e-3
#: Smallest margin of a strictly feasible first-order motion, relative to the path speed.
STRICT_MARGIN = 1e-7
#: A wide Jacobian counts as rank deficient when lambda_min / lambda_max of ``G G^T`` is below this.
RANK_DROP = 1e-10
#: Samples tried as seeds of the path-barrier intersection solve, per barrier set.
MAX_SEEDS = 50

LOWER, UPPER = -1, 1


# -- monitors ------------------------------------------------------------------------------------------
def sigma_min(G: np.ndarray) -> float:
    """Smallest singular value of an m x k Jacobian (0 when k < m), from the eigenvalues of ``G G^T``."""
    m, k = G.shape
    if k < m:
        return 0.0
    A = G @ G.T
    if m == 1:
        lam = float(A[0, 0])
    elif m == 2:
        a, b, c = A.ravel()[[0, 1, 3]].tolist()
        lam = 0.5 * (a + c) - math.hypot(0.5 * (a - c), b)
    else:
        lam = np.linalg.eigvalsh(A)[0]
    return float(np.sqrt(max(lam, 0.0)))


def limit_distances(robot: Robot, x: np.ndarray) -> np.ndarray:
    """Signed distance of each joint coordinate to its nearer limit [rad or m]; negative outside, inf if
    the joint has no limits."""
    return np.minimum(x - robot.lower, robot.upper - x)


def held_joints(robot: Robot, x: np.ndarray, tol: float = DEFAULT_LIMIT_TOL) -> list[tuple[int, int]]:
    """Joints within ``tol`` of (or past) a limit, as ``(index, LOWER or UPPER)``."""
    held = []
    for i in np.flatnonzero(limit_distances(robot, x) <= tol):
        held.append((int(i), LOWER if x[i] - robot.lower[i] <= robot.upper[i] - x[i] else UPPER))
    return held


def coupled_sigma_min(G: np.ndarray, held: Sequence[int]) -> float:
    """Smallest singular value of the Jacobian of the joints not in ``held`` (NaN when none is held)."""
    if len(held) == 0:
        return float("nan")
    free = np.setdiff1d(np.arange(G.shape[1]), held)
    return sigma_min(G[:, free])


def locate(fun: Callable[[float], float], t0: float, t1: float) -> float:
    """Root of ``fun`` between ``t0`` (fun >= 0) and ``t1`` (fun <= 0), by Brent's method; ``t1`` when
    ``fun`` does not change sign (the crossing is then placed at the step's end)."""
    f0, f1 = fun(t0), fun(t1)
    if f0 * f1 > 0:
        return t1
    return float(brentq(fun, min(t0, t1), max(t0, t1), xtol=EVENT_XTOL))


# -- crossability --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Crossability:
    """Whether the arm can move on with the path's velocity (and acceleration) from a configuration.

    Attributes:
        crossable: the verdict.
        order: 1 when the velocity cone decided, 2 when the acceleration test did.
        explanation: one sentence.
    """

    crossable: bool
    order: int
    explanation: str

    def to_dict(self) -> dict:
        return {"crossable": self.crossable, "order": self.order, "explanation": self.explanation}


def task_jacobian(task: Task, x: np.ndarray, t: float | None = None) -> np.ndarray:
    """Task Jacobian (m x nv) at joint coordinates ``x`` and path parameter ``t`` (default: the path's
    first; position tasks do not depend on it)."""
    return task.evaluate(task.robot.to_q(x), task.path.t_start if t is None else t)[1]


def crossability(task: Task, x: np.ndarray, velocity: np.ndarray, acceleration: np.ndarray | None = None,
                 limit_tol: float = DEFAULT_LIMIT_TOL, singular_tol: float = DEFAULT_SINGULAR_TOL,
                 t: float | None = None) -> Crossability:
    """Can the arm at ``x`` give the task coordinates the velocity ``velocity`` (and ``acceleration``)?

    First order: some joint velocity ``qd`` with ``G qd = velocity`` where joints at an upper limit may
    only decrease and joints at a lower limit only increase (a linear program). If such a ``qd`` exists
    strictly (held joints moving away from their limits, ``G`` of full rank) the barrier is crossable; if
    none exists it is not. Otherwise (a held joint must stay still, or ``G`` is singular) the second-order
    test asks whether some admissible ``qd`` and ``qdd`` give ``G qdd + G'(qd) qd = acceleration``, the
    held joints that stay still accelerating only away from their limits.

    Args:
        task: the task (its Jacobian).
        x: joint coordinates [rad or m].
        velocity: desired task velocity (e.g. the path tangent in the direction of travel).
        acceleration: desired task acceleration (default zero: a straight path at constant speed).
        limit_tol: joints this close to a limit are held there [rad or m].
        singular_tol: below this smallest singular value ``G`` counts as singular.
        t: path parameter (the Jacobian of pose and axis tasks depends on it; default: the path's first).
    """
    x = np.asarray(x, dtype=float)
    v = np.asarray(velocity, dtype=float)
    a = np.zeros_like(v) if acceleration is None else np.asarray(acceleration, dtype=float)
    G = task_jacobian(task, x, t)
    held = held_joints(task.robot, x, limit_tol)
    names = ", ".join(f"q{i + 1} (at its {'upper' if s == UPPER else 'lower'} limit)" for i, s in held)
    speed = float(np.linalg.norm(v))
    margin, qd = _first_order(G, v, held)
    if qd is None:
        residual = np.linalg.norm(G @ np.linalg.lstsq(G, v, rcond=None)[0] - v)
        if residual > 1e-9 * max(speed, 1.0):
            why = "the path tangent lies outside the range of the Jacobian"
        else:
            why = f"producing the path tangent would drive {names} past the limit"
        return Crossability(False, 1, f"not crossable: {why}.")
    singular = sigma_min(G) < singular_tol
    if margin > STRICT_MARGIN * max(speed, 1.0) and not singular:
        who = f" moving {names} away from the limit" if held else ""
        return Crossability(True, 1, f"crossable: a joint velocity{who} produces the path tangent.")
    ok = bool(_second_order(task, x, G, v, a, held, qd, t))
    what = "the Jacobian is singular" if singular else f"{names} can only stand still to first order"
    verdict = "crossable" if ok else "not crossable"
    return Crossability(ok, 2, f"{verdict}: {what}, and the path's acceleration is "
                               f"{'' if ok else 'not '}achievable to second order.")


def _sign_bounds(nv: int, held: Sequence[tuple[int, int]]) -> tuple[np.ndarray, np.ndarray]:
    """Bounds on joint rates: held at an upper limit <= 0, at a lower limit >= 0."""
    lo, up = np.full(nv, -np.inf), np.full(nv, np.inf)
    for i, side in held:
        (up if side == UPPER else lo)[i] = 0.0
    return lo, up


def _first_order(G: np.ndarray, v: np.ndarray, held: Sequence[tuple[int, int]]
                 ) -> tuple[float, np.ndarray | None]:
    """Largest margin s <= 1 of a ``qd`` with ``G qd = v`` and held joints moving away by >= s."""
    nv = G.shape[1]
    A_ub = np.zeros((len(held), nv + 1))
    for row, (i, side) in enumerate(held):
        A_ub[row, i] = side            # side * qd_i + s <= 0
        A_ub[row, nv] = 1.0
    res = linprog(np.r_[np.zeros(nv), -1.0], A_ub=A_ub if held else None,
                  b_ub=np.zeros(len(held)) if held else None, A_eq=np.c_[G, np.zeros(len(G))], b_eq=v,
                  bounds=[(None, None)] * nv + [(0.0, 1.0)], method="highs")
    if res.status != 0:
        return 0.0, None
    return float(res.x[-1]), res.x[:nv]


def _velocity_product(task: Task, x: np.ndarray, qd: np.ndarray, t: float | None,
                      eps: float = 1e-6) -> np.ndarray:
    """``G'(qd) qd``: the task acceleration produced by ``qd`` with zero joint acceleration."""
    robot = task.robot
    q = robot.to_q(x)
    t = task.path.t_start if t is None else t
    Gp = task.evaluate(robot.integrate(q, eps * qd), t)[1]
    Gm = task.evaluate(robot.integrate(q, -eps * qd), t)[1]
    return (Gp - Gm) @ qd / (2 * eps)


def _second_order(task: Task, x: np.ndarray, G: np.ndarray, v: np.ndarray, a: np.ndarray,
                  held: Sequence[tuple[int, int]], qd0: np.ndarray, t: float | None) -> bool:
    """Whether some admissible ``qd = qd0 + N w`` (N: null space of G) admits an admissible ``qdd``.

    The search over ``w`` minimises the residual of ``G qdd = a - G'(qd) qd`` (bounded least squares in
    ``qdd``) with a penalty keeping ``qd`` admissible.
    """
    nv = G.shape[1]
    scale = max(float(np.linalg.norm(a)), float(np.linalg.norm(v)) ** 2, 1e-12)
    _, s, Vt = np.linalg.svd(G)
    null = Vt[int(np.sum(s > 1e-9 * max(s[0], 1.0))):].T
    lo, up = _sign_bounds(nv, held)

    def infeasibility(w: np.ndarray) -> float:
        qd = qd0 + null @ w
        b = a - _velocity_product(task, x, qd, t)
        still = [(i, side) for i, side in held if abs(qd[i]) <= 1e-9 * max(1.0, np.abs(qd).max())]
        res = lsq_linear(G, b, bounds=_sign_bounds(nv, still))
        outside = float(np.sum(np.maximum(lo - qd, 0) + np.maximum(qd - up, 0)))
        return float(np.linalg.norm(G @ res.x - b)) / scale + 1e3 * outside / np.sqrt(scale)

    w0 = np.zeros(null.shape[1])
    if not len(w0) or infeasibility(w0) <= 1e-7:
        return infeasibility(w0) <= 1e-7
    options = {"xtol": 1e-10, "ftol": 1e-12} if len(w0) == 1 else {"xatol": 1e-10, "fatol": 1e-12}
    best = minimize(infeasibility, w0, method="Powell" if len(w0) == 1 else "Nelder-Mead", options=options)
    return float(best.fun) <= 1e-6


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
    """

    barrier: BarrierSet
    joints: np.ndarray
    points: np.ndarray
    ordered: bool


def _free_box(robot: Robot, free: Sequence[int]) -> tuple[np.ndarray, np.ndarray]:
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


def sample_barrier(task: Task, barrier: BarrierSet, budget: int = 20000, seed: int = 0) -> BarrierSample:
    """Singular configurations of ``barrier`` and their images.

    With fewer free joints than task dimensions every configuration is singular: the free joints are
    sampled on a grid. With as many, the zero set of ``det G_F`` is located by sign changes along the grid
    lines and Brent's method. With more, candidates where ``G_F`` is nearly singular are driven onto the
    singular set by minimising the smallest eigenvalue of ``G_F G_F^T``.

    Args:
        task: the task (its Jacobian and the realised task coordinates).
        barrier: which joints are held and which move.
        budget: about how many Jacobians to evaluate for the search.
        seed: seed of the random candidates used when a grid would be too coarse.
    """
    robot, m = task.robot, task.dim
    task.prepare(np.array([task.path.t_start]))
    free = list(barrier.free)
    lo, up = _free_box(robot, free)
    rng = np.random.default_rng(seed)

    def G_free(u: np.ndarray) -> np.ndarray:
        return task_jacobian(task, barrier.configuration(robot, u))[:, free]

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


def _det_zeros(G_free: Callable[[np.ndarray], np.ndarray], lo: np.ndarray, up: np.ndarray, budget: int,
               rng: np.random.Generator) -> np.ndarray:
    """Points where ``det G_F`` changes sign along the grid lines (square ``G_F``)."""
    grid, n = _candidates(lo, up, budget, rng)
    if n is None:
        return _rank_drops(G_free, lo, up, budget, rng)
    det = np.array([np.linalg.det(G_free(u)) for u in grid]).reshape((n,) * len(lo))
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


def _rank_drops(G_free: Callable[[np.ndarray], np.ndarray], lo: np.ndarray, up: np.ndarray, budget: int,
                rng: np.random.Generator, keep: int = 80) -> np.ndarray:
    """Configurations where a wide ``G_F`` loses rank, refined from the most nearly singular candidates.

    The refinement drives ``w^T G_F / s_max`` to zero by bounded least squares, ``w`` the left singular
    vector of the smallest singular value (its norm is ``s_min / s_max``).
    """
    grid = _candidates(lo, up, budget, rng)[0]

    def ratio(u: np.ndarray) -> float:
        G = G_free(u)
        ev = np.linalg.eigvalsh(G @ G.T)
        return float(max(ev[0], 0.0) / max(ev[-1], 1e-300))

    def residual(u: np.ndarray) -> np.ndarray:
        G = G_free(u)
        W, s, _ = np.linalg.svd(G)
        return W[:, -1] @ G / max(s[0], 1e-300)

    r = np.array([ratio(u) for u in grid])
    found = []
    for u0 in grid[np.argsort(r)[:keep]]:
        res = least_squares(residual, u0, bounds=(lo, up))
        if float(res.fun @ res.fun) < RANK_DROP:
            found.append(res.x)
    return np.array(found).reshape(-1, len(lo))


def stationary_task(robot: Robot, kind: str | None = None) -> Task:
    """A task on a one-point path at the arm's neutral pose, for maps drawn without a path.

    ``kind`` defaults to ``xy`` when the end-effector never leaves its plane (the z row of the position
    Jacobian vanishes at random configurations) and to ``xyz`` otherwise.
    """
    rng = np.random.default_rng(0)
    lo, up = _free_box(robot, range(robot.nv))
    if kind is None:
        samples = lo + (up - lo) * rng.random((5, robot.nv))
        planar = all(np.allclose(robot.placement_and_jacobian(robot.to_q(x))[1][2], 0.0) for x in samples)
        kind = "xy" if planar else "xyz"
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
                          f"task '{task.kind}'; map the position barriers with --task xyz")
    return [sample_barrier(task, b, budget, seed) for b in barrier_sets(task.robot, max_held)]


# -- path-barrier intersections and the paper's test (Eq. 15) ------------------------------------------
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


def path_motion(task: Task, q: np.ndarray, t: float, dt: float = 1e-5) -> tuple[np.ndarray, np.ndarray]:
    """Velocity and acceleration the path asks of the task coordinates at configuration ``q``, with
    respect to the path parameter in the path's direction of travel: ``-g_t`` (in the constraints' own
    coordinates, so orientation rows suit pose and axis tasks) and its central difference in ``t``."""
    path = task.path
    lo, up = min(path.t_start, path.t_end), max(path.t_start, path.t_end)
    t0, t1 = max(t - dt, lo), min(t + dt, up)
    acc = -(task.g_t(q, t1) - task.g_t(q, t0)) / (t1 - t0)
    return -path.direction * task.g_t(q, t), acc


def path_intersections(task: Task, samples: Sequence[BarrierSample], n_path: int = 2000,
                       limit_tol: float = DEFAULT_LIMIT_TOL, singular_tol: float = DEFAULT_SINGULAR_TOL
                       ) -> list[Intersection]:
    """Where the task's path crosses each sampled barrier, solved exactly from the nearest samples.

    For each barrier, the sampled points near the path seed a least-squares solve for ``(t, q_F)`` with
    the arm on the path (``achieved(q) = target(t)``) and ``q`` on the singular set; each solution is
    classified by :func:`crossability` with the path's velocity and acceleration there, in the path's
    direction and against it.

    Args:
        task: the task and its path.
        samples: from :func:`barrier_map`.
        n_path: path points used to find the seeds.
        limit_tol, singular_tol: passed to :func:`crossability`.
    """
    robot, path, m = task.robot, task.path, task.dim
    ts = np.linspace(path.t_start, path.t_end, n_path)
    task.prepare(ts)
    targets = np.array([task.target(t)[0] for t in ts])
    spacing = float(np.max(np.linalg.norm(np.diff(targets, axis=0), axis=1)))
    path_tree = cKDTree(targets)
    out: list[Intersection] = []
    for sample in samples:
        if not len(sample.points):
            continue
        b, free = sample.barrier, list(sample.barrier.free)
        lo, up = _free_box(robot, free)
        d, nearest = path_tree.query(sample.points)
        near = np.flatnonzero(d <= max(2 * _sample_gap(sample.points), 2 * spacing))
        tmin, tmax = min(path.t_start, path.t_end), max(path.t_start, path.t_end)
        found: list[float] = []
        dt = 3 * abs(ts[1] - ts[0])
        for j in near[np.argsort(d[near])][:MAX_SEEDS]:
            t0 = ts[nearest[j]]
            if any(abs(t0 - f) < dt for f in found):
                continue

            def residual(u, b=b, free=free):
                x = b.configuration(robot, u[1:])
                g, G = task.evaluate(robot.to_q(x), u[0])
                return np.r_[g, _singular_residual(G[:, free], m)]

            u0 = np.r_[t0, sample.joints[j, free]]
            res = least_squares(residual, u0, bounds=(np.r_[tmin, lo], np.r_[tmax, up]), xtol=1e-15,
                                ftol=1e-15, gtol=1e-15)
            t = float(res.x[0])
            if np.linalg.norm(res.fun) > 1e-8 or any(abs(t - f) < 1e-6 for f in found):
                continue
            found.append(t)
            x = b.configuration(robot, res.x[1:])
            velocity, acceleration = path_motion(task, robot.to_q(x), t)
            verdict = crossability(task, x, velocity, acceleration, limit_tol, singular_tol, t)
            reverse = crossability(task, x, -velocity, acceleration, limit_tol, singular_tol, t)
            out.append(Intersection(b, t, task.target(t)[0].copy(), x, verdict, reverse))
    out.sort(key=lambda i: path.fraction(i.t))
    return out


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

"""Per-step barrier monitors the tracker records, and the crossability test of a configuration.

A configuration meets a *Jacobian singularity* where the task Jacobian ``G`` loses rank, a *joint-limit
singularity* where a joint is at a limit, and a *coupled singularity* where the Jacobian of the joints not
held at a limit loses rank (paper EXAMPLE, after Yeh). This module measures those at one configuration
(smallest singular values, limit distances), and decides whether the arm can move on along the path from
a configuration on a barrier (first- and second-order crossability). It imports no tracker: the tracker
calls it after every step.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linprog, lsq_linear, minimize

from .defaults import DEFAULT_LIMIT_TOL, DEFAULT_SINGULAR_TOL
from .kinematics import FrameKinematics
from .robot import Robot
from .singular import sigma_min
from .tasks import Task

#: Smallest margin of a strictly feasible first-order motion, relative to the path speed.
STRICT_MARGIN = 1e-7

LOWER, UPPER = -1, 1

# -- monitors ------------------------------------------------------------------------------------------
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


def path_motion(task: Task, q: np.ndarray, t: float, dt: float = 1e-5) -> tuple[np.ndarray, np.ndarray]:
    """Velocity and acceleration the path asks of the task coordinates at configuration ``q``, with
    respect to the path parameter in the path's direction of travel: ``-g_t`` (in the constraints' own
    coordinates, so orientation rows suit pose and axis tasks) and its central difference in ``t``."""
    path, kin = task.path, FrameKinematics.of(task.robot, q)  # one snapshot for the three rates

    def g_t(s: float) -> np.ndarray:
        return task.terms(kin, task.target(s))[2][0]

    lo, up = min(path.t_start, path.t_end), max(path.t_start, path.t_end)
    t0, t1 = max(t - dt, lo), min(t + dt, up)
    acc = -(g_t(t1) - g_t(t0)) / (t1 - t0)
    return -path.direction * g_t(t), acc

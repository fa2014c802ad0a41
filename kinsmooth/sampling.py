"""Candidate starts: inverse kinematics at the path's first point from many random seeds, batched,
deduplicated and spread out by farthest-point selection (step 1 of the paper's search procedure).

For a redundant task the solutions spread over the self-motion manifold; for a non-redundant one they are
the distinct IK branches.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from .bounds import MAX_CANDIDATES
from .defaults import DEFAULT_CANDIDATES
from .errors import OptionError, StartConfigurationError, UnreachableStart
from .kinematics import FrameKinematics
from .path import Path
from .robot import Robot
from .tasks import Task, make_task
from .trials import BATCH_LANES
from .workers import Context, Workers

#: IK seeds tried per requested candidate (the solutions are then thinned by farthest-point selection).
SEEDS_PER_CANDIDATE = 4
#: IK converged when the task residual norm is below this [task units: m, and rad for orientation].
IK_TOL = 1e-12
#: An IK solution whose residual is at most this counts as on the path [task units].
IK_ACCEPT = 10 * IK_TOL
#: Largest number of Levenberg-Marquardt iterations per IK solve.
IK_MAXITER = 100
#: Two IK solutions closer than this (max-norm of the joint difference) are the same [rad or m].
DEDUP_TOL = 1e-4
#: IK seeds per process below which :func:`sample_starts` solves them all in this one: those of a batch of
#: trials' candidates (:data:`kinsmooth.trials.BATCH_LANES`), so that the seeds are shared out over no more
#: processes than the trials will be (a worker forked for the IK alone costs more than it saves).
PARALLEL_MIN_SEEDS = BATCH_LANES * SEEDS_PER_CANDIDATE


def check_seed(seed: int) -> None:
    """Raise :class:`OptionError` unless ``seed`` (of the random IK seeds) is a non-negative integer."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise OptionError(f"seed must be a non-negative integer, got {seed!r}")


def inverse_kinematics(robot: Robot, task: Task, t: float, seed: np.ndarray,
                       maxiter: int = IK_MAXITER, tol: float = IK_TOL) -> tuple[np.ndarray, float]:
    """Joint coordinates putting the task on the path at ``t``, from ``seed``, kept inside the limits.

    Projected Levenberg-Marquardt: damped least-squares steps ``dq = -G^T (G G^T + lambda I)^-1 g``,
    each clipped to the joint limits, with the damping adapted to the progress.

    Returns:
        The coordinates [rad or m] and the final residual norm ``||g||`` [m] (at most ``tol`` when it
        converged; infinite where the residual is not a number, e.g. a tool axis exactly opposite the
        target's, where the axis task's error is infinite).
    """
    x = np.clip(np.asarray(seed, dtype=float), robot.lower, robot.upper)
    g, G = task.evaluate(robot.to_q(x), t)
    err, damping = float(g @ g), 1e-3
    if not np.isfinite(err):  # no step can be taken from there
        return x, np.inf
    eye = np.eye(task.dim)
    for _ in range(maxiter):
        if err <= tol * tol:
            break
        dx = -G.T @ np.linalg.solve(G @ G.T + damping * eye, g)
        x_new = np.clip(x + dx, robot.lower, robot.upper)
        g_new, G_new = task.evaluate(robot.to_q(x_new), t)
        err_new = float(g_new @ g_new)
        if err_new < err:
            x, g, G, err = x_new, g_new, G_new, err_new
            damping = max(damping / 3.0, 1e-12)
        else:
            damping *= 5.0
            if damping > 1e6:
                break
    return x, float(np.sqrt(err))


def inverse_kinematics_batch(robot: Robot, task: Task, t: float, seeds: np.ndarray,
                             maxiter: int = IK_MAXITER, tol: float = IK_TOL) -> tuple[np.ndarray, np.ndarray]:
    """:func:`inverse_kinematics` from every row of ``seeds`` at once (the same iteration, seed by seed, with
    the damped solves of all seeds still iterating batched).

    Returns:
        The coordinates (rows) [rad or m] and the final residual norms [m].
    """
    X = np.clip(np.asarray(seeds, dtype=float), robot.lower, robot.upper)

    target = task.target(t)

    def residuals(xs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The task residuals and Jacobians of the rows of ``xs``, from one snapshot."""
        g, G, _ = task.terms(FrameKinematics.of(robot, robot.to_q_rows(xs)), target)
        return g, G

    g, G = residuals(X)
    err, damping = np.einsum("ij,ij->i", g, g), np.full(len(X), 1e-3)
    running = np.ones(len(X), dtype=bool)
    eye = np.eye(task.dim)
    for _ in range(maxiter):
        running &= err > tol * tol
        k = np.flatnonzero(running)
        if not len(k):
            break
        A = G[k] @ np.swapaxes(G[k], 1, 2) + damping[k, None, None] * eye
        dx = -np.einsum("kmn,km->kn", G[k], np.linalg.solve(A, g[k][:, :, None])[:, :, 0])
        x_new = np.clip(X[k] + dx, robot.lower, robot.upper)
        g_new, G_new = residuals(x_new)
        err_new = np.einsum("ij,ij->i", g_new, g_new)
        better = err_new < err[k]
        b, w = k[better], k[~better]
        X[b], g[b], G[b], err[b] = x_new[better], g_new[better], G_new[better], err_new[better]
        damping[b] = np.maximum(damping[b] / 3.0, 1e-12)
        damping[w] *= 5.0
        running[w[damping[w] > 1e6]] = False
    return X, np.sqrt(err)


def _distances(robot: Robot, points: np.ndarray, x: np.ndarray, wrapped: np.ndarray | None) -> np.ndarray:
    """Max-norm joint distance from each row of ``points`` to ``x``, the ``wrapped`` joints (a mask;
    ``None``: the continuous ones) modulo 2 pi (:meth:`Robot.wrapped`)."""
    return np.max(np.abs(robot.wrapped(points - x, wrapped)), axis=1)


def _farthest_points(robot: Robot, points: np.ndarray, chosen: list[int], count: int,
                     wrapped: np.ndarray | None) -> list[int]:
    """Extend ``chosen`` (indices into ``points``) by farthest-point selection up to ``count`` points,
    stopping when every remaining point is within :data:`DEDUP_TOL` of a chosen one."""
    chosen = list(chosen)
    nearest = np.min([_distances(robot, points, points[k], wrapped) for k in chosen], axis=0)
    while len(chosen) < count:
        k = int(np.argmax(nearest))
        if nearest[k] <= DEDUP_TOL:
            break
        chosen.append(k)
        nearest = np.minimum(nearest, _distances(robot, points, points[k], wrapped))
    return chosen


class SampledStarts(list):
    """The starts :func:`sample_starts` found (a list of joint coordinates), and how many it could find.

    Attributes:
        asked: the number of starts asked for.
        seeds: IK seeds tried; ``converged``: how many converged to a solution inside the limits.
        left_out: distinct solutions found but left out, not in the list, because they are in collision
            (an extra barrier is met there).
    """

    def __init__(self, starts: Sequence[np.ndarray], asked: int, seeds: int, converged: int,
                 left_out: int = 0):
        super().__init__(starts)
        self.asked, self.seeds, self.converged, self.left_out = asked, seeds, converged, left_out

    def describe(self) -> str:
        """How many distinct starts were found, why fewer than asked, and how many of them are left out
        in collision, in words."""
        distinct = len(self) + self.left_out
        found = f"found {distinct} distinct IK solution{'s' if distinct != 1 else ''} of {self.asked} asked"
        why = []
        repeated, failed = self.converged - distinct, self.seeds - self.converged
        if distinct < self.asked and repeated > 0:
            why.append(f"{repeated} of the {self.converged} IK solutions found repeated a posture already "
                       f"found (joint distance <= {DEDUP_TOL:g}, continuous joints modulo 2 pi)")
        if distinct < self.asked and failed > 0:
            why.append(f"{failed} of the {self.seeds} IK seeds did not converge inside the joint limits")
        if why:
            found += ": " + "; ".join(why)
        if self.left_out:
            found += (f". {self.left_out} of the {distinct} {'is' if self.left_out == 1 else 'are'} in "
                      f"collision and left out, so {len(self)} {'is' if len(self) == 1 else 'are'} tracked")
        return found


def sample_starts(robot: Robot, path: Path, task: Task | str | None = None,
                  count: int = DEFAULT_CANDIDATES, seed: int = 0, *,
                  workers: Workers | None = None) -> SampledStarts:
    """Distinct IK solutions inside the joint limits at the path's first point, spread out.

    ``SEEDS_PER_CANDIDATE * count`` seeds drawn uniformly inside the limits (continuous joints in
    [-pi, pi]) are solved with :func:`inverse_kinematics_batch`; converged solutions have their
    continuous joints wrapped to (-pi, pi] (as the output files hold them; a 2 pi copy of a continuous
    joint is the same configuration, never a new start), are deduplicated and thinned to ``count`` by
    farthest-point selection, starting from the solution nearest the mid-range: first over postures
    (angles modulo 2 pi, so each IK branch is represented once), then over the joint values themselves (a
    2 pi-shifted copy of a bounded joint reaches other joint limits). ``workers`` (a search's
    :class:`~kinsmooth.workers.Workers`, of this robot, path and task: ``task`` is then that
    :class:`Task` or ``None``) share the seeds out, at least :data:`PARALLEL_MIN_SEEDS` each: the same
    solutions (each seed's iteration is its own).

    Raises:
        OptionError: ``count`` outside 1 to :data:`~kinsmooth.bounds.MAX_CANDIDATES`, a bad ``seed``
            (:func:`check_seed`).
        UnreachableStart: no seed converged (the message names the point and the reach).
        ValueError: ``workers`` of another robot, path or task.
    """
    if not 1 <= count <= MAX_CANDIDATES:
        raise OptionError(f"candidates must be an integer from 1 to {MAX_CANDIDATES}, got {count}")
    check_seed(seed)
    if workers is not None:
        task = workers.task_for("sample_starts", robot, path, task)
    if not isinstance(task, Task):
        task = make_task(robot, path, task)
    t0 = path.t_start
    rng = np.random.default_rng(seed)
    lo, hi = robot.sampling_box()
    seeds = rng.uniform(lo, hi, size=(SEEDS_PER_CANDIDATE * count, robot.nv))
    X, residuals = _solved(robot, task, t0, seeds, workers)
    on_path = residuals <= IK_ACCEPT
    if not on_path.any():
        raise _unreachable(robot, task, t0, X[int(np.argmin(residuals))])
    points = robot.coordinates_rows(robot.to_q_rows(X[on_path]))  # continuous joints in (-pi, pi]
    angular = np.array([j.angular for j in robot.joints])
    chosen = [int(np.argmin(_distances(robot, points, robot.neutral_coordinates(), None)))]
    chosen = _farthest_points(robot, points, chosen, count, angular)  # postures: every angle modulo 2 pi
    chosen = _farthest_points(robot, points, chosen, count, None)  # joint values: continuous modulo 2 pi
    return SampledStarts([points[k] for k in chosen], count, len(seeds), int(on_path.sum()))


def _solved(robot: Robot, task: Task, t: float, seeds: np.ndarray, workers: Workers | None
            ) -> tuple[np.ndarray, np.ndarray]:
    """:func:`inverse_kinematics_batch` of ``seeds``, in pieces over ``workers`` where that pays."""
    pieces = 1 if workers is None else workers.processes(len(seeds) // PARALLEL_MIN_SEEDS)
    if pieces <= 1:
        return inverse_kinematics_batch(robot, task, t, seeds)
    solved = workers.map(_solve_piece, [(t, part) for part in np.array_split(seeds, pieces)])
    return np.concatenate([X for X, _ in solved]), np.concatenate([r for _, r in solved])


def _solve_piece(context: Context, piece: tuple[float, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """:func:`inverse_kinematics_batch` of a piece ``(t, seeds)`` (a piece of :meth:`Workers.map`)."""
    t, seeds = piece
    return inverse_kinematics_batch(context.robot, context.task, t, seeds)


def _unreachable(robot: Robot, task: Task, t0: float, closest_x: np.ndarray) -> UnreachableStart:
    point = task.target(t0)[0]
    achieved = task.achieved(robot.to_q(closest_x))
    axes = ["xyz".index(c) for c in task.components if c in "xyz"]
    origins = robot.joint_origins(pin.neutral(robot.model))
    reach = float(np.sum(np.linalg.norm(np.diff(origins, axis=0), axis=1)))
    base = origins[0][axes]
    fmt = ", ".join
    point, achieved = point[:len(axes)], achieved[:len(axes)]  # the position components come first
    distance = float(np.linalg.norm(achieved - point))
    return UnreachableStart(
        f"the path's first point ({fmt(f'{v:.4g}' for v in point)}) at t = {t0:g} is out of reach: the "
        f"closest frame '{robot.frame_name}' gets inside the joint limits is "
        f"({fmt(f'{v:.4g}' for v in achieved)}), {distance:.4g} m away (the point is "
        f"{np.linalg.norm(point - base):.4g} m from the base at ({fmt(f'{v:.4g}' for v in base)}); the arm "
        f"reaches at most about {reach:.4g} m)", point, achieved, distance, reach)


def free_starts(robot: Robot, starts: Sequence[np.ndarray], barriers: Sequence) -> list[np.ndarray]:
    """The starts where every extra barrier's gap is positive (e.g. not in collision).

    Raises:
        StartConfigurationError: there were starts and every one is rejected (the message names what the
            first meets).
    """
    free = [s for s in starts if all(b.gap(robot.to_q(s)) > 0 for b in barriers)]
    if starts and not free:
        b = next(b for b in barriers if b.gap(robot.to_q(starts[0])) <= 0)
        a, c = b.bodies(robot.to_q(starts[0]))
        raise StartConfigurationError(f"all {len(starts)} IK starts at the path's first point are in "
                                      f"{b.kind} (the first: '{a}' and '{c}')")
    return free

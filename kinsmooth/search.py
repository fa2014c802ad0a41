"""Start-configuration search: which starts admit a kinematically smooth motion, and which is best.

The paper's procedure (sections OPTIMIZATION and EXAMPLE), for any arm:

1. **Candidates**: inverse kinematics at the first path point from many random seeds inside the joint
   limits (projected Levenberg-Marquardt on the task residual). For a redundant task the solutions
   spread over the self-motion manifold; for a non-redundant one they are the distinct IK branches.
   Solutions are deduplicated and thinned to the requested count by farthest-point selection.
2. **Trials**: every candidate is tracked along the whole path with :func:`kinsmooth.tracker.track`,
   optionally in parallel processes, and classified by how its run ended.
3. **Choice and refinement**: the cheapest trial that reached the end is refined by Nelder-Mead over
   the self-motion manifold at the first point (a null-space displacement projected back onto the
   path's first point); each refinement evaluation is a full tracked run, runs that do not reach the end
   are penalised, and the best feasible run seen is kept, so the result is never worse than the best
   sampled start.
"""

from __future__ import annotations

import concurrent.futures as cf
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.linalg import null_space
from scipy.optimize import minimize

from .costs import Cost, StartCost, make_cost
from .defaults import DEFAULT_CANDIDATES, DEFAULT_COST, DEFAULT_REFINE_EVALUATIONS, DEFAULT_STEP
from .errors import OptionError, UnreachableStart
from .intersections import DEFAULT_EPS, Intersection, check_intersections
from .path import Path
from .redundancy import DEFAULT_FALLBACK, MIN_NORM, make_self_motion
from .robot import Robot
from .tasks import Task, make_task
from .tracker import TrackResult, check_start, track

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
#: Size of the initial Nelder-Mead simplex along each null-space direction [rad or m].
REFINE_SIMPLEX = 0.05

Progress = Callable[[int, int, int], None]
"""Called as ``progress(done, total, reached)`` while trials run."""


@dataclass
class Trial:
    """One candidate start and its tracked run.

    Attributes:
        index: number of the trial (0-based, in the order tracked).
        q0: start joint coordinates [rad or m].
        origin: ``sampled`` (IK candidate), ``given`` (an extra start) or ``refined``.
        run: the tracked run.
        cost: the search's cost of the run (over the part covered if it stopped early).
        interruption: the paper's Eq. 15 verdict (``ArrivalVerdict.to_dict``) at the first non-crossable
            path-barrier intersection the run arrived at in the barrier's singular configuration, or
            ``None``; an interrupted trial is rejected even if its run reached the end.
        redundancy: the redundancy resolution of the run (a ``--redundancy`` spec, e.g. ``min-norm``).
    """

    index: int
    q0: np.ndarray
    origin: str
    run: TrackResult
    cost: float
    interruption: dict | None = None
    redundancy: str = MIN_NORM

    @property
    def status(self) -> str:
        return "interrupted" if self.interruption else self.run.status.value

    @property
    def reached(self) -> bool:
        return self.run.reached and self.interruption is None

    @property
    def t_stop(self) -> float:
        """Where the trial stopped: the end of its run, or the intersection that interrupted it."""
        return self.interruption["t"] if self.interruption else self.run.t_stop

    @property
    def fraction(self) -> float:
        """Fraction of the path covered before the trial stopped (0 to 1)."""
        return self.run.fraction_at(self.t_stop)


def interruption(robot: Robot, run: TrackResult, intersections: Sequence[Intersection],
                 eps: float = DEFAULT_EPS) -> dict | None:
    """Eq. 15 for one run: the first intersection it arrives at in the singular configuration, or None."""
    for verdict in check_intersections(run, intersections, eps):
        if verdict.interrupted:
            return verdict.to_dict(robot)
    return None


@dataclass
class Refinement:
    """What the local optimisation over the self-motion manifold did.

    Attributes:
        dim: dimension of the self-motion manifold at the start (0: nothing to refine).
        evaluations: tracked runs spent.
        initial_cost: cost of the start it began from; ``cost``: cost of the best feasible start found.
        improved: whether it found a cheaper feasible start.
    """

    dim: int
    evaluations: int
    initial_cost: float
    cost: float
    improved: bool

    def to_dict(self) -> dict:
        return {"dim": self.dim, "evaluations": self.evaluations, "initial_cost": self.initial_cost,
                "cost": self.cost, "improved": self.improved}


@dataclass
class SearchResult:
    """Every trial of a search, the best sampled one and the chosen (refined) start.

    Attributes:
        trials: the candidate starts and their runs, in the order tracked.
        cost: the cost function used.
        best: the cheapest trial that reached the end (``None`` if none did).
        chosen: the start to use: the refined one if refinement found a cheaper feasible start, else
            ``best``.
        refinement: what the refinement did (``None`` if it did not run).
        t0: path parameter of the first point; ``point``: the first point (task coordinates).
        intersections: the path-barrier intersections Eq. 15 was applied at.
        sampling: the sampled starts, with how many were asked and found (:class:`SampledStarts`).
    """

    trials: list[Trial]
    cost: Cost
    best: Trial | None
    chosen: Trial | None
    refinement: Refinement | None
    t0: float
    point: np.ndarray
    intersections: Sequence[Intersection] = ()
    sampling: SampledStarts | None = None

    @property
    def feasible(self) -> list[Trial]:
        """Trials that reached the end of the path."""
        return [tr for tr in self.trials if tr.reached]

    @property
    def furthest(self) -> Trial:
        """The trial that covered most of the path (the cheapest of those that tie)."""
        return max(self.trials, key=lambda tr: (round(tr.fraction, 12), -tr.cost))


# -- inverse kinematics ------------------------------------------------------------------------------
def inverse_kinematics(robot: Robot, task: Task, t: float, seed: np.ndarray,
                       maxiter: int = IK_MAXITER, tol: float = IK_TOL) -> tuple[np.ndarray, float]:
    """Joint coordinates putting the task on the path at ``t``, from ``seed``, kept inside the limits.

    Projected Levenberg-Marquardt: damped least-squares steps ``dq = -G^T (G G^T + lambda I)^-1 g``,
    each clipped to the joint limits, with the damping adapted to the progress.

    Returns:
        The coordinates [rad or m] and the final residual norm ``||g||`` [m] (at most ``tol`` when it
        converged).
    """
    x = np.clip(np.asarray(seed, dtype=float), robot.lower, robot.upper)
    g, G = task.evaluate(robot.to_q(x), t)
    err, damping = float(g @ g), 1e-3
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


def _distances(points: np.ndarray, x: np.ndarray, wrapped: np.ndarray) -> np.ndarray:
    """Max-norm joint distance from each row of ``points`` to ``x``, the ``wrapped`` joints modulo 2 pi."""
    d = points - x
    d[:, wrapped] = (d[:, wrapped] + np.pi) % (2 * np.pi) - np.pi
    return np.max(np.abs(d), axis=1)


def _farthest_points(points: np.ndarray, chosen: list[int], count: int, wrapped: np.ndarray) -> list[int]:
    """Extend ``chosen`` (indices into ``points``) by farthest-point selection up to ``count`` points,
    stopping when every remaining point is within :data:`DEDUP_TOL` of a chosen one."""
    chosen = list(chosen)
    nearest = np.min([_distances(points, points[k], wrapped) for k in chosen], axis=0)
    while len(chosen) < count:
        k = int(np.argmax(nearest))
        if nearest[k] <= DEDUP_TOL:
            break
        chosen.append(k)
        nearest = np.minimum(nearest, _distances(points, points[k], wrapped))
    return chosen


class SampledStarts(list):
    """The starts :func:`sample_starts` found (a list of joint coordinates), and how many it could find.

    Attributes:
        asked: the number of starts asked for.
        seeds: IK seeds tried; ``converged``: how many converged to a solution inside the limits.
    """

    def __init__(self, starts: Sequence[np.ndarray], asked: int, seeds: int, converged: int):
        super().__init__(starts)
        self.asked, self.seeds, self.converged = asked, seeds, converged

    def describe(self) -> str:
        """How many distinct starts were found, and why fewer than asked, in words."""
        found = f"found {len(self)} distinct IK solution{'s' if len(self) != 1 else ''} of {self.asked} asked"
        if len(self) >= self.asked:
            return found
        why = []
        repeated, failed = self.converged - len(self), self.seeds - self.converged
        if repeated > 0:
            why.append(f"{repeated} of the {self.converged} IK solutions found repeated a posture already "
                       f"found (joint distance <= {DEDUP_TOL:g}, continuous joints modulo 2 pi)")
        if failed > 0:
            why.append(f"{failed} of the {self.seeds} IK seeds did not converge inside the joint limits")
        return f"{found}: " + "; ".join(why)


def sample_starts(robot: Robot, path: Path, task: Task | str | None = None,
                  count: int = DEFAULT_CANDIDATES, seed: int = 0) -> SampledStarts:
    """Distinct IK solutions inside the joint limits at the path's first point, spread out.

    ``SEEDS_PER_CANDIDATE * count`` seeds drawn uniformly inside the limits (continuous joints in
    [-pi, pi]) are solved with :func:`inverse_kinematics`; converged solutions have their continuous
    joints wrapped to (-pi, pi] (as the output files hold them; a 2 pi copy of a continuous joint is the
    same configuration, never a new start), are deduplicated and thinned to ``count`` by farthest-point
    selection, starting from the solution nearest the mid-range: first over postures (angles modulo
    2 pi, so each IK branch is represented once), then over the joint values themselves (a 2 pi-shifted
    copy of a bounded joint reaches other joint limits).

    Raises:
        OptionError: ``count`` < 1.
        UnreachableStart: no seed converged (the message names the point and the reach).
    """
    if count < 1:
        raise OptionError(f"candidates must be a positive integer, got {count}")
    if not isinstance(task, Task):
        task = make_task(robot, path, task)
    t0 = path.t_start
    rng = np.random.default_rng(seed)
    continuous = np.array([j.continuous for j in robot.joints])
    lo, hi = robot.sampling_box()
    solutions, closest = [], (np.inf, None)
    seeds = rng.uniform(lo, hi, size=(SEEDS_PER_CANDIDATE * count, robot.nv))
    for s in seeds:
        x, residual = inverse_kinematics(robot, task, t0, s)
        if residual <= IK_ACCEPT:
            solutions.append(robot.coordinates(robot.to_q(x)))
        elif residual < closest[0]:
            closest = (residual, x)
    if not solutions:
        raise _unreachable(robot, task, t0, closest[1])
    points = np.array(solutions)
    angular = np.array([j.angular for j in robot.joints])
    chosen = [int(np.argmin(_distances(points, robot.neutral_coordinates(), continuous)))]
    chosen = _farthest_points(points, chosen, count, angular)
    chosen = _farthest_points(points, chosen, count, continuous)
    return SampledStarts([points[k] for k in chosen], count, len(seeds), len(solutions))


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


# -- trials ------------------------------------------------------------------------------------------
_WORKER: dict = {}


def _init_worker(robot: Robot, path: Path, task_kind: str, tool_axis: str, options: dict) -> None:
    _WORKER.update(robot=robot, path=path, task=make_task(robot, path, task_kind, tool_axis), options=options)


def _track_in_worker(start: np.ndarray) -> TrackResult:
    w = _WORKER
    run = track(w["robot"], w["path"], start, task=w["task"], **w["options"])
    run.robot = run.path = None  # the parent has them: do not pickle them back
    return run


def check_jobs(jobs: int) -> None:
    """Raise :class:`OptionError` unless ``jobs`` (worker processes) is a positive integer."""
    if jobs < 1:
        raise OptionError(f"jobs must be a positive integer (number of worker processes), got {jobs}")


def run_trials(robot: Robot, path: Path, starts: Sequence[np.ndarray], task: Task | str | None = None,
               step: float = DEFAULT_STEP, z_correction: bool = True, jobs: int = 1,
               progress: Progress | None = None, **track_options) -> list[TrackResult]:
    """Track ``path`` from every start; ``jobs`` > 1 uses that many worker processes.

    ``track_options`` (e.g. ``singular_tol``, ``limit_tol``) go to :func:`kinsmooth.tracker.track`.

    Returns:
        The runs, in the order of ``starts``.

    Raises:
        OptionError: ``jobs`` < 1.
    """
    check_jobs(jobs)
    if not isinstance(task, Task):
        task = make_task(robot, path, task)
    options = {"step": step, "z_correction": z_correction, **track_options}
    runs: list[TrackResult | None] = [None] * len(starts)
    reached = 0
    if jobs == 1 or len(starts) < 2:
        for i, s in enumerate(starts):
            runs[i] = track(robot, path, s, task=task, **options)
            reached += runs[i].reached
            if progress:
                progress(i + 1, len(starts), reached)
        return runs
    with cf.ProcessPoolExecutor(max_workers=min(jobs, len(starts)), initializer=_init_worker,
                                initargs=(robot, path, task.kind, getattr(task, "tool_axis", "z"),
                                          options)) as pool:
        futures = {pool.submit(_track_in_worker, s): i for i, s in enumerate(starts)}
        try:
            for done, fut in enumerate(cf.as_completed(futures), start=1):
                runs[futures[fut]] = fut.result()
                runs[futures[fut]].robot, runs[futures[fut]].path = robot, path
                reached += runs[futures[fut]].reached
                if progress:
                    progress(done, len(starts), reached)
        except BaseException:  # Ctrl-C or an error: drop the queued trials instead of running them
            pool.shutdown(wait=True, cancel_futures=True)  # waits for the few already handed to workers
            raise
    return runs


def _trials(robot: Robot, path: Path, task: Task, cost: Cost, sampled: list, given: list, spec: str,
            self_motion, first: int, intersections: Sequence[Intersection], **options) -> list[Trial]:
    """The trials of every start tracked with one redundancy resolution, numbered from ``first``."""
    starts = sampled + given
    if self_motion is not None:
        options["self_motion"] = self_motion
    runs = run_trials(robot, path, starts, task, **options)
    return [Trial(first + i, np.asarray(s, dtype=float), "sampled" if i < len(sampled) else "given", run,
                  cost(run), interruption(robot, run, intersections), spec)
            for i, (s, run) in enumerate(zip(starts, runs, strict=True))]


# -- refinement --------------------------------------------------------------------------------------
def refine(robot: Robot, path: Path, task: Task, cost: Cost, start: Trial, step: float = DEFAULT_STEP,
           z_correction: bool = True, evaluations: int = DEFAULT_REFINE_EVALUATIONS,
           intersections: Sequence[Intersection] = (), **track_options) -> tuple[Trial | None, Refinement]:
    """Nelder-Mead over the self-motion manifold at the first point, from a feasible trial.

    A point ``u`` of the null space of the task Jacobian at ``start.q0`` maps to the start found by
    :func:`inverse_kinematics` from ``start.q0 + N u``; its cost is that of its tracked run, or a penalty
    above ``start.cost`` if the run does not reach the end or is interrupted at one of ``intersections``.
    For a cost that depends on the start only, a start no cheaper than the best so far is not tracked
    (it cannot be chosen). ``track_options`` go to :func:`kinsmooth.tracker.track`.

    Returns:
        The best feasible refined trial if it is cheaper than ``start`` (else ``None``), and a summary.
    """
    t0 = path.t_start
    N = null_space(task.evaluate(robot.to_q(start.q0), t0)[1])
    summary = Refinement(N.shape[1], 0, start.cost, start.cost, False)
    if N.shape[1] == 0 or evaluations < 1:
        return None, summary
    best: list = [start.cost, None]
    penalty_base = start.cost + abs(start.cost) + 1.0
    start_only = isinstance(cost, StartCost)

    def objective(u: np.ndarray) -> float:
        x, residual = inverse_kinematics(robot, task, t0, start.q0 + N @ u)
        if residual > IK_ACCEPT:
            return penalty_base + 1.0
        if start_only:
            c = cost.evaluate(np.array([t0]), x[None, :], t0, path.t_end)
            if c >= best[0]:
                return c
        summary.evaluations += 1
        run = track(robot, path, x, task=task, step=step, z_correction=z_correction, **track_options)
        if not run.reached or interruption(robot, run, intersections):
            return penalty_base + (1.0 - run.fraction)
        c = cost(run)
        if c < best[0]:
            best[:] = [c, Trial(-1, x, "refined", run, c, redundancy=start.redundancy)]
        return c

    d = N.shape[1]
    simplex = np.vstack([np.zeros(d), REFINE_SIMPLEX * np.eye(d)])
    minimize(objective, np.zeros(d), method="Nelder-Mead",
             options={"initial_simplex": simplex, "xatol": 1e-7, "fatol": 1e-10, "maxfev": 4 * evaluations,
                      "maxiter": 4 * evaluations},
             callback=_budget(summary, evaluations))
    summary.cost, summary.improved = best[0], best[1] is not None
    return best[1], summary


def _budget(summary: Refinement, evaluations: int) -> Callable:
    def stop(*_args) -> None:
        if summary.evaluations >= evaluations:
            raise StopIteration
    return stop


# -- the whole search --------------------------------------------------------------------------------
def search(robot: Robot, path: Path, task: Task | str | None = None, cost: Cost | str | None = None,
           candidates: int = DEFAULT_CANDIDATES, seed: int = 0, extra_starts: Sequence[Sequence[float]] = (),
           jobs: int = 1, refine_evaluations: int = DEFAULT_REFINE_EVALUATIONS,
           step: float = DEFAULT_STEP, z_correction: bool = True,
           intersections: Sequence[Intersection] | Callable[[], Sequence[Intersection]] = (),
           progress: Progress | None = None, redundancy: str | Sequence[str] | None = None,
           **track_options) -> SearchResult:
    """Find starts that track the whole path, and pick and refine the cheapest.

    Args:
        robot: the arm.
        path: the path; candidates are IK solutions at its first point.
        task: a :class:`Task`, a task kind, or ``None`` for the path's default.
        cost: a :class:`Cost`, a cost name (:data:`kinsmooth.costs.COSTS`), or ``None`` for the default
            (``checkpoints`` about the mid-range posture).
        candidates: number of IK candidates (fewer if the IK has fewer distinct solutions).
        seed: seed of the random IK seeds (the search is deterministic for a given seed).
        extra_starts: more starts to try (joint coordinates [rad or m]), tracked after the candidates.
        jobs: worker processes for the trials.
        refine_evaluations: tracked runs the refinement may spend (0: no refinement).
        step: |h| of the tracker; ``z_correction``: as in :func:`track`.
        intersections: path-barrier intersections (:func:`kinsmooth.barrier_map.path_intersections`) at
            which the paper's Eq. 15 rejects a trial that arrives in the barrier's singular configuration;
            or a function computing them, called once the candidates are found (so that bad input fails
            before the costly barrier map).
        progress: called as ``progress(done, total, reached)`` while trials run.
        redundancy: the redundancy resolutions (:func:`kinsmooth.redundancy.make_self_motion` specs)
            every start is tracked with, a trial per (start, resolution); ``None``: ``min-norm``, then,
            on a redundant task where no minimum-norm trial reached the end,
            :data:`kinsmooth.redundancy.DEFAULT_FALLBACK` from the same starts.
        **track_options: more options of :func:`kinsmooth.tracker.track` (``singular_tol``, ...).

    Raises:
        UnreachableStart: the first point is out of reach.
        OptionError: ``candidates`` or ``jobs`` < 1, an unknown cost.
        StartConfigurationError: an extra start is malformed, outside the limits, or not on the path.
    """
    if not isinstance(task, Task):
        task = make_task(robot, path, task)
    if not isinstance(cost, Cost):
        cost = make_cost(cost or DEFAULT_COST, robot)
    check_jobs(jobs)
    if refine_evaluations < 0:
        raise OptionError(f"refine_evaluations must be >= 0 (tracked runs), got {refine_evaluations}")
    specs = [MIN_NORM] if redundancy is None else [redundancy] if isinstance(redundancy, str) else redundancy
    if not specs:
        raise OptionError("redundancy: give at least one resolution (e.g. 'min-norm')")
    span = abs(path.t_end - path.t_start)
    resolutions = {spec: make_self_motion(spec, robot, task.kind, span) for spec in specs}
    given = [robot.coordinates(check_start(robot, task, path.t_start, s)) for s in extra_starts]
    sampled = sample_starts(robot, path, task, candidates, seed)
    if callable(intersections):
        intersections = intersections()
    trials: list[Trial] = []
    for spec, self_motion in resolutions.items():
        trials += _trials(robot, path, task, cost, sampled, given, spec, self_motion, len(trials),
                          intersections, step=step, z_correction=z_correction, jobs=jobs, progress=progress,
                          **track_options)
    if redundancy is None and task.dim < robot.nv and not any(tr.reached for tr in trials):
        resolutions[DEFAULT_FALLBACK] = make_self_motion(DEFAULT_FALLBACK, robot, task.kind, span)
        trials += _trials(robot, path, task, cost, sampled, given, DEFAULT_FALLBACK,
                          resolutions[DEFAULT_FALLBACK], len(trials), intersections, step=step,
                          z_correction=z_correction, jobs=jobs, progress=progress, **track_options)
    feasible = [tr for tr in trials if tr.reached]
    best = min(feasible, key=lambda tr: tr.cost) if feasible else None
    chosen, refinement = best, None
    if best is not None and refine_evaluations > 0:
        refined, refinement = refine(robot, path, task, cost, best, step=step, z_correction=z_correction,
                                     evaluations=refine_evaluations, intersections=intersections,
                                     self_motion=resolutions[best.redundancy], **track_options)
        if refined is not None and refined.cost <= best.cost:
            refined.index = len(trials)
            chosen = refined
    return SearchResult(trials, cost, best, chosen, refinement, path.t_start, task.target(path.t_start)[0],
                        intersections, sampled)

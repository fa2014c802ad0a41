"""Start-configuration search: which starts admit a kinematically smooth motion, and which is best.

The paper's procedure (sections OPTIMIZATION and EXAMPLE), for any arm:

1. **Candidates**: inverse kinematics at the first path point from many random seeds inside the joint
   limits, deduplicated and spread out (:mod:`kinsmooth.sampling`).
2. **Trials**: every candidate is tracked along the whole path, each posture once, as the lanes of batched
   runs, optionally in worker processes (:mod:`kinsmooth.trials`), and classified by how its run ended
   and by Eq. 15 at the path-barrier intersections (:mod:`kinsmooth.verdicts`).
3. **Choice and refinement**: the cheapest trial that reached the end is refined over the self-motion
   manifold at the first point by a batched pattern search (:mod:`kinsmooth.refine`); the result is never
   worse than the best sampled start.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from .costs import Cost, make_cost
from .defaults import DEFAULT_CANDIDATES, DEFAULT_COST, DEFAULT_REFINE_EVALUATIONS
from .errors import OptionError
from .intersections import Intersection
from .options import TrackOptions
from .path import Path
from .records import TrackResult
from .redundancy import DEFAULT_FALLBACK, MIN_NORM, make_self_motion
from .refine import Refinement, refine
from .robot import Robot
from .sampling import (
    DEDUP_TOL,
    IK_ACCEPT,
    SampledStarts,
    free_starts,
    inverse_kinematics,
    inverse_kinematics_batch,
    sample_starts,
)
from .tasks import Task, make_task
from .tracker import check_start
from .trials import POSTURE_TOL, Progress, run_trials
from .verdicts import Interruption, Trial, interruption
from .workers import Workers, check_jobs

__all__ = ["DEDUP_TOL", "IK_ACCEPT", "Interruption", "Refinement", "SampledStarts", "SearchResult", "Trial",
           "inverse_kinematics", "inverse_kinematics_batch", "interruption", "refine", "run_trials",
           "sample_starts", "search"]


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
        rejected: IK starts dropped before tracking because an extra barrier is met there (in collision).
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
    rejected: int = 0

    @property
    def feasible(self) -> list[Trial]:
        """Trials that reached the end of the path."""
        return [tr for tr in self.trials if tr.reached]

    @property
    def furthest(self) -> Trial:
        """The trial that covered most of the path (the cheapest of those that tie)."""
        return max(self.trials, key=lambda tr: (round(tr.fraction, 12), -tr.cost))


# -- the whole search --------------------------------------------------------------------------------
def search(robot: Robot, path: Path, task: Task | str | None = None, cost: Cost | str | None = None,
           candidates: int = DEFAULT_CANDIDATES, seed: int = 0, extra_starts: Sequence[Sequence[float]] = (),
           jobs: int | None = None, refine_evaluations: int = DEFAULT_REFINE_EVALUATIONS,
           step: float | None = None, z_correction: bool | None = None,
           intersections: Sequence[Intersection] | Callable[[], Sequence[Intersection]] = (),
           progress: Progress | None = None, redundancy: str | Sequence[str] | None = None, *,
           options: TrackOptions | None = None, **track_options) -> SearchResult:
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
        jobs: processes tracking the trials (and, on a redundant task, solving the IK seeds), this one
            included (``None``: as many as pay, :func:`kinsmooth.workers.default_jobs`).
        refine_evaluations: tracked runs the refinement may spend (0: no refinement).
        step, z_correction: override the fields of ``options`` (as in :func:`track`).
        intersections: path-barrier intersections (:func:`kinsmooth.intersections.path_intersections`) at
            which the paper's Eq. 15 rejects a trial that arrives in the barrier's singular configuration;
            or a function computing them, called once the candidates are found (so that bad input fails
            before the costly barrier map).
        progress: called as ``progress(done, total, reached)`` while trials run.
        redundancy: the redundancy resolutions (:func:`kinsmooth.redundancy.make_self_motion` specs)
            every start is tracked with, a trial per (start, resolution); ``None``: ``min-norm``, then,
            on a redundant task where no minimum-norm trial reached the end,
            :data:`kinsmooth.redundancy.DEFAULT_FALLBACK` from the same starts.
        options: the options of every tracked run (:class:`kinsmooth.options.TrackOptions`); its
            ``min_margin`` is the clearance the refinement keeps from every joint limit.
        **track_options: more overrides of ``options`` (``singular_tol``, ...).

    Raises:
        UnreachableStart: the first point is out of reach.
        OptionError: ``candidates`` or ``jobs`` < 1, an unknown cost.
        StartConfigurationError: an extra start is malformed, outside the limits, or not on the path.
    """
    if not isinstance(task, Task):
        task = make_task(robot, path, task)
    if not isinstance(cost, Cost):
        cost = make_cost(cost or DEFAULT_COST, robot)
    options = TrackOptions.build(options, step=step, z_correction=z_correction, **track_options)
    options = options.for_path(path)
    _check_counts(jobs, refine_evaluations)
    span = abs(path.t_end - path.t_start)
    specs, resolutions = _resolutions(robot, task, redundancy, span)
    given = [robot.coordinates(check_start(robot, task, path.t_start, s, options.start_tolerance,
                                           options.barriers)) for s in extra_starts]
    fallback = span if redundancy is None and task.dim < robot.nv else None
    with Workers(robot, path, task, jobs) as workers:
        sampled, rejected = _free_sampled_starts(robot, path, task, candidates, seed, options, workers)
        if callable(intersections):
            intersections = intersections()
        trials = _all_trials(robot, path, task, cost, (sampled, given), specs, resolutions, fallback,
                             intersections, options, workers, progress)
        return _choose(robot, path, task, cost, trials, refine_evaluations, intersections, options,
                       resolutions, sampled, rejected, workers)


def _check_counts(jobs: int | None, refine_evaluations: int) -> None:
    """Reject a worker count < 1 or a negative refinement budget (:class:`OptionError`)."""
    if jobs is not None:
        check_jobs(jobs)
    if refine_evaluations < 0:
        raise OptionError(f"refine_evaluations must be >= 0 (tracked runs), got {refine_evaluations}")


def _resolutions(robot: Robot, task: Task, redundancy: str | Sequence[str] | None,
                 span: float) -> tuple[Sequence[str], dict]:
    """The asked redundancy resolutions in order (``None``: ``min-norm`` alone) and the self-motion of
    each, by spec; ``span``: the path's parameter span."""
    specs = [MIN_NORM] if redundancy is None else [redundancy] if isinstance(redundancy, str) else redundancy
    if not specs:
        raise OptionError("redundancy: give at least one resolution (e.g. 'min-norm')")
    return specs, {spec: make_self_motion(spec, robot, task.kind, span) for spec in specs}


def _all_trials(robot: Robot, path: Path, task: Task, cost: Cost, starts: tuple[list, list],
                specs: Sequence[str], resolutions: dict, fallback: float | None,
                intersections: Sequence[Intersection], options: TrackOptions, workers: Workers,
                progress: Progress | None) -> list[Trial]:
    """The trials of the ``(sampled, given)`` starts with every resolution in ``specs``; then, when
    ``fallback`` (the path's parameter span) is given and no trial reached the end, with
    :data:`DEFAULT_FALLBACK` too (added to ``resolutions``)."""
    trials: list[Trial] = []

    def add(spec: str) -> None:
        trials.extend(_trials(robot, path, task, cost, *starts, spec, len(trials), intersections,
                              dataclasses.replace(options, self_motion=resolutions[spec]), workers, progress))

    for spec in specs:
        add(spec)
    if fallback is not None and not any(tr.reached for tr in trials):
        note = getattr(progress, "note", None)
        if note is not None:
            note(f"no trial reached the end: the starts tracked again with the '{DEFAULT_FALLBACK}' "
                 "redundancy resolution")
        resolutions[DEFAULT_FALLBACK] = make_self_motion(DEFAULT_FALLBACK, robot, task.kind, fallback)
        add(DEFAULT_FALLBACK)
    return trials


def _choose(robot: Robot, path: Path, task: Task, cost: Cost, trials: list[Trial], refine_evaluations: int,
            intersections: Sequence[Intersection], options: TrackOptions, resolutions: dict,
            sampled: SampledStarts, rejected: int, workers: Workers) -> SearchResult:
    """The search's result: the cheapest trial that reached the end, refined over the self-motion
    manifold with its own redundancy resolution (``workers`` may track ahead for it)."""
    feasible = [tr for tr in trials if tr.reached]
    best = min(feasible, key=lambda tr: tr.cost) if feasible else None
    chosen, refinement = best, None
    if best is not None and refine_evaluations > 0:
        chosen, refinement = _refined(robot, path, task, cost, best, len(trials), refine_evaluations,
                                      intersections, dataclasses.replace(
                                          options, self_motion=resolutions[best.redundancy]), workers)
    return SearchResult(trials, cost, best, chosen, refinement, path.t_start, task.target(path.t_start)[0],
                        intersections, sampled, rejected)


def _refined(robot: Robot, path: Path, task: Task, cost: Cost, best: Trial, index: int, evaluations: int,
             intersections: Sequence[Intersection], options: TrackOptions, workers: Workers
             ) -> tuple[Trial, Refinement]:
    """The refined start if the refinement finds one no worse than ``best`` (numbered ``index``), else
    ``best``; and what the refinement did."""
    refined, refinement = refine(robot, path, task, cost, best, evaluations=evaluations,
                                 intersections=intersections, options=options, workers=workers)
    if refined is None or refined.cost > best.cost:
        return best, refinement
    refined.index = index
    return refined, refinement


def _free_sampled_starts(robot: Robot, path: Path, task: Task, candidates: int, seed: int,
                         options: TrackOptions, workers: Workers) -> tuple[SampledStarts, int]:
    """The IK starts at the first point that no extra barrier rejects, and how many were rejected. The
    seeds are shared out over ``workers`` for a redundant task only (:func:`sample_starts`: a batch of
    trials' worth per process): there the distinct starts are as many as asked, so the trials use as many
    processes; a non-redundant task has a few IK branches (at most 16 for six joints), tracked as one batch
    in this process, and a worker forked for the seeds alone costs this process more than it saves (its
    pages then copied as it writes them)."""
    redundant = task.dim < robot.nv
    sampled = sample_starts(robot, path, task, candidates, seed, workers=workers if redundant else None)
    free = free_starts(robot, sampled, options.barriers)
    left_out = len(sampled) - len(free)
    return SampledStarts(free, sampled.asked, sampled.seeds, sampled.converged, left_out), left_out


def _trials(robot: Robot, path: Path, task: Task, cost: Cost, sampled: list, given: list, spec: str,
            first: int, intersections: Sequence[Intersection], options: TrackOptions, workers: Workers,
            progress: Progress | None) -> list[Trial]:
    """The trials of every start tracked with one redundancy resolution, numbered from ``first``."""
    starts = sampled + given
    runs = run_trials(robot, path, starts, task, progress=progress, options=options, workers=workers)
    return [Trial(first + i, _start_of(s, run), "sampled" if i < len(sampled) else "given", run, cost(run),
                  interruption(robot, run, intersections), spec)
            for i, (s, run) in enumerate(zip(starts, runs, strict=True))]


def _start_of(start: np.ndarray, run: TrackResult) -> np.ndarray:
    """The start a trial reports: the given one, or its run's when the run was derived from another
    posture's by an exact 2 pi shift (they differ by the IK tolerance)."""
    start = np.asarray(start, dtype=float)
    gap = np.max(np.abs(run.joints[0] - start))
    return run.joints[0].copy() if 0 < gap <= POSTURE_TOL else start

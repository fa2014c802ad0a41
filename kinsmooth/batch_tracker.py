"""Many starts tracked at once: :func:`track_batch` runs them as the lanes of one batched solve.

Each step serves every lane with the same NumPy operations (:class:`kinsmooth.dae.BatchLobattoIIIA`) and
one task evaluation (one Pinocchio call) per lane and point; each lane is watched by the tracker's own
lane monitor (:class:`kinsmooth.tracker._Lane`), so its events are located exactly as :func:`track` does.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .dae import BatchLobattoIIIA, StepInterpolant
from .flow import BatchTrackingDAE, Trace, TrackingDAE
from .monitors import sigma_min
from .options import TrackOptions
from .path import Path
from .records import TrackResult
from .robot import Robot
from .tasks import Task, make_task
from .tracker import _Lane, check_start, step_grid, track_shifted


def track_batch(robot: Robot, path: Path, starts: Sequence[Sequence[float]], shifts: Sequence[np.ndarray],
                task: Task | str | None = None, options: TrackOptions | None = None
                ) -> list[list[TrackResult]]:
    """Track ``path`` from many starts at once, as lanes of one batched solve (K x n arrays per step).

    ``shifts[i]`` are the 2 pi shifts of start ``i`` as in :func:`track_shifted`. Lane by lane the runs
    are those of :func:`track_shifted` (to rounding); a lane whose Newton iteration fails is tracked again
    alone, where a failed step is halved.

    Returns:
        Per start, its runs (one per shift).
    """
    options = (options or TrackOptions()).for_path(path)
    if not isinstance(task, Task):
        task = make_task(robot, path, task)
    task.prepare(step_grid(path, options.step))  # the targets of the grid, the start's too
    tol, extra = options.start_tolerance, options.barriers
    q0s = [check_start(robot, task, path.t_start, s, tol, extra) for s in starts]
    lanes = [[_Lane(robot, task, options, s) for s in np.atleast_2d(shift)] for shift in shifts]
    for q0, group in zip(q0s, lanes, strict=True):
        for lane in group[1:]:
            check_start(robot, task, path.t_start, robot.coordinates(q0) + lane.shift, tol, extra)
    problem = BatchTrackingDAE(TrackingDAE(task, options.self_motion, path.direction))
    solver = BatchLobattoIIIA(problem, path.t_start, np.array(q0s), path.t_end, options.step * path.direction,
                              z_correction=options.z_correction, newton_tol=options.newton_tol)
    views = [_RowView(solver, row) for row in range(len(q0s))]
    traces = [Trace(view) for view in views]
    counts: list[np.ndarray | None] = [None] * len(q0s)
    failed: set[int] = set()
    _record_rows(robot, problem, solver, views, lanes, options)
    while solver.running:
        solver.step()
        failed.update(i for i, _ in solver.failed)
        keep = np.ones(len(solver.lanes), dtype=bool)
        for row, (i, view) in enumerate(zip(solver.lanes, _record_rows(robot, problem, solver, views, lanes,
                                                                       options), strict=True)):
            traces[i].append(view)
            for lane in lanes[i]:
                if lane.stop is None:
                    lane.crossing(view, traces[i].rows)
            if all(lane.stop is not None for lane in lanes[i]):
                keep[row], counts[i] = False, solver.counts[row].copy()
        if not keep.all():
            solver.drop(keep)
    for row, i in enumerate(solver.lanes):
        counts[i] = solver.counts[row].copy()
    return [track_shifted(robot, path, starts[i], shifts[i], task, options) if i in failed else
            _results(lanes[i], traces[i].arrays(task), _Counts(counts[i]), path) for i in range(len(q0s))]


def _results(lanes: list[_Lane], shared: dict, counts: _Counts, path: Path) -> list[TrackResult]:
    """The runs of one start's lanes from their shared trace (computed once)."""
    return [lane.result(shared, counts, path) for lane in lanes]


def _record_rows(robot: Robot, problem: BatchTrackingDAE, solver: BatchLobattoIIIA, views: list,
                 lanes: list[list[_Lane]], options: TrackOptions) -> list[_RowView]:
    """Record the monitors of every row's accepted step; returns the rows' views."""
    G = problem.jacobian_rows(solver.t, solver.y)
    sigma = _sigma_rows(G) if options.monitors else [None] * len(G)
    out = []
    for row, i in enumerate(solver.lanes):
        view = views[i]
        view.row = row
        x = robot.coordinates(solver.y[row])
        for lane in lanes[i]:
            if lane.stop is None:
                lane.record(G[row], x, sigma[row], solver.y[row])
        out.append(view)
    return out


def _sigma_rows(G: np.ndarray) -> list[float]:
    """:func:`~kinsmooth.monitors.sigma_min` of each Jacobian of a stack (K, m, nv), batched by LAPACK."""
    K, m, k = G.shape
    if m == 1 or k < m:
        return [sigma_min(g) for g in G]
    A = G @ np.swapaxes(G, 1, 2)
    if m == 2:  # the closed form of sigma_min, row by row
        a, b, c = A[:, 0, 0], A[:, 0, 1], A[:, 1, 1]
        lam = 0.5 * (a + c) - np.hypot(0.5 * (a - c), b)
    else:
        lam = np.linalg.eigvalsh(A)[:, 0]
    return np.sqrt(np.maximum(lam, 0.0)).tolist()


class _RowView:
    """One row of a batched solver, seen by a lane as a single-lane solver."""

    def __init__(self, solver: BatchLobattoIIIA, row: int):
        self.solver, self.row, self.message = solver, row, ""

    @property
    def t(self) -> float:
        return self.solver.t

    @property
    def n_steps(self) -> int:
        return self.solver.n_steps

    @property
    def y(self) -> np.ndarray:
        return self.solver.y[self.row]

    @property
    def z(self) -> np.ndarray:
        return self.solver.z[self.row]

    @property
    def stage_z(self) -> np.ndarray:
        return self.solver.stage_z[self.row]

    @property
    def residual(self) -> float:
        return float(self.solver.residual[self.row])

    @property
    def newton_iterations(self) -> int:
        return int(self.solver.newton_iterations[self.row])

    @property
    def problem(self):
        return self.solver.problem

    def dense_output(self) -> StepInterpolant:
        return self.solver.dense_output(self.row)


class _Counts:
    """A lane's solver work, as the single-lane solver reports it."""

    def __init__(self, counts: np.ndarray):
        self.nfev, self.njev, self.nlu = (int(c) for c in counts)
        self.n_halvings = 0

"""Many starts tracked at once: :func:`track_batch` runs them as the lanes of one batched solve.

Each step serves every lane with the same NumPy operations (:class:`kinsmooth.dae.BatchLobattoIIIA`),
one kinematics snapshot (one Pinocchio call per row) and one task evaluation for all rows per point; the
lanes are watched by :class:`kinsmooth.lanes.Lanes` as :func:`track` watches its own, so their events are
located exactly as there.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from .dae import BatchLobattoIIIA, SolverState
from .flow import BatchTrackingDAE
from .lanes import Lanes, StepView, join, record_step, splice
from .options import TrackOptions
from .path import Path
from .records import TrackResult
from .robot import Robot
from .tasks import Task, make_task
from .trace import RunTrace
from .tracker import check_start, step_grid, track_on, track_shifted


def track_batch(robot: Robot, path: Path, starts: Sequence[Sequence[float]], shifts: Sequence[np.ndarray],
                task: Task | str | None = None, options: TrackOptions | None = None
                ) -> list[list[TrackResult]]:
    """Track ``path`` from many starts at once, as lanes of one batched solve (K x n arrays per step).

    ``shifts[i]`` are the 2 pi shifts of start ``i`` as in :func:`track_shifted`. Lane by lane the runs
    are those of :func:`track_shifted` (to rounding); a row whose Newton iteration fails goes on alone
    from there (:func:`kinsmooth.tracker.track_on`), where the failed step is halved, and comes back into
    the batch once steady again (:data:`kinsmooth.tracker.REJOIN_STEPS` steps without halving). One start
    is tracked alone (the single-lane solver's step costs less than a batched step).

    Returns:
        Per start, its runs (one per shift).
    """
    options = (options or TrackOptions()).for_path(path)
    if len(starts) == 1:
        return [track_shifted(robot, path, starts[0], shifts[0], task, options)]
    if not isinstance(task, Task):
        task = make_task(robot, path, task)
    task.prepare(step_grid(path, options.step))  # the targets of the grid, the start's too
    q0s = _checked_starts(robot, path, task, options, starts, shifts)
    batch = _Batch(robot, path, task, options, q0s, [np.atleast_2d(shift) for shift in shifts])
    batch.run()
    return batch.results()


class _Batch:
    """One batched solve: the solver, its lanes and trace, and the rows gone on alone (a row whose Newton
    iteration fails goes on alone with its lanes, where its step is halved, and comes back into the batch
    once steady again, or ends alone)."""

    def __init__(self, robot: Robot, path: Path, task: Task, options: TrackOptions, q0s: list[np.ndarray],
                 shifts: list[np.ndarray]):
        self.robot, self.path, self.task, self.options = robot, path, task, options
        self.lanes = Lanes(robot, task, options, np.repeat(np.arange(len(q0s)), [len(s) for s in shifts]),
                           np.vstack(shifts))
        self.problem = BatchTrackingDAE(task, options.self_motion, path.direction)
        self.solver = BatchLobattoIIIA(self.problem, path.t_start, np.array(q0s), path.t_end,
                                       options.step * path.direction, z_correction=options.z_correction,
                                       newton_tol=options.newton_tol)
        self.trace, self.counts = RunTrace(), np.zeros((len(q0s), 3), dtype=int)
        self.lone: dict[int, list[_Lone]] = {}  # per row, its parts alone (in order)
        self.pending: dict[int, SolverState] = {}  # rows alone and steady again, ahead of the batch
        self.halvings = np.zeros(len(q0s), dtype=int)  # per row, the steps halved alone

    def run(self) -> None:
        solver, lanes, trace = self.solver, self.lanes, self.trace
        self._record()
        self._drop_idle()  # rows whose lanes all stopped at the start (singular there)
        while solver.running:
            solver.step()
            for i, state in solver.failed_states.items():  # Newton failed: on alone, where a step is halved
                mine, theirs = lanes.split(i, len(trace.t))
                left = int(lanes.stop[mine[0]])  # the lanes' rows here when they left
                lanes.leave([i])
                self.lone.setdefault(i, []).append(_Lone(mine, theirs, self._alone(theirs, state, i), left))
            if len(solver.lanes):
                self._record()
                self._cross()
            self._come_back()
        for i, state in self.pending.items():  # steady again, but not taken back (the batch ended): alone
            part = self.lone[i][-1]
            still, rest = part.lanes.split(0)
            for j, run in zip(still, self._alone(rest, state, i, until_steady=False), strict=True):
                part.runs[j] = join(self.robot, part.runs[j], run)
        self.counts[solver.lanes] = solver.counts

    def _record(self) -> None:
        solver = self.solver
        record_step(self.trace, self.lanes, solver.t, solver.lanes, self.problem.point(solver.t, solver.y),
                    solver.z, solver.stage_z, solver.residual, solver.newton_iterations,
                    solver.newton_matrix, solver.newton_inverse)

    def _cross(self) -> None:
        """Stop the lanes that met a barrier in the last step; drop the rows left without a lane."""
        if self.lanes.cross(self._view, len(self.trace.t)):
            self._drop_idle()

    def _drop_idle(self) -> None:
        """Drop the solver rows left without a lane (their work so far counted)."""
        solver, lanes = self.solver, self.lanes
        keep = np.isin(solver.lanes, lanes.row[lanes.active])  # rows with a lane still going
        if not keep.all():
            self.counts[solver.lanes[~keep]] = solver.counts[~keep]
            solver.drop(keep)

    def _view(self) -> StepView:
        solver = self.solver
        return StepView(solver.t, solver.n_steps + solver.halved, solver.y, solver.dense_output)

    def _alone(self, lanes: Lanes, state: SolverState, row: int, until_steady: bool = True
               ) -> list[TrackResult]:
        """Row ``row``'s ``lanes`` on alone from ``state``, to the end or until steady again (pending)."""
        runs, steady = track_on(self.robot, self.path, self.task, self.options, lanes, state, until_steady)
        self.halvings[row] += runs[0].counters["halvings"]
        if steady is not None:
            self.pending[row] = steady
        return runs

    def _come_back(self) -> None:
        """Rows alone, steady again at the batch's step, back into the batch."""
        solver = self.solver
        for i in [i for i, state in self.pending.items() if state.grid_steps == solver.n_steps]:
            if solver.fits(self.pending[i]):
                solver.admit(i, self.pending.pop(i))
                part = self.lone[i][-1]
                part.back = self.lanes.admit(part.mine, part.lanes, len(self.trace.t), part.left)

    def results(self) -> list[list[TrackResult]]:
        """Per start, the runs of its lanes: from the batched trace, with the parts alone spliced in (a
        lane that came back) or joined (one that ended alone); every lane of a row gets the row's work."""
        robot, lanes, path = self.robot, self.lanes, self.path
        targets = self.task.targets_along(self.trace.t)
        out = []
        for i, work in enumerate(self.counts):
            parts = self.lone.get(i, [])
            if parts and parts[-1].back is None:  # the row ended alone: its work is counted there
                work = [parts[-1].runs[0].counters[k] for k in ("nfev", "njev", "nlu")]
            counters = dict(zip(("nfev", "njev", "nlu"), (int(c) for c in work), strict=True),
                            halvings=int(self.halvings[i]))
            shared = self.trace.arrays(i, self.task, targets)
            runs = []
            for lane in np.flatnonzero(lanes.row == i):
                run, offset = lanes.result(lane, shared, counters, path), 0
                for part in (part for part in parts if lane in part.mine):
                    piece = part.runs[int(np.flatnonzero(part.mine == lane)[0])]
                    if part.back is not None and lane in part.back:
                        run, offset = splice(robot, run, part.left + offset, piece), offset + len(piece.t) - 1
                    else:
                        run = join(robot, run, piece)
                runs.append(dataclasses.replace(run, counters=counters))
            out.append(runs)
        return out


class _Lone:
    """A part of a row's run alone: its lanes (indices in the batch's lanes, ``mine``, and as split off,
    ``lanes``), their runs alone (row 0: where they left), the lanes' rows in the batch when they left, and
    the lanes that came back into the batch (``back``; ``None``: none did)."""

    def __init__(self, mine: np.ndarray, lanes: Lanes, runs: list[TrackResult], left: int):
        self.mine, self.lanes, self.runs, self.left = mine, lanes, runs, left
        self.back: np.ndarray | None = None


def _checked_starts(robot: Robot, path: Path, task: Task, options: TrackOptions,
                    starts: Sequence[Sequence[float]], shifts: Sequence[np.ndarray]) -> list[np.ndarray]:
    """The Pinocchio configurations of the starts, each start and each of its shifted copies checked."""
    tol, extra = options.start_tolerance, options.barriers
    q0s = [check_start(robot, task, path.t_start, s, tol, extra) for s in starts]
    for q0, shift in zip(q0s, shifts, strict=True):
        for s in np.atleast_2d(shift)[1:]:
            check_start(robot, task, path.t_start, robot.coordinates(q0) + s, tol, extra)
    return q0s

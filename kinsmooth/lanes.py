"""The lanes of a run: many starts watched at once, their barriers found, located and made into results.

A *lane* is one start of a run: a row of the solver (a start making its own motion), or that row shifted
by multiples of 2 pi on revolute joints (it then makes the row's motion, shifted: the kinematics is 2
pi-periodic). After every accepted step :class:`Lanes` records the barrier monitors of every active lane
as arrays (limit distances, the smallest singular value of the task Jacobian, or a lower bound of it
where that clears the singular tolerance, and of the Jacobian of the joints not held at a limit, the extra
barriers' gaps), flags with array tests the lanes that met a barrier
in the step, and locates each flagged lane's crossing within the step by root finding on the step's dense
output (its per-step arrays by epoch, :class:`kinsmooth.trace.Series`, as the solver rows' trace,
:class:`kinsmooth.trace.RunTrace`). A row whose batched Newton iteration fails goes on alone (its
lanes :meth:`Lanes.split` off) and, once steady again, comes back (:meth:`Lanes.admit`); its runs are
the batched rows with the lone part spliced in (:func:`splice`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence

import numpy as np

from .dae import StepInterpolant, locate
from .kinematics import FrameKinematics
from .monitors import coupled_sigma_min, crossability, limit_distances, path_motion
from .options import BarrierKind, TrackOptions
from .path import Path
from .records import Event, TrackResult
from .robot import Robot
from .singular import lower_triangles, sigma_min, sigma_min_bound_rows, sigma_min_rows
from .tasks import Task
from .trace import RunTrace, Series


class _Step:
    """The monitors of the active lanes at the last step recorded, as the crossing tests read them."""

    __slots__ = ("lanes", "at", "distance", "near", "sigma", "held", "coupled", "before", "gaps", "quiet")

    def __init__(self, lanes: np.ndarray, at: np.ndarray, distance: np.ndarray, near: bool):
        self.lanes, self.at, self.distance, self.near = lanes, at, distance, near
        self.sigma = self.held = self.coupled = self.before = self.gaps = None
        self.quiet = False


def record_step(trace: RunTrace, lanes: Lanes, t: float, ids: np.ndarray, point, z: np.ndarray,
                stage_z: np.ndarray | None, residual: np.ndarray, iterations: np.ndarray,
                gram: np.ndarray, gram_inverse: np.ndarray) -> None:
    """Record an accepted step of the solver rows ``ids`` at ``t`` (``point``: the tracking DAE's
    :class:`~kinsmooth.flow.TaskPoint` there; ``stage_z`` ``None`` before the first step;
    ``gram``, ``gram_inverse``: per row ``G G^T`` and its inverse, the solver's Newton matrix there and
    its inverse)."""
    trace.append(t, ids, point.kin, z, np.full_like(z, np.nan) if stage_z is None else stage_z, residual,
                 iterations)
    lanes.record(t, ids, point.kin, point.G, gram, gram_inverse)


class StepView:
    """Where a solver is after an accepted step, as the lanes read it: ``t``, and per row the steps taken
    (``n_steps``), the configuration and the step's dense output."""

    def __init__(self, t: float, n_steps: np.ndarray, Y: np.ndarray,
                 dense_output: Callable[[int], StepInterpolant]):
        self.t, self.n_steps, self.Y, self.dense_output = t, n_steps, Y, dense_output


class Lanes:
    """The monitors, barrier crossings and results of lanes: lane ``l`` is solver row ``rows[l]`` (the
    row's id in the run) shifted by ``shifts[l]`` (multiples of 2 pi on revolute joints, 0 elsewhere)."""

    def __init__(self, robot: Robot, task: Task, options: TrackOptions, rows: Sequence[int],
                 shifts: np.ndarray):
        self.robot, self.task, self.options = robot, task, options
        self.row = np.asarray(rows, dtype=int)
        self.shift = np.asarray(shifts, dtype=float).reshape(len(self.row), robot.nv)
        self.zero = ~self.shift.any(axis=1)
        L = len(self.row)
        self.active = np.arange(L)
        self.stop = np.full(L, -1)  # the number of trace rows when the lane stopped; -1: it did not
        self.events: list[Event | None] = [None] * L
        self.messages = [""] * L
        self.series = Series(4 if options.monitors else 2)  # distance, gaps (, G G^T, coupled)
        self._sigma_first, self._sigma_last = np.full(L, np.nan), np.full(L, np.nan)
        self._coupled_last = np.full(L, np.nan)
        self._held_last = np.zeros((L, robot.nv), dtype=bool)
        self._held_any = False  # a lane held a joint at the last record
        self._step: _Step | None = None
        self._started = False  # a record was made (the start's)
        self._no_gaps, self._nan = np.empty((L, 0)), np.full(L, np.nan)  # read-only rows to slice
        self._found: dict[tuple, object] = {}  # crossings located and crossability tests, by row and step
        self._missed = np.zeros(L, dtype=int)  # per lane, the steps recorded while it was away (alone)
        # (solver rows, active lanes, the lanes' rows and shifts, whether the lanes are the rows, and the
        # read-only rows of no gaps and of NaN for as many lanes)
        self._members: tuple | None = None

    def q(self, lane: int, y: np.ndarray) -> np.ndarray:
        """The lane's configuration where its row is at ``y``."""
        return y if self.zero[lane] else self.robot.integrate(y, self.shift[lane])

    def split(self, row: int, rows: int | None = None) -> tuple[np.ndarray, Lanes]:
        """The active lanes of solver row ``row`` (indices here) as a set of their own (row 0) that goes on
        from their monitors so far, for a solve that continues that row alone; with ``rows`` (the steps
        recorded here so far) their runs here end there (``stop``: their rows here when they left) until
        they come back (:meth:`admit`)."""
        mine = self.active[self.row[self.active] == row]
        if rows is not None:
            self.stop[mine] = rows - self._missed[mine]
        out = Lanes(self.robot, self.task, self.options, np.zeros(len(mine), dtype=int), self.shift[mine])
        for name in ("_sigma_first", "_sigma_last", "_coupled_last", "_held_last"):
            getattr(out, name)[:] = getattr(self, name)[mine]
        out._held_any, out._started = self._held_any, True
        return mine, out

    def admit(self, mine: np.ndarray, lone: Lanes, rows: int, left: int) -> np.ndarray:
        """Take back the lanes ``mine`` (indices here) that went on alone as ``lone`` (:meth:`split`) and are
        still going there, their monitors carried; ``rows``: the steps recorded now, ``left``: the lanes'
        rows here when they left. Returns the lanes taken back."""
        back = mine[lone.active]
        for name in ("_sigma_last", "_coupled_last", "_held_last"):
            getattr(self, name)[back] = getattr(lone, name)[lone.active]
        self._held_any = self._held_any or lone._held_any
        self._missed[back], self.stop[back] = rows - left, -1
        self.active = np.sort(np.concatenate([self.active, back]))
        return back

    # -- monitors -----------------------------------------------------------------------------------------
    def record(self, t: float, ids: np.ndarray, kin: FrameKinematics, G: np.ndarray, gram: np.ndarray,
               gram_inverse: np.ndarray) -> None:
        """Store the monitors of an accepted step of the solver rows ``ids`` (sorted; their snapshot ``kin``,
        task Jacobians ``G``, ``G G^T`` and its inverse) for every active lane."""
        lanes, options, robot = self.active, self.options, self.robot
        if self._members is None or self._members[0] is not ids or self._members[1] is not lanes:
            at = np.searchsorted(ids, self.row[lanes])
            # the lanes are the rows themselves, in order and unshifted
            same = np.array_equal(at, np.arange(len(ids))) and not self.shift[lanes].any()
            self._members = (ids, lanes, at, self.shift[lanes], same, self._no_gaps[:len(lanes)],
                             self._nan[:len(lanes)])
        at, shift, same, no_gaps, no_coupled = self._members[2:]
        x = robot.coordinates_rows(kin.q) if same else robot.coordinates_rows(kin.q)[at] + shift
        distance = limit_distances(robot, x)
        lowest = distance.min()
        near = bool(lowest <= options.limit_tol)  # a joint of some lane held at a limit
        step = _Step(lanes, at, distance, near)
        quiet = not near and lowest >= 0
        if options.barriers:
            gaps = [[float(b.gap(self.q(lane, kin.q[a]))) for b in options.barriers]
                    for lane, a in zip(lanes.tolist(), at.tolist(), strict=True)]
            step.gaps = np.array(gaps).reshape(len(lanes), -1)
            quiet = quiet and not any(gap <= 0 for row in gaps for gap in row)
        else:
            step.gaps = no_gaps
        if options.monitors:
            sigma = self._sigma_or_bound(G, gram_inverse)  # per solver row
            if not same:  # per lane
                sigma, gram = sigma[at], gram[at]
            quiet = quiet and sigma.min() >= options.singular_tol
            step.sigma, step.coupled = sigma, no_coupled  # NaN: no joint held
            if near or self._held_any:
                step.coupled = np.full(len(lanes), np.nan)
                step.held = distance <= options.limit_tol
                for k in np.flatnonzero(step.held.any(axis=1)):
                    step.coupled[k] = coupled_sigma_min(G[at[k]], np.flatnonzero(step.held[k]))
            if not quiet:  # what the crossing tests compare with
                step.before = (self._sigma_last[lanes], self._held_last[lanes], self._coupled_last[lanes])
            self.series.append(lanes, distance, step.gaps, gram, step.coupled)
            if not self._started:  # the first record: the start
                self._sigma_first[lanes] = sigma
                self._stop_singular_starts(t, kin, lanes, at, sigma)
            self._sigma_last[lanes], self._coupled_last[lanes] = sigma, step.coupled
            if near or self._held_any:
                self._held_last[lanes], self._held_any = step.held, near
        else:
            self.series.append(lanes, distance, step.gaps)
        step.quiet = quiet
        self._step, self._started = step, True

    def _stop_singular_starts(self, t: float, kin: FrameKinematics, lanes: np.ndarray, at: np.ndarray,
                              sigma: np.ndarray) -> None:
        """Stop at once the lanes whose start is already below the singular tolerance (a run stops where the
        task Jacobian's smallest singular value ``sigma`` is below it: there it is from the start)."""
        low = np.flatnonzero(~(sigma >= self.options.singular_tol))
        for k in low:
            lane, q = int(lanes[k]), self.q(int(lanes[k]), kin.q[at[k]])
            coordinates = tuple(float(v) for v in self.robot.coordinates(q))
            point = tuple(float(v) for v in self.task.achieved(q))
            self.events[lane] = Event(BarrierKind.SINGULARITY, None, None, 0, t, coordinates, t_star=t,
                                      q_star=coordinates, point=point)
            self.stop[lane] = 1
        if len(low):
            self.active = np.delete(self.active, low)

    def _sigma_or_bound(self, G: np.ndarray, gram_inverse: np.ndarray) -> np.ndarray:
        """Per row, the smallest singular value of ``G``, or a lower bound of it where that is at least the
        singular tolerance (:func:`~kinsmooth.singular.sigma_min_bound_rows`: the crossing tests need no
        more, and the runs compute the values from their stored Gram triangles when read); exact at the
        start, and for one row (there the value costs no more than the bound)."""
        if not self._started or len(G) == 1:
            return sigma_min_rows(G)
        sigma, tol = sigma_min_bound_rows(gram_inverse), self.options.singular_tol
        if not sigma.min() >= tol:  # a row below it (or NaN): its value itself
            low = ~(sigma >= tol)
            sigma[low] = sigma_min_rows(G[low])
        return sigma

    def cross(self, where: Callable[[], StepView], rows: int) -> bool:
        """Stop the lanes that met a barrier in the last step recorded, their events located (``where``:
        the solver's :class:`StepView`, asked only when the step is not quiet; ``rows``: the number of
        trace rows so far); whether any stopped."""
        step, tol = self._step, self.options.singular_tol
        if step.quiet:  # no limit passed or held, no gap closed, no singular value below the tolerance
            return False
        view = where()
        flags = {"limit": step.distance.min(axis=1) < 0, "gap": (step.gaps <= 0).any(axis=1)}
        if step.sigma is not None:
            sigma_before, held_before, coupled_before = step.before
            held = step.held if step.held is not None else np.zeros_like(held_before)
            flags["singular"] = (step.sigma < tol) & (tol <= sigma_before)
            same = (held == held_before).all(axis=1)
            flags["coupled"] = (step.coupled < tol) & ~(same & (coupled_before < tol))
        met = np.logical_or.reduce(list(flags.values()))
        stopped = [k for k in np.flatnonzero(met)
                   if self._locate(k, {name: bool(f[k]) for name, f in flags.items()}, view, rows)]
        if stopped:
            self.active = np.delete(self.active, stopped)
        return bool(stopped)

    def leave(self, rows: Sequence[int]) -> None:
        """Take the lanes of solver rows ``rows`` out of the run (no event: their row left the batch)."""
        if len(rows):
            self.active = self.active[~np.isin(self.row[self.active], rows)]

    def fail(self, view: StepView, message: str, rows: int) -> None:
        """Stop every active lane: the step of their one solver row (``view.Y[0]``) failed."""
        for lane in self.active:
            text = message
            if self.options.monitors:
                last = sigma_min(self.task.evaluate(self.q(lane, view.Y[0]), view.t)[1])
                text += (f"; there the task Jacobian's smallest singular value is "
                         f"{last:.3g} (singular below {self.options.singular_tol:g}, "
                         f"{self._sigma_first[lane]:.3g} at the start)")
            self.stop[lane], self.messages[lane] = rows, text
            self.events[lane] = Event(BarrierKind.NEWTON_FAILURE, None, None, int(view.n_steps[0]), view.t,
                                      tuple(self.robot.coordinates(self.q(lane, view.Y[0]))))
        self.active = self.active[:0]

    # -- the barriers crossed in the last step -------------------------------------------------------------
    def _locate(self, k: int, met: dict, view: StepView, rows: int) -> bool:
        """Locate the first barrier lane ``active[k]`` crossed in the last step; whether it stopped."""
        step, lane = self._step, int(self._step.lanes[k])
        gaps = self._gaps(k, met, view)
        if not gaps:
            return False
        interp = view.dense_output(int(step.at[k]))
        located = []
        for kind, joints, gap, barrier, key in gaps:
            t_star = self._found.get(key) if key is not None else None
            if t_star is None:
                t_star = locate(lambda t, gap=gap: gap(self.q(lane, interp(t)), t), interp.t_old,
                                interp.t_new)
                if key is not None:
                    self._found[key] = t_star
            located.append((abs(t_star - interp.t_old), t_star, kind.value, joints, kind, barrier))
        _, t_star, _, joints, kind, barrier = min(located, key=lambda item: item[:4])
        self.events[lane] = self._event(lane, view, int(step.at[k]), interp, kind, joints, t_star, barrier)
        self.stop[lane] = rows - self._missed[lane]
        return True

    def _gaps(self, k: int, met: dict, view: StepView) -> list[tuple]:
        """The barriers lane ``active[k]`` met in the last step: ``(kind, joints, gap(q, t), barrier, key)``.

        What a 2 pi copy of a lane meets in the same step is located once per row (``key``; ``None``: per
        lane): the kinematics is 2 pi periodic, so with the same shift on the joints involved the gap, its
        root and the crossability test are the same."""
        step, lane, robot, options = self._step, int(self._step.lanes[k]), self.robot, self.options
        shift, where = self.shift[lane], (int(self.row[lane]), view.t)
        gaps: list[tuple] = []
        for i in np.flatnonzero(step.distance[k] < 0):
            gaps.append((BarrierKind.JOINT_LIMIT, [int(i)], lambda q, t, i=i: limit_distances(
                robot, robot.coordinates(q))[i], None, (*where, "limit", int(i), float(shift[i]))))
        if met.get("singular"):
            gaps.append((BarrierKind.SINGULARITY, [], self._sigma_gap, None, (*where, "singular")))
        if met.get("coupled"):
            held = np.flatnonzero(step.held[k])
            key = (*where, tuple(held.tolist()), tuple(shift[held].tolist()))
            crossable = (*key, "crossable")
            if crossable not in self._found:
                self._found[crossable] = self._crossable_here(self.q(lane, view.Y[step.at[k]]), view.t)
            if not self._found[crossable]:
                gaps.append((BarrierKind.COUPLED_SINGULARITY, held.tolist(),
                             lambda q, t, held=held: self._coupled_gap(q, t, held), None, (*key, "coupled")))
        for barrier, gap in zip(options.barriers, step.gaps[k], strict=True):
            if gap <= 0:
                gaps.append((BarrierKind(barrier.kind), [], lambda q, t, b=barrier: float(b.gap(q)), barrier,
                             None))
        return gaps

    def _sigma_gap(self, q: np.ndarray, t: float) -> float:
        return sigma_min(self.task.evaluate(q, t)[1]) - self.options.singular_tol

    def _coupled_gap(self, q: np.ndarray, t: float, held: np.ndarray) -> float:
        """<= 0 where every joint held now is within the tolerance and its complement is singular."""
        distance = limit_distances(self.robot, self.robot.coordinates(q))[held]
        sigma = coupled_sigma_min(self.task.evaluate(q, t)[1], held)
        return max(float(distance.max()) - self.options.limit_tol, sigma - self.options.singular_tol)

    def _crossable_here(self, q: np.ndarray, t: float) -> bool:
        """Whether the arm at ``q`` can move on along the path (first/second-order test)."""
        velocity, acceleration = path_motion(self.task, q, t)
        return crossability(self.task, self.robot.coordinates(q), velocity, acceleration, t=t).crossable

    def _event(self, lane: int, view: StepView, at: int, interp: StepInterpolant, kind: BarrierKind,
               joints: list[int], t_star: float, barrier) -> Event:
        robot, q_star = self.robot, self.q(lane, interp(t_star))
        first = joints[0] if joints else None
        return Event(kind, None if first is None else robot.joint_names[first], first, int(view.n_steps[at]),
                     view.t, tuple(robot.coordinates(self.q(lane, view.Y[at]))),
                     joints=tuple(robot.joint_names[i] for i in joints), t_star=float(t_star),
                     q_star=tuple(float(v) for v in robot.coordinates(q_star)),
                     point=tuple(float(v) for v in self.task.achieved(q_star)),
                     bodies=None if barrier is None else tuple(barrier.bodies(q_star)))

    # -- the results ----------------------------------------------------------------------------------------
    def result(self, lane: int, shared: dict, counters: dict, path: Path) -> TrackResult:
        """The lane's run from its row's trace (``shared``: :meth:`RunTrace.arrays`), shifted."""
        rows = slice(0, None if self.stop[lane] < 0 else int(self.stop[lane]))
        arrays = {k: v[rows] for k, v in shared.items()}
        if not self.zero[lane]:
            arrays["joints"] = arrays["joints"] + self.shift[lane]
            arrays["q"] = self.robot.integrate_rows(arrays["q"], self.shift[lane])
        monitors = {}
        if self.options.monitors:
            distance, gaps, gram, coupled = self.series.of(lane)
            monitors = {"task_gram": lower_triangles(gram), "limit_distance": distance,
                        "coupled_sigma_min": coupled}
        else:
            distance, gaps = self.series.of(lane)
        event = self.events[lane]
        return TrackResult(
            status=BarrierKind.REACHED if event is None else BarrierKind(event.kind),
            solver_message=self.messages[lane], task=self.task.kind, joint_names=list(self.robot.joint_names),
            components=list(self.task.components), **arrays, event=event, t_start=path.t_start,
            t_end_path=path.t_end, counters=counters, options=self.options, **monitors,
            barrier_gaps={b.column: gaps[:, j] for j, b in enumerate(self.options.barriers)})


#: The per-row fields of a :class:`TrackResult` (their first axis: the rows of the run).
ROW_FIELDS = ("t", "q", "z", "stage_z", "achieved", "target", "residual", "newton_iterations",
              "task_gram", "limit_distance", "coupled_sigma_min")


def join(robot: Robot, before: TrackResult, after: TrackResult) -> TrackResult:
    """The run ``before`` continued by ``after``, whose row 0 repeats ``before``'s last row (a solve that
    went on alone from there): the rows joined, the rest (event, status, counters) from ``after``."""
    return dataclasses.replace(after, **_rows_with(robot, before, len(before.t), after))


def splice(robot: Robot, batched: TrackResult, left: int, lone: TrackResult) -> TrackResult:
    """The batched run of a lane that left after its row ``left`` and came back with the rows of ``lone``
    (whose row 0 repeats that row): the rows joined, the rest (event, status, counters) from ``batched``."""
    return dataclasses.replace(batched, **_rows_with(robot, batched, left, lone))


def _rows_with(robot: Robot, run: TrackResult, at: int, piece: TrackResult) -> dict:
    """The per-row fields of ``run`` with the rows of ``piece`` but its first (a repeat of ``run``'s row
    ``at - 1``) put in before row ``at``."""
    rows = {f: np.concatenate([getattr(run, f)[:at], getattr(piece, f)[1:], getattr(run, f)[at:]])
            for f in ROW_FIELDS if getattr(run, f) is not None}
    gaps = {c: np.concatenate([g[:at], piece.barrier_gaps[c][1:], g[at:]])
            for c, g in run.barrier_gaps.items()}
    return {**rows, "joints": robot.coordinates_along(rows["q"]), "barrier_gaps": gaps}

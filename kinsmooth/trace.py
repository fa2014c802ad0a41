"""The per-step records of a run: :class:`Series` (per-step arrays of some fields, by epoch) and
:class:`RunTrace` (the accepted steps of a solver's rows, made into the fields of a
:class:`~kinsmooth.records.TrackResult`)."""

from __future__ import annotations

import numpy as np

from .kinematics import FrameKinematics
from .tasks import Task


class Series:
    """Per-step arrays of some fields, one row per member (sorted ids); stored by epoch (a run of steps
    with the same ids array: a new one whenever members leave or come back)."""

    def __init__(self, fields: int):
        self._fields = fields
        self._epochs: list[tuple[np.ndarray, int, list | tuple]] = []  # (ids, first step, steps)
        self._count = 0  # steps appended

    def append(self, ids: np.ndarray, *values: np.ndarray) -> None:
        if not self._epochs or self._epochs[-1][0] is not ids:
            self._epochs.append((ids, self._count, []))
        self._epochs[-1][2].append(values)
        self._count += 1

    def of(self, member: int) -> list[np.ndarray]:
        """Each field's rows of the member over the steps it was in (call once the run is over)."""
        parts: list[list[np.ndarray]] = [[] for _ in range(self._fields)]
        for e, (ids, first, steps) in enumerate(self._epochs):
            pos = _position(ids, member)
            if pos is None:
                continue
            if isinstance(steps, list):
                steps = tuple(np.array(field) for field in zip(*steps, strict=True))  # np.stack: 2x slower
                self._epochs[e] = ids, first, steps
            for part, field in zip(parts, steps, strict=True):
                part.append(field[:, pos])
        return [np.concatenate(part) for part in parts]

    def steps(self, member: int) -> np.ndarray:
        """The indices (in the order appended, from 0) of the steps the member was in."""
        ends = [first for _, first, _ in self._epochs[1:]] + [self._count]
        return np.concatenate([np.arange(first, end)
                               for (ids, first, _), end in zip(self._epochs, ends, strict=True)
                               if _position(ids, member) is not None])


def _position(ids: np.ndarray, member: int) -> int | None:
    """Where ``member`` is in the sorted ``ids`` (``None``: not there)."""
    pos = int(np.searchsorted(ids, member))
    return pos if pos < len(ids) and ids[pos] == member else None


class RunTrace:
    """The accepted steps of a solver's rows (row 0: the start): ``t`` per step; per row ``q``, ``z``,
    the stage ``Z_s``, the residual, the Newton iterations and the end-effector placement."""

    FIELDS = ("q", "z", "stage_z", "residual", "newton_iterations", "p", "R")

    def __init__(self):
        self.t: list[float] = []
        self._series = Series(len(self.FIELDS))

    def append(self, t: float, ids: np.ndarray, kin: FrameKinematics, z: np.ndarray, stage_z: np.ndarray,
               residual: np.ndarray, iterations: np.ndarray) -> None:
        self._series.append(ids, kin.q, z, stage_z, residual, iterations, kin.p, kin.R)
        self.t.append(t)

    def arrays(self, row: int, task: Task, targets: np.ndarray) -> dict:
        """The trace of solver row ``row`` as :class:`TrackResult` fields; ``targets``: the task
        coordinates the path asks at every ``t`` of the run."""
        s = dict(zip(self.FIELDS, self._series.of(row), strict=True))
        k = self._series.steps(row)  # its rows of the trace
        return {"t": np.array(self.t)[k], "q": s["q"], "joints": task.robot.coordinates_along(s["q"]),
                "z": s["z"], "stage_z": s["stage_z"], "residual": s["residual"],
                "newton_iterations": s["newton_iterations"],
                "achieved": task.achieved_rows(s["p"], s["R"], targets[k]), "target": targets[k]}

"""The targets of a run's step grid, precomputed and found by index: :class:`TargetTable`."""

from __future__ import annotations

import math

import numpy as np


class TargetTable:
    """Targets precomputed at a grid of path parameters, found by the index of the parameter: its position
    on the grid when the grid is a step grid (a constant step from its first point, the last step possibly
    shorter), else by a binary search."""

    #: A parameter within this many float spacings of a grid point is that grid point.
    ULPS = 4

    def __init__(self, ts: np.ndarray, arrays: tuple[np.ndarray, ...]):
        self._list, self._rows = ts.tolist(), list(zip(*arrays, strict=True))
        self._ts, self.coordinates = ts.copy(), arrays[0]  # per row: the task coordinates (first target)
        self._order = np.argsort(ts, kind="stable")
        self._sorted = ts[self._order]
        self._t0 = self._list[0]
        self._dt = self._list[1] - self._t0 if len(ts) > 1 else 0.0  # signed: the path's direction

    def at(self, t: float) -> tuple[np.ndarray, ...] | None:
        """The targets at ``t`` if ``t`` is a grid point, else ``None``."""
        if not math.isfinite(t):
            return None
        ts, n = self._list, len(self._list)
        i = round((t - self._t0) / self._dt) if self._dt != 0 else 0
        if 0 <= i < n and ts[i] == t:
            return self._rows[i]
        j, tol = int(np.searchsorted(self._sorted, t)), self.ULPS * np.spacing(abs(t))
        for k in (j, j - 1, j + 1):
            if 0 <= k < n and abs(self._sorted[k] - t) <= tol:
                return self._rows[self._order[k]]
        return None

    def step_of(self, t: float) -> int | None:
        """The index of the step grid's step holding ``t`` (from grid point ``i`` to ``i + 1``), ``None``
        off the grid (or where the grid is no step grid there)."""
        i = math.floor((t - self._t0) / self._dt) if self._dt != 0 and math.isfinite(t) else -1
        if not 0 <= i < len(self._list) - 1:
            return None
        a, b = self._list[i], self._list[i + 1]
        return i if min(a, b) <= t <= max(a, b) else None

    def substeps(self, i: int, t: float, levels: int) -> np.ndarray | None:
        """The points of grid step ``i`` at the multiples of ``2**-levels`` of it (its ends left out) if
        ``t`` is one of them (where halved steps go, down to ``levels`` halvings), else ``None``."""
        parts = 2 ** levels
        a, b = self._list[i], self._list[i + 1]
        j = (t - a) / (b - a) * parts
        if not (0.5 <= j <= parts - 0.5 and abs(j - round(j)) <= 1e-6):
            return None
        return a + (b - a) * (np.arange(1, parts) / parts)

    def indices(self, ts: np.ndarray) -> np.ndarray:
        """The rows of the parameters ``ts`` that are exactly grid points by their position on a step
        grid, -1 for the others (which :meth:`at` may still find)."""
        n = len(self._list)
        with np.errstate(invalid="ignore", over="ignore"):
            i = np.rint((ts - self._t0) / self._dt) if self._dt != 0 else np.zeros(len(ts))
        i = np.where(np.isfinite(i) & (i >= 0) & (i < n), i, -1).astype(int)
        return np.where((i >= 0) & (self._ts[np.maximum(i, 0)] == ts), i, -1)

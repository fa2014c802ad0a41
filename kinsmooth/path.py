"""Desired end-effector paths ``p(t)`` from CSV waypoints.

A path file has a header row. Its first column ``t`` is the path parameter, strictly monotonic in the
order the rows are traversed (increasing or decreasing); the other columns are the constrained
components (``x,y`` for a planar task, ``x,y,z`` for a position task) [m]. Each column is interpolated
by a not-a-knot cubic spline in ``t``: C2, and exact for a straight line or any cubic.
"""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path as FilePath

import numpy as np
from scipy.interpolate import CubicSpline

from .errors import PathFileError


class Path:
    """A smooth path ``p(t)`` through waypoints.

    Args:
        t: path parameter of each waypoint, strictly monotonic (the traversal order).
        values: waypoint values, one row per ``t``, one column per component.
        columns: names of the components (e.g. ``("x", "y")``).
        source: file the path came from, for messages.

    Raises:
        PathFileError: fewer than two waypoints, values not finite, or ``t`` not strictly monotonic.
    """

    def __init__(self, t: Sequence[float], values: np.ndarray, columns: Sequence[str],
                 source: str = "<array>"):
        t = np.asarray(t, dtype=float).ravel()
        values = np.asarray(values, dtype=float).reshape(len(t), -1)
        self.source = source
        self.columns = tuple(columns)
        if len(self.columns) != values.shape[1]:
            raise PathFileError(f"{source}: {values.shape[1]} value columns but {len(self.columns)} names")
        if len(t) < 2:
            raise PathFileError(f"{source}: a path needs at least two rows, got {len(t)}")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(values))):
            raise PathFileError(f"{source}: path values must be finite numbers")
        dt = np.diff(t)
        if not (np.all(dt > 0) or np.all(dt < 0)):
            k = int(np.flatnonzero(np.sign(dt) != np.sign(dt[0]))[0]) if np.any(dt) else 0
            raise PathFileError(f"{source}: column t must be strictly monotonic; it is not at rows "
                                f"{k + 1} and {k + 2} (t = {t[k]:g}, {t[k + 1]:g})")
        self.t = t
        self.values = values
        order = np.argsort(t)
        self._spline = CubicSpline(t[order], values[order], axis=0)
        self._dspline = self._spline.derivative()

    @classmethod
    def from_csv(cls, file: str | FilePath) -> Path:
        """Read a path file (see the module docstring for the format).

        Raises:
            PathFileError: missing file, no header, no ``t`` column, a cell that is not a number, NaN,
                fewer than two rows, or non-monotonic ``t``.
        """
        path = FilePath(file)
        if not path.is_file():
            raise PathFileError(f"{path}: no such path file")
        with path.open(newline="") as fh:
            rows = [(n, row) for n, row in enumerate(csv.reader(fh), start=1)
                    if row and not row[0].lstrip().startswith("#")]
        if not rows:
            raise PathFileError(f"{path}: empty path file; expected a header such as 't,x,y'")
        header = [c.strip() for c in rows[0][1]]
        if header[0] != "t":
            raise PathFileError(f"{path}:{rows[0][0]}: first column must be 't', got '{header[0]}'")
        if len(header) < 2 or len(set(header)) != len(header) or "" in header:
            raise PathFileError(f"{path}:{rows[0][0]}: header needs 't' and distinct component names, "
                                f"got {','.join(header)}")
        data = []
        for n, row in rows[1:]:
            if len(row) != len(header):
                raise PathFileError(f"{path}:{n}: {len(row)} values, the header has {len(header)} columns")
            try:
                values = [float(c) for c in row]
            except ValueError:
                bad = next(i for i, c in enumerate(row) if not _is_number(c))
                raise PathFileError(f"{path}:{n}: column '{header[bad]}' is not a number: "
                                    f"'{row[bad].strip()}'") from None
            if not all(np.isfinite(values)):
                bad = next(i for i, v in enumerate(values) if not np.isfinite(v))
                raise PathFileError(f"{path}:{n}: column '{header[bad]}' is not finite: "
                                    f"'{row[bad].strip()}'")
            data.append(values)
        array = np.array(data).reshape(len(data), len(header))
        return cls(array[:, 0], array[:, 1:], header[1:], source=str(path))

    # -- evaluation ------------------------------------------------------------------------------
    @property
    def t_start(self) -> float:
        """Path parameter of the first waypoint."""
        return float(self.t[0])

    @property
    def t_end(self) -> float:
        """Path parameter of the last waypoint."""
        return float(self.t[-1])

    @property
    def direction(self) -> int:
        """+1 if ``t`` increases along the path, -1 if it decreases."""
        return 1 if self.t[-1] > self.t[0] else -1

    def has(self, *names: str) -> bool:
        """Whether the path has all the given components."""
        return all(n in self.columns for n in names)

    def index(self, names: Sequence[str]) -> list[int]:
        """Column indices of the given components."""
        return [self.columns.index(n) for n in names]

    def value(self, t: float | np.ndarray) -> np.ndarray:
        """Interpolated components at ``t`` (one row per ``t`` for an array)."""
        return self._spline(t)

    def derivative(self, t: float | np.ndarray) -> np.ndarray:
        """Derivative of the components with respect to ``t``."""
        return self._dspline(t)

    def fraction(self, t: float) -> float:
        """Fraction of the path parameter range covered from the start to ``t`` (0 to 1)."""
        return float((t - self.t_start) / (self.t_end - self.t_start))

    def __repr__(self) -> str:
        return (f"Path({self.source!r}, t={self.t_start:g}..{self.t_end:g}, "
                f"columns={','.join(self.columns)}, rows={len(self.t)})")


def _is_number(cell: str) -> bool:
    try:
        float(cell)
    except ValueError:
        return False
    return True

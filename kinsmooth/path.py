"""Desired end-effector paths ``p(t)`` from CSV waypoints.

A path file has a header row. Its first column ``t`` is the path parameter, strictly monotonic in the
order the rows are traversed (increasing or decreasing); the other columns are the constrained
components (``x,y`` for a planar task, ``x,y,z`` for a position task) [m]. Each column is interpolated
by a not-a-knot cubic spline in ``t``: C2, and exact for a straight line or any cubic.

An orientation may follow the position, in world axes:

- ``qx,qy,qz,qw``: a unit quaternion (scalar last). Rows are normalised; a sign flip between consecutive
  rows (``q`` and ``-q`` are the same rotation) is undone, so the interpolation never takes the long way.
- ``roll,pitch,yaw`` [rad]: the URDF convention ``R = Rz(yaw) Ry(pitch) Rx(roll)``.
- ``ax,ay,az``: a tool-axis direction (normalised), for the ``axis`` task.

Rotations are interpolated by a C2 rotation spline (:class:`scipy.spatial.transform.RotationSpline`);
the axis by a cubic spline of the unit vectors, renormalised.
"""

from __future__ import annotations

import copy
import warnings
from collections.abc import Sequence
from pathlib import Path as FilePath

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import Rotation, RotationSpline

from .bounds import MAX_PATH_VALUE
from .defaults import DEFAULT_MAX_DISPLACEMENT, DEFAULT_MAX_ROTATION_DEG, INTERPOLATIONS
from .errors import OptionError, PathFileError
from .path_file import read_path_file
from .polyline import DEFAULT_BLEND, BlendedPolyline, polyline_deviation

QUATERNION = ("qx", "qy", "qz", "qw")
EULER = ("roll", "pitch", "yaw")
AXIS = ("ax", "ay", "az")
#: The column groups a path file may have (besides t); a group is given whole or not at all.
COLUMN_GROUPS = (("x", "y"), ("z",), QUATERNION, EULER, AXIS)
POSITION = ("x", "y", "z")
#: Default bound of the end-effector rotation per tracker step [rad].
DEFAULT_MAX_ROTATION = float(np.radians(DEFAULT_MAX_ROTATION_DEG))
#: Samples per segment for the path's largest speeds.
SPEED_SAMPLES = 16
#: Rows whose orientation columns have a smaller norm than this are rejected.
MIN_NORM = 1e-9
#: Between two waypoints the interpolated unit tool axes may shrink to this norm at least before they are
#: renormalised (two unit vectors 178.9 degrees apart, joined straight, shrink to 0.01 halfway): an axis
#: that reverses between waypoints passes through the zero vector, which is no direction.
MIN_AXIS_NORM = 0.01
#: Points per waypoint interval at which that is checked, and intervals checked at a time (memory); an
#: interval where the axes shrink below AXIS_RECHECK_NORM there is checked again at AXIS_CHECK_CLOSER points.
AXIS_CHECK_POINTS, AXIS_CHECK_CHUNK, AXIS_RECHECK_NORM, AXIS_CHECK_CLOSER = 15, 1 << 15, 0.25, 1024


class Path:
    """A smooth path ``p(t)`` through waypoints.

    Args:
        t: path parameter of each waypoint, strictly monotonic (the traversal order).
        values: waypoint values, one row per ``t``, one column per component.
        columns: names of the components (e.g. ``("x", "y")``).
        source: file the path came from, for messages.
        lines: file line of each waypoint, for messages (default: row numbers).

    Raises:
        PathFileError: fewer than two waypoints, values not finite, ``t`` not strictly monotonic, both a
            quaternion and Euler angles, or an orientation row of zero norm.
    """

    def __init__(self, t: Sequence[float], values: np.ndarray, columns: Sequence[str],
                 source: str = "<array>", lines: Sequence[int] | None = None):
        t = np.asarray(t, dtype=float).ravel()
        self.source = source
        self.columns = tuple(columns)
        _check_columns(self.columns, source)
        if len(t) < 2:
            raise PathFileError(f"{source}: a path needs at least two rows, got {len(t)}")
        values = np.asarray(values, dtype=float).reshape(len(t), -1)
        if len(self.columns) != values.shape[1]:
            raise PathFileError(f"{source}: {values.shape[1]} value columns but {len(self.columns)} names")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(values))):
            raise PathFileError(f"{source}: path values must be finite numbers")
        self._lines = list(lines) if lines is not None else list(range(1, len(t) + 1))
        self._check_magnitudes(values)
        _check_t(t, source, self._lines)
        values = values.copy()
        if self.has(*QUATERNION) and self.has(*EULER):
            raise PathFileError(f"{source}: give the orientation once, as qx,qy,qz,qw or as roll,pitch,yaw")
        if self.has(*QUATERNION):
            cols = self.index(QUATERNION)
            quats = self._unit_rows(values[:, cols], QUATERNION)
            values[:, cols] = continuous_quaternions(quats)
        if self.has(*AXIS):
            cols = self.index(AXIS)
            values[:, cols] = self._unit_rows(values[:, cols], AXIS)
        self.t = t
        self.values = values
        order = np.argsort(t)
        with np.errstate(all="ignore"):
            self._spline = _interpolant(CubicSpline, t[order], values[order], source)
            self._dspline = self._spline.derivative()
            self._rotations: RotationSpline | None = None
            sorted_values = values[order]
            if self.has(*QUATERNION):
                rotations = Rotation.from_quat(sorted_values[:, self.index(QUATERNION)])
                self._rotations = _interpolant(RotationSpline, t[order], rotations, source)
            elif self.has(*EULER):
                rotations = Rotation.from_euler("xyz", sorted_values[:, self.index(EULER)])
                self._rotations = _interpolant(RotationSpline, t[order], rotations, source)
            self._check_axis_turns()

    def _check_magnitudes(self, values: np.ndarray) -> None:
        """Positions and Euler angles beyond :data:`~kinsmooth.bounds.MAX_PATH_VALUE` are refused."""
        cols = [i for i, c in enumerate(self.columns) if c in ("x", "y", "z", *EULER)]
        big = np.argwhere(np.abs(values[:, cols]) > MAX_PATH_VALUE)
        if big.size:
            row, col = big[0][0], cols[big[0][1]]
            raise PathFileError(f"{self.source}:{self._lines[row]}: column '{self.columns[col]}' is "
                                f"{values[row, col]:g}; path positions [m] and angles [rad] are at most "
                                f"{MAX_PATH_VALUE:g} in magnitude")

    def _check_axis_turns(self) -> None:
        """Refuse a tool axis whose interpolation passes near the zero vector between two waypoints, sampled
        :data:`AXIS_CHECK_POINTS` times in each interval, and :data:`AXIS_CHECK_CLOSER` times where it
        shrinks below :data:`AXIS_RECHECK_NORM` (a path without an axis passes)."""
        if not self.has(*AXIS):
            return
        order = np.argsort(self.t)
        t = self.t[order]
        for first in range(0, len(t) - 1, AXIS_CHECK_CHUNK):
            t0, t1 = t[first:first + AXIS_CHECK_CHUNK], t[first + 1:first + 1 + AXIS_CHECK_CHUNK]
            norms = self._axis_norms(t0[:len(t1)], t1, AXIS_CHECK_POINTS)
            for k in np.flatnonzero(~(norms >= AXIS_RECHECK_NORM)):
                closer = self._axis_norms(t0[k:k + 1], t1[k:k + 1], AXIS_CHECK_CLOSER)[0]
                if not closer >= MIN_AXIS_NORM:
                    self._refuse_axis_turn(order, first + int(k))

    def _axis_norms(self, t0: np.ndarray, t1: np.ndarray, points: int) -> np.ndarray:
        """Per interval ``[t0, t1]``, the smallest norm of the interpolated axis at ``points`` inner
        points."""
        ts = (t0[:, None] + (t1 - t0)[:, None] * np.linspace(0, 1, points + 2)[1:-1]).ravel()
        return np.linalg.norm(self._spline(ts)[:, self.index(AXIS)], axis=1).reshape(len(t0), -1).min(axis=1)

    def _refuse_axis_turn(self, order: np.ndarray, k: int) -> None:
        """Raise :class:`PathFileError` for the axis turn between waypoints ``order[k]`` and
        ``order[k + 1]``."""
        a, b = self.values[order[k], self.index(AXIS)], self.values[order[k + 1], self.index(AXIS)]
        angle = np.degrees(np.arccos(np.clip(a @ b, -1.0, 1.0)))
        lines = sorted((self._lines[order[k]], self._lines[order[k + 1]]))
        raise PathFileError(f"{self.source}: the tool axis turns by {angle:.1f} deg between lines {lines[0]} "
                            f"and {lines[1]}: its {self.interp} interpolation passes near the zero vector, "
                            "which is no direction; add waypoints between them")

    def _unit_rows(self, rows: np.ndarray, names: Sequence[str]) -> np.ndarray:
        # scaled by the largest component first, so that the norm of huge components does not overflow
        scale = np.max(np.abs(rows), axis=1)
        with np.errstate(all="ignore"):
            units = rows / np.where(scale > 0, scale, 1.0)[:, None]
            norms = scale * np.linalg.norm(units, axis=1)
        bad = np.flatnonzero(~(norms > MIN_NORM))
        if bad.size:
            raise PathFileError(f"{self.source}:{self._lines[bad[0]]}: columns {','.join(names)} have norm "
                                f"{norms[bad[0]]:g}; expected a nonzero vector (it is normalised)")
        return units / np.linalg.norm(units, axis=1)[:, None]

    @classmethod
    def from_csv(cls, file: str | FilePath) -> Path:
        """Read a path file (see the module docstring for the format; :mod:`kinsmooth.path_file`).

        Raises:
            PathFileError: missing file, no header, no ``t`` column, a cell that is not a number, NaN,
                fewer than two rows, or non-monotonic ``t``.
        """
        t, values, columns, lines = read_path_file(file)
        return cls(t, values, columns, source=str(FilePath(file)), lines=lines)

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

    @property
    def has_rotation(self) -> bool:
        """Whether the path gives a full orientation (quaternion or roll, pitch, yaw)."""
        return self._rotations is not None

    def rotation(self, t: float | np.ndarray) -> np.ndarray:
        """Desired rotation matrix (3, 3) at ``t`` (n, 3, 3 for an array), world axes."""
        return self._require_rotation()(t).as_matrix()

    def angular_velocity(self, t: float | np.ndarray) -> np.ndarray:
        """Angular velocity of the desired rotation, ``d/dt``, in world axes [rad per unit of t]."""
        return self.orientation(t)[1]

    def orientation(self, t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The desired rotation at ``t`` three ways from the spline's value and rate at ``t``: its matrix
        (as :meth:`rotation`), its angular velocity (as :meth:`angular_velocity`) and its unit quaternion
        ``qx,qy,qz,qw`` (sign as the spline gives it)."""
        spline = self._require_rotation()
        rotation = spline(t)
        R = rotation.as_matrix()
        return R, np.einsum("...ij,...j->...i", R, spline(t, 1)), rotation.as_quat()

    def axis(self, t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Desired unit tool axis at ``t`` (world axes) and its derivative with respect to ``t``."""
        cols = self.index(AXIS)
        s, ds = self.value(t)[..., cols], self.derivative(t)[..., cols]
        norm = np.linalg.norm(s, axis=-1, keepdims=True)
        a = s / norm
        return a, (ds - a * np.sum(a * ds, axis=-1, keepdims=True)) / norm

    def _require_rotation(self) -> RotationSpline:
        if self._rotations is None:
            raise PathFileError(f"{self.source}: the path has no orientation columns; expected "
                                f"{','.join(QUATERNION)} or {','.join(EULER)}")
        return self._rotations

    def between(self, t_from: float, t_to: float) -> Path:
        """The same path restricted to ``[t_from, t_to]`` and traversed from ``t_from`` to ``t_to``
        (reversed when that runs against this path's order).

        The interpolants are shared, not re-fitted, so the sub-path is exactly this path on that range;
        its waypoints are the bounds and this path's waypoints strictly between them.

        Raises:
            PathFileError: ``t_from == t_to`` or a bound outside this path's parameter range.
        """
        lo, hi = sorted((float(self.t[0]), float(self.t[-1])))
        if not (lo <= t_from <= hi and lo <= t_to <= hi) or t_from == t_to:
            raise PathFileError(f"{self.source}: a sub-path needs two distinct bounds within t = {lo:g} to "
                                f"{hi:g}, got {t_from:g} to {t_to:g}")
        inside = (self.t - t_from) * (self.t - t_to) < 0
        order = np.argsort(self.t[inside] * np.sign(t_to - t_from))
        t = np.r_[t_from, self.t[inside][order], t_to]
        sub = copy.copy(self)
        sub.t = t
        sub.values = np.vstack([self.value(t_from), self.values[inside][order], self.value(t_to)])
        return sub

    def fraction(self, t: float) -> float:
        """Fraction of the path parameter range covered from the start to ``t`` (0 to 1)."""
        return covered_fraction(t, self.t_start, self.t_end)

    # -- interpolation and step size -------------------------------------------------------------
    #: ``spline`` (C2 not-a-knot cubic, the default) or ``linear`` (see :meth:`with_interpolation`).
    interp = "spline"

    def with_interpolation(self, interp: str, blend: float = DEFAULT_BLEND) -> Path:
        """This path with the positions (and tool axis) interpolated by ``interp``.

        ``spline``: the C2 not-a-knot cubic spline through the waypoints. ``linear``: straight segments
        with parabolic C1 corner blends starting ``blend`` [m] before and ending ``blend`` after each
        waypoint (at most half way along the shorter segment; :class:`kinsmooth.polyline.BlendedPolyline`).
        The orientation keeps its C2 rotation spline in both cases.

        Raises:
            OptionError: an unknown ``interp`` or a ``blend`` that is not positive.
            PathFileError: the tool axis interpolated so passes near the zero vector between two waypoints.
        """
        if interp not in INTERPOLATIONS:
            raise OptionError(f"interp must be one of {', '.join(INTERPOLATIONS)}, got '{interp}'")
        if not (np.isfinite(blend) and blend > 0):
            raise OptionError(f"blend must be a positive distance [m], got {blend:g}")
        path = copy.copy(self)
        path.interp = interp
        order = np.argsort(self.t)
        if interp == "linear":
            position = self.index([c for c in POSITION if c in self.columns])
            path._spline = BlendedPolyline(self.t[order], self.values[order], blend, position)
        else:
            path._spline = CubicSpline(self.t[order], self.values[order], axis=0)
        path._dspline = path._spline.derivative()
        path._check_axis_turns()
        return path

    def polyline_deviation(self) -> float:
        """Largest distance of the interpolated position from the waypoint polyline [m] (0 for ``t,x``)."""
        cols = self.index([c for c in POSITION if c in self.columns])
        return polyline_deviation(self.t, self.values[:, cols], lambda t: self.value(t)[..., cols])

    def speeds(self, samples: int = SPEED_SAMPLES) -> tuple[float, float]:
        """Largest end-effector speed ``|p'(t)|`` [m per unit of t] and angular speed (of the rotation or
        the tool axis) [rad per unit of t] over the path, sampled ``samples`` times per segment."""
        u = np.linspace(0.0, 1.0, samples + 1)
        ts = (self.t[:-1, None] + u * np.diff(self.t)[:, None]).ravel()
        cols = self.index([c for c in POSITION if c in self.columns])
        linear = float(np.linalg.norm(self.derivative(ts)[:, cols], axis=1).max()) if cols else 0.0
        if self.has_rotation:
            angular = float(np.linalg.norm(self.angular_velocity(ts), axis=1).max())
        elif self.has(*AXIS):
            angular = float(np.linalg.norm(self.axis(ts)[1], axis=1).max())
        else:
            angular = 0.0
        return linear, angular

    def default_step(self, max_displacement: float = DEFAULT_MAX_DISPLACEMENT,
                     max_rotation: float = DEFAULT_MAX_ROTATION) -> float:
        """The step |h| in t that moves the end-effector at most ``max_displacement`` [m] and turns it
        at most ``max_rotation`` [rad] per step, from the path's largest speeds (:meth:`speeds`); the
        whole range of t for a path that does not move; shortened to divide the range into equal steps."""
        with np.errstate(over="ignore", invalid="ignore"):  # t steps of 1e-300: checked below
            linear, angular = self.speeds()
            rates = [r for r in (linear / max_displacement, angular / max_rotation) if r > 0]
            span = abs(self.t_end - self.t_start)
            step = span / np.ceil(span * max(rates) * (1 - 1e-6)) if rates else span
        if not (np.isfinite(step) and step > 0):
            raise PathFileError(f"{self.source}: the path moves too fast in t for floating point (t from "
                                f"{self.t_start:g} to {self.t_end:g}); rescale t")
        return float(step)

    def __repr__(self) -> str:
        return (f"Path({self.source!r}, t={self.t_start:g}..{self.t_end:g}, "
                f"columns={','.join(self.columns)}, rows={len(self.t)})")


def _check_t(t: np.ndarray, source: str, lines: Sequence[int]) -> None:
    """``t`` strictly monotonic with finite steps; messages name the file lines."""
    with np.errstate(over="ignore"):
        dt = np.diff(t)
        direction = np.sign(t[-1] - t[0])
    bad = np.flatnonzero(~(dt * direction > 0)) if direction else [0]
    if len(bad):
        k = int(bad[0])
        raise PathFileError(f"{source}: column t must be strictly monotonic; it is not at lines "
                            f"{lines[k]} and {lines[k + 1]} (t = {t[k]:g}, {t[k + 1]:g})")
    if not np.all(np.isfinite(dt)):
        raise PathFileError(f"{source}: the t range {t[0]:g} to {t[-1]:g} is too wide for floating point")


def _interpolant(kind, t: np.ndarray, values, source: str):
    """A spline of ``kind`` through ``values``, refused if its coefficients are not finite numbers (values
    near the float limit, or ``t`` steps so small that the slopes overflow)."""
    try:
        with warnings.catch_warnings():  # e.g. an ill-conditioned spline system
            warnings.simplefilter("ignore")
            spline = kind(t, values, **({"axis": 0} if kind is CubicSpline else {}))
    except ValueError:
        spline = None
    poly = spline if kind is CubicSpline or spline is None else spline.interpolator
    if poly is None or not np.all(np.isfinite(poly.c)) or not _finite_between(poly, t):
        raise PathFileError(f"{source}: the path cannot be interpolated in floating point (values too large "
                            "for their t steps, or t steps too long); scale the values or t")
    return spline


def _finite_between(poly, t: np.ndarray) -> bool:
    """Whether the piecewise polynomial ``poly`` and its slope are finite at the knots ``t`` and halfway
    between them (with t steps of 1e200 its powers of t overflow, where its coefficients do not)."""
    ts = np.concatenate([t, 0.5 * t[1:] + 0.5 * t[:-1]])
    with np.errstate(all="ignore"):
        return bool(np.all(np.isfinite(poly(ts))) and np.all(np.isfinite(poly(ts, 1))))


def continuous_quaternions(quats: np.ndarray) -> np.ndarray:
    """Unit quaternions (rows) with signs flipped so that no two neighbours are more than 180 degrees
    apart as 4-vectors (non-negative dot products); the first row keeps its sign."""
    flips = np.cumprod(np.r_[1.0, np.where(np.sum(quats[1:] * quats[:-1], axis=1) < 0, -1.0, 1.0)])
    return quats * flips[:, None]


def covered_fraction(t: float | np.ndarray, t_start: float, t_end: float) -> float | np.ndarray:
    """Fraction of the parameter range ``t_start`` to ``t_end`` covered at ``t`` (0 to 1; no -0.0)."""
    fraction = (np.asarray(t, dtype=float) - t_start) / (t_end - t_start) + 0.0
    return float(fraction) if fraction.ndim == 0 else fraction


def _check_columns(columns: Sequence[str], source: str) -> None:
    """Reject unknown columns and partial groups (e.g. qx,qy,qz without qw), which would be ignored."""
    known = [c for group in COLUMN_GROUPS for c in group]
    unknown = [c for c in columns if c not in known]
    if unknown:
        raise PathFileError(f"{source}: unknown column{'s' if len(unknown) > 1 else ''} {','.join(unknown)}; "
                            f"path columns are t and {','.join(known)}")
    for group in COLUMN_GROUPS:
        present = [c for c in group if c in columns]
        if present and len(present) < len(group):
            missing = ",".join(c for c in group if c not in columns)
            raise PathFileError(f"{source}: has {','.join(present)} but not {missing}; give all of "
                                f"{','.join(group)}")

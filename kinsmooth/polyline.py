"""Straight segments between waypoints with parabolic (C1) corner blends, and deviation from a polyline.

:class:`BlendedPolyline` is the ``linear`` interpolation of :class:`kinsmooth.path.Path`: each component
moves at constant velocity ``v_i = (P_{i+1} - P_i) / (t_{i+1} - t_i)`` along segment ``i``; around each
inner waypoint ``t_i`` the velocity changes linearly from ``v_{i-1}`` to ``v_i`` over the window
``[t_i - tau_i, t_i + tau_i]`` (constant acceleration, a parabola: C1, the "linear segments with
parabolic blends" of industrial controllers). ``tau_i`` makes the blend start at most ``blend`` [m] from
the waypoint along either segment, and at most half way along the shorter one:
``tau_i = min(blend / max(|v_{i-1}|, |v_i|), min(dt_{i-1}, dt_i) / 2)`` (speeds of the position
components). The corner point moves by ``|v_i - v_{i-1}| tau_i / 4`` at ``t_i``; for two segments of
equal speed at an angle ``theta`` (90 degrees: a right-angle corner) the path passes ``blend sin(theta) / 4``
from the polyline. Outside the windows the path is on the straight segments exactly.
"""

from __future__ import annotations

import numpy as np

from .defaults import DEFAULT_BLEND

#: Samples per segment for measuring the deviation from the polyline.
DEVIATION_SAMPLES = 32


class BlendedPolyline:
    """Straight segments with parabolic corner blends through ``values`` at increasing ``t``.

    Args:
        t: strictly increasing knots.
        values: one row per knot, one column per component.
        blend: distance from a waypoint along each segment where its corner blend starts [m], > 0.
        position: indices of the position columns (their speed converts ``blend`` to ``t``).
    """

    def __init__(self, t: np.ndarray, values: np.ndarray, blend: float = DEFAULT_BLEND,
                 position: list[int] | None = None):
        if not blend > 0:
            raise ValueError(f"blend must be positive, got {blend}")
        self.t, self.values = np.asarray(t, dtype=float), np.asarray(values, dtype=float)
        dt = np.diff(self.t)
        self.velocity = np.diff(self.values, axis=0) / dt[:, None]  # per segment
        cols = list(range(self.values.shape[1])) if position is None else position
        speed = np.linalg.norm(self.velocity[:, cols], axis=1)
        fastest = np.maximum(speed[:-1], speed[1:])
        half = 0.5 * np.minimum(dt[:-1], dt[1:])
        with np.errstate(divide="ignore"):
            self.tau = np.minimum(np.where(fastest > 0, blend / fastest, np.inf), half)  # per inner knot
        self.dv = self.velocity[1:] - self.velocity[:-1]

    def _parts(self, t: np.ndarray):
        """Segment index, nearest inner knot and its local blend coordinate ``s`` for each ``t``."""
        seg = np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, len(self.t) - 2)
        inner = np.clip(np.where(t - self.t[seg] < self.t[seg + 1] - t, seg, seg + 1) - 1, 0,
                        max(len(self.tau) - 1, 0))
        return seg, inner

    def __call__(self, t: float | np.ndarray, nu: int = 0) -> np.ndarray:
        """Value (``nu`` = 0) or first derivative (``nu`` = 1) at ``t`` (rows for an array ``t``)."""
        ts = np.atleast_1d(np.asarray(t, dtype=float))
        seg, inner = self._parts(ts)
        if nu == 0:
            out = self.values[seg] + self.velocity[seg] * (ts - self.t[seg])[:, None]
        else:
            out = self.velocity[seg].copy()
        if len(self.tau):
            tau = self.tau[inner]
            s = ts - self.t[inner + 1] + tau
            inside = (s > 0) & (s < 2 * tau)
            s, tau = s[inside], tau[inside]
            right = seg[inside] == inner[inside] + 1  # on the segment after the knot: its velocity is v_i
            shape = (s * s / (4 * tau) - right * (s - tau)) if nu == 0 else (s / (2 * tau) - right)
            out[inside] += self.dv[inner[inside]] * shape[:, None]
        return out if np.ndim(t) else out[0]

    def derivative(self) -> BlendedDerivative:
        return BlendedDerivative(self)


class BlendedDerivative:
    """The first derivative of a :class:`BlendedPolyline`, callable like a spline's derivative."""

    def __init__(self, polyline: BlendedPolyline):
        self.polyline = polyline

    def __call__(self, t: float | np.ndarray) -> np.ndarray:
        return self.polyline(t, 1)


def polyline_deviation(t: np.ndarray, points: np.ndarray, curve, samples: int = DEVIATION_SAMPLES) -> float:
    """Largest distance of ``curve(t)`` from the polyline through ``points`` [units of the points].

    ``curve`` is sampled ``samples`` times per segment; each sample's distance is to the nearest of the
    segment it lies in and its two neighbours (the polyline near it).
    """
    t, points = np.asarray(t, dtype=float), np.asarray(points, dtype=float)
    n = len(t) - 1
    u = np.linspace(0.0, 1.0, samples + 1)
    worst = 0.0
    for j in range(n):
        c = np.atleast_2d(curve(t[j] + u * (t[j + 1] - t[j])))
        near = np.min([_segment_distance(c, points[k], points[k + 1])
                       for k in range(max(j - 1, 0), min(j + 2, n))], axis=0)
        worst = max(worst, float(near.max()))
    return worst


def _segment_distance(c: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance of each row of ``c`` from the segment ``a``-``b``."""
    d = b - a
    length2 = float(d @ d)
    w = np.clip((c - a) @ d / length2, 0.0, 1.0) if length2 > 0 else np.zeros(len(c))
    return np.linalg.norm(c - (a + w[:, None] * d), axis=1)

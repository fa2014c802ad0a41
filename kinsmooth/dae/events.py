"""Event location on a step's dense output: the root of a gap function, as scipy's solve_event_equation."""

from __future__ import annotations

from collections.abc import Callable

from scipy.optimize import brentq

#: Tolerance of the located event parameter ``t*`` [time units of the problem].
EVENT_XTOL = 1e-13


def locate(fun: Callable[[float], float], t0: float, t1: float) -> float:
    """Root of ``fun`` between ``t0`` (fun >= 0) and ``t1`` (fun <= 0), by Brent's method; ``t1`` when
    ``fun`` does not change sign (the crossing is then placed at the step's end)."""
    f0, f1 = fun(t0), fun(t1)
    if f0 * f1 > 0:
        return t1
    return float(brentq(fun, min(t0, t1), max(t0, t1), xtol=EVENT_XTOL))

"""The batched pattern search of the refinement: rounds of candidates around the best point so far, on any
objective that evaluates a round's candidates at once (:class:`Objective`; no robotics here).

Each round evaluates a pattern around the best point so far (along every axis, at ``L`` fractions of the
pattern's size on either side); the centre moves to the cheapest candidate, the size doubles when that one
is at the pattern's edge and shrinks by ``L`` when the centre stays the cheapest (in one dimension also when
the cheapest lies between two dearer points). In one dimension (a redundant arm with one degree of
redundancy, the shipped examples' case) the rounds aim at the minimum:

- the first round's offsets double from one to the next (:data:`EXPANSION`), so that one round brackets
  a minimum at any scale from a sixteenth to eight times the starting size (the Panda circle's lies 0.24
  away: one round where doubling the pattern took two more);
- where the cheapest candidate keeps the joint-limit margin and its neighbour falls short of that only,
  the minimum is usually where the margin is met (the paper's example): the next round's candidates close
  in on where the margin slack interpolates to zero (:data:`MARGIN_SPREAD`);
- elsewhere the next round is centred on the vertex of the parabola through the cheapest candidate and its
  neighbours, ``L`` times smaller again (the Panda circle's: 3 rounds where shrinking took 5), until a
  vertex misses; the objective is told the vertex first (:meth:`Objective.track_ahead`).

The rounds end when the size falls below ``xtol`` or the objective is flat to :data:`REFINE_FTOL` around
the centre.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

#: Candidates evaluated together in one round (in the refinement, the lanes of one batched run).
REFINE_LANES = 16
#: A round that closes in on the joint-limit margin's boundary spreads its candidates around where the
#: slack interpolates to zero, over the distance between the cheapest point and its neighbour past the
#: boundary divided by this (on either side): the slack is smooth, so the interpolation is close (the
#: paper's example: 1e-3 of that distance in the first such round).
MARGIN_SPREAD = 32.0
#: In one dimension, the first round's offsets grow by this factor from one to the next (around the
#: starting size); at most 2, so that the offset of the cheapest one is the size of its bracket.
EXPANSION = 2.0
#: The pattern search stops when its size falls below this [rad or m] ...
REFINE_XTOL = 1e-7
#: ... or when the objective is flat around the cheapest point (:func:`_flat`) to this times
#: ``max(1, |cost|)``: relative for costs above 1, absolute below.
REFINE_FTOL = 1e-7


class Objective(Protocol):
    """What the pattern search evaluates: ``objective(U, confirm)``, the values at the rows of ``U`` (a
    round's candidates; ``confirm``: at the final resolution, else screening); after each call ``slack``,
    per candidate the joint-limit margin slack (NaN: unknown); ``runs``, the evaluations so far per
    ``confirm``; ``penalty``, the value at and above which a candidate is infeasible;
    ``track_ahead(u)``: told a point likely to be the next confirmed, before the round around it."""

    slack: np.ndarray
    runs: dict
    penalty: float

    def __call__(self, U: np.ndarray, confirm: bool) -> np.ndarray: ...

    def track_ahead(self, u: np.ndarray) -> None: ...


@dataclass
class Focus:
    """A round around a point instead of the centre, in one dimension: the point (where the margin is met,
    or a parabola's vertex), the size of the plain pattern the round stands in for [rad or m], and the
    point past the margin's boundary as ``(u, value, slack)`` (``None`` for a vertex)."""

    point: np.ndarray
    plain: float
    beyond: tuple | None = None


def pattern_search(objective: Objective, centre: np.ndarray, value: float, size: float, confirm: bool,
                    rounds: int, budget: int, xtol: float, expand: bool = False
                    ) -> tuple[np.ndarray, float, float]:
    """Rounds of the batched pattern search from ``centre`` (objective ``value``) with pattern ``size``,
    at most ``rounds`` of them and ``budget`` tracked runs, until the size falls below ``xtol`` or the
    objective is flat (:func:`_flat`); returns the final centre, value and size. In one dimension, with
    ``expand`` the first round's offsets grow geometrically (:func:`_fractions`) and the next size is the
    scale at which the cheapest candidate lies, and the next round may be around a point
    (:func:`_line_focus`); in more, every round is the plain pattern."""
    d, slack, focus = len(centre), math.nan, None  # slack: the centre's margin slack
    parabolic = d == 1  # vertices tried: until one misses (the objective is no parabola there)
    for round_ in range(rounds):
        lanes = min(REFINE_LANES, budget - objective.runs[confirm]) - (focus is not None)
        L = lanes // (2 * d)
        if L < 1 or (size if focus is None else focus.plain) < xtol:  # (a round around a point: try it)
            break
        geometric = expand and round_ == 0 and d == 1
        fractions = _fractions(L, geometric)
        offsets = np.concatenate([s * np.outer(fractions, axis) for axis in np.eye(d) for s in (-1.0, 1.0)])
        at = centre if focus is None else focus.point
        U = at + size * offsets if focus is None else np.vstack([at + size * offsets, at])
        if not confirm and focus is not None and focus.beyond is None:  # a vertex: often the cheapest
            objective.track_ahead(at)  # of its round, and then of the last (the Panda circle's)
        values = objective(U, confirm)
        k = int(np.argmin(values))
        better = values[k] < value
        scale = size * fractions[k % L] if k < len(offsets) else 0.0  # the cheapest one's offset (or 0)
        if better and k < len(offsets) and k % L == L - 1:  # at the pattern's edge: look further (from a
            # round around a point: with the plain pattern it stood in for, no more vertices)
            centre, value, slack = U[k], float(values[k]), objective.slack[k]
            size = 2.0 * scale if focus is None else focus.plain
            parabolic, focus = parabolic and (focus is None or focus.beyond is not None), None
            continue
        if focus is None and better and d > 1:  # inside: the other directions may still improve
            centre, value, slack = U[k], float(values[k]), objective.slack[k]
            continue
        # the centre, or on a line a point between two dearer ones: the minimum is within size / L
        samples, sampled, slacks = _samples(centre, value, slack, U, values, objective.slack, focus)
        # a round around a point that found nothing cheaper: lying to one side of the centre, it gives way to
        # the plain pattern it stood in for (unless a round around the margin's boundary follows, which then
        # spreads over the whole bracket); one around a vertex ends the vertex rounds
        missed = focus is not None and not better
        retreat = missed and not U[:, 0].min() < centre[0] < U[:, 0].max()
        spread = missed and focus.beyond is not None
        parabolic = parabolic and not (missed and focus.beyond is None)
        if better:
            centre, value, slack = U[k], float(values[k]), objective.slack[k]
        # between the neighbours of the cheapest: a geometric round's bracket is its offset (the next
        # offset out is twice as far), the centre's its smallest offset
        size = (focus.plain if retreat else (scale if better else size * fractions[0]) if geometric
                else size / L)
        if d == 1:
            focus, size = _line_focus(samples, sampled, slacks, objective.penalty, size, L,
                                      parabolic and not geometric, spread)
        if _flat(samples, sampled, objective.penalty):
            break
    return centre, value, size


def _samples(centre: np.ndarray, value: float, slack: float, U: np.ndarray, values: np.ndarray,
             slacks: np.ndarray, focus: Focus | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The points a round's decisions read (rows), their values and margin slacks: the centre first (so
    that a tie keeps it), the round's candidates, and the point past the margin's boundary if the round
    was around it."""
    points, sampled, slacked = np.vstack([centre, U]), np.append(value, values), np.append(slack, slacks)
    if focus is not None and focus.beyond is not None:
        u, v, s = focus.beyond
        points, sampled, slacked = np.vstack([points, u]), np.append(sampled, v), np.append(slacked, s)
    return points, sampled, slacked


def _line_focus(U: np.ndarray, values: np.ndarray, slacks: np.ndarray, penalty: float, size: float, L: int,
                parabolic: bool, spread: bool = False) -> tuple[Focus | None, float]:
    """In one dimension, after a round (its points ``U``, ``values`` and margin ``slacks``), the next round
    around a point and its size, where there is one: where the margin is met (:func:`_margin_bracket`,
    :data:`MARGIN_SPREAD`; with ``spread``, after such a round whose candidates all fell short, the middle
    of the bracket and all of it), or (``parabolic``) the vertex of the parabola through the cheapest point
    and its neighbours (:func:`_vertex`), its pattern ``L`` times smaller than the plain one (``size``);
    else ``(None, size)``."""
    bracket = _margin_bracket(U, values, slacks)
    if bracket is not None:
        point, n, width = bracket
        beyond = (U[n], values[n], slacks[n])
        if spread:  # the interpolation overshot: evenly over the bracket, inside its ends
            return Focus(0.5 * (U[int(np.argmin(values))] + U[n]), size, beyond), 0.5 * width * L / (L + 1)
        return Focus(point, size, beyond), width / MARGIN_SPREAD
    vertex = _vertex(U, values, penalty) if parabolic else None
    return (None, size) if vertex is None else (Focus(vertex, size), size / L)


def _margin_bracket(U: np.ndarray, values: np.ndarray, slacks: np.ndarray
                    ) -> tuple[np.ndarray, int, float] | None:
    """In one dimension, when the cheapest of the points ``U`` (rows) keeps more than the joint-limit margin
    and its nearest neighbour on one side falls short of it (a run that reached the end, uninterrupted):
    where the margin is met between the two (their ``slacks``, :func:`_margin_slack`, interpolated
    linearly), that neighbour's row and how far it is [rad or m]; else ``None``."""
    best = int(np.argmin(values))
    offset = U[:, 0] - U[best, 0]
    if not slacks[best] > 0:
        return None
    for n in _nearest(offset, np.arange(len(U))):
        if n is not None and slacks[n] < 0:
            share = slacks[best] / (slacks[best] - slacks[n])
            return U[best] + share * (U[n] - U[best]), n, float(abs(offset[n]))
    return None


def _vertex(U: np.ndarray, values: np.ndarray, penalty: float) -> np.ndarray | None:
    """In one dimension: the vertex of the parabola through the cheapest of the points ``U`` (rows) and its
    nearest neighbours on either side, when both are feasible (``values`` below ``penalty``); else ``None``.
    It lies between the neighbours (the cheapest is in the middle, so the parabola opens upwards)."""
    best = int(np.argmin(values))
    offset = U[:, 0] - U[best, 0]
    near = _nearest(offset, np.flatnonzero(values < penalty))
    if None in near:
        return None
    (a, c), fb = offset[near], values[best]
    fa, fc = values[near]
    denominator = c * (fb - fa) - a * (fb - fc)
    if denominator == 0:  # all three equal: no parabola
        return None
    return U[best] - 0.5 * (a * a * (fb - fc) - c * c * (fb - fa)) / denominator


def _fractions(L: int, geometric: bool) -> np.ndarray:
    """Offsets of a pattern's ``L`` candidates on either side, as fractions of its size: evenly spaced up to
    1, or (``geometric``) growing by :data:`EXPANSION` from one to the next around 1 (L = 8: 1/16 to 8)."""
    if geometric:
        return EXPANSION ** (np.arange(L) - (L - 1) // 2 - (L > 1))
    return np.arange(1, L + 1) / L


def _flat(U: np.ndarray, values: np.ndarray, penalty: float) -> bool:
    """Whether the objective is flat to :data:`REFINE_FTOL` around the cheapest of the points ``U`` (rows)
    of a round (the first of equally cheap ones): along every axis it has a neighbour on either side (among
    the points that differ from it along that axis only), and the nearest ones are dearer by at most that
    much where feasible (``< penalty``; an infeasible one is left out), one at least feasible per axis. For
    an objective convex along each axis no point between them on those axes is cheaper by more than that."""
    best = int(np.argmin(values))
    offset = U - U[best]
    tol = REFINE_FTOL * max(1.0, abs(values[best]))
    for axis in range(U.shape[1]):
        line = np.flatnonzero((np.count_nonzero(offset, axis=1) == 1) & (offset[:, axis] != 0))
        near = _nearest(offset[:, axis], line)
        feasible = [values[i] for i in near if i is not None and values[i] < penalty]
        if None in near or not feasible or max(feasible) - values[best] > tol:
            return False
    return True


def _nearest(offset: np.ndarray, rows: np.ndarray) -> list[int | None]:
    """Of the ``rows`` (indices), the one with the smallest negative ``offset`` and the one with the
    smallest positive one (``None``: none on that side)."""
    sides = (rows[offset[rows] < 0], rows[offset[rows] > 0])
    return [int(side[np.argmin(np.abs(offset[side]))]) if len(side) else None for side in sides]

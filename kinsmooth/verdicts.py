"""A trial of the start search: one candidate start, its tracked run, its cost, and the paper's Eq. 15
verdict at the path-barrier intersections (:class:`Trial`, :class:`Interruption`)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .intersections import DEFAULT_EPS, Intersection, check_intersections
from .options import BarrierKind
from .records import TrackResult
from .redundancy import MIN_NORM
from .robot import Robot


@dataclass(frozen=True)
class Interruption:
    """The paper's Eq. 15 verdict that rejected a trial: it arrived in the singular configuration of a
    non-crossable path-barrier intersection.

    Attributes:
        barrier: the barrier's label (e.g. ``q2 = pi/3, q3 = -pi/3``); ``t``: the intersection's path
            parameter; ``q_s``: the barrier's singular configuration there [rad or m]; ``q_c``: the run's
            configuration there; ``distance2``: ``||q_c - q_s||^2`` [rad^2].
    """

    barrier: str
    t: float
    q_s: tuple[float, ...]
    q_c: tuple[float, ...]
    distance2: float

    def to_dict(self) -> dict:
        return {"barrier": self.barrier, "t": self.t, "q_s": list(self.q_s), "reached": True,
                "q_c": list(self.q_c), "distance2": self.distance2, "interrupted": True}


@dataclass
class Trial:
    """One candidate start and its tracked run.

    Attributes:
        index: number of the trial (0-based, in the order tracked).
        q0: start joint coordinates [rad or m].
        origin: ``sampled`` (IK candidate), ``given`` (an extra start) or ``refined``.
        run: the tracked run.
        cost: the search's cost of the run (over the part covered if it stopped early).
        interruption: the paper's Eq. 15 verdict at the first non-crossable path-barrier intersection the
            run arrived at in the barrier's singular configuration, or ``None``; an interrupted trial is
            rejected even if its run reached the end.
        redundancy: the redundancy resolution of the run (a ``--redundancy`` spec, e.g. ``min-norm``).
    """

    index: int
    q0: np.ndarray
    origin: str
    run: TrackResult
    cost: float
    interruption: Interruption | None = None
    redundancy: str = MIN_NORM

    @property
    def status(self) -> BarrierKind:
        return BarrierKind.INTERRUPTED if self.interruption else self.run.status

    @property
    def reached(self) -> bool:
        return self.run.reached and self.interruption is None

    @property
    def t_stop(self) -> float:
        """Where the trial stopped: the end of its run, or the intersection that interrupted it."""
        return self.interruption.t if self.interruption else self.run.t_stop

    @property
    def fraction(self) -> float:
        """Fraction of the path covered before the trial stopped (0 to 1)."""
        return self.run.fraction_at(self.t_stop)


def interruption(robot: Robot, run: TrackResult, intersections: Sequence[Intersection],
                 eps: float = DEFAULT_EPS) -> Interruption | None:
    """Eq. 15 for one run: the first intersection it arrives at in the singular configuration, or None."""
    for verdict in check_intersections(run, intersections, eps):
        if verdict.interrupted:
            inter = verdict.intersection
            return Interruption(inter.barrier.label(robot), inter.t, tuple(inter.q_s.tolist()),
                                tuple(verdict.q_c.tolist()), verdict.distance2)
    return None

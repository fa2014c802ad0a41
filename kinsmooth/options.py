"""What a tracked run may be asked: one frozen :class:`TrackOptions`, and one vocabulary of barrier kinds.

:class:`TrackOptions` travels unchanged from the CLI or :func:`kinsmooth.plan` through the search to
:func:`kinsmooth.tracker.track` and is stored on every result. :class:`BarrierKind` names how a run or a
trial ended; its values are the strings of ``report.json`` (``status``, ``event.kind``).
"""

from __future__ import annotations

import enum
from collections.abc import Sequence
from dataclasses import dataclass, field, fields, replace
from typing import Any

from .dae import NEWTON_TOL
from .defaults import (
    DEFAULT_LIMIT_TOL,
    DEFAULT_MIN_MARGIN,
    DEFAULT_MIN_MARGIN_PRISMATIC,
    DEFAULT_SINGULAR_TOL,
    DEFAULT_STEP,  # noqa: F401 (re-exported by the tracker)
)

#: A start farther than this from the first path point (norm of the task residual [m, rad]) is rejected.
START_TOLERANCE = 1e-2
#: A failed step is halved at most this many times before the run stops as a Newton failure.
MAX_HALVINGS = 10


class BarrierKind(str, enum.Enum):
    """How a run ended, or what it met: one name for ``TrackStatus``, ``Event.kind``, ``BarrierSet.kind``
    and ``Trial.status``."""

    REACHED = "reached"
    JOINT_LIMIT = "joint_limit"
    SINGULARITY = "singularity"
    COUPLED_SINGULARITY = "coupled_singularity"
    NEWTON_FAILURE = "newton_failure"
    COLLISION = "collision"
    #: a trial whose run reached the end but arrived in a non-crossable barrier's configuration (Eq. 15)
    INTERRUPTED = "interrupted"

    def __str__(self) -> str:
        return self.value


@dataclass(frozen=True)
class TrackOptions:
    """Options of one tracked run.

    Attributes:
        step: |h| in path-parameter units; the sign follows the path direction; ``None``: the path's
            default (:meth:`kinsmooth.path.Path.default_step`, see :meth:`for_path`).
        z_correction: re-solve ``z`` from paper Eq. 7 after each step.
        newton_tol: Newton tolerance of the DAE solver [units of q].
        start_tolerance: largest accepted ``||g(q0, t0)||`` of the start [m, rad].
        monitors: record the barrier monitors and stop on (coupled) singularities.
        singular_tol: smallest singular value below which a Jacobian counts as singular.
        limit_tol: joints this close to a limit count as held there [rad or m].
        min_margin: clearance from every limit the search's refinement keeps along the whole trajectory
            [rad]; prismatic joints use ``min_margin_prismatic`` [m]. 0 reproduces the paper's Table 6.
        max_halvings: a step whose Newton iteration fails is halved up to this many times.
        barriers: extra barriers: objects with ``kind``, ``column``, ``gap(q)`` and ``bodies(q)`` (see
            :mod:`kinsmooth.tracker`); the run stops where a gap becomes <= 0.
        self_motion: ``None`` (the paper's minimum-norm flow ``q' = J^T z``) or an object with ``name`` and
            ``__call__(q, J) -> w`` (size nv): the flow is then ``q' = J^T z + P w``, ``P`` the projector
            onto the null space of ``J`` (``w`` per unit of path progress: on a path whose ``t`` decreases
            the term's sign follows, so a descent direction ``w`` descends either way).
    """

    step: float | None = None
    z_correction: bool = True
    newton_tol: float = NEWTON_TOL
    start_tolerance: float = START_TOLERANCE
    monitors: bool = True
    singular_tol: float = DEFAULT_SINGULAR_TOL
    limit_tol: float = DEFAULT_LIMIT_TOL
    min_margin: float = DEFAULT_MIN_MARGIN
    min_margin_prismatic: float = DEFAULT_MIN_MARGIN_PRISMATIC
    max_halvings: int = MAX_HALVINGS
    barriers: tuple = field(default=(), compare=False)
    self_motion: Any = field(default=None, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "barriers", tuple(self.barriers))

    @classmethod
    def build(cls, options: TrackOptions | None = None, **overrides) -> TrackOptions:
        """``options`` (default: the defaults) with the keyword ``overrides`` that are not ``None``."""
        base = options if options is not None else cls()
        given = {k: v for k, v in overrides.items() if v is not None}
        unknown = sorted(set(given) - {f.name for f in fields(cls)})
        if unknown:
            raise TypeError(f"unknown track options: {', '.join(unknown)}")
        return replace(base, **given) if given else base

    def for_path(self, path) -> TrackOptions:
        """These options with the step resolved for ``path`` (its default step when ``step`` is ``None``)."""
        return self if self.step is not None else replace(self, step=path.default_step())

    def margins(self, angular: Sequence[bool]) -> list[float]:
        """The smallest clearance per joint: ``min_margin`` for angles, ``min_margin_prismatic`` else."""
        return [self.min_margin if a else self.min_margin_prismatic for a in angular]

    def tolerances(self) -> dict:
        """The thresholds written to ``report.json`` ``tolerances``."""
        return {"newton_tol": self.newton_tol, "start_tolerance": self.start_tolerance,
                "singular_tol": self.singular_tol if self.monitors else None,
                "limit_tol": self.limit_tol if self.monitors else None,
                "min_margin": self.min_margin, "max_halvings": self.max_halvings}

"""What a tracked run returns: plain records of its trace (:class:`TrackResult`) and of the barrier it met
(:class:`Event`); no robot, path or views on them (the presentation functions take them as arguments)."""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from .options import BarrierKind, TrackOptions
from .path import covered_fraction
from .singular import sigma_min_lower

#: How a tracked run ended (the barrier kinds; ``interrupted`` is only a trial's status).
TrackStatus = BarrierKind


@dataclass(frozen=True)
class Event:
    """Where and why a run stopped.

    Attributes:
        kind: the barrier met (``joint_limit``, ``singularity``, ``coupled_singularity``,
            ``newton_failure``, or an extra barrier's kind such as ``collision``).
        joint: name of the joint involved (``None`` if none; for a coupled singularity the first held one).
        joint_index: its index in the joint coordinates (``None`` if none).
        step: step number at which it was detected.
        t: path parameter there.
        q: joint coordinates there [rad or m].
        joints: names of every joint involved (the held joints of a coupled singularity).
        t_star: path parameter where the barrier was crossed, located within the step (``None`` if not
            located, e.g. a Newton failure).
        q_star: joint coordinates at ``t_star`` [rad or m].
        point: task coordinates the arm realises at ``t_star``.
        bodies: what an extra barrier met there (e.g. the closest pair of bodies); ``None`` for the others.
    """

    kind: BarrierKind
    joint: str | None
    joint_index: int | None
    step: int
    t: float
    q: tuple[float, ...]
    joints: tuple[str, ...] = ()
    t_star: float | None = None
    q_star: tuple[float, ...] | None = None
    point: tuple[float, ...] | None = None
    bodies: tuple[str, ...] | None = None

    def to_dict(self) -> dict:
        return {"kind": BarrierKind(self.kind).value, "joint": self.joint, "joint_index": self.joint_index,
                "step": self.step, "t": self.t, "q": list(self.q), "joints": list(self.joints),
                "t_star": self.t_star, "q_star": None if self.q_star is None else list(self.q_star),
                "point": None if self.point is None else list(self.point),
                "bodies": None if self.bodies is None else list(self.bodies)}


@dataclass
class TrackResult:
    """The trace of one tracked run, one row per accepted step (row 0 is the start): a plain record.

    Attributes:
        status: how the run ended (:func:`kinsmooth.show.text.describe` says it in words).
        solver_message: the solver's own account of a failed step (empty otherwise).
        task: the task kind (``xy``, ``xyz``, ...).
        joint_names: names of the joint coordinates; ``components``: names of the task coordinates.
        t: path parameter of each step.
        q: Pinocchio configurations (rows of size nq).
        joints: joint coordinates [rad or m], continuous joints unwrapped (rows of size nv).
        z: multipliers after each step (corrected, or the last stage); ``stage_z``: the stage ``Z_s``
            (NaN in row 0).
        achieved: task coordinates realised by the arm; ``target``: the path's point at ``t``.
        residual: ``||g(q, t)||`` after each step (row 0: at the start).
        newton_iterations: per step (0 in row 0).
        event: why it stopped early, or ``None`` if it reached the end.
        t_start, t_end_path: the path's parameter range.
        counters: solver work (``nfev``, ``njev``, ``nlu``, ``halvings``; ``nfev`` and ``njev`` count the
            problem's evaluations, not the terms it carried to a step's accepted point from the last Newton
            iterate, :meth:`kinsmooth.dae.DAEProblem.carry`).
        options: the options of the run (``tolerances`` gives the thresholds written to ``report.json``).
        task_gram: the Gram matrix ``G G^T`` of the task Jacobian per step, its lower triangle row by row
            (rows of m (m + 1) / 2; ``None`` without monitors); :attr:`sigma_min`, the smallest singular
            value of ``G`` per step, is computed from it when first read.
        limit_distance: signed distance of each joint to its nearer limit per step [rad or m].
        coupled_sigma_min: smallest singular value of the Jacobian of the joints not held at a limit
            (NaN where no joint is held).
        barrier_gaps: each extra barrier's gap per step, by its ``trajectory.csv`` column.
    """

    status: BarrierKind
    solver_message: str
    task: str
    joint_names: list[str]
    components: list[str]
    t: np.ndarray
    q: np.ndarray
    joints: np.ndarray
    z: np.ndarray
    stage_z: np.ndarray
    achieved: np.ndarray
    target: np.ndarray
    residual: np.ndarray
    newton_iterations: np.ndarray
    event: Event | None
    t_start: float
    t_end_path: float
    counters: dict = field(default_factory=dict)
    options: TrackOptions = field(default_factory=TrackOptions)
    task_gram: np.ndarray | None = None
    limit_distance: np.ndarray | None = None
    coupled_sigma_min: np.ndarray | None = None
    barrier_gaps: dict[str, np.ndarray] = field(default_factory=dict)

    @functools.cached_property
    def sigma_min(self) -> np.ndarray | None:
        """Smallest singular value of the task Jacobian per step (``None`` without monitors); computed once,
        when first read, and kept outside the fields (a copy made by ``dataclasses.replace`` computes it
        anew from its own ``task_gram``)."""
        return None if self.task_gram is None else sigma_min_lower(self.task_gram)

    @property
    def limit_margin(self) -> np.ndarray | None:
        """Smallest distance of any joint to its limits per step [rad or m]."""
        return None if self.limit_distance is None else self.limit_distance.min(axis=1)

    @property
    def smallest_margin(self) -> float:
        """Smallest distance of any joint to its limits over the whole run [rad or m]."""
        distance = self.limit_distance
        if distance is None:
            return float("nan")
        return float(np.min(distance)) if distance.size else float("inf")

    @property
    def tolerances(self) -> dict:
        """The thresholds of the run, as written to ``report.json``."""
        return self.options.tolerances()

    @property
    def reached(self) -> bool:
        """Whether the run tracked the whole path."""
        return self.status is BarrierKind.REACHED

    @property
    def steps(self) -> int:
        """Number of accepted steps."""
        return len(self.t) - 1

    @property
    def t_stop(self) -> float:
        """Path parameter of the last step."""
        return float(self.t[-1])

    @property
    def fraction(self) -> float:
        """Fraction of the path parameter range covered (1.0 when the end was reached)."""
        return self.fraction_at(self.t[-1])

    def fraction_at(self, t: float | np.ndarray) -> float | np.ndarray:
        """Fraction of the path parameter range covered from the path's start to ``t`` (0 to 1)."""
        return covered_fraction(t, self.t_start, self.t_end_path)

    @property
    def max_residual(self) -> float:
        """Largest constraint residual after an accepted step (0 if no step was taken)."""
        return float(np.max(self.residual[1:])) if self.steps else 0.0

"""The interface of a semi-explicit index-2 DAE (one point, or a stack of points: :class:`BatchDAE`)."""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np


class DAEProblem(ABC):
    """What a single-lane and a batched index-2 DAE share: ``f``, ``g``, ``g_t`` at a point (a batched
    problem: at every row of a stack), the offset ``f_0`` of a problem linear in ``z`` and the update of
    a point by a tangent displacement (both row by row for a batched problem).

    Attributes:
        n_v: size of the tangent space of ``y`` (of ``f``).
        n_z: number of algebraic variables (of ``z`` and of ``g``).
    """

    n_v: int
    n_z: int

    @abstractmethod
    def evaluate(self, t: float, y: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(f(t, y, z), g(t, y))``."""

    @abstractmethod
    def g_t(self, t: float, y: np.ndarray) -> np.ndarray:
        """Partial derivative of ``g`` with respect to ``t`` at fixed ``y``."""

    def offset(self, t: float, y: np.ndarray) -> np.ndarray | None:
        """``f_0(t, y) = f(t, y, 0)`` of a problem linear in ``z``, or ``None`` when it is zero."""
        return None

    def integrate(self, y: np.ndarray, dy: np.ndarray) -> np.ndarray:
        """Point reached from ``y`` by the tangent displacement ``dy`` (vector space: ``y + dy``)."""
        return y + dy

    def evaluated(self) -> object | None:
        """A token of the terms of the last :meth:`evaluate`, for :meth:`carry` (``None``: none kept, the
        default)."""
        return None

    def carry(self, t: float, y: np.ndarray, dy: np.ndarray, evaluations: list[tuple]) -> bool:
        """Told where a step is accepted, at ``t``: ``y`` (a point, or rows) is reached by the last Newton
        corrections ``dy`` (rows, within the Newton tolerance) from points this problem evaluated at ``t``,
        ``evaluations`` ``(token, rows, at)`` (the tokens :meth:`evaluated` gave), in order: rows ``rows``
        of ``y`` (``None``: all) from that evaluation's rows ``at`` (``None``: all of them, in order; a row
        in several: from the last). The problem may carry its terms from there to ``y`` instead of evaluating
        them anew (to first order in ``dy``: ``g`` then errs by O(|dy|^2), the Jacobians, ``f`` and ``g_t``
        by O(|dy|), so a step by O(h |dy|)); returns whether it did (default: no, the solver's next calls
        evaluate at ``y``)."""
        return False


class IndexTwoDAE(DAEProblem):
    """``y' = f(t, y, z)``, ``0 = g(t, y)`` with ``g_y f_z`` invertible.

    ``y`` may live on a manifold: velocities and Newton corrections are tangent vectors of size
    :attr:`n_v`, applied with :meth:`integrate`. ``g_y`` is the derivative along those tangent vectors.
    A problem may cache work between :meth:`evaluate` and :meth:`jacobians` at the same ``y`` object.

    Attributes:
        n_v, n_z: as :class:`DAEProblem`.
        linear_in_z: ``f(t, y, z) = f_z(t, y) z + f_0(t, y)`` exactly, ``f_0`` given by :meth:`offset`
            (then the consistent ``z`` is one linear solve).
    """

    linear_in_z: bool = False

    @abstractmethod
    def jacobians(self, t: float, y: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(f_z, g_y)``: shapes (n_v, n_z) and (n_z, n_v)."""

    def difference(self, y0: np.ndarray, y1: np.ndarray) -> np.ndarray:
        """Tangent displacement from ``y0`` to ``y1`` (vector space: ``y1 - y0``)."""
        return y1 - y0

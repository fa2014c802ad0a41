"""Butcher tableaus of the Lobatto IIIA family."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Tableau:
    """Coefficients ``A, b, c`` of an s-stage Runge-Kutta method.

    The DAE solver needs a Lobatto IIIA-type method: first row of ``A`` zero (so the first stage is the
    current point) and stiffly accurate (last row of ``A`` equal to ``b``, so the new point is the last
    stage and satisfies the constraint).
    """

    name: str
    A: np.ndarray
    b: np.ndarray
    c: np.ndarray

    def check(self) -> None:
        """Raise ValueError unless the tableau has the Lobatto IIIA structure the solver relies on."""
        if np.any(self.A[0]) or not np.allclose(self.A[-1], self.b) or self.c[0] != 0 or self.c[-1] != 1:
            raise ValueError(f"{self.name}: need a(1,j) = 0, a(s,j) = b(j), c(1) = 0 and c(s) = 1")


#: 2-stage Lobatto IIIA: the trapezoidal rule (paper Eq. 10). Order 2 in y for index-2 DAEs.
LOBATTO_IIIA_2 = Tableau("Lobatto IIIA (2 stages)", np.array([[0.0, 0.0], [0.5, 0.5]]),
                         np.array([0.5, 0.5]), np.array([0.0, 1.0]))

#: 3-stage Lobatto IIIA (Simpson-based). Order 4 in y for index-2 DAEs.
LOBATTO_IIIA_3 = Tableau("Lobatto IIIA (3 stages)",
                         np.array([[0.0, 0.0, 0.0], [5 / 24, 1 / 3, -1 / 24], [1 / 6, 2 / 3, 1 / 6]]),
                         np.array([1 / 6, 2 / 3, 1 / 6]), np.array([0.0, 0.5, 1.0]))

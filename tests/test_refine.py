"""The batched pattern search of the refinement, on objectives with a known minimiser."""

import numpy as np
import pytest

from kinsmooth.refine import REFINE_FTOL, REFINE_LANES, REFINE_XTOL, _pattern_search


class Quadratic:
    """``|u - centre|^2``, infeasible (penalised by the shortfall) beyond ``bound`` on the first axis;
    counts its evaluations as the refinement's objective counts tracked runs."""

    def __init__(self, centre, bound=np.inf, penalty=10.0):
        self.centre, self.bound, self.penalty = np.asarray(centre, dtype=float), bound, penalty
        self.runs = {True: 0, False: 0}
        self.rounds = 0

    def __call__(self, U, confirm):
        self.runs[confirm] += len(U)
        self.rounds += 1
        value = np.sum((U - self.centre) ** 2, axis=1)
        over = U[:, 0] - self.bound
        return np.where(over > 0, self.penalty + over, value)


def test_pattern_search_finds_an_interior_minimum_in_one_dimension():
    f = Quadratic([-0.0443])
    centre, value, size = _pattern_search(f, np.zeros(1), f(np.zeros((1, 1)), True)[0], 0.05, True, 20, 400,
                                          REFINE_XTOL)
    # it ends when the objective is flat to REFINE_FTOL around the centre (the minimum is 0), before the
    # pattern shrinks below REFINE_XTOL
    assert value == (centre[0] + 0.0443) ** 2 <= REFINE_FTOL and size > REFINE_XTOL
    assert f.runs[True] <= 1 + 9 * REFINE_LANES   # about eight-fold shrinking per round of 16


def test_pattern_search_stops_at_a_feasibility_boundary():
    f = Quadratic([0.3], bound=0.25)
    centre, value, _ = _pattern_search(f, np.zeros(1), 0.09, 0.05, True, 30, 1000, REFINE_XTOL)
    assert 0.25 - 1e-6 <= centre[0] <= 0.25
    assert value == pytest.approx(0.05 ** 2, abs=1e-6)


def test_pattern_search_in_two_dimensions_and_its_budget():
    f = Quadratic([0.02, -0.07])
    centre, value, _ = _pattern_search(f, np.zeros(2), float(np.sum(f.centre ** 2)), 0.05, True, 40, 2000,
                                       REFINE_XTOL)
    assert value == np.sum((centre - f.centre) ** 2) <= REFINE_FTOL  # the minimum is 0
    assert np.allclose(centre, f.centre, atol=np.sqrt(REFINE_FTOL))
    g = Quadratic([0.02, -0.07])
    _pattern_search(g, np.zeros(2), 1.0, 0.05, False, 40, 20, REFINE_XTOL)
    assert g.runs[False] <= 20 and g.runs[True] == 0

"""The batched pattern search of the refinement (kinsmooth.pattern_search), on objectives with a known
minimiser."""

import numpy as np
import pytest

from kinsmooth.pattern_search import (
    REFINE_FTOL,
    REFINE_LANES,
    REFINE_XTOL,
    _flat,
    _fractions,
    _margin_bracket,
    _vertex,
    pattern_search,
)
from kinsmooth.refine import REFINE_SIZE


class Quadratic:
    """``|u - centre|^2``, infeasible (penalised by the shortfall) beyond ``bound`` on the first axis;
    counts its evaluations as the refinement's objective counts tracked runs."""

    def __init__(self, centre, bound=np.inf, penalty=10.0):
        self.centre, self.bound, self.penalty = np.asarray(centre, dtype=float), bound, penalty
        self.runs = {True: 0, False: 0}
        self.rounds = 0
        self.ahead = []  # the points a worker would track ahead

    def track_ahead(self, u):
        self.ahead.append(np.array(u))

    def __call__(self, U, confirm):
        self.runs[confirm] += len(U)
        self.rounds += 1
        self.slack = np.full(len(U), np.nan)  # no margin slack measured
        value = np.sum((U - self.centre) ** 2, axis=1)
        over = U[:, 0] - self.bound
        return np.where(over > 0, self.penalty + over, value)


class Margin(Quadratic):
    """A quadratic whose runs fall short of the joint-limit margin beyond ``bound`` on the first axis, the
    slack (:func:`kinsmooth.refine._margin_slack`) falling smoothly through zero there, as the paper's
    example's does near its minimum."""

    def __call__(self, U, confirm):
        value = super().__call__(U, confirm)
        self.slack = 0.16 * (self.bound - U[:, 0]) + 0.5 * (self.bound - U[:, 0]) ** 2
        return value


def test_pattern_search_finds_an_interior_minimum_in_one_dimension():
    f = Quadratic([-0.0443])
    centre, value, size = pattern_search(f, np.zeros(1), f(np.zeros((1, 1)), True)[0], 0.05, True, 20, 400,
                                          REFINE_XTOL)
    # it ends when the objective is flat to REFINE_FTOL around the centre (the minimum is 0), before the
    # pattern shrinks below REFINE_XTOL
    assert value == (centre[0] + 0.0443) ** 2 <= REFINE_FTOL and size > REFINE_XTOL
    assert centre[0] == pytest.approx(-0.0443, abs=1e-4)
    assert f.runs[True] <= 1 + 9 * REFINE_LANES   # about eight-fold shrinking per round of 16
    assert f.ahead == []  # rounds at the run's step confirm themselves: nothing to track ahead


def test_pattern_search_stops_at_a_feasibility_boundary():
    f = Quadratic([0.3], bound=0.25)
    centre, value, _ = pattern_search(f, np.zeros(1), 0.09, 0.05, True, 30, 1000, REFINE_XTOL)
    assert 0.25 - 1e-6 <= centre[0] <= 0.25
    assert value == pytest.approx(0.05 ** 2, abs=1e-6)


def test_pattern_search_in_two_dimensions_and_its_budget():
    f = Quadratic([0.02, -0.07])
    centre, value, _ = pattern_search(f, np.zeros(2), float(np.sum(f.centre ** 2)), 0.05, True, 40, 2000,
                                       REFINE_XTOL)
    assert value == np.sum((centre - f.centre) ** 2) <= REFINE_FTOL  # the minimum is 0
    assert np.allclose(centre, f.centre, atol=1e-4)
    g = Quadratic([0.02, -0.07])
    pattern_search(g, np.zeros(2), 1.0, 0.05, False, 40, 20, REFINE_XTOL)
    assert g.runs[False] <= 20 and g.runs[True] == 0


def test_a_first_round_of_doubling_offsets_brackets_a_far_minimum_in_fewer_rounds():
    """The Panda circle's minimum lies about 0.24 from the start: evenly spaced rounds double the pattern
    twice to reach it, a first round whose offsets double (1/16 to 8 sizes) brackets it at once, a round
    fewer in all."""
    rounds = {}
    for expand in (False, True):
        f = Quadratic([-0.24])
        centre, value, _ = pattern_search(f, np.zeros(1), 0.24 ** 2, REFINE_SIZE, False, 20, 400,
                                           REFINE_XTOL, expand=expand)
        assert value == (centre[0] + 0.24) ** 2 <= REFINE_FTOL
        rounds[expand] = f.rounds
        # a screening round around a parabola's vertex has the vertex tracked ahead at the run's step, the
        # start the search confirms next: here the last vertex is the minimum
        assert f.ahead and np.array_equal(f.ahead[-1], centre)
    assert rounds[True] <= rounds[False] - 1
    f = Quadratic([0.3], bound=0.25)  # and it still ends at a feasibility boundary
    centre, value, _ = pattern_search(f, np.zeros(1), 0.09, REFINE_SIZE, True, 30, 1000, REFINE_XTOL,
                                       expand=True)
    assert 0.25 - 1e-6 <= centre[0] <= 0.25
    g = Quadratic([0.02, -0.07])  # and in two dimensions
    centre, value, _ = pattern_search(g, np.zeros(2), float(np.sum(g.centre ** 2)), REFINE_SIZE, True, 40,
                                       2000, REFINE_XTOL, expand=True)
    assert value <= REFINE_FTOL and np.allclose(centre, g.centre, atol=1e-4)


def test_rounds_close_in_on_the_margin_boundary_where_the_slack_crosses_zero():
    """The paper's example: the cost falls towards a start whose run meets the margin 0.044 away. Rounds
    that shrink the pattern eightfold need six rounds to come within REFINE_FTOL of it; interpolating the
    slack takes three."""
    rounds = {}
    for cls in (Quadratic, Margin):
        f = cls([0.1], bound=0.0443)  # the minimum lies past the boundary
        centre, value, _ = pattern_search(f, np.zeros(1), 0.01, REFINE_SIZE, False, 20, 400, REFINE_XTOL,
                                           expand=True)
        assert centre[0] <= 0.0443 and value - (0.0443 - 0.1) ** 2 <= REFINE_FTOL
        rounds[cls] = f.rounds
    assert rounds[Margin] <= 3 < rounds[Quadratic]


class CurvedMargin(Quadratic):
    """A quadratic whose margin slack ``slack(bound - u)`` falls through zero at ``bound`` along a curve."""

    def __init__(self, centre, bound, slack):
        super().__init__(centre, bound=bound)
        self.curve = slack

    def __call__(self, U, confirm):
        value = super().__call__(U, confirm)
        self.slack = self.curve(self.bound - U[:, 0])
        return value


@pytest.mark.parametrize("slack", [
    lambda x: 0.16 * x + 0.5 * x ** 2,  # curved: the interpolation falls short of the boundary
    lambda x: np.tanh(10 * x) ** 3,  # flat where it crosses zero: the interpolation overshoots
])
def test_rounds_at_the_margin_boundary_end_within_the_tolerance(slack):
    """Whatever the slack's shape, the search tries the point it closes in on and ends within REFINE_FTOL
    of the constrained minimum, inside the screening's ten rounds."""
    f = CurvedMargin([0.4], 0.3, slack)
    centre, value, _ = pattern_search(f, np.zeros(1), 0.16, REFINE_SIZE, False, 10, 160, REFINE_XTOL,
                                       expand=True)
    assert centre[0] <= 0.3 and value - 0.1 ** 2 <= REFINE_FTOL


def test_more_dimensions_search_with_the_plain_pattern_only():
    """The doubling first round and the rounds around a point are one-dimensional: in two the search is the
    plain pattern search, expand or not."""
    ends = []
    for expand in (False, True):
        f = Quadratic([0.02, -0.07])
        ends.append((*pattern_search(f, np.zeros(2), 0.0053, REFINE_SIZE, True, 40, 2000, REFINE_XTOL,
                                      expand=expand), f.rounds))
    assert np.array_equal(ends[0][0], ends[1][0]) and ends[0][1:] == ends[1][1:]


def test_margin_bracket_interpolates_the_slack():
    U = np.array([[0.0], [0.1], [0.2], [-0.1]])
    values, slacks = np.array([1.0, 0.5, 9.0, 2.0]), np.array([0.3, 0.1, -0.3, 0.5])
    anchor, n, width = _margin_bracket(U, values, slacks)
    assert anchor[0] == pytest.approx(0.125) and n == 2 and width == pytest.approx(0.1)
    slacks[2] = np.nan  # the neighbour past it did not reach the end: no margin to interpolate
    assert _margin_bracket(U, values, slacks) is None
    slacks[2], slacks[1] = -0.3, np.nan  # nor where the cheapest one's slack is unknown
    assert _margin_bracket(U, values, slacks) is None


class Curve(Quadratic):
    """A one-dimensional objective ``fn(u)`` (no margin slack)."""

    def __init__(self, fn):
        super().__init__([0.0])
        self.fn = fn

    def __call__(self, U, confirm):
        super().__call__(U, confirm)
        return self.fn(U[:, 0])


@pytest.mark.parametrize(("fn", "u_min", "most"), [
    (lambda u: (u - 0.3) ** 4, 0.3, 3),  # flat-bottomed: the parabolas undershoot
    (lambda u: np.cosh(3 * (u - 0.5)) - 1, 0.5, 5),
    (lambda u: -np.cos(4 * (u - 0.17)), 0.17, 4),
    (lambda u: np.where(u < -0.02, 3 * (-0.02 - u), 0.3 * (u + 0.02)), -0.02, 8),  # a kink: vertices miss
    (lambda u: np.where(u > 0.07, 5 * (u - 0.07), (u - 0.07) ** 2), 0.07, 9),
])
def test_pattern_search_on_curves_ends_within_the_tolerance_of_the_minimum(fn, u_min, most):
    f = Curve(fn)
    centre, value, _ = pattern_search(f, np.zeros(1), float(fn(np.zeros(1))[0]), REFINE_SIZE, False, 30, 600,
                                       REFINE_XTOL, expand=True)
    assert value - fn(np.array([u_min]))[0] <= REFINE_FTOL and f.rounds <= most


def test_vertex_of_the_parabola_through_the_cheapest_and_its_neighbours():
    U = np.array([[0.0], [0.3], [-0.1], [0.7], [-0.5]])  # unevenly spaced
    values = 2.0 * (U[:, 0] - 0.05) ** 2 + 1.0
    assert _vertex(U, values, 10.0)[0] == pytest.approx(0.05, abs=1e-15)
    values[2] = 11.0  # the nearest neighbour on the left is infeasible: the next one is used
    assert _vertex(U, values, 10.0)[0] == pytest.approx(0.05, abs=1e-15)
    values[[2, 4]] = 11.0  # none feasible on the left
    assert _vertex(U, values, 10.0) is None
    assert _vertex(U, np.ones(5), 10.0) is None  # flat: no parabola


def test_pattern_fractions():
    np.testing.assert_array_equal(_fractions(4, False), [0.25, 0.5, 0.75, 1.0])
    np.testing.assert_array_equal(_fractions(8, True), 2.0 ** np.arange(-4, 4))
    np.testing.assert_array_equal(_fractions(1, True), [1.0])  # one candidate a side: the size itself


class Constant(Quadratic):
    """A constant objective (a cost that is zero everywhere, e.g. no joint with limits to keep off)."""

    def __call__(self, U, confirm):
        super().__call__(U, confirm)
        return np.zeros(len(U))


@pytest.mark.parametrize("d", [1, 2])
@pytest.mark.parametrize("expand", [False, True])
def test_pattern_search_stops_after_one_round_on_a_constant_objective(d, expand):
    f = Constant(np.zeros(d))
    centre, value, _ = pattern_search(f, np.zeros(d), 0.0, 0.05, False, 10, 10 * REFINE_LANES, REFINE_XTOL,
                                       expand=expand)
    assert f.rounds == 1 and value == 0.0 and np.all(centre == 0)  # a tie keeps the centre


def test_flat_reads_the_nearest_feasible_neighbours_on_every_axis():
    """A 2-D pattern around the origin (two points on either side of both axes, at 0.1 and 0.2)."""
    U = np.vstack([np.zeros(2)] + [s * f * axis for axis in np.eye(2) for s in (-1, 1) for f in (0.1, 0.2)])
    quadratic, penalty = np.sum(U ** 2, axis=1), 10.0
    assert not _flat(U, quadratic, penalty)  # the nearest neighbours are dearer by 0.01
    assert _flat(U, 1e-9 * quadratic, penalty)  # by 1e-11: flat
    assert not _flat(U, 1e-4 * quadratic, penalty)  # by 1e-6 (the tolerance is absolute below 1)
    assert _flat(U, 1e4 * (1.0 + 1e-12 * quadratic), penalty * 1e5)  # by 1e-10 of 1e4: relative above 1
    assert _flat(U, np.zeros(len(U)), penalty)  # a tie: around the first of the cheapest, the centre
    one_side = np.where(U[:, 0] > 0, penalty + 1.0, 1e-9 * quadratic)
    assert _flat(U, one_side, penalty)  # an infeasible side is left out
    no_axis = np.where(U[:, 0] != 0, penalty + 1.0, 1e-9 * quadratic)
    assert not _flat(U, no_axis, penalty)  # nothing feasible along the first axis
    shifted = np.sum((U - [0.1, 0.0]) ** 2, axis=1) * 1e-9
    assert not _flat(U, shifted, penalty)  # around (0.1, 0) no point lies on its line along the second axis

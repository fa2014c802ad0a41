"""Cost plug-ins against closed forms."""


import numpy as np
import pytest
from conftest import PAPER_PATH

from kinsmooth import Path, track
from kinsmooth.costs import CheckpointCost, MarginCost, PathCost, StartCost, make_cost
from kinsmooth.errors import OptionError


def test_start_cost_is_eq16_at_the_first_row():
    joints = np.array([[1.0, 2.0, 3.0], [9.0, 9.0, 9.0]])
    assert StartCost([0.0, 1.0, 1.0]).evaluate(np.array([0.0, 1.0]), joints, 0.0, 1.0) == pytest.approx(6.0)


def test_checkpoint_cost_is_the_mean_over_evenly_spaced_checkpoints():
    # q(t) = t on t in [0, 1], q_N = 0: checkpoints 0, 1/4, 1/2, 3/4, 1 -> mean of t^2 = 0.375.
    t = np.linspace(0.0, 1.0, 11)
    assert CheckpointCost([0.0], 5).evaluate(t, t[:, None], 0.0, 1.0) == pytest.approx(0.375, abs=1e-14)
    # Piecewise-linear interpolation between steps: q = 2 t sampled at t = 0 and 1 only.
    two = np.array([[0.0], [2.0]])
    assert CheckpointCost([0.0], 3).evaluate(np.array([0.0, 1.0]), two, 0.0, 1.0) == pytest.approx(5 / 3)


def test_checkpoint_cost_of_an_early_stop_on_a_decreasing_path_uses_the_covered_checkpoints():
    # Path from t = 1 down to 0, run stopped at t = 0.5: checkpoints 1, 0.75, 0.5 are covered.
    t = np.linspace(1.0, 0.5, 6)
    cost = CheckpointCost([0.0], 5).evaluate(t, t[:, None], 1.0, 0.0)
    assert cost == pytest.approx((1.0 + 0.5625 + 0.25) / 3, abs=1e-14)


def test_path_cost_is_the_trapezoidal_mean():
    # Two steps: the trapezoid gives the mean of the end values, whatever the direction of t.
    joints = np.array([[1.0, 0.0], [0.0, 2.0]])
    for t in (np.array([0.0, 2.0]), np.array([3.0, 1.0])):
        assert PathCost([0.0, 0.0]).evaluate(t, joints, t[0], t[-1]) == pytest.approx(2.5)
    # q(t) = t on [0, 1]: mean of t^2 is 1/3 (trapezoid error h^2 / 6).
    t = np.linspace(0.0, 1.0, 1001)
    assert PathCost([0.0]).evaluate(t, t[:, None], 0.0, 1.0) == pytest.approx(1 / 3, abs=1e-6)


def test_margin_cost_is_minus_the_smallest_distance_to_a_limit():
    cost = MarginCost([-1.0, -2.0, -np.inf], [1.0, 2.0, np.inf])
    joints = np.array([[0.5, 0.0, 100.0], [0.2, 1.9, -50.0]])
    assert cost.evaluate(np.array([0.0, 1.0]), joints, 0.0, 1.0) == pytest.approx(-0.1)
    assert MarginCost([-np.inf], [np.inf]).evaluate(np.array([0.0]), np.zeros((1, 1)), 0.0, 1.0) == 0.0


def test_costs_of_a_tracked_run(planar3r):
    path = Path.from_csv(PAPER_PATH)
    run = track(planar3r, path, [0.7615, 0.5989, 0.2234], step=0.0005)
    q0 = np.array([0.7615, 0.5989, 0.2234])
    assert make_cost("start", planar3r, [0, 0, 0])(run) == pytest.approx(float(q0 @ q0), abs=1e-12)
    # Mid-range of [-pi/3, pi/3] is 0: the default neutral is the paper's q_N = 0.
    assert make_cost("checkpoints", planar3r)(run) == pytest.approx(
        np.mean([run.joints[k] @ run.joints[k] for k in (0, 200, 400, 600, 800)]), abs=1e-12)
    margin = np.min(np.pi / 3 - np.abs(run.joints))
    assert make_cost("margin", planar3r)(run) == pytest.approx(-margin, abs=1e-12)


@pytest.mark.parametrize("name, neutral, count, match", [
    ("nope", None, 5, "unknown cost 'nope'; choose one of start, checkpoints, path, margin"),
    ("start", [0.0, 0.0], 5, "neutral takes 3 finite numbers"),
    ("checkpoints", None, 1, "checkpoints must be an integer from 2"),
    ("checkpoints", None, 10_001, r"checkpoints must be an integer from 2 .* to 10000, got 10001"),
])
def test_make_cost_rejects_bad_options(planar3r, name, neutral, count, match):
    with pytest.raises(OptionError, match=match):
        make_cost(name, planar3r, neutral, count)

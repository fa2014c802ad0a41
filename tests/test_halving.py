"""A failed Newton step is halved, not a barrier (issue 12 item 4): on the paper's arm and path."""

from __future__ import annotations

import numpy as np
from conftest import PAPER_PATH, PLANAR3R

from kinsmooth import Path, Robot, TrackStatus, track
from kinsmooth.options import TrackOptions

START = [0.7615, 0.5989, 0.2234]  # the paper's optimised start (Table 6), on the path's first point


def test_a_step_longer_than_the_path_reaches_the_end_through_halved_steps():
    robot, path = Robot.from_urdf(PLANAR3R), Path.from_csv(PAPER_PATH)
    fine = track(robot, path, START)
    coarse = track(robot, path, START, step=5.0)
    assert coarse.reached and coarse.counters["halvings"] > 0
    assert coarse.max_residual <= 1e-9
    assert coarse.t[-1] == path.t_end and np.all(np.diff(coarse.t) < 0)  # the path runs towards smaller t
    # the same motion, up to the trapezoidal rule's O(h^2) error at the halved step
    assert np.max(np.abs(coarse.joints[-1] - fine.joints[-1])) < 2e-3
    assert fine.counters["halvings"] == 0


def test_newton_failure_only_when_the_smallest_step_fails_and_it_says_how_singular():
    robot, path = Robot.from_urdf(PLANAR3R), Path.from_csv(PAPER_PATH)
    run = track(robot, path, START, options=TrackOptions(step=5.0, max_halvings=1))
    assert run.status is TrackStatus.NEWTON_FAILURE and run.steps == 0
    assert "halved 1 times" in run.solver_message and "smallest singular value is" in run.solver_message

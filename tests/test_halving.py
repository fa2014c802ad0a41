"""A failed Newton step is halved, not a barrier (issue 12 item 4): on the paper's arm and path, and a
planar 2R arm out of its reach."""

from __future__ import annotations

import warnings

import numpy as np
from conftest import PAPER_PATH, PLANAR3R, ROOT

from kinsmooth import Path, Robot, TrackStatus, track
from kinsmooth.options import MAX_HALVINGS, TrackOptions
from kinsmooth.sampling import sample_starts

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


def test_the_halvings_between_two_grid_points_add_up_to_the_smallest_step():
    # the planar 2R arm's path runs out of its reach (r from 1.6 to 2.02, links 1 + 1) with the singular
    # monitor all but off: near the boundary each step halved anew from the last one's size, down to steps
    # of 1e-16 (57 halvings) and a zero-length one that the predictor divided by; now no step between two
    # grid points is shorter than their interval halved max_halvings times, and the run ends there
    robot = Robot.from_urdf(ROOT / "robots" / "planar2r.urdf")
    ts = np.linspace(0.0, 1.0, 21)
    r, angle = 1.6 + 0.42 * ts, 0.3 + 0.5 * ts
    path = Path(ts, np.c_[r * np.cos(angle), r * np.sin(angle)], ("x", "y"))
    for start in sample_starts(robot, path, count=2, seed=2):
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # no division by a zero step
            run = track(robot, path, start, options=TrackOptions(step=0.005, singular_tol=1e-12))
        assert run.status is TrackStatus.NEWTON_FAILURE and 0.9 < run.t[-1] < 0.96
        assert np.diff(run.t).min() >= 0.005 / 2 ** MAX_HALVINGS * (1 - 1e-9)
        assert run.counters["halvings"] <= 2 * MAX_HALVINGS

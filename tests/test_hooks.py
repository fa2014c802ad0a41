"""The two hooks of TrackOptions: extra barriers (a gap function) and a self-motion term ``q' = J^T z + P w``.

On the paper's arm and path (the end-effector runs along x = t from t = 3.3 to 2.9, so the path itself gives
an independent t* where the tool crosses a plane x = c).
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import PAPER_PATH, PLANAR3R
from scipy.optimize import brentq

from kinsmooth import Path, Robot, TrackStatus, track
from kinsmooth.errors import StartConfigurationError
from kinsmooth.options import TrackOptions
from kinsmooth.tasks import make_task

START = [0.7615, 0.5989, 0.2234]  # the paper's optimised start (Table 6)


class Plane:
    """A wall ``x = c``: gap = x_tool - c [m], > 0 on the start's side."""

    kind, column = "collision", "min_distance"

    def __init__(self, robot: Robot, c: float):
        self.robot, self.c = robot, c

    def gap(self, q: np.ndarray) -> float:
        return float(self.robot.placement(q).translation[0] - self.c)

    def bodies(self, q: np.ndarray) -> tuple[str, str]:
        return ("ee", "wall")


class Centring:
    """Gradient descent on the joint-centring potential ``|x - x_mid|^2 / 2``: ``w = -k (x - x_mid)``."""

    name = "centring"

    def __init__(self, robot: Robot, gain: float = 2.0):
        self.mid, self.gain = robot.neutral_coordinates(), gain

    def __call__(self, q: np.ndarray, J: np.ndarray) -> np.ndarray:
        return -self.gain * (q - self.mid)


@pytest.fixture(scope="module")
def arm():
    return Robot.from_urdf(PLANAR3R), Path.from_csv(PAPER_PATH)


def test_an_extra_barrier_stops_the_run_where_its_gap_crosses_zero(arm):
    robot, path = arm
    wall = Plane(robot, 3.1234)
    run = track(robot, path, START, options=TrackOptions(barriers=(wall,)))
    assert run.status is TrackStatus.COLLISION and run.event.kind == "collision"
    t_ref = brentq(lambda t: path.value(np.array([t]))[0, 0] - wall.c, 3.3, 2.9, xtol=1e-14)
    assert run.event.t_star == pytest.approx(t_ref, abs=1e-8)
    assert run.event.bodies == ("ee", "wall") and run.event.to_dict()["bodies"] == ["ee", "wall"]
    gaps = run.barrier_gaps["min_distance"]
    assert len(gaps) == len(run.t) and gaps[-1] <= 0 < gaps[-2]
    assert abs(wall.gap(robot.to_q(run.event.q_star))) < 1e-9
    # without the wall the same run goes on: the wall is the only reason it stopped
    assert track(robot, path, START).reached


def test_a_start_on_the_far_side_of_an_extra_barrier_is_rejected(arm):
    robot, path = arm
    with pytest.raises(StartConfigurationError, match="is in collision"):
        track(robot, path, START, options=TrackOptions(barriers=(Plane(robot, 3.5),)))


def test_self_motion_moves_in_the_null_space_and_leaves_z_as_the_minimum_norm_flow(arm):
    robot, path = arm
    task = make_task(robot, path)
    plain = track(robot, path, START, task=task)
    run = track(robot, path, START, task=task, options=TrackOptions(self_motion=Centring(robot)))
    assert run.reached and run.max_residual <= 1e-9
    assert np.max(np.abs(run.joints - plain.joints)) > 1e-3  # the term does move the arm (4.7e-3)
    mid = robot.neutral_coordinates()
    assert np.sum((run.joints[-1] - mid) ** 2) < np.sum((plain.joints[-1] - mid) ** 2)
    w = Centring(robot)
    for q, t, z in zip(run.q[1:], run.t[1:], run.z[1:], strict=True):
        G = task.evaluate(q, t)[1]
        Pw = w(q, G) - G.T @ np.linalg.solve(G @ G.T, G @ w(q, G))
        assert np.max(np.abs(G @ Pw)) <= 1e-12
        z_min_norm = -np.linalg.solve(G @ G.T, task.g_t(q, t))  # Eq. 7 at the same (t, q)
        assert np.max(np.abs(z - z_min_norm)) <= 1e-10

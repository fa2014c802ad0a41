"""Barrier monitors along tracked runs and the location of the crossing inside the last step.

Independent references: the paper's closed-form Jacobian (Eq. 13) for the planar 3R, numpy's SVD, and the
roots of the interpolating cubic computed with numpy's polynomial root finder.
"""

import csv
import io
from pathlib import Path as FilePath

import numpy as np
import pytest
from conftest import UR5

from kinsmooth import Path, Robot, track
from kinsmooth.show.report import trajectory_csv
from kinsmooth.show.text import describe
from kinsmooth.tasks import make_task

ROOT = FilePath(__file__).resolve().parents[1]
TABLE1_START = [0.8030, 0.7816, -0.5946]


def jacobian_eq13(x):
    c = np.cumsum(x)
    lengths = np.array([4.0, 2.0, 1.0])
    J = np.zeros((2, 3))
    for i in range(3):
        J[0, i] = -np.sum(lengths[i:] * np.sin(c[i:]))
        J[1, i] = np.sum(lengths[i:] * np.cos(c[i:]))
    return J


@pytest.fixture(scope="module")
def table1():
    robot = Robot.from_urdf(ROOT / "robots" / "planar3r.urdf")
    path = Path.from_csv(ROOT / "paths" / "paper_line.csv")
    return robot, track(robot, path, TABLE1_START, step=0.0005)


def test_monitors_match_the_closed_form_jacobian(table1):
    robot, result = table1
    for k in (0, 100, result.steps):
        x = result.joints[k]
        assert result.sigma_min[k] == pytest.approx(np.linalg.svd(jacobian_eq13(x), compute_uv=False)[-1],
                                                    rel=1e-7)
        assert result.limit_margin[k] == pytest.approx(np.min(np.pi / 3 - np.abs(x)), abs=1e-12)
    assert result.limit_margin[-1] < 0 < result.limit_margin[-2]
    assert np.isnan(result.coupled_sigma_min[0])
    rows = list(csv.DictReader(io.StringIO(trajectory_csv(result))))
    assert {"sigma_min", "limit_margin", "coupled_sigma_min"} <= set(rows[0])
    assert float(rows[100]["sigma_min"]) == pytest.approx(result.sigma_min[100], rel=1e-10)


def test_joint_limit_crossing_located_at_the_root_of_the_interpolated_motion(table1):
    robot, result = table1
    e = result.event
    assert (e.kind, e.joint_index, e.step) == ("joint_limit", 1, 314)
    assert e.t == pytest.approx(3.1430, abs=1e-9)
    # Independent root: the cubic Hermite of joint 2 between steps 313 and 314, slopes q' = J^T z (Eq. 6a).
    n = e.step - 1
    t0, t1 = result.t[n], result.t[n + 1]
    h = t1 - t0
    y0, y1 = result.joints[n, 1], result.joints[n + 1, 1]
    f0 = (jacobian_eq13(result.joints[n]).T @ result.z[n])[1]
    f1 = (jacobian_eq13(result.joints[n + 1]).T @ result.z[n + 1])[1]
    # y(s) = y0 + (s^3 - 2 s^2 + s) h f0 + (3 s^2 - 2 s^3)(y1 - y0) + (s^3 - s^2) h f1
    cubic = [h * f0 - 2 * (y1 - y0) + h * f1, -2 * h * f0 + 3 * (y1 - y0) - h * f1, h * f0, y0 - np.pi / 3]
    s = [r.real for r in np.roots(cubic) if abs(r.imag) < 1e-12 and 0 <= r.real <= 1]
    assert len(s) == 1
    assert e.t_star == pytest.approx(t0 + s[0] * h, abs=1e-6)
    assert abs(e.t_star - (t0 + s[0] * h)) < 1e-10
    assert e.q_star[1] == pytest.approx(np.pi / 3, abs=1e-12)
    assert e.point == pytest.approx([e.t_star, np.sqrt(3) * e.t_star], abs=1e-7)
    d = e.to_dict()
    assert {"kind", "joint", "step", "t", "q", "t_star", "point"} <= set(d)
    assert "t* = 3.1434" in describe(result, robot)


def planar2r():
    return Robot.from_urdf(ROOT / "robots" / "planar2r.urdf")


def test_2r_stops_at_a_located_jacobian_singularity_and_not_on_a_path_avoiding_it():
    robot = planar2r()
    start = np.array([0.0, 1.2])
    p0 = robot.placement(robot.to_q(start)).translation[:2].copy()
    ts = np.linspace(0.0, 1.0, 20)
    direction = p0 / np.linalg.norm(p0)
    outward = Path(ts, p0 + np.outer(ts, direction), ("x", "y"))       # to radius > 2: through the boundary
    result = track(robot, outward, start, step=0.0002, singular_tol=0.05)
    assert result.status.value == "singularity"
    e = result.event
    J = make_task(robot, outward).evaluate(robot.to_q(e.q_star), e.t_star)[1]
    assert np.linalg.svd(J, compute_uv=False)[-1] == pytest.approx(0.05, abs=1e-6)
    assert np.linalg.norm(e.point) < 2.0
    assert result.t[-2] <= e.t_star <= result.t[-1]
    assert "singular" in describe(result, robot)
    short = Path(ts, p0 + np.outer(0.3 * ts, direction), ("x", "y"))
    assert track(robot, short, start, step=0.001, singular_tol=0.05).reached


def test_monitors_off_still_locate_joint_limits(table1):
    robot, result = table1
    off = track(robot, Path.from_csv(ROOT / "paths" / "paper_line.csv"), TABLE1_START, step=0.0005,
                monitors=False)
    assert off.sigma_min is None and "sigma_min" not in trajectory_csv(off).splitlines()[0]
    assert off.event.t_star == pytest.approx(result.event.t_star, abs=1e-14)


def ur5():
    return Robot.from_urdf(UR5, frame="tool0")


UR5_START = np.array([0.0, -1.2, 1.5, -1.9, -1.57, 0.0])


def test_ur5_position_task_stops_at_the_stretched_arm_singularity():
    """Position task: the 3 x 6 Jacobian loses rank only at the reach boundary (arm stretched), which a
    straight line away from the shoulder crosses; the wrist singularity does not affect the position."""
    robot = ur5()
    p0 = robot.placement(robot.to_q(UR5_START)).translation.copy()
    shoulder = robot.data.oMi[2].translation.copy()
    direction = (p0 - shoulder) / np.linalg.norm(p0 - shoulder)
    ts = np.linspace(0.0, 0.6, 30)
    result = track(robot, Path(ts, p0 + np.outer(ts, direction), ("x", "y", "z")), UR5_START, step=0.0005,
                   singular_tol=0.05)
    assert result.status.value == "singularity"
    e = result.event
    J = robot.placement_and_jacobian(robot.to_q(e.q_star))[1][:3]
    assert np.linalg.svd(J, compute_uv=False)[-1] == pytest.approx(0.05, abs=1e-5)
    inside = Path(ts, p0 + np.outer(0.15 * ts, direction), ("x", "y", "z"))
    assert track(robot, inside, UR5_START, step=0.002, singular_tol=0.05).reached


def joint_line_poses(robot, x0, x1, n=40):
    """Roll-pitch-yaw pose path of the tool along the straight joint motion from x0 to x1."""
    from scipy.spatial.transform import Rotation

    ts = np.linspace(0.0, 1.0, n)
    rows = []
    for s in ts:
        placement = robot.placement(robot.to_q((1 - s) * x0 + s * x1))
        rows.append(np.r_[placement.translation, Rotation.from_matrix(placement.rotation).as_euler("xyz")])
    return Path(ts, np.array(rows), ("x", "y", "z", "roll", "pitch", "yaw"))


def test_ur5_pose_task_stops_at_the_wrist_singularity():
    """Pose task: a pose path swept by a joint motion through q5 = 0 (wrist axes 4 and 6 aligned) stops
    with a located Jacobian singularity; the same sweep kept at q5 <= -0.3 does not."""
    robot = ur5()
    through = UR5_START.copy(), UR5_START + np.array([0.2, 0.1, -0.1, 0.2, 1.57 + 0.4, 0.3])
    result = track(robot, joint_line_poses(robot, *through), through[0], task="pose", step=0.002)
    assert result.status.value == "singularity"
    assert abs(result.event.q_star[4]) < 0.05
    avoid = UR5_START.copy(), UR5_START + np.array([0.2, 0.1, -0.1, 0.2, 1.57 - 0.3, 0.3])
    assert track(robot, joint_line_poses(robot, *avoid), avoid[0], task="pose", step=0.002).reached

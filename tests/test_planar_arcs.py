"""Closed-form singular arcs of planar revolute arms against Pinocchio and against the numeric sampler.

Every closed-form configuration must be singular by Pinocchio's Jacobian and realise its point by
Pinocchio's forward kinematics; every configuration the sampler finds (grid, Brent, least squares: an
independent computation) must lie on one of the closed form's arcs. Arms: the paper's 3R, the planar 4R
and a skewed planar 3R (joint offsets off the x axis, a joint turning about -z, a continuous joint, so
2 pi shifts and folded arcs occur).
"""

from pathlib import Path as FilePath

import numpy as np
import pytest

from kinsmooth import Path, Robot
from kinsmooth.barrier_map import barrier_sets, free_box, sample_barrier
from kinsmooth.planar_arcs import revolute_axis_signs
from kinsmooth.tasks import make_task

ROOT = FilePath(__file__).resolve().parents[1]

SKEWED = """<robot name="skewed3r">
  <link name="base"/><link name="l1"/><link name="l2"/><link name="l3"/><link name="ee"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 -1"/>
    <origin xyz="0.2 -0.1 0" rpy="0 0 0.4"/><limit lower="-2.5" upper="2.0" effort="1" velocity="1"/></joint>
  <joint name="j2" type="continuous"><parent link="l1"/><child link="l2"/><axis xyz="0 0 1"/>
    <origin xyz="1.0 0.5 0" rpy="0 0 0.3"/></joint>
  <joint name="j3" type="revolute"><parent link="l2"/><child link="l3"/><axis xyz="0 0 1"/>
    <origin xyz="0.7 -0.2 0" rpy="0 0 -0.6"/><limit lower="-3.1" upper="3.1" effort="1" velocity="1"/></joint>
  <joint name="tip" type="fixed"><parent link="l3"/><child link="ee"/><origin xyz="0.4 0.3 0"/></joint>
</robot>
"""


def _xy_task(robot: Robot):
    return make_task(robot, Path([0.0, 1.0], np.zeros((2, 2)), ("x", "y")), "xy")


@pytest.fixture(scope="module", params=["planar3r", "planar4r", "skewed"])
def arm(request, tmp_path_factory):
    if request.param == "skewed":
        urdf = tmp_path_factory.mktemp("skewed") / "skewed3r.urdf"
        urdf.write_text(SKEWED)
        robot = Robot.from_urdf(urdf, frame="ee")
    else:
        robot = Robot.from_urdf(ROOT / "robots" / f"{request.param}.urdf")
    return robot, _xy_task(robot)


def _rank_ratio(robot, x, free):
    """sigma_min / sigma_max of the free columns of Pinocchio's xy Jacobian (0: rank lost)."""
    J = robot.placement_and_jacobian(robot.to_q(x))[1][:2, free]
    s = np.linalg.svd(J, compute_uv=False)
    return 0.0 if len(free) < 2 else s[-1] / s[0]


def test_a_planar_revolute_arm_is_detected_and_a_spatial_one_is_not(arm, ur5):
    robot, _ = arm
    signs = revolute_axis_signs(robot)
    assert signs is not None and set(np.abs(signs)) == {1.0}
    assert revolute_axis_signs(ur5) is None


def test_closed_form_arcs_are_singular_and_realise_their_points(arm):
    robot, task = arm
    for barrier in barrier_sets(robot):
        sample = sample_barrier(task, barrier, budget=60)
        lo, up = free_box(robot, barrier.free)
        free = list(barrier.free)
        assert np.all(sample.joints[:, free] >= lo - 1e-12) and np.all(sample.joints[:, free] <= up + 1e-12)
        for x, p in zip(sample.joints, sample.points, strict=True):
            assert _rank_ratio(robot, x, free) < 1e-9
            assert p == pytest.approx(task.achieved(robot.to_q(x)), abs=1e-12)
            for i, v in barrier.held_values(robot).items():
                assert x[i] == v


def test_the_numeric_sampler_finds_only_points_of_the_closed_form_arcs(arm):
    robot, task = arm
    checked = 0
    sets = barrier_sets(robot, max_held=1)
    for barrier in (sets[0], sets[1], sets[-1]):  # nothing held, the first and the last joint held
        free = list(barrier.free)
        exact = sample_barrier(task, barrier, budget=400)
        sampled = sample_barrier(task, barrier, budget=1500, closed_form=False)
        arcs = exact.joints[:, free[1:]]  # each arc fixes every free joint but the first
        for x in sampled.joints:
            offset = np.abs(np.angle(np.exp(1j * (arcs - x[free[1:]]))))  # modulo 2 pi (continuous j2)
            assert np.min(np.max(offset, axis=1)) < 1e-5, (barrier.label(robot), x)
        checked += len(sampled.joints)
    assert checked > 50


def test_full_stretch_of_the_skewed_arm_folds_where_its_limits_allow(tmp_path):
    """The skewed arm's continuous joint 2 reaches both the aligned and the folded value of its segment
    pair, joint 3's wide range both too: four radii |L1 +- L2 +- L3| about joint 1."""
    urdf = tmp_path / "skewed3r.urdf"
    urdf.write_text(SKEWED)
    robot = Robot.from_urdf(urdf, frame="ee")
    task = _xy_task(robot)
    jac = sample_barrier(task, barrier_sets(robot, max_held=0)[0], budget=50)
    origins = robot.joint_origins(robot.to_q(np.zeros(3)))[:, :2]
    lengths = np.linalg.norm(np.diff(origins, axis=0), axis=1)
    expected = sorted({round(abs(lengths[0] + a * lengths[1] + b * lengths[2]), 12)
                       for a in (1, -1) for b in (1, -1)})
    radii = np.linalg.norm(jac.points - origins[0], axis=1)
    assert sorted(set(np.round(radii, 9))) == pytest.approx(expected, abs=1e-9)


def test_every_singular_configuration_at_a_crossing_is_reported():
    """The planar 4R's sweep x = 0.8, y = -2.5 + 5 t meets the unit circle about the base at t = 0.38 and
    0.62 (y = -+0.6). Holding q3 = -2pi/3, two configurations put the tip there on the singular set:
    joints 2, 3, 4 all at -2pi/3 (a closed triangle: the tip on joint 2) and q2 = pi/3 (links 2 and 3 fold
    onto link 1's line): both are reported, each singular by Pinocchio's Jacobian."""
    from kinsmooth.intersections import path_intersections

    robot = Robot.from_urdf(ROOT / "robots" / "planar4r.urdf")
    task = make_task(robot, Path.from_csv(ROOT / "paths" / "planar4r_sweep.csv"))
    found = [i for i in path_intersections(task, [sample_barrier(task, b) for b in barrier_sets(robot)])
             if i.barrier.label(robot) == "q3 = -2pi/3" and abs(i.t - 0.38) < 1e-6]
    q2s = sorted(i.q_s[1] for i in found)
    assert q2s == pytest.approx([-2 * np.pi / 3, np.pi / 3], abs=1e-9)
    for i in found:
        assert i.t == pytest.approx(0.38, abs=1e-9)
        assert task.achieved(robot.to_q(i.q_s)) == pytest.approx([0.8, -0.6], abs=1e-9)
        assert _rank_ratio(robot, i.q_s, list(i.barrier.free)) < 1e-9

"""Forward kinematics and Jacobians against closed forms, finite differences and yourdfpy."""

import copy
import pickle

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy
from conftest import PLANAR3R, UR5

from kinsmooth import Robot
from kinsmooth.errors import FrameNotFound, URDFError


def paper_fk(q):
    """Paper Eq. 12."""
    a1, a12, a123 = q[0], q[0] + q[1], q[0] + q[1] + q[2]
    return np.array([4 * np.cos(a1) + 2 * np.cos(a12) + np.cos(a123),
                     4 * np.sin(a1) + 2 * np.sin(a12) + np.sin(a123)])


def paper_jacobian(q):
    """Paper Eq. 13."""
    a1, a12, a123 = q[0], q[0] + q[1], q[0] + q[1] + q[2]
    s1, s12, s123 = np.sin(a1), np.sin(a12), np.sin(a123)
    c1, c12, c123 = np.cos(a1), np.cos(a12), np.cos(a123)
    return np.array([[-4 * s1 - 2 * s12 - s123, -2 * s12 - s123, -s123],
                     [4 * c1 + 2 * c12 + c123, 2 * c12 + c123, c123]])


def random_configurations(robot, n, seed=0):
    rng = np.random.default_rng(seed)
    lo = np.where(np.isfinite(robot.lower), robot.lower, -np.pi)
    hi = np.where(np.isfinite(robot.upper), robot.upper, np.pi)
    return [robot.to_q(rng.uniform(lo, hi)) for _ in range(n)]


def fd_jacobian(robot, q, eps=1e-6):
    """Central differences of the frame position and orientation through pin.integrate."""
    J = np.zeros((6, robot.nv))
    M0 = robot.placement(q).copy()
    for k in range(robot.nv):
        dv = np.zeros(robot.nv)
        dv[k] = eps
        Mp, Mm = robot.placement(pin.integrate(robot.model, q, dv)).copy(), \
            robot.placement(pin.integrate(robot.model, q, -dv)).copy()
        J[:3, k] = (Mp.translation - Mm.translation) / (2 * eps)
        # world-aligned angular velocity: log(R(q+) R0^T) / eps
        J[3:, k] = (pin.log3(Mp.rotation @ M0.rotation.T) - pin.log3(Mm.rotation @ M0.rotation.T)) / (2 * eps)
    return J


def test_planar3r_matches_paper_eq12_and_eq13(planar3r):
    assert planar3r.frame_name == "ee" and planar3r.joint_names == ["joint1", "joint2", "joint3"]
    assert np.allclose(planar3r.lower, -np.pi / 3) and np.allclose(planar3r.upper, np.pi / 3)
    for q in random_configurations(planar3r, 20):
        M, J = planar3r.placement_and_jacobian(q)
        assert np.allclose(M.translation[:2], paper_fk(q), atol=1e-12)
        assert abs(M.translation[2]) < 1e-12
        assert np.allclose(J[:2], paper_jacobian(q), atol=1e-12)


@pytest.mark.parametrize("urdf,frame", [(PLANAR3R, "ee"), (UR5, "tool0")])
def test_jacobian_matches_finite_differences(urdf, frame):
    robot = Robot.from_urdf(urdf, frame=frame)
    for q in random_configurations(robot, 10, seed=1):
        J = robot.placement_and_jacobian(q)[1]
        assert np.allclose(J, fd_jacobian(robot, q), atol=1e-7)


def test_placements_of_a_pickled_robot_follow_its_own_data(ur5):
    """The rows' placements come from a live reference into the robot's Pinocchio data: a copy made by
    pickling (as for worker processes), a deep copy, or a robot given new data must read its own data, not
    a frozen copy of the original's."""
    Q = np.array(random_configurations(ur5, 3, seed=2))
    ur5.placements_and_jacobians(Q)  # the reference made
    renewed = copy.copy(ur5)
    renewed.data = ur5.model.createData()
    for robot in (pickle.loads(pickle.dumps(ur5)), copy.deepcopy(ur5), renewed, ur5):
        P, R, J = robot.placements_and_jacobians(Q)
        for q, Pk, Rk, Jk in zip(Q, P, R, J, strict=True):
            M, Jq = robot.placement_and_jacobian(q)
            assert np.array_equal(Pk, M.translation) and np.array_equal(Rk, M.rotation)
            assert np.array_equal(Jk, Jq)
        one = robot.placements_and_jacobians(Q[1:2])
        robot.placements_and_jacobians(Q[2:])  # the single row's arrays are its own, not views of the data
        assert np.array_equal(one[0][0], robot.placement(Q[1]).translation)
        assert np.array_equal(one[1][0], robot.placement(Q[1]).rotation)


@pytest.mark.parametrize("urdf,frame", [(PLANAR3R, "ee"), (UR5, "tool0")])
def test_fk_matches_yourdfpy(urdf, frame):
    robot = Robot.from_urdf(urdf, frame=frame)
    other = yourdfpy.URDF.load(str(urdf), load_meshes=False, build_collision_scene_graph=False,
                               load_collision_meshes=False)
    for q in random_configurations(robot, 10, seed=2):
        other.update_cfg(dict(zip(robot.joint_names, robot.coordinates(q), strict=True)))
        T = other.get_transform(frame_to=frame, frame_from=other.base_link)
        M = robot.placement(q)
        assert np.allclose(M.translation, T[:3, 3], atol=1e-9)
        assert np.allclose(M.rotation, T[:3, :3], atol=1e-9)


def test_default_frame_is_the_tip_of_the_chain(ur5):
    assert Robot.from_urdf(UR5).frame_name == "tool0"
    assert ur5.nv == 6 and ur5.joint_names[0] == "shoulder_pan_joint"


def test_unknown_frame_lists_the_frames():
    with pytest.raises(FrameNotFound) as err:
        Robot.from_urdf(PLANAR3R, frame="tool")
    assert "ee" in err.value.frames and "link2" in str(err.value)


def test_malformed_urdf_names_line(tmp_path):
    bad = tmp_path / "bad.urdf"
    bad.write_text('<robot name="x">\n  <link name="a">\n</robot>\n')
    with pytest.raises(URDFError, match=r"bad.urdf:3:\d+: malformed URDF"):
        Robot.from_urdf(bad)
    with pytest.raises(URDFError, match="no such URDF"):
        Robot.from_urdf(tmp_path / "missing.urdf")


def test_quaternions_of_rotations_are_scipys_in_every_branch():
    from scipy.spatial.transform import Rotation

    from kinsmooth.kinematics import quaternions

    rng = np.random.default_rng(4)
    axes = rng.normal(size=(400, 3))
    # angles near 0 (the trace is largest) and near pi about each axis (a diagonal entry is)
    angles = np.r_[rng.uniform(0, 0.5, 100), np.pi - rng.uniform(0, 0.1, 300)]
    R = Rotation.from_rotvec(axes / np.linalg.norm(axes, axis=1)[:, None] * angles[:, None]).as_matrix()
    R[100:200] = Rotation.from_rotvec(np.c_[np.pi - angles[100:200], 0 * angles[100:200], 0 * angles[100:200]]
                                      ).as_matrix()
    q = quaternions(R)
    assert np.array_equal(q, Rotation.from_matrix(R).as_quat())
    assert set(np.argmax(np.abs(q), axis=1)) == {0, 1, 2, 3}  # each of the four formulas taken

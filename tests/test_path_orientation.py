"""Paths with orientation: quaternions (sign flips), roll/pitch/yaw, tool axes; errors name file and line."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from kinsmooth.errors import PathFileError
from kinsmooth.path import Path
from kinsmooth.registry import load_robot
from kinsmooth.tasks import make_task


def write(tmp_path, header, rows, name="p.csv"):
    file = tmp_path / name
    file.write_text(header + "\n" + "\n".join(",".join(str(v) for v in r) for r in rows) + "\n")
    return file


def skew_vector(W):
    return np.array([W[2, 1], W[0, 2], W[1, 0]])


def test_quaternion_sign_flips_and_scale_are_undone(tmp_path):
    t = np.linspace(0, 1, 6)
    rotations = Rotation.from_rotvec(np.c_[0.5 * t, 0.2 * t, 1.5 * t])
    quats = rotations.as_quat() * np.array([1, -1, 2, -1, 1, -0.5])[:, None]  # flipped and scaled rows
    path = Path.from_csv(write(tmp_path, "t,x,y,z,qx,qy,qz,qw", np.c_[t, 0 * t, t, 0 * t, quats]))
    np.testing.assert_allclose(path.rotation(t), rotations.as_matrix(), atol=1e-12)
    # between waypoints the interpolation stays close to the true slow rotation (no long way round)
    mid = (t[1:] + t[:-1]) / 2
    angles = (Rotation.from_matrix(path.rotation(mid)).inv()
              * Rotation.from_rotvec(np.c_[0.5 * mid, 0.2 * mid, 1.5 * mid])).magnitude()
    assert np.max(angles) < 1e-3


def test_angular_velocity_is_in_world_axes(tmp_path):
    t = np.linspace(0, 2, 9)
    rotations = Rotation.from_euler("xyz", np.c_[np.sin(t), 0.3 * t, t**2 / 4])
    path = Path(t, np.c_[t, t, t, rotations.as_quat()], ["x", "y", "z", "qx", "qy", "qz", "qw"])
    h, s = 1e-6, 0.77
    dR = (path.rotation(s + h) - path.rotation(s - h)) / (2 * h)
    np.testing.assert_allclose(path.angular_velocity(s), skew_vector(dR @ path.rotation(s).T), atol=1e-8)


def test_roll_pitch_yaw_is_the_urdf_convention():
    t = np.array([0.0, 1.0, 2.0])
    rpy = np.c_[0.1 * t, -0.2 * t, 0.7 * t]
    path = Path(t, np.c_[t, t, t, rpy], ["x", "y", "z", "roll", "pitch", "yaw"])
    r, p, y = rpy[2]
    Rx = np.array([[1, 0, 0], [0, np.cos(r), -np.sin(r)], [0, np.sin(r), np.cos(r)]])
    Ry = np.array([[np.cos(p), 0, np.sin(p)], [0, 1, 0], [-np.sin(p), 0, np.cos(p)]])
    Rz = np.array([[np.cos(y), -np.sin(y), 0], [np.sin(y), np.cos(y), 0], [0, 0, 1]])
    np.testing.assert_allclose(path.rotation(2.0), Rz @ Ry @ Rx, atol=1e-12)


def test_tool_axis_is_unit_with_its_derivative():
    t = np.linspace(0, 1, 5)
    path = Path(t, np.c_[t, t, t, 2 * np.sin(t), 0 * t, -2 * np.cos(t)], ["x", "y", "z", "ax", "ay", "az"])
    a, da = path.axis(0.37)
    assert abs(np.linalg.norm(a) - 1) < 1e-15
    h = 1e-6
    np.testing.assert_allclose(da, (path.axis(0.37 + h)[0] - path.axis(0.37 - h)[0]) / (2 * h), atol=1e-8)
    np.testing.assert_allclose(a, [np.sin(0.37), 0, -np.cos(0.37)], atol=1e-4)


@pytest.mark.parametrize("cells, message", [
    ("0,0,0,0", "p.csv:3: columns qx,qy,qz,qw have norm 0; expected a nonzero vector"),
    ("nan,0,0,1", "p.csv:3: column 'qx' is not finite: 'nan'"),
])
def test_bad_quaternion_names_file_and_line(tmp_path, cells, message):
    file = tmp_path / "p.csv"
    file.write_text(f"t,x,y,z,qx,qy,qz,qw\n0,0,0,0,0,0,0,1\n1,1,0,0,{cells}\n")
    with pytest.raises(PathFileError, match=message):
        Path.from_csv(file)


def test_zero_axis_and_double_orientation_are_rejected(tmp_path):
    with pytest.raises(PathFileError, match=r"p.csv:3: columns ax,ay,az have norm 0"):
        Path.from_csv(write(tmp_path, "t,x,y,z,ax,ay,az", [[0, 0, 0, 0, 0, 0, 1], [1, 1, 0, 0, 0, 0, 0]]))
    with pytest.raises(PathFileError, match="give the orientation once"):
        Path.from_csv(write(tmp_path, "t,x,y,z,qx,qy,qz,qw,roll,pitch,yaw",
                            [[0, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0], [1, 1, 0, 0, 0, 0, 0, 1, 0, 0, 0]]))


def test_task_needing_missing_columns(tmp_path):
    file = write(tmp_path, "t,x,y,z", [[0, 0.4, 0, 0.3], [1, 0.5, 0, 0.3]])
    robot = load_robot("ur5")
    with pytest.raises(PathFileError, match=r"p.csv: task 'pose' needs path columns x,y,z with qx,qy,qz,qw "
                                            r"or roll,pitch,yaw; the path has x,y,z \(missing qx,qy,qz,qw\)"):
        make_task(robot, Path.from_csv(file), "pose")
    with pytest.raises(PathFileError, match=r"task 'axis' needs path columns x,y,z,ax,ay,az"):
        make_task(robot, Path.from_csv(file), "axis")


def test_axis_sweeping_over_every_world_axis_is_rejected():
    t = np.linspace(0, 1, 4)
    axes = [[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 0, 0]]
    path = Path(t, np.c_[t, t, t, axes], ["x", "y", "z", "ax", "ay", "az"])
    with pytest.raises(PathFileError, match="the tool axis sweeps too widely"):
        make_task(load_robot("ur5"), path, "axis")


def test_decreasing_t_with_orientation():
    t = np.linspace(1, 0, 6)
    rotations = Rotation.from_rotvec(np.c_[0.5 * t, 0.2 * t, 1.5 * t])
    path = Path(t, np.c_[t, t, t, rotations.as_quat()], ["x", "y", "z", "qx", "qy", "qz", "qw"])
    h, s = 1e-6, 0.41
    dR = (path.rotation(s + h) - path.rotation(s - h)) / (2 * h)
    np.testing.assert_allclose(path.angular_velocity(s), skew_vector(dR @ path.rotation(s).T), atol=1e-8)
    np.testing.assert_allclose(path.rotation(t), rotations.as_matrix(), atol=1e-12)

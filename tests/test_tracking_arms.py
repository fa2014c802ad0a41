"""Tracking real arms: UR5 pose and axis tasks, Panda pose and xyz, Kinova crossing the +-pi seam."""

from __future__ import annotations

from pathlib import Path as FilePath

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from kinsmooth.cli import main
from kinsmooth.path import Path
from kinsmooth.search import inverse_kinematics, sample_starts, search
from kinsmooth.tasks import make_task
from kinsmooth.tracker import track

PATHS = FilePath(__file__).resolve().parent.parent / "paths"


def largest_jump_and_bound(result, task):
    """Largest per-step joint change [rad], and h times the largest joint rate q' = G^T z of its step."""
    step = abs(result.t[1] - result.t[0])
    rates = np.array([np.abs(task.evaluate(q, t)[1].T @ z).max()
                      for q, t, z in zip(result.q, result.t, result.z, strict=True)])
    jumps = np.abs(np.diff(result.joints, axis=0)).max(axis=1)
    k = int(np.argmax(jumps))
    return jumps[k], step * max(rates[k], rates[k + 1])


def physical(branch):
    """Joint angles wrapped to (-pi, pi]: the same arm posture whatever the 2 pi turns."""
    return tuple(np.round(np.angle(np.exp(1j * np.asarray(branch))), 4))


def test_ur5_pose_on_the_weld_seam(robots):
    robot = robots("ur5")
    path = Path.from_csv(PATHS / "ur5_weld_seam.csv")
    task = make_task(robot, path, "pose")
    starts = sample_starts(robot, path, task, count=6)
    assert len({physical(b) for b in starts}) >= 4  # distinct IK branches (the UR5 has 8 for this pose)
    # closed form of the seam: along +y at x = 0.45, z = 0.25, torch orientation fixed
    R_d = (Rotation.from_euler("x", np.pi) * Rotation.from_euler("x", np.deg2rad(15))).as_matrix()
    reached = 0
    for start in starts:
        result = track(robot, path, start, task=task)
        assert result.max_residual < 1e-8
        placements = [robot.placement(q) for q in result.q]
        p_d = np.c_[0.45 + 0 * result.t, -0.15 + 0.3 * result.t, 0.25 + 0 * result.t]
        position_error = max(np.linalg.norm(m.translation - p) for m, p in zip(placements, p_d, strict=True))
        angle_error = max(Rotation.from_matrix(R_d.T @ m.rotation).magnitude() for m in placements)
        assert max(position_error, angle_error) < 1e-8
        if result.reached:
            reached += 1
            assert all(robot.limit_violation(q) is None for q in result.q)
            jump, bound = largest_jump_and_bound(result, task)
            assert jump <= 1.01 * bound, (jump, bound)
    assert reached >= 2


def test_ur5_pose_search_on_the_weld_seam(robots):
    robot = robots("ur5")
    path = Path.from_csv(PATHS / "ur5_weld_seam.csv")
    result = search(robot, path, task="pose", candidates=8, refine_evaluations=0, step=0.002)
    assert len({physical(tr.q0) for tr in result.trials}) >= 4  # distinct IK branches, each tracked
    assert all(tr.run.max_residual < 1e-8 for tr in result.trials)
    run = result.chosen.run
    assert run.reached and all(robot.limit_violation(q) is None for q in run.q)
    jump, bound = largest_jump_and_bound(run, make_task(robot, path, "pose"))
    assert jump <= 1.01 * bound, (jump, bound)


@pytest.mark.parametrize("kind, redundancy", [("pose", 1), ("xyz", 4)])
def test_panda_on_the_circle(robots, kind, redundancy):
    robot = robots("panda")
    path = Path.from_csv(PATHS / "panda_circle.csv")
    task = make_task(robot, path, kind)
    assert robot.nv - task.dim == redundancy
    results = (track(robot, path, s, task=task) for s in sample_starts(robot, path, task, count=12))
    result = next(r for r in results if r.reached)
    assert result.max_residual < 1e-8
    achieved = np.array([robot.placement(q).translation for q in result.q])
    radius = np.linalg.norm(achieved[:, :2] - [0.5, 0.0], axis=1)
    np.testing.assert_allclose(radius, 0.1, atol=1e-5)  # cubic spline through 37 points of the circle
    if kind == "pose":
        down = np.array([robot.placement(q).rotation[:, 2] for q in result.q])
        np.testing.assert_allclose(down, np.tile([0, 0, -1], (len(down), 1)), atol=1e-8)


def test_ur5_axis_task_leaves_the_spin_free(robots):
    robot = robots("ur5")
    path = Path.from_csv(PATHS / "ur5_tool_axis.csv")
    task = make_task(robot, path, "axis")
    assert robot.nv - task.dim == 1
    start = next(b for b in sample_starts(robot, path, task, count=8) if abs(b[5]) < 2 * np.pi - 1)
    # spinning the tool about its axis at the first point gives a continuum of starts on the path
    spins = []
    for spin in (-0.6, 0.0, 0.6):
        seed = start + spin * np.eye(6)[5]
        x, residual = inverse_kinematics(robot, task, path.t_start, seed)
        assert residual < 1e-11
        spins.append(robot.placement(robot.to_q(x)).rotation[:, 0])
        result = track(robot, path, x, task=task)
        assert result.reached and result.max_residual < 1e-8
        tool = np.array([robot.placement(q).rotation[:, 2] for q in result.q])
        np.testing.assert_allclose(tool, path.axis(result.t)[0], atol=1e-8)
    angles = [np.arccos(np.clip(spins[0] @ x, -1, 1)) for x in spins[1:]]
    assert min(angles) > 0.5  # distinct spins of the tool about its axis


def test_kinova_crosses_the_pi_seam_without_a_jump(robots, tmp_path):
    robot = robots("kinova")
    t = np.linspace(0, 1, 13)
    azimuth = np.deg2rad(30 + 90 * t)
    path_file = tmp_path / "arc.csv"
    rows = np.c_[t, 0.45 * np.cos(azimuth), 0.45 * np.sin(azimuth), 0.4 + 0 * t]
    path_file.write_text("t,x,y,z\n" + "\n".join(",".join(f"{v:.12g}" for v in r) for r in rows) + "\n")
    task = make_task(robot, Path.from_csv(path_file), "xyz")
    start, residual = inverse_kinematics(robot, task, 0.0, [0.88, 1.22, 0.54, -2.85, 5.28, 2.59])
    assert residual < 1e-11
    out = tmp_path / "out"
    code = main(["--robot", "kinova", "--path", str(path_file),
                 "--start=" + ",".join(f"{v:.15g}" for v in start), "--out", str(out), "--quiet"])
    assert code == 0
    table = np.genfromtxt(out / "trajectory.csv", delimiter=",", names=True)
    joint4 = table["j2s6s200_joint_4"]
    assert joint4.min() < -np.pi < joint4.max()  # the continuous joint 4 passes -pi ...
    assert np.abs(np.diff(joint4)).max() < 1e-3  # ... without a 2 pi jump in the output


def test_ur5_axis_search_picks_among_spins(robots):
    robot = robots("ur5")
    path = Path.from_csv(PATHS / "ur5_tool_axis.csv")
    result = search(robot, path, task="axis", candidates=4, refine_evaluations=6, step=0.002)
    a_d, p_d = path.axis(path.t_start)[0], path.value(path.t_start)[:3]
    starts = [tr.q0 for tr in result.trials] + [result.chosen.q0]
    rotations = [robot.placement(robot.to_q(x)).rotation for x in starts]
    for x, R in zip(starts, rotations, strict=True):  # every start holds position and tool axis ...
        np.testing.assert_allclose(robot.placement(robot.to_q(x)).translation, p_d, atol=1e-8)
        np.testing.assert_allclose(R[:, 2], a_d, atol=1e-8)
    ref = rotations[0][:, 0]  # ... and they differ by the spin about it
    spins = [np.arctan2(np.cross(ref, R[:, 0]) @ a_d, ref @ R[:, 0]) for R in rotations]
    assert np.ptp(spins[:-1]) > np.pi / 2
    assert result.refinement.dim == 1  # the refinement moves along the one-dimensional spin manifold
    assert result.chosen.reached and result.chosen.cost <= result.best.cost

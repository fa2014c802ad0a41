"""Task residuals: Jacobians against finite differences through ``pinocchio.integrate``, ``g_t`` against
finite differences in ``t``, for every registry arm and every task kind."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import random_coordinates
from scipy.spatial.transform import Rotation

from kinsmooth.errors import OptionError
from kinsmooth.flow import TaskPoint
from kinsmooth.kinematics import FrameKinematics
from kinsmooth.path import Path
from kinsmooth.registry import load_robot, registry
from kinsmooth.tasks import make_task
from kinsmooth.tracker import track

EPS = 1e-6


def moving_path(robot, q) -> Path:
    """A path through the pose at ``q`` whose position, rotation and tool axis all vary with t."""
    placement = robot.placement(q)
    t = np.linspace(-1.0, 1.0, 9)
    position = placement.translation + 0.05 * np.c_[np.sin(t), t**2, t]
    rotation = Rotation.from_matrix(placement.rotation) * Rotation.from_rotvec(np.c_[0.3 * t, 0.2 * t**2,
                                                                                      -0.4 * t])
    axis = rotation.apply([0.1, -0.2, 1.0])
    return Path(t, np.hstack([position, rotation.as_quat(), axis]),
                ["x", "y", "z", "qx", "qy", "qz", "qw", "ax", "ay", "az"])


@pytest.mark.parametrize("kind", ["xyz", "pose", "axis"])
@pytest.mark.parametrize("name", list(registry()))
def test_jacobian_and_g_t_by_finite_differences(name, kind, robots):
    check_derivatives(robots(name), kind)


@pytest.mark.parametrize("kind", ["xyz", "pose", "axis"])
def test_derivatives_with_a_prismatic_joint(kind):
    check_derivatives(load_robot("panda", frame="panda_leftfinger"), kind)


#: Coordinates each task holds.
TASK_DIMS = {"xyz": 3, "pose": 6, "axis": 5}


def check_derivatives(robot, kind):
    """G against central differences through pinocchio.integrate, g_t against differences in t."""
    rng = np.random.default_rng(3)
    q0 = robot.to_q(random_coordinates(robot, rng))
    if TASK_DIMS[kind] > robot.nv:  # singular at every configuration: refused
        with pytest.raises(OptionError, match=f"task '{kind}' holds {TASK_DIMS[kind]} coordinates but the "
                                              f"arm has {robot.nv} joints"):
            make_task(robot, moving_path(robot, q0), kind)
        return
    task = make_task(robot, moving_path(robot, q0), kind)
    q = pin.integrate(robot.model, q0, 0.1 * rng.normal(size=robot.nv))  # off the path: g != 0
    t = 0.3
    g, G = task.evaluate(q, t)
    assert G.shape == (task.dim, robot.nv) and np.linalg.norm(g) > 1e-3
    fd = np.column_stack([
        (task.evaluate(pin.integrate(robot.model, q, EPS * e), t)[0]
         - task.evaluate(pin.integrate(robot.model, q, -EPS * e), t)[0]) / (2 * EPS)
        for e in np.eye(robot.nv)])
    np.testing.assert_allclose(G, fd, atol=1e-7)
    fd_t = (task.evaluate(q, t + EPS)[0] - task.evaluate(q, t - EPS)[0]) / (2 * EPS)
    np.testing.assert_allclose(task.g_t(q, t), fd_t, atol=1e-7)


def test_pose_residual_is_the_rotation_angle(robots):
    robot = robots("ur5")
    q = robot.to_q([0.3, -1.2, 1.4, -1.7, -1.5, 0.2])
    path = moving_path(robot, q)
    task = make_task(robot, path, "pose")
    t = 0.4
    g = task.evaluate(q, t)[0]
    # closed form: the path's rotation at t is R(q) * exp([0.3 t, 0.2 t^2, -0.4 t]) up to spline error
    angle = np.linalg.norm([0.3 * t, 0.2 * t**2, -0.4 * t])
    assert abs(np.linalg.norm(g[3:]) - angle) < 1e-3
    assert np.linalg.norm(g[:3] - (robot.placement(q).translation - path.value(t)[:3])) < 1e-15


def test_pose_tracking_terms_agree_with_log3_near_the_path_and_are_their_own_jacobian(robots):
    # a batched run takes sin(theta) u in place of log3: the same g, G, g_t to second order in theta
    robot = robots("panda")
    rng = np.random.default_rng(5)
    q0 = robot.to_q(random_coordinates(robot, rng))
    task, t = make_task(robot, moving_path(robot, q0), "pose"), 0.0  # at t = 0 the path passes through q0
    target = task.target(t)
    for theta, tol in ((1e-9, 1e-15), (1e-4, 1e-7)):
        Q = np.array([pin.integrate(robot.model, q0, v) for v in theta * rng.normal(size=(4, 7))])
        kin = FrameKinematics.of(robot, Q)
        for a, b in zip(task.terms(kin, target), task.tracking_terms(kin, target), strict=True):
            np.testing.assert_allclose(b, a, rtol=0, atol=tol)
    g, G, _ = task.tracking_terms(FrameKinematics.of(robot, Q), target)  # its G: its g's Jacobian
    fd = np.stack([(task.tracking_terms(FrameKinematics.of(robot, np.array(
        [pin.integrate(robot.model, q, EPS * e) for q in Q])), target)[0]
        - task.tracking_terms(FrameKinematics.of(robot, np.array(
            [pin.integrate(robot.model, q, -EPS * e) for q in Q])), target)[0]) / (2 * EPS)
        for e in np.eye(robot.nv)], axis=2)
    np.testing.assert_allclose(G, fd, atol=1e-7)
    stacked = task.tracking_terms(FrameKinematics.of(robot, Q), target)  # a row's values: the same alone
    for k in range(len(Q)):
        alone = task.tracking_terms(FrameKinematics.of(robot, Q[k:k + 1]), target)
        assert all(np.array_equal(a[k:k + 1], b) for a, b in zip(stacked, alone, strict=True))


@pytest.mark.parametrize("kind", ["xyz", "pose", "axis"])
@pytest.mark.parametrize("name", ["panda", "ur5"])
def test_terms_carried_to_a_nearby_point_are_its_terms_to_second_order(name, kind, robots):
    # a step's accepted point takes the terms of the last Newton iterate carried by its last correction:
    # g and the poses to O(|dq|^2) (measured: the error falls 100x when dq does 10x), G and g_t to O(|dq|)
    robot = robots(name)
    rng = np.random.default_rng(7)
    q0 = robot.to_q(random_coordinates(robot, rng))
    task, t = make_task(robot, moving_path(robot, q0), kind), 0.3
    Q = np.array([pin.integrate(robot.model, q0, v) for v in 0.1 * rng.normal(size=(3, robot.nv))])
    here = TaskPoint(task, t, Q, stacked=True)
    direction = rng.normal(size=(3, robot.nv))
    errors = []
    for size in (1e-4, 1e-5):
        dQ = size * direction
        Y = np.array([pin.integrate(robot.model, q, d) for q, d in zip(Q, dQ, strict=True)])
        carried = TaskPoint.carried(t, Y, dQ, [(here, None, None)])
        fresh = TaskPoint(task, t, Y, stacked=True)
        assert carried.Y is Y and np.array_equal(carried.kin.q, Y)
        np.testing.assert_allclose(carried.G, fresh.G, atol=10 * size)
        np.testing.assert_allclose(carried.g_t, fresh.g_t, atol=10 * size)
        errors.append([np.abs(a - b).max() for a, b in ((carried.g, fresh.g), (carried.kin.p, fresh.kin.p),
                                                         (carried.kin.R, fresh.kin.R))])
    orders = np.log10(np.array(errors[0]) / np.array(errors[1]))
    assert np.all(orders > 1.9) and np.all(np.array(errors[1]) < 1e-9), (errors, orders)
    # rows carried from several evaluations: each from the last it is in, as carried alone
    first, second = TaskPoint(task, t, Q, stacked=True), TaskPoint(task, t, Q[[2, 0]] + 1e-3, stacked=True)
    dQ = 1e-6 * direction
    both = TaskPoint.carried(t, Q, dQ, [(first, None, None), (second, np.array([2, 0]), None)])
    for k, (point, at) in enumerate(((second, 1), (first, 1), (second, 0))):
        alone = TaskPoint.carried(t, Q[k:k + 1], dQ[k:k + 1], [(point, np.array([0]), np.array([at]))])
        assert np.array_equal(both.g[k], alone.g[0]) and np.array_equal(both.kin.R[k], alone.kin.R[0])
    assert not np.array_equal(both.g[0], TaskPoint.carried(t, Q, dQ, [(first, None, None)]).g[0])


def test_axis_error_is_zero_only_on_the_desired_axis(robots):
    robot = robots("ur5")
    q = robot.to_q([0.3, -1.2, 1.4, -1.7, -1.5, 0.2])
    R = robot.placement(q).rotation
    t = np.array([0.0, 1.0])
    # theta from the desired axis: |g| = 2 tan(theta / 2); reversed (theta = pi): infinite
    for theta in (0.0, 0.3, np.pi - 0.1, np.pi):
        desired = Rotation.from_rotvec(theta * R[:, 0]).apply(R[:, 2])
        rows = np.tile(np.r_[robot.placement(q).translation, desired], (2, 1))
        task = make_task(robot, Path(t, rows, ["x", "y", "z", "ax", "ay", "az"]), "axis")
        with np.errstate(invalid="ignore"):
            g = task.evaluate(q, 0.5)[0]
        np.testing.assert_allclose(np.linalg.norm(g), 2 * np.tan(theta / 2) if theta < np.pi else np.inf,
                                   rtol=1e-9, atol=1e-12)
    # spinning the tool about its axis leaves the axis error at zero: the spin is redundancy
    task = make_task(robot, Path(t, np.tile(np.r_[robot.placement(q).translation, R[:, 2]], (2, 1)),
                                 ["x", "y", "z", "ax", "ay", "az"]), "axis")
    spun = robot.to_q(robot.coordinates(q) + 0.7 * np.eye(6)[5])  # wrist 3 turns about tool0 z
    assert np.linalg.norm(task.evaluate(spun, 0.5)[0]) < 1e-10


def test_default_task_from_columns(robots):
    robot = robots("ur5")
    q = robot.to_q(np.zeros(6))
    path = moving_path(robot, q)
    assert make_task(robot, path).kind == "pose"
    cols = path.index(["x", "y", "z", "ax", "ay", "az"])
    axis_path = Path(path.t, path.values[:, cols], ["x", "y", "z", "ax", "ay", "az"])
    assert make_task(robot, axis_path).kind == "axis"
    assert make_task(robot, axis_path).dim == 5


def test_pose_run_turning_270_degrees_keeps_continuous_quaternions():
    """A tool spin of 3*pi/2 about its own z (the UR5's wrist 3 alone): the quaternion columns of the run
    do not flip sign, and the arm's agree with the path's at every step."""
    robot = load_robot("ur5")
    start = np.array([0.3, -1.2, 1.5, -1.9, -1.6, -2.0])
    M0 = robot.placement(robot.to_q(start))
    t = np.linspace(0.0, 1.0, 31)
    quats = [Rotation.from_matrix(M0.rotation @ Rotation.from_rotvec([0, 0, 1.5 * np.pi * s]).as_matrix())
             .as_quat() for s in t]
    path = Path(t, np.column_stack([np.tile(M0.translation, (len(t), 1)), quats]), ("x", "y", "z", "qx", "qy",
                                                                                 "qz", "qw"))
    run = track(robot, path, start, task="pose", step=0.002)
    assert run.reached and run.max_residual < 1e-8
    assert np.max(np.abs(np.diff(run.achieved[:, 3:], axis=0))) < 0.01  # no sign flip between steps
    assert np.max(np.abs(np.diff(run.target[:, 3:], axis=0))) < 0.01
    assert np.max(np.abs(run.achieved - run.target)) < 1e-7
    assert run.joints[-1, 5] - start[5] == pytest.approx(1.5 * np.pi, abs=1e-6)


def test_targets_along_a_prepared_grid_are_the_targets_computed_one_by_one(planar3r, paper_path):
    """The prepared table's rows (found by their place on the step grid) and the parameters off it
    (computed) give what an unprepared task computes at each parameter."""
    from kinsmooth.tracker import step_grid

    task, fresh = make_task(planar3r, paper_path), make_task(planar3r, paper_path)
    grid = step_grid(paper_path, 0.001)
    task.prepare(grid)
    ts = np.concatenate([grid[::37], 0.5 * (grid[1:4] + grid[:3]), grid[-1:], [np.nextafter(grid[5], 9.0)]])
    np.testing.assert_allclose(task.targets_along(ts), fresh.targets_along(ts), rtol=0, atol=1e-14)
    assert np.array_equal(task._table.indices(ts[:3]), [0, 37, 74])
    assert (task._table.indices(ts[-5:-2]) == -1).all()  # off the grid


def test_targets_where_halved_steps_go_are_computed_once_per_grid_step(ur5):
    """A target at a point of a grid step that halved steps reach (t + h/2, t + h/2 + h/4, ..., summed as
    the solver sums them) comes with that step's other such points in one evaluation, equal to what an
    unprepared task computes there; a point elsewhere in the step, or past the grid, is computed alone."""
    from kinsmooth.tracker import step_grid

    q = ur5.to_q(np.array([0.3, -1.2, 1.5, -1.9, -1.6, -2.0]))
    path = moving_path(ur5, q)
    task, fresh = make_task(ur5, path, "pose"), make_task(ur5, path, "pose")
    grid = step_grid(path, 0.03)  # the last step is shorter (2 / 0.03 is not a whole number)
    task.prepare(grid)
    calls = []
    compute = task.target_arrays
    task.target_arrays = lambda ts: calls.append(len(ts)) or compute(ts)
    for i in (3, len(grid) - 2):
        h = grid[i + 1] - grid[i]
        halved = [grid[i] + h / 2, grid[i] + h / 2 + h / 4, grid[i] + h / 2 + h / 4 + h / 8, grid[i] + h / 16]
        before = len(calls)
        for t in halved:
            for got, want in zip(task.target(t), fresh.target(t), strict=True):
                np.testing.assert_allclose(got, want, rtol=0, atol=1e-13)
        assert calls[before:] == [16]  # fifteen points of the step at multiples of h / 16, and t
    for t in (grid[3] + 0.3 * (grid[4] - grid[3]), grid[-1] + 0.01):
        before = len(calls)
        np.testing.assert_allclose(task.target(t)[0], fresh.target(t)[0], rtol=0, atol=1e-13)
        assert calls[before:] == [1]
    position = make_task(ur5, path, "xyz")
    position.prepare(grid)
    assert np.isnan(position.target(np.nan)[0]).all()  # no grid step holds it: computed, not looked up


def test_targets_where_halved_steps_go_keep_the_grids_quaternion_sign(ur5):
    """On a path that turns a full revolution, the grid's quaternions keep one sign along the path (unlike
    each point's own, taken on the side of the first orientation): the points between grid points take the
    grid's side, so the targets along a lane gone alone change smoothly."""
    from kinsmooth.tracker import step_grid

    q = ur5.to_q(np.array([0.3, -1.2, 1.5, -1.9, -1.6, -2.0]))
    placement = ur5.placement(q)
    t = np.linspace(0.0, 1.0, 41)
    turn = Rotation.from_rotvec(np.c_[0 * t, 0 * t, 2 * np.pi * t])
    rotation = Rotation.from_matrix(placement.rotation) * turn
    path = Path(t, np.hstack([np.tile(placement.translation, (len(t), 1)), rotation.as_quat()]),
                ["x", "y", "z", "qx", "qy", "qz", "qw"])
    task, fresh = make_task(ur5, path, "pose"), make_task(ur5, path, "pose")
    grid = step_grid(path, 0.1)
    task.prepare(grid)
    between = [a + (b - a) * k / 16 for a, b in zip(grid[:-1], grid[1:], strict=True) for k in (1, 8, 15)]
    ts = np.sort(np.concatenate([grid, between]))
    quats = task.targets_along(ts)[:, 3:]
    assert np.max(np.abs(np.diff(quats, axis=0))) < 0.2  # a step of 0.1 turns the frame by 0.63 rad at most
    alone = fresh.targets_along(ts)[:, 3:]
    assert np.max(np.abs(np.diff(alone, axis=0))) > 1.0  # each point alone flips where the turn passes pi
    np.testing.assert_allclose(np.abs(np.sum(quats * alone, axis=1)), 1.0, atol=1e-12)  # the same rotations


def test_pose_terms_of_one_row_are_the_stacks_row(robots):
    # one row takes 2-D arithmetic of its own (NumPy's cost per call): the values of that row in a stack
    robot = robots("ur5")
    rng = np.random.default_rng(7)
    Q = np.array([robot.to_q(random_coordinates(robot, rng)) for _ in range(3)])
    task = make_task(robot, moving_path(robot, Q[0]), "pose")
    for t in (-0.7, 0.0, 0.4):
        stacked = task.terms(FrameKinematics.of(robot, Q), task.target(t))
        for k in range(len(Q)):
            alone = task.terms(FrameKinematics.of(robot, Q[k:k + 1]), task.target(t))
            assert all(np.array_equal(a[k:k + 1], b) for a, b in zip(stacked, alone, strict=True))

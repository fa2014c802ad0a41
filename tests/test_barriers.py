"""Barriers on the paper's planar 3R (Figs. 2-3, Eq. 15) and crossability on a planar 2R.

Expected numbers are closed forms: with q2, q3 held, the 3R's tip is
``e^{i q1} (4 + 2 e^{i q2} + e^{i(q2+q3)})``, so a coupled arc lies at radius
``|4 + 2 e^{i q2} + e^{i(q2+q3)}|``; the path ``(t, sqrt(3) t)`` meets the radius r at ``t = r / 2``.
"""

from pathlib import Path as FilePath

import numpy as np
import pytest

from kinsmooth import Path, Robot, track
from kinsmooth.barrier_map import barrier_map, barrier_sets, sample_barrier
from kinsmooth.intersections import arrives_in, check_intersections, path_intersections
from kinsmooth.monitors import LOWER, UPPER, coupled_sigma_min, crossability
from kinsmooth.singular import (
    lower_triangles,
    sigma_min,
    sigma_min_bound_rows,
    sigma_min_lower,
    sigma_min_rows,
)
from kinsmooth.tasks import make_task

ROOT = FilePath(__file__).resolve().parents[1]
P3 = np.pi / 3
TABLE2_START = [0.8516, 0.2157, 0.8078]


def radius(q2: float, q3: float) -> float:
    return abs(4 + 2 * np.exp(1j * q2) + np.exp(1j * (q2 + q3)))


@pytest.fixture(scope="module")
def planar3r():
    robot = Robot.from_urdf(ROOT / "robots" / "planar3r.urdf")
    path = Path.from_csv(ROOT / "paths" / "paper_line.csv")
    return robot, path, make_task(robot, path)


@pytest.fixture(scope="module")
def paper_map(planar3r):
    robot, path, task = planar3r
    samples = barrier_map(task, budget=4000)
    return samples, path_intersections(task, samples)


def by_label(samples, robot, label):
    return next(s for s in samples if s.barrier.label(robot) == label)


def test_sigma_min_agrees_with_the_svd():
    rng = np.random.default_rng(1)
    for m, k in ((1, 3), (2, 3), (3, 6), (6, 6)):
        G = rng.normal(size=(m, k))
        assert sigma_min(G) == pytest.approx(np.linalg.svd(G, compute_uv=False)[-1], rel=1e-9)
    G = rng.normal(size=(2, 3))
    assert coupled_sigma_min(G, [1, 2]) == 0.0          # one free column cannot span the plane
    assert coupled_sigma_min(G, [2]) == pytest.approx(abs(np.linalg.det(G[:, :2])) /
                                                      np.linalg.svd(G[:, :2], compute_uv=False)[0])
    assert np.isnan(coupled_sigma_min(G, []))
    for m in (2, 3, 6):  # rank-deficient: 0 (a rounding below 0 is clipped); a NaN entry: NaN
        G = rng.normal(size=(m, 7))
        G[-1] = G[0]
        assert 0.0 <= sigma_min(G) < 1e-7
        G[0, 0] = np.nan
        assert np.isnan(sigma_min(G))
        assert np.isnan(sigma_min_rows(np.stack([G, G]))).all()  # batched too (eigvalsh raises on NaN)


def test_the_cheap_bound_of_sigma_min_lies_between_it_over_the_fourth_root_of_m_and_it():
    # the lanes test the singular tolerance against 1 / sqrt(||(G G^T)^-1||_inf) and compute sigma_min
    # itself only below it: the bound must never exceed sigma_min, and is tight within m ** 0.25
    rng = np.random.default_rng(7)
    for m, k in ((1, 3), (2, 3), (3, 6), (5, 6), (6, 7)):
        G = rng.normal(size=(200, m, k)) * rng.uniform(1e-3, 1.0, size=(200, 1, k))
        sigma = np.linalg.svd(G, compute_uv=False)[:, -1]
        bound = sigma_min_bound_rows(np.linalg.inv(G @ np.swapaxes(G, 1, 2)))
        assert np.all(bound <= sigma * (1 + 1e-9)) and np.all(bound >= sigma / m ** 0.25 * (1 - 1e-9))
        # what a run keeps per step, G G^T's lower triangle, gives sigma_min itself, bitwise
        lower = lower_triangles(G @ np.swapaxes(G, 1, 2))
        assert lower.shape == (200, m * (m + 1) // 2)
        assert np.array_equal(sigma_min_lower(lower), sigma_min_rows(G))
    assert np.isnan(sigma_min_bound_rows(np.full((1, 6, 6), np.nan))).all()


def test_barrier_sets_of_the_3r(planar3r):
    robot = planar3r[0]
    sets = barrier_sets(robot)
    kinds = [s.kind for s in sets]
    assert kinds.count("jacobian") == 1 and kinds.count("joint_limit") == 6 and kinds.count("coupled") == 12
    assert {s.label(robot) for s in sets} >= {"singular Jacobian", "q2 = pi/3, q3 = -pi/3", "q1 = -pi/3"}


def test_fig2_curves_lie_at_their_closed_form_radii(paper_map, planar3r):
    robot = planar3r[0]
    samples, _ = paper_map
    arc = by_label(samples, robot, "q2 = pi/3, q3 = -pi/3")
    assert np.allclose(np.hypot(*arc.points.T), np.sqrt(39), atol=1e-12)
    assert arc.joints[:, 0].min() == pytest.approx(-P3) and arc.joints[:, 0].max() == pytest.approx(P3)
    for q2, q3 in ((P3, P3), (-P3, -P3), (-P3, P3)):
        s = by_label(samples, robot, f"q2 = {'-' if q2 < 0 else ''}pi/3, q3 = {'-' if q3 < 0 else ''}pi/3")
        assert np.allclose(np.hypot(*s.points.T), radius(q2, q3), atol=1e-12)
    stretch = by_label(samples, robot, "singular Jacobian")
    assert len(stretch.points) > 20
    assert np.allclose(np.hypot(*stretch.points.T), 7.0, atol=1e-8)
    assert np.allclose(stretch.joints[:, 1:], 0.0, atol=1e-4)
    # q2 held at pi/3: joints 1 and 3 lose rank when link 3 points along the radius through joint 3.
    held = by_label(samples, robot, "q2 = pi/3")
    r3 = abs(4 + 2 * np.exp(1j * P3))
    r = np.hypot(*held.points.T)
    assert len(r) > 20 and np.allclose(np.minimum(abs(r - r3 - 1), abs(r - r3 + 1)), 0.0, atol=1e-9)


def test_path_meets_the_non_crossable_arc_at_c(paper_map, planar3r):
    robot = planar3r[0]
    _, intersections = paper_map
    c = next(i for i in intersections if i.barrier.label(robot) == "q2 = pi/3, q3 = -pi/3")
    assert c.t == pytest.approx(np.sqrt(39) / 2, abs=1e-9)
    assert c.t == pytest.approx(3.1225, abs=1e-4)
    assert c.point == pytest.approx([3.1225, 5.4083], abs=1e-4)
    assert c.q_s == pytest.approx([0.7662, P3, -P3], abs=1e-4)
    assert c.q_s[0] == pytest.approx(P3 - np.arctan2(np.sqrt(3), 6), abs=1e-9)
    assert not c.crossability.crossable and c.crossability.order == 1
    assert "q2" in c.crossability.explanation and "q3" in c.crossability.explanation
    assert c.reverse.crossable          # Fig. 3: the curve is crossed one way only (outward)


def test_eq15_accepts_the_table2_start_and_rejects_one_arriving_in_q_s(paper_map, planar3r):
    robot, path, _ = planar3r
    _, intersections = paper_map
    c = [i for i in intersections if i.barrier.label(robot) == "q2 = pi/3, q3 = -pi/3"]
    accepted = check_intersections(track(robot, path, TABLE2_START, step=0.0005), c)
    assert accepted[0].reached and not accepted[0].interrupted
    assert accepted[0].q_c == pytest.approx([0.7556, 0.4152, 1.0037], abs=1e-4)
    # A start that arrives at C in q_s: integrate backwards from q_s at C to A on the reversed path.
    ts = np.linspace(c[0].t, path.t_start, 50)
    back = track(robot, Path(ts, np.c_[ts, np.sqrt(3) * ts], ("x", "y")), c[0].q_s, step=0.0005)
    assert back.reached
    trial = track(robot, path, back.joints[-1], step=0.0005)
    rejected = check_intersections(trial, c)
    assert rejected[0].reached and rejected[0].interrupted and rejected[0].distance2 < 1e-6
    # The tracker itself stops there, on the coupled singularity of joints 2 and 3.
    assert trial.status.value == "coupled_singularity"
    assert set(trial.event.joints) == {"joint2", "joint3"}
    assert trial.event.t_star == pytest.approx(c[0].t, abs=2e-3)
    assert arrives_in(c[0].q_s + 1e-3, c[0].q_s) and not arrives_in(accepted[0].q_c, c[0].q_s)


@pytest.fixture(scope="module")
def planar2r():
    robot = Robot.from_urdf(ROOT / "robots" / "planar2r.urdf")
    return robot, make_task(robot, Path([0.0, 1.0], np.zeros((2, 2)), ("x", "y")), "xy")


def test_full_stretch_outward_is_not_crossable_tangential_is(planar2r):
    _, task = planar2r
    stretch = np.zeros(2)
    out = crossability(task, stretch, [1.0, 0.0])
    assert not out.crossable and out.order == 1 and "range of the Jacobian" in out.explanation
    # Tangentially along a circle of radius <= 2 (the boundary) the arm follows to second order ...
    for r in (1.0, 2.0):
        along = crossability(task, stretch, [0.0, 1.0], [-1.0 / r, 0.0])
        assert along.crossable and along.order == 2
    # ... but not along the straight tangent line or a flatter circle, which leave the workspace.
    assert not crossability(task, stretch, [0.0, 1.0]).crossable
    assert not crossability(task, stretch, [0.0, 1.0], [-1.0 / 3.0, 0.0]).crossable


def test_joint_at_its_limit_pushed_outward_vs_inward(planar2r):
    robot, task = planar2r
    for side, x in ((UPPER, np.array([0.3, np.pi / 2])), (LOWER, np.array([0.3, -np.pi / 2]))):
        G = task.evaluate(robot.to_q(x), 0.0)[1]
        outward = crossability(task, x, G @ [0.0, side])
        inward = crossability(task, x, G @ [0.0, -side])
        assert not outward.crossable and outward.order == 1 and "q2" in outward.explanation
        assert inward.crossable and inward.order == 1


def test_sampled_barrier_without_held_joints_of_the_2r(planar2r):
    robot, task = planar2r
    jac = sample_barrier(task, barrier_sets(robot, max_held=0)[0], budget=400)
    assert len(jac.points) > 5 and np.allclose(np.hypot(*jac.points.T), 2.0, atol=1e-9)


def test_a_run_leaving_q_s_against_the_path_crosses_and_along_it_stops(planar3r):
    """Fig. 3: in q_s at C the arc q2 = pi/3, q3 = -pi/3 is crossable towards A only."""
    robot = planar3r[0]
    t_c = np.sqrt(39) / 2
    q_s = [np.pi / 3 - np.arctan(np.sqrt(3) / 6), np.pi / 3, -np.pi / 3]
    towards_a = np.linspace(t_c, 3.3, 5)
    run = track(robot, Path(towards_a, np.column_stack([towards_a, np.sqrt(3) * towards_a]), ("x", "y")),
                q_s)
    assert run.reached and run.max_residual < 1e-9
    towards_b = np.linspace(t_c, 2.9, 5)
    run = track(robot, Path(towards_b, np.column_stack([towards_b, np.sqrt(3) * towards_b]), ("x", "y")),
                q_s)
    assert run.status.value == "joint_limit" and run.steps == 1 and run.event.joint == "joint2"
    assert run.event.t_star == pytest.approx(t_c, abs=1e-6)


def test_a_sampled_barrier_evaluates_at_most_twice_its_budget_of_jacobians(monkeypatch):
    # the grid takes the budget and the refinements as much again (their finite differences included):
    # unbounded, an 8-joint arm's map took 22 s at the smallest budget (1200 least-squares runs)
    from kinsmooth import load_robot
    from kinsmooth.barrier_map import _FreeJacobian, stationary_task

    task = stationary_task(load_robot("panda"), "xyz")
    barrier = barrier_sets(task.robot, 0)[0]  # no joint held: G_F is 3 x 7, wide
    evaluated = []
    batch = _FreeJacobian.batch
    monkeypatch.setattr(_FreeJacobian, "batch", lambda self, us: evaluated.append(len(us)) or batch(self, us))
    sample = sample_barrier(task, barrier, budget=100)
    assert 100 < sum(evaluated) <= 200 and len(sample.points)

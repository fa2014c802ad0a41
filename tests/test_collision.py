"""Collision as a barrier: a closed-form planar case, UR5 self-collision, the SRDF, the per-pair bound."""

import pickle

import numpy as np
import pytest
from conftest import PLANAR3R, ROOT
from scipy.optimize import brentq

from kinsmooth import Path, Robot, track
from kinsmooth.collision import CollisionBarrier
from kinsmooth.errors import StartConfigurationError
from kinsmooth.options import TrackOptions
from kinsmooth.scene import Obstacle, Scene, load_scene
from kinsmooth.search import search
from kinsmooth.show.json_report import search_summary
from kinsmooth.show.text import describe

DATA = ROOT / "tests" / "data"
#: The fixture's vertical edge nearest the arm (x, y) [m], its centre and half sizes
#: (tests/data/elbow_box.yaml), and the elbow sphere's radius [m].
EDGE, CENTRE, HALF, RADIUS = np.array([0.83, -0.72]), np.array([1.08, -0.97]), np.array([0.25, 0.25]), 0.1


def track_with(robot, path, start, barrier, task=None, **kw):
    """track() with one extra barrier (``options=TrackOptions(barriers=(barrier,))``)."""
    return track(robot, path, start, task=task, options=TrackOptions(barriers=(barrier,), **kw))


@pytest.fixture(scope="module")
def planar():
    robot = Robot.from_urdf(DATA / "planar2r_elbow.urdf")
    return robot, CollisionBarrier(robot, load_scene(DATA / "elbow_box.yaml"))


def line_path() -> Path:
    """The tip goes up the line x = 1.5 from y = -0.4 to 0.4 (t in [0, 1])."""
    return Path([0.0, 0.5, 1.0], [[1.5, -0.4], [1.5, 0.0], [1.5, 0.4]], ("x", "y"))


def elbow(t: float, sign: int) -> np.ndarray:
    """Closed form: the elbow of the 2R arm (unit links) with its tip on the line; sign -1 is the elbow
    below the line from the base to the tip."""
    p = np.array([1.5, -0.4 + 0.8 * t])
    rho = np.linalg.norm(p)
    normal = np.array([-p[1], p[0]]) / rho
    return p / 2 + sign * normal * np.sqrt(1 - rho ** 2 / 4)


def box_gap(t: float, clearance: float = 0.0) -> float:
    """Closed form: distance from the elbow sphere to the box (in the arm's plane) minus the clearance."""
    outside = np.maximum(np.abs(elbow(t, -1) - CENTRE) - HALF, 0.0)
    return float(np.linalg.norm(outside)) - RADIUS - clearance


def ik(t: float, sign: int) -> list[float]:
    """Joint coordinates putting the elbow at :func:`elbow`."""
    e = elbow(t, sign)
    p = np.array([1.5, -0.4 + 0.8 * t])
    q1 = np.arctan2(e[1], e[0])
    d = p - e
    return [q1, np.arctan2(d[1], d[0]) - q1]


def test_elbow_meets_the_fixture_edge_at_the_closed_form_t(planar):
    robot, barrier = planar
    assert barrier.pairs == [("link1", "fixture")]
    t_exact = brentq(box_gap, 0.0, 0.5, xtol=1e-15)
    e = elbow(t_exact, -1)
    assert e[0] < EDGE[0] and e[1] > EDGE[1]  # the nearest feature is the edge: left of and above it
    run = track_with(robot, line_path(), ik(0.0, -1), barrier)
    assert run.status.value == "collision"
    assert run.event.bodies == ("link1", "fixture")
    assert abs(run.event.t_star - t_exact) < 1e-6
    column = run.barrier_gaps["min_distance"]
    assert column[0] == pytest.approx(box_gap(0.0), abs=1e-9)
    assert column[-1] <= 0 < column[-2]
    assert "'link1' and 'fixture'" in describe(run, robot)


def test_search_rejects_the_colliding_posture_and_takes_the_other(planar):
    robot, barrier = planar
    result = search(robot, line_path(), candidates=4, refine_evaluations=0, barriers=(barrier,))
    statuses = sorted(tr.status for tr in result.trials)
    assert statuses == ["collision", "reached"]
    assert result.chosen.q0[1] < 0  # elbow above the line (the fixture is below it)
    assert result.chosen.run.reached
    assert np.all(result.chosen.run.barrier_gaps["min_distance"] > 0)


def test_start_in_collision_is_rejected(planar):
    robot, barrier = planar
    inside = Scene((Obstacle("post", "sphere", (0.05,), (1.0, 0.0, 0.0, 0, 0, 0)),))
    blocked = CollisionBarrier(robot, inside)
    with pytest.raises(StartConfigurationError, match="in collision: 'link1' and 'post'"):
        track_with(robot, Path([0, 1], [[2.0, 0.0], [1.9, 0.0]], ("x", "y")), [0.0, 0.0], blocked)


def test_clearance_stops_the_run_earlier(planar):
    robot, _ = planar
    barrier = CollisionBarrier(robot, load_scene(DATA / "elbow_box.yaml"), clearance=0.05)
    t_exact = brentq(box_gap, 0.0, 0.5, args=(0.05,), xtol=1e-15)  # meets the side face's clearance
    run = track_with(robot, line_path(), ik(0.0, -1), barrier)
    assert abs(run.event.t_star - t_exact) < 1e-6


def test_ur5_fold_into_the_base_stops_while_the_straightforward_start_passes(robots):
    """tests/data/ur5_fold.csv: the tool follows the UR5 folding its elbow from 1.2 to 2.7 rad from
    [0, -1, 1.2, -1.5, -1.57, 0]; that start tracks it, an IK start with the shoulder flipped folds the
    forearm into the base."""
    robot = robots("ur5")
    barrier = CollisionBarrier(robot)
    path = Path.from_csv(DATA / "ur5_fold.csv")
    folded = track_with(robot, path, [-6.249883, -5.85427, -1.532515, 0.215823, 1.850804, 2.161351], barrier,
                        step=0.002)
    assert folded.status.value == "collision"
    assert set(folded.event.bodies) == {"base_link", "forearm_link"}
    q_star = robot.to_q(folded.event.q_star)
    assert abs(barrier.distances(q_star).min()) < 1e-6  # the located point is the contact
    passed = track_with(robot, path, [0, -1.0, 1.2, -1.5, -1.57, 0], barrier, step=0.002)
    assert passed.reached
    assert passed.barrier_gaps["min_distance"].min() > 0


def test_srdf_and_adjacent_pairs_are_not_checked(robots):
    robot = robots("ur5")
    barrier = CollisionBarrier(robot)
    assert barrier.srdf.endswith("ur5.srdf")
    pairs = {frozenset(p) for p in barrier.pairs}
    assert frozenset(("upper_arm_link", "forearm_link")) not in pairs      # SRDF
    assert frozenset(("base_link", "upper_arm_link")) not in pairs         # SRDF
    assert frozenset(("wrist_3_link", "ee_link")) not in pairs             # rigidly attached
    assert frozenset(("wrist_2_link", "wrist_3_link")) not in pairs        # adjacent
    assert frozenset(("base_link", "forearm_link")) in pairs
    unfiltered = CollisionBarrier(robot, srdf=str(DATA / "empty.srdf"))
    assert len(unfiltered.pairs) > len(barrier.pairs)


def test_per_pair_bound_gives_the_exact_minimum_with_fewer_distances(robots):
    robot = robots("ur5")
    scene = Scene((Obstacle("table", "box", (1.0, 1.0, 0.05), (0.5, 0.0, -0.05, 0, 0, 0)),
                   Obstacle("post", "cylinder", (0.05, 0.8), (0.4, 0.4, 0.4, 0, 0, 0)),
                   Obstacle("ball", "sphere", (0.1,), (0.3, -0.4, 0.5, 0, 0, 0))))
    barrier = CollisionBarrier(robot, scene)
    rng = np.random.default_rng(3)
    x = np.array([0.3, -1.2, 1.5, -1.9, -1.6, 0.2])
    for _ in range(200):
        x = x + rng.normal(scale=0.003, size=6)
        q = robot.to_q(x)
        assert barrier.gap(q) == pytest.approx(barrier.distances(q).min(), abs=1e-9)
    assert barrier.pair_evaluations < 0.3 * 200 * len(barrier.pairs)


def test_urdf_without_collision_geometry_turns_self_collision_off():
    robot = Robot.from_urdf(PLANAR3R)
    barrier = CollisionBarrier(robot)
    assert barrier.pairs == [] and not barrier.active
    assert barrier.notes == ["robot planar3r: the URDF has no <collision> geometry: self-collision is off"]
    assert barrier.gap(robot.to_q([0.1, 0.2, 0.3])) == np.inf


def test_barrier_pickles_for_worker_processes(planar):
    robot, barrier = planar
    copy = pickle.loads(pickle.dumps(barrier))
    q = robot.to_q(ik(0.2, -1))
    assert copy.gap(q) == barrier.gap(q) and copy.bodies(q) == barrier.bodies(q)


def test_panda_registry_srdf_and_locked_fingers(robots):
    robot = robots("panda")
    barrier = CollisionBarrier(robot)
    assert barrier.srdf.endswith("panda.srdf")
    assert all("finger" not in a or "finger" not in b for a, b in barrier.pairs)  # same locked joint
    assert barrier.gap(robot.to_q(robot.neutral_coordinates())) > 0


def test_clearance_cost_ranks_runs_by_their_smallest_distance(planar):
    robot, barrier = planar
    result = search(robot, line_path(), cost="clearance", candidates=4, refine_evaluations=0,
                    barriers=(barrier,))
    run = result.chosen.run
    assert result.chosen.cost == pytest.approx(-run.barrier_gaps["min_distance"].min())
    assert result.chosen.cost < 0


def test_mesh_obstacle_is_checked_by_its_convex_hull(tmp_path, robots):
    import shutil

    from kinsmooth.registry import share_dir
    stl = share_dir() / "example-robot-data/robots/ur_description/meshes/ur5/collision/base.stl"
    shutil.copy(stl, tmp_path / "part.stl")
    (tmp_path / "scene.yaml").write_text("obstacles:\n  - {name: part, type: mesh, file: part.stl, "
                                         "scale: 2, x: 0.6, yaw: 0.3}\n")
    scene = load_scene(tmp_path / "scene.yaml")
    assert scene.obstacles[0].file == str(tmp_path / "part.stl")
    robot = robots("ur5")
    barrier = CollisionBarrier(robot, scene, self_collision=False)
    assert {b for _, b in barrier.pairs} == {"part"}
    q = robot.to_q([0.0, -1.57, 0.0, -1.57, 0.0, 0.0])
    assert np.isfinite(barrier.gap(q)) and barrier.bodies(q)[1] == "part"


def test_plots_show_min_distance_and_the_obstacles(planar, tmp_path):
    from kinsmooth.show.plots import monitors_figure, plot

    robot, barrier = planar
    run = track_with(robot, line_path(), ik(0.0, -1), barrier)
    fig = monitors_figure(run)
    assert any(ax.get_ylabel() == "min_distance" for ax in fig.axes)
    contact = barrier.closest_points(robot.to_q(run.event.q_star))
    assert np.linalg.norm(contact[0] - contact[1]) < 1e-6  # touching at t*
    assert contact[1][:2] == pytest.approx(EDGE, abs=1e-6) and contact[1][2] == pytest.approx(0, abs=1e-6)
    written = plot(robot, run, tmp_path, obstacles=barrier.scene.obstacles, contact=contact)
    assert {w.name for w in written} == {"joints.png", "monitors.png", "snapshots.png"}


def test_search_leaves_out_ik_starts_in_collision(planar):
    robot, _ = planar
    post = Scene((Obstacle("post", "sphere", (0.05,), (*elbow(0.0, -1), 0.0, 0, 0, 0)),))
    result = search(robot, line_path(), candidates=4, refine_evaluations=0,
                    barriers=(CollisionBarrier(robot, post),))
    assert result.rejected == 1 and len(result.trials) == 1
    assert result.chosen.q0[1] < 0 and search_summary(result, robot)["rejected"] == 1

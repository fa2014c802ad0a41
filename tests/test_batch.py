"""Batched lanes (issue 10): lane by lane the batched run is the single-start run, also for lanes that stop
mid-batch at a joint limit, a singularity or a coupled singularity; 2 pi copies of a posture are derived
from one run; the search's report does not depend on the number of worker processes."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import PAPER_PATH, PLANAR3R, ROOT

from kinsmooth import Path, Robot, TrackStatus, load_robot, track, trials
from kinsmooth.batch_tracker import track_batch
from kinsmooth.cli import main
from kinsmooth.dae.batch import BatchLobattoIIIA
from kinsmooth.flow import BatchTrackingDAE
from kinsmooth.options import TrackOptions
from kinsmooth.search import run_trials, sample_starts
from kinsmooth.tasks import make_task
from kinsmooth.tracker import track_shifted
from kinsmooth.trials import posture_groups

TABLE1_START = [0.8030, 0.7816, -0.5946]   # stops at joint 2's limit (paper Table 1)
CHOSEN = [0.7615, 0.5989, 0.2234]          # reaches the end (paper Table 6)


def assert_same_run(batched, single):
    assert batched.status is single.status and batched.steps == single.steps
    for name in ("t", "q", "joints", "residual", "sigma_min", "limit_distance", "achieved"):
        np.testing.assert_allclose(getattr(batched, name), getattr(single, name), rtol=0, atol=1e-12,
                                   err_msg=name)
    # z grows like 1/sigma_min towards a singularity (to ~40 here): the same to 1e-12 relative
    np.testing.assert_allclose(batched.z, single.z, rtol=1e-12, atol=1e-12)
    assert batched.counters == single.counters and batched.solver_message == single.solver_message
    if single.event is not None:
        a, b = batched.event, single.event
        assert (a.kind, a.joints, a.step) == (b.kind, b.joints, b.step)
        assert a.t_star == pytest.approx(b.t_star, abs=1e-12)
        np.testing.assert_allclose(a.q_star, b.q_star, rtol=0, atol=1e-12)


def coupled_start(robot, path):
    """A start whose run arrives in q_s of the coupled barrier q2 = pi/3, q3 = -pi/3 at C (t = sqrt(39)/2):
    integrated backwards from q_s on the reversed path (the links are 4, 2, 1: at C the arm points along
    6 + i sqrt(3))."""
    t_c = np.sqrt(39) / 2
    q_s = [np.pi / 3 - np.arctan2(np.sqrt(3), 6), np.pi / 3, -np.pi / 3]
    ts = np.linspace(t_c, path.t_start, 50)
    return track(robot, Path(ts, np.c_[ts, np.sqrt(3) * ts], ("x", "y")), q_s).joints[-1]


def test_lanes_stopping_at_limits_and_coupled_singularities_match_single_runs():
    robot, path = Robot.from_urdf(PLANAR3R), Path.from_csv(PAPER_PATH)
    starts = [TABLE1_START, coupled_start(robot, path), CHOSEN, *sample_starts(robot, path, count=5, seed=3)]
    batched = track_batch(robot, path, starts, [np.zeros((1, 3))] * len(starts))
    singles = [track(robot, path, s) for s in starts]
    statuses = {run.status for run in singles}
    assert {TrackStatus.JOINT_LIMIT, TrackStatus.COUPLED_SINGULARITY, TrackStatus.REACHED} <= statuses
    for (b,), s in zip(batched, singles, strict=True):
        assert_same_run(b, s)


def test_lanes_stopping_at_a_jacobian_singularity_match_single_runs():
    robot = Robot.from_urdf(ROOT / "robots" / "planar2r.urdf")
    start = np.array([0.0, 1.2])
    p0 = robot.placement(robot.to_q(start)).translation[:2].copy()
    ts = np.linspace(0.0, 1.0, 20)
    outward = Path(ts, p0 + np.outer(ts, p0 / np.linalg.norm(p0)), ("x", "y"))  # through the reach boundary
    starts = [start, sample_starts(robot, outward, count=2, seed=0)[-1]]
    kw = {"step": 0.0002, "singular_tol": 0.05}
    singles = [track(robot, outward, s, **kw) for s in starts]
    assert all(run.status is TrackStatus.SINGULARITY for run in singles)
    batched = track_batch(robot, outward, starts, [np.zeros((1, 2))] * 2, options=TrackOptions(**kw))
    for (b,), s in zip(batched, singles, strict=True):
        assert_same_run(b, s)


@pytest.mark.parametrize("case", ["paper", "panda"])
def test_the_reported_residual_pose_and_z_are_those_at_the_reported_configuration(case):
    # a batched step's point takes its terms from the last Newton iterate, carried by the last correction:
    # what a run reports there is still the residual and the pose of its configuration, recomputed from
    # scratch, and z that of the minimum-norm flow there to 1e-9 of its size (its Jacobians are the
    # iterate's, at most the Newton tolerance away)
    if case == "paper":
        robot, path, kind = Robot.from_urdf(PLANAR3R), Path.from_csv(PAPER_PATH), "xy"
    else:
        robot, path, kind = load_robot("panda"), Path.from_csv(ROOT / "paths" / "panda_circle.csv"), "pose"
    task = make_task(robot, path, kind)
    starts = list(sample_starts(robot, path, task=kind, count=3, seed=4))
    options = TrackOptions(step=0.004 if case == "panda" else 0.002)
    runs = [run for (run,) in track_batch(robot, path, starts, [np.zeros((1, robot.nv))] * 3, kind, options)]
    longest = int(np.argmax([run.steps for run in runs]))
    runs.append(track(robot, path, starts[longest], task=kind, options=options))
    assert runs[-1].steps > 50
    rounding = 1e-14  # a few rounding units of coordinates of the order of a metre
    for run in runs:
        for k in range(0, run.steps + 1, 5):
            g = task.evaluate(robot.to_q(run.joints[k]), run.t[k])[0]
            assert abs(run.residual[k] - np.linalg.norm(g)) <= rounding
            achieved = task.achieved(robot.to_q(run.joints[k]), run.t[k])
            np.testing.assert_allclose(run.achieved[k], achieved, rtol=0, atol=rounding)
            _, G = task.evaluate(robot.to_q(run.joints[k]), run.t[k])
            z = -np.linalg.solve(G @ G.T, task.g_t(robot.to_q(run.joints[k]), run.t[k]))
            np.testing.assert_allclose(run.z[k], z, rtol=0, atol=1e-9 * np.abs(z).max())


def test_2pi_copies_are_one_run_shifted():
    robot = load_robot("ur5")
    path = Path.from_csv(ROOT / "paths" / "ur5_weld_seam.csv")
    start = sample_starts(robot, path, task="pose", count=1)[0]
    copy = start + np.array([2 * np.pi, 0, 0, 0, 0, 0]) * (1 if start[0] < 0 else -1)
    groups = posture_groups(robot, [start, copy])
    assert len(groups) == 1 and len(groups[0][1]) == 2
    derived = run_trials(robot, path, [start, copy], task="pose", step=0.002)
    direct = track(robot, path, copy, task="pose", step=0.002)
    assert derived[1].status is direct.status and derived[1].steps == direct.steps
    n = min(len(direct.t), len(derived[0].t))  # each meets its own limits: here the start stops first
    shift = np.tile(copy - start, (n, 1))
    np.testing.assert_allclose(derived[1].joints[:n] - derived[0].joints[:n], shift, rtol=0, atol=1e-12)
    np.testing.assert_allclose(derived[1].joints, direct.joints, rtol=0, atol=1e-9)
    if direct.event is not None:
        assert derived[1].event.kind == direct.event.kind
        assert derived[1].event.t_star == pytest.approx(direct.event.t_star, abs=1e-9)


def test_a_copy_past_a_limit_by_the_shifts_rounding_is_its_own_posture():
    robot = load_robot("ur5")
    rep = np.array([robot.upper[0] - 2 * np.pi + 1e-13, -1.6, 1.5, -1.5, -1.6, 0.0])
    at_limit = rep.copy()
    at_limit[0] = robot.upper[0]  # about 2 pi: rep + 2 pi lies 1e-13 past it
    inside = rep + np.array([-2 * np.pi, 0, 0, 0, 0, 0])
    groups = posture_groups(robot, [rep, at_limit, inside])
    assert [[i for i, _ in members] for _, members in groups] == [[0, 2], [1]]


def test_jobs_do_not_change_the_report(tmp_path, capsys):
    reports = []
    for jobs in ("1", "2"):
        out = tmp_path / f"jobs{jobs}"
        assert main(["--urdf", str(PLANAR3R), "--path", str(PAPER_PATH), "--step", "0.002", "--candidates",
                     "40", "--refine-evaluations", "3", "--barrier-check", "off", "--jobs", jobs, "--quiet",
                     "--out", str(out)]) == 0
        reports.append(json.loads((out / "report.json").read_text()))
    capsys.readouterr()
    assert reports[0] == reports[1]


def test_batched_ik_sampling_is_the_seed_by_seed_solve():
    from kinsmooth.search import inverse_kinematics, inverse_kinematics_batch
    from kinsmooth.tasks import make_task
    robot = load_robot("ur5")
    path = Path.from_csv(ROOT / "paths" / "ur5_weld_seam.csv")
    task = make_task(robot, path)
    seeds = np.random.default_rng(0).uniform(*robot.sampling_box(), size=(12, robot.nv))
    X, residuals = inverse_kinematics_batch(robot, task, path.t_start, seeds)
    for seed, x, residual in zip(seeds, X, residuals, strict=True):
        x1, r1 = inverse_kinematics(robot, task, path.t_start, seed)
        np.testing.assert_allclose(x, x1, rtol=0, atol=1e-10)
        assert residual == pytest.approx(r1, abs=1e-12)
    assert np.sum(residuals <= 1e-11) >= 6  # most seeds converge onto the first point


def test_lanes_whose_batched_newton_fails_go_on_alone_as_single_runs_do():
    # the paper's line with a sharp ripple on its second half: at h = 0.01 every lane's Newton iteration
    # fails at step 20; from there each goes on alone (halved steps), to the end or to a joint limit
    robot = Robot.from_urdf(PLANAR3R)
    ts = np.linspace(2.9, 3.3, 801)
    ripple = np.where(ts < 3.1, 0.0, 0.5 * np.sin(100 * (ts - 3.1)) ** 2)
    path = Path(ts, np.c_[ts, np.sqrt(3) * ts + ripple], ("x", "y"))
    options = TrackOptions(step=0.01)
    starts = sample_starts(robot, path, None, 3)
    batched = track_batch(robot, path, list(starts), [np.zeros((1, 3))] * 3, options=options)
    statuses = set()
    for start, (run,) in zip(starts, batched, strict=True):
        single = track(robot, path, start, options=options)
        assert single.counters["halvings"] > 0 and single.steps > 20
        assert_same_run(run, single)
        statuses.add(single.status)
    assert statuses == {TrackStatus.REACHED, TrackStatus.JOINT_LIMIT}


class _Wall:
    """An extra barrier (the documented protocol): joint 1 may not pass |q1| = 6.1 rad."""

    kind, column = "collision", "wall_gap"

    def gap(self, q):
        return 6.1 - abs(q[0])

    def bodies(self, q):
        return ("link1", "wall")


def test_2pi_copies_stopping_before_their_row_goes_on_alone_keep_the_runs_work():
    # UR5 on its line with a ripple on the second half: a 2 pi copy of a start meets the wall before the
    # row's Newton iteration fails (the row then goes on alone); every lane is its single run, counters too
    robot, base = load_robot("ur5"), Path.from_csv(ROOT / "paths" / "ur5_line.csv")
    ts = np.linspace(base.t_start, base.t_end, 801)
    points = base.value(ts)[:, base.index(("x", "y", "z"))]
    u = (ts - ts[0]) / (ts[-1] - ts[0])
    points[:, 2] += np.where(u < 0.5, 0.0, 0.05 * np.sin(60 * (u - 0.5)) ** 2)
    path = Path(ts, points, ("x", "y", "z"))
    starts = list(sample_starts(robot, path, task="xyz", count=4, seed=2))
    shifts = []
    for s in starts:
        copies = np.zeros((3, 6))
        copies[1, 0], copies[2, 5] = -np.sign(s[0]) * 2 * np.pi, -np.sign(s[5]) * 2 * np.pi
        shifts.append(copies[[k for k in range(3) if 6.1 - abs(s[0] + copies[k, 0]) > 0.05]])
    options = TrackOptions(step=(ts[-1] - ts[0]) / 60, barriers=(_Wall(),))
    batched = track_batch(robot, path, starts, shifts, "xyz", options)
    kinds = set()
    for start, shift, runs in zip(starts, shifts, batched, strict=True):
        for run, single in zip(runs, track_shifted(robot, path, start, shift, "xyz", options), strict=True):
            assert_same_run(run, single)
            np.testing.assert_allclose(run.barrier_gaps["wall_gap"], single.barrier_gaps["wall_gap"], rtol=0,
                                       atol=1e-12)
            kinds.add((single.status, single.counters["halvings"] > 0))
    assert (TrackStatus.COLLISION, True) in kinds and (TrackStatus.REACHED, True) in kinds


def test_rows_that_went_on_alone_come_back_into_the_batch_as_single_runs_do():
    # the Panda circle's default candidates at three times the default step: starts 35 and 38 need halved
    # steps, go on alone there and, steady again, come back into the batch the other starts kept going;
    # lane by lane, track()
    robot, path = load_robot("panda"), Path.from_csv(ROOT / "paths" / "panda_circle.csv")
    starts = [sample_starts(robot, path, None, 64)[k] for k in (35, 38, 0, 1)]
    step = 3 * TrackOptions().for_path(path).step
    batched = track_batch(robot, path, starts, [np.zeros((1, 7))] * len(starts),
                          options=TrackOptions(step=step))
    for start, (run,) in zip(starts, batched, strict=True):
        single = track(robot, path, start, step=step)
        assert_same_run(run, single)
    assert [run.counters["halvings"] > 0 for (run,) in batched] == [True, True, False, False]


def test_the_trials_runs_are_the_batchs_runs(planar3r, paper_path, monkeypatch):
    # a worker's runs, handed back through shared memory, are bitwise the batch's
    monkeypatch.setattr(trials, "BATCH_LANES", 3)  # two batches: the second one tracked by a worker
    starts = list(sample_starts(planar3r, paper_path, count=6, seed=2))
    for monitors in (True, False):
        options = TrackOptions(step=0.001, monitors=monitors)
        runs = run_trials(planar3r, paper_path, starts, jobs=2, options=options)
        batch = track_batch(planar3r, paper_path, starts[3:], [np.zeros((1, 3))] * 3, None, options)
        for run, (alone,) in zip(runs[3:], batch, strict=True):
            for name, value in vars(alone).items():
                if isinstance(value, np.ndarray):
                    assert np.array_equal(getattr(run, name), value, equal_nan=True), name
            assert run.event == alone.event and run.counters == alone.counters
            assert (run.limit_distance is None) is (not monitors)


@pytest.mark.parametrize("arm,path_file,kind", [("panda", "panda_circle.csv", "pose"),
                                                ("ur5", "ur5_tool_axis.csv", "axis")])
def test_a_lanes_run_does_not_depend_on_the_other_lanes_of_its_batch(arm, path_file, kind):
    # the same runs, bitwise, in one batch or in any split of it (the search may split a batch over
    # processes): on the Panda a pose task whose Newton iterations leave some lanes iterating alone
    robot = load_robot(arm)
    path = Path.from_csv(ROOT / "paths" / path_file)
    starts = list(sample_starts(robot, path, task=kind, count=6, seed=1))
    options = TrackOptions(step=0.004)
    shifts = [np.zeros((1, robot.nv))] * len(starts)
    whole = track_batch(robot, path, starts, shifts, kind, options)
    parts = (track_batch(robot, path, starts[:2], shifts[:2], kind, options)
             + track_batch(robot, path, starts[2:], shifts[2:], kind, options))
    assert len(whole) == 6 and (kind != "pose" or max(run.newton_iterations.max() for (run,) in whole) > 1)
    for (a,), (b,) in zip(whole, parts, strict=True):
        for name in ("t", "q", "z", "stage_z", "residual", "task_gram", "newton_iterations"):
            assert np.array_equal(getattr(a, name), getattr(b, name), equal_nan=True), name
        assert a.event == b.event and a.counters == b.counters


@pytest.mark.parametrize("arm,path_file,kind", [("panda", "panda_circle.csv", "pose"),
                                                ("ur5", "ur5_tool_axis.csv", "axis"),
                                                ("ur5", "ur5_line.csv", "xyz")])
def test_a_row_of_the_batched_solver_does_not_depend_on_how_many_rows_it_steps_with(arm, path_file, kind):
    # lanes stop as a batch runs: a row's steps are the same, bitwise, alone in the batch or with others
    robot = load_robot(arm)
    path = Path.from_csv(ROOT / "paths" / path_file)
    task = make_task(robot, path, kind)
    starts = np.array([robot.to_q(s) for s in sample_starts(robot, path, task, count=5, seed=1)])

    def rows(Y0):  # per lane, its y and z after each step while it is in the batch
        solver = BatchLobattoIIIA(BatchTrackingDAE(task), path.t_start, Y0, path.t_end,
                                  (path.t_end - path.t_start) / 200)
        out: dict[int, list] = {int(lane): [] for lane in solver.lanes}
        for _ in range(40):
            solver.step()
            for row, lane in enumerate(solver.lanes):
                out[int(lane)].append(np.concatenate([solver.y[row], solver.z[row]]))
        return {lane: np.array(steps) for lane, steps in out.items()}

    together = rows(starts)
    assert len(starts) == 5 and sum(len(steps) for steps in together.values()) > 100
    for k in range(len(starts)):
        assert np.array_equal(rows(starts[k:k + 1])[0], together[k])


def test_a_start_already_below_the_singular_tolerance_stops_there_alone_or_in_a_batch(planar3r, paper_path):
    # a run stops where sigma_min is below the tolerance: the Table 1 start (0.899) is there from the start
    options = TrackOptions(step=0.0005, singular_tol=1.0)
    single = track(planar3r, paper_path, TABLE1_START, options=options)
    assert single.status is TrackStatus.SINGULARITY and single.steps == 0 and single.event.step == 0
    assert single.event.t_star == paper_path.t_start and len(single.t) == 1
    assert single.sigma_min[0] == pytest.approx(0.8993578, abs=1e-6)
    (low,), (going,) = track_batch(planar3r, paper_path, [TABLE1_START, CHOSEN], [np.zeros(3)] * 2,
                                   options=options)
    assert_same_run(low, single)
    assert_same_run(going, track(planar3r, paper_path, CHOSEN, options=options))
    assert going.reached

"""Start-configuration search: the paper's example, a UR5 position path, the command line."""

import base64
import concurrent.futures as cf
import importlib.metadata
import io
import json
import multiprocessing
import os
import re
import signal
import time

import numpy as np
import pytest
import yourdfpy
from conftest import PAPER_PATH, PLANAR3R, ROOT
from scipy.optimize import minimize

import kinsmooth.workers as workers_module
from kinsmooth import Path, Robot, TrackStatus, load_robot
from kinsmooth.barrier_map import barrier_map
from kinsmooth.cli import main
from kinsmooth.costs import make_cost
from kinsmooth.errors import UnreachableStart
from kinsmooth.intersections import path_intersections
from kinsmooth.search import refine, run_trials, sample_starts, search
from kinsmooth.show.json_report import trial_summary
from kinsmooth.show.search_report import ProgressBar
from kinsmooth.tasks import make_task
from kinsmooth.workers import Workers

PLANAR = PLANAR3R
UR5_PATH = ROOT / "paths" / "ur5_line.csv"
UR5_URDF = importlib.metadata.distribution("example-robot-data").locate_file(
    "cmeel.prefix/share/example-robot-data/robots/ur_description/urdf/ur5_robot.urdf")
#: Paper Table 1: the unsuccessful trial, stopped at step 314, t = 3.1430 by joint 2.
TABLE1_START = [0.8030, 0.7816, -0.5946]
#: Paper Table 4: the start accepted without optimisation (checked only up to C, t = 3.1225).
TABLE4_START = [0.8516, 0.2157, 0.8078]
LIMIT = np.pi / 3


def paper_fk(q):
    """Paper Eq. 12."""
    q1, q12, q123 = q[0], q[0] + q[1], q[0] + q[1] + q[2]
    return np.array([4 * np.cos(q1) + 2 * np.cos(q12) + np.cos(q123),
                     4 * np.sin(q1) + 2 * np.sin(q12) + np.sin(q123)])


POINT_A = np.array([3.3, 3.3 * np.sqrt(3)])


@pytest.fixture(scope="module")
def paper_search(planar3r, paper_path):
    cost = make_cost("start", planar3r, [0.0, 0.0, 0.0])
    return search(planar3r, paper_path, cost=cost, candidates=24, seed=1, step=0.0005,
                  extra_starts=[TABLE1_START, TABLE4_START], min_margin=0)  # the paper's Table 6


def test_candidates_are_distinct_ik_solutions_inside_the_limits(planar3r, paper_path):
    starts = sample_starts(planar3r, paper_path, count=24, seed=1)
    assert len(starts) == 24
    for q in starts:
        assert np.linalg.norm(paper_fk(q) - POINT_A) < 1e-10
        assert np.all(np.abs(q) <= LIMIT)
    gaps = [np.max(np.abs(a - b)) for i, a in enumerate(starts) for b in starts[i + 1:]]
    assert min(gaps) > 1e-3
    # They spread over the self-motion curve: q3 spans most of [-pi/3, pi/3].
    q3 = np.array(starts)[:, 2]
    assert q3.max() - q3.min() > 1.5


def test_candidates_are_reproducible_with_the_seed(planar3r, paper_path):
    a = sample_starts(planar3r, paper_path, count=8, seed=3)
    assert np.array_equal(np.array(a), np.array(sample_starts(planar3r, paper_path, count=8, seed=3)))
    assert not np.array_equal(np.array(a), np.array(sample_starts(planar3r, paper_path, count=8, seed=4)))


def test_candidates_from_seeds_shared_out_over_workers_are_the_serial_ones(planar3r, paper_path):
    """The workers solve pieces of the seeds (each seed's iteration its own): the same starts, bitwise, on
    a redundant planar task and on the Panda's pose task; a piece per batch of trials' worth of seeds
    (32 candidates'), so that fewer are solved here alone."""
    panda = load_robot("panda")
    circle = Path.from_csv(ROOT / "paths" / "panda_circle.csv")
    for robot, path in ((planar3r, paper_path), (panda, circle)):
        task = make_task(robot, path)
        for count in (32, 64):
            serial = np.array(sample_starts(robot, path, count=count, seed=2))
            for jobs in (2, 3):
                with Workers(robot, path, task, jobs=jobs) as workers:
                    shared = sample_starts(robot, path, task, count=count, seed=2, workers=workers)
                    started = workers.ahead(_sleep, 0.0) is not None  # a worker was started for the seeds
                assert np.array_equal(np.array(shared), serial) and started == (count == 64)
    with Workers(planar3r, paper_path, make_task(planar3r, paper_path), jobs=2) as workers:
        for path, task in ((Path.from_csv(PAPER_PATH), None), (paper_path, "xy")):  # not the workers' own
            with pytest.raises(ValueError, match="another robot, path or task"):
                sample_starts(planar3r, path, task, workers=workers)


TWO_LINK = """<?xml version="1.0"?>
<robot name="planar2r">
  <link name="base"/><link name="l1"/><link name="l2"/><link name="tip"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="1 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="tip_joint" type="fixed"><parent link="l2"/><child link="tip"/><origin xyz="1 0 0"/></joint>
</robot>
"""


def test_non_redundant_task_gives_the_distinct_ik_branches(tmp_path):
    urdf = tmp_path / "planar2r.urdf"
    urdf.write_text(TWO_LINK)
    robot = Robot.from_urdf(urdf, frame="tip")
    line = tmp_path / "line.csv"
    line.write_text("t,x,y\n0,1.2,0.5\n1,1.2,0.9\n")
    starts = sample_starts(robot, Path.from_csv(line), count=16)
    # Closed-form IK of a 1-1 two-link arm at (1.2, 0.5): elbow up and elbow down.
    x, y = 1.2, 0.5
    q2 = np.arccos((x * x + y * y - 2) / 2)
    branches = [np.array([np.arctan2(y, x) - np.arctan2(np.sin(s * q2), 1 + np.cos(s * q2)), s * q2])
                for s in (1, -1)]
    assert len(starts) == 2
    for b in branches:
        assert min(np.max(np.abs(q - b)) for q in starts) < 1e-9
    result = search(robot, Path.from_csv(line), candidates=16, step=0.01)
    assert result.refinement is not None and result.refinement.dim == 0
    assert result.chosen is result.best


def test_paper_table1_start_fails_at_joint_2(paper_search):
    trial = next(tr for tr in paper_search.trials if tr.origin == "given"
                 and np.allclose(tr.q0, TABLE1_START))
    assert trial.status == TrackStatus.JOINT_LIMIT.value
    assert trial.run.event.joint_index == 1
    assert trial.run.event.step == 314
    assert trial.t_stop == pytest.approx(3.1430, abs=1e-9)
    assert trial.fraction == pytest.approx((3.3 - 3.1430) / 0.4, abs=1e-9)


def test_paper_table4_start_fails_at_joint_3_after_c(paper_search):
    trial = next(tr for tr in paper_search.trials if tr.origin == "given"
                 and np.allclose(tr.q0, TABLE4_START))
    assert trial.status == TrackStatus.JOINT_LIMIT.value
    assert trial.run.event.joint_index == 2
    assert trial.run.joints[-1][2] > LIMIT > trial.run.joints[-2][2]
    assert trial.t_stop < 3.1225   # it passes the paper's intersection point C, then fails before B


def test_paper_search_beats_table6(paper_search, planar3r):
    result = paper_search
    assert result.feasible and result.best is not None
    chosen = result.chosen
    assert chosen.reached
    assert chosen.cost <= 0.9885
    assert chosen.cost == pytest.approx(float(chosen.q0 @ chosen.q0), abs=1e-12)
    assert chosen.cost <= result.best.cost
    assert np.linalg.norm(paper_fk(chosen.q0) - POINT_A) < 1e-10
    assert all(planar3r.limit_violation(q) is None for q in chosen.run.q)
    assert chosen.run.max_residual < 1e-9
    # An independent computation: the minimum-norm IK point at A (SLSQP on Eq. 12) is feasible, and the
    # search lands on it; it is close to the paper's optimised start [0.7614, 0.5982, 0.2245].
    ref = minimize(lambda q: q @ q, [0.76, 0.6, 0.22], method="SLSQP", options={"ftol": 1e-14},
                   constraints={"type": "eq", "fun": lambda q: paper_fk(q) - POINT_A})
    assert chosen.cost == pytest.approx(ref.fun, abs=1e-7)
    assert np.allclose(chosen.q0, [0.7614, 0.5982, 0.2245], atol=2e-3)


def test_refinement_never_returns_a_worse_start(planar3r, paper_path):
    cost = make_cost("checkpoints", planar3r)
    result = search(planar3r, paper_path, cost=cost, candidates=6, seed=2, refine_evaluations=8)
    assert result.best is not None
    assert result.chosen.cost <= result.best.cost
    # Refining from the refined start (a local minimum) cannot make it worse either.
    again, summary = refine(planar3r, paper_path, make_task(planar3r, paper_path), cost, result.chosen,
                            evaluations=5)
    assert summary.cost <= result.chosen.cost
    assert again is None or again.cost < result.chosen.cost


def test_parallel_trials_match_serial(planar3r, paper_path):
    starts = sample_starts(planar3r, paper_path, count=4, seed=5)
    serial = run_trials(planar3r, paper_path, starts, jobs=1)
    parallel = run_trials(planar3r, paper_path, starts, jobs=2)
    for a, b in zip(serial, parallel, strict=True):
        assert a.status is b.status and a.steps == b.steps
        assert np.array_equal(a.joints, b.joints)


def test_unreachable_first_point_names_the_point_and_the_reach(planar3r, tmp_path):
    far = tmp_path / "far.csv"
    far.write_text("t,x,y\n0,8,0\n1,7.5,0\n")
    with pytest.raises(UnreachableStart, match=r"first point \(8, 0\) at t = 0 is out of reach") as info:
        sample_starts(planar3r, Path.from_csv(far), count=4)
    assert info.value.reach == pytest.approx(7.0)       # links 4 + 2 + 1
    assert info.value.distance == pytest.approx(1.0, abs=1e-6)


# -- UR5 -------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def ur5_search():
    robot = Robot.from_urdf(str(UR5_URDF), frame="tool0")
    path = Path.from_csv(UR5_PATH)
    return robot, path, search(robot, path, candidates=6, seed=0, step=0.002, refine_evaluations=10)


def test_ur5_search_finds_distinct_classified_starts(ur5_search):
    robot, path, result = ur5_search
    assert len(result.trials) == 6
    starts = np.array([tr.q0 for tr in result.trials])
    gaps = [np.max(np.abs(a - b)) for i, a in enumerate(starts) for b in starts[i + 1:]]
    assert min(gaps) > 0.1
    for tr in result.trials:
        assert tr.status in {s.value for s in TrackStatus}
        assert 0.0 < tr.fraction <= 1.0
        assert tr.reached == (tr.fraction == pytest.approx(1.0))
        assert tr.reached or tr.run.event is not None


def test_ur5_chosen_run_stays_on_the_path_inside_the_limits(ur5_search):
    robot, path, result = ur5_search
    run = result.chosen.run
    assert run.reached and run.t_stop == pytest.approx(path.t_end)
    assert result.chosen.cost <= result.best.cost
    assert run.max_residual < 1e-9
    assert np.all(run.joints >= robot.lower) and np.all(run.joints <= robot.upper)
    # Independent forward kinematics (yourdfpy) against the straight line x = 0.4, y = t - 0.2, z = 0.3.
    urdf = yourdfpy.URDF.load(str(UR5_URDF), load_meshes=False, build_collision_scene_graph=False,
                              load_collision_meshes=False)
    for k in list(range(0, run.steps + 1, 20)) + [run.steps]:
        urdf.update_cfg(dict(zip(robot.joint_names, run.joints[k], strict=True)))
        position = urdf.get_transform(frame_to="tool0")[:3, 3]
        assert np.allclose(position, [0.4, run.t[k] - 0.2, 0.3], atol=1e-9)


# -- command line ----------------------------------------------------------------------------------
def test_cli_search_on_the_paper_example(tmp_path, capsys):
    out = tmp_path / "out"
    code = main(["--urdf", str(PLANAR), "--path", str(PAPER_PATH), "--cost", "start", "--neutral", "0,0,0",
                 "--candidates", "12", "--compare-at", "3.1225", "--step", "0.0005", "--trace",
                 "--min-margin", "0", "--out", str(out)])
    text = capsys.readouterr().out
    assert code == 0
    assert "comparison (paper Table 6)" in text and "At t = 3.1225 (with optimisation)" in text
    report = json.loads((out / "report.json").read_text())
    assert len(report["trials"]) == 12
    assert set(report["trials"][0]) >= {"q0", "status", "t_stop", "fraction", "cost"}
    assert report["chosen"]["cost"] <= 0.9885
    rows = (out / "trajectory.csv").read_text().splitlines()
    assert len(rows) == 802
    assert np.allclose([float(v) for v in rows[1].split(",")[2:5]], report["chosen"]["q0"], atol=1e-11)


def test_cli_classifies_an_extra_start(capsys):
    code = main(["--urdf", str(PLANAR), "--path", str(PAPER_PATH), "--candidates", "2", "--barrier-check",
                 "off", "--refine-evaluations", "0", "--also-try", ",".join(map(str, TABLE1_START)),
                 "--step", "0.0005", "--trace"])
    row = [line for line in capsys.readouterr().out.splitlines() if line.startswith("  2 given")]
    assert code in (0, 1) and len(row) == 1
    assert "joint_limit" in row[0] and "t = 3.1430, joint2" in row[0]


def test_progress_bar_draws_on_a_terminal_and_writes_sparse_lines_elsewhere():
    class Terminal(io.StringIO):
        def isatty(self):
            return True

    tty, pipe, silent = Terminal(), io.StringIO(), io.StringIO()
    for stream in (tty, pipe, silent):
        bar = ProgressBar(stream, width=10, lines=stream is not silent)
        bar(1, 4, 0)
        bar(4, 4, 2)
    assert tty.getvalue() == ("\rtrials [##........] 1/4, 0 reached the end"
                              "\rtrials [##########] 4/4, 2 reached the end\n")
    assert pipe.getvalue() == "trials 1/4 (25 %), 0 reached the end\ntrials 4/4 (100 %), 2 reached the end\n"
    assert silent.getvalue() == ""


def test_progress_lines_come_at_each_tenth_and_restart_with_the_next_trials():
    pipe = io.StringIO()
    bar = ProgressBar(pipe)
    for total in (200, 3):          # e.g. the min-norm trials, then the fallback resolution's
        for done in range(1, total + 1):
            bar(done, total, 0)
    lines = pipe.getvalue().splitlines()
    first = ["1/200"] + [f"{20 * k}/200" for k in range(1, 11)]     # the first done, then every tenth
    assert [line.split()[1] for line in lines] == first + ["1/3", "2/3", "3/3"]


def test_a_search_says_why_it_tracks_the_starts_again_with_the_fallback_resolution():
    # the tight 4R arm's sweep: no minimum-norm trial reaches the end, the joint-limit resolution's do; a
    # progress with a note() is told between the two sets of trials (the CLI's bar prints it as a line)
    class Recorder:
        def __init__(self):
            self.log = []

        def __call__(self, done, total, reached):
            self.log.append((done, total, reached))

        def note(self, text):
            self.log.append(text)

    recorder = Recorder()
    robot = Robot.from_urdf(ROOT / "robots" / "planar4r_tight.urdf")
    result = search(robot, Path.from_csv(ROOT / "paths" / "planar4r_sweep.csv"), candidates=4, step=0.01,
                    refine_evaluations=0, progress=recorder)
    (first, note, second) = recorder.log
    assert first == (4, 4, 0) and second[:2] == (4, 4) and second[2] == len(result.feasible) > 0
    assert note.startswith("no trial reached the end") and "'limits' redundancy resolution" in note
    pipe = io.StringIO()
    ProgressBar(pipe).note(note)
    assert pipe.getvalue() == note + "\n"


def test_cli_says_when_nothing_is_smooth(tmp_path, capsys):
    # Both waypoints are reachable, but the chord between them passes within 4.6 of the base, where the
    # limits cannot bend the arm enough (below about 5.2).
    chord = tmp_path / "chord.csv"
    chord.write_text("t,x,y\n3.3,3.3,5.71576766497729\n2.0,5.168,-1.881\n")
    out = tmp_path / "out"
    code = main(["--urdf", str(PLANAR), "--path", str(chord), "--candidates", "6", "--quiet",
                 "--step", "0.001", "--out", str(out)])
    text = capsys.readouterr().out
    assert code == 1
    assert "NOT SMOOTH: none of the 6 candidate starts tracks the whole path; the furthest" in text
    report = json.loads((out / "report.json").read_text())
    assert report["chosen"] is None and report["reached"] == 0
    furthest = max(report["trials"], key=lambda tr: tr["fraction"])
    assert report["fraction"] == furthest["fraction"] < 1.0     # trajectory.csv holds the furthest run


def test_cli_reports_an_unreachable_waypoint_before_the_search(tmp_path, capsys):
    # From A towards the base: below about 5.2 from the base the limits cannot bend the arm enough.
    short = tmp_path / "inward.csv"
    short.write_text("t,x,y\n3.3,3.3,5.71576766497729\n2.0,2.0,3.46410161513775\n")
    out = tmp_path / "out"
    assert main(["--urdf", str(PLANAR), "--path", str(short), "--quiet", "--out", str(out)]) == 1
    text = capsys.readouterr().out
    assert "NOT SMOOTH: waypoint 1 (line 3, t = 2) has no inverse kinematics solution" in text
    assert json.loads((out / "report.json").read_text())["status"] == "unreachable"


@pytest.mark.parametrize("extra, needle", [
    (["--neutral", "0,0"], "--neutral takes 3 numbers"),
    (["--cost", "comfort"], "--cost: unknown cost 'comfort'"),
    (["--jobs", "0"], "--jobs: must be a positive integer"),
    (["--candidates", "0"], "--candidates: must be an integer from 1 to 2048"),
    (["--candidates", "300000000"], "--candidates: must be an integer from 1 to 2048"),
    (["--seed", "-1"], "--seed: must be an integer >= 0"),
    (["--checkpoints", "100000000"], "--checkpoints: must be an integer from 2 to 10000"),
])
def test_cli_rejects_bad_search_options(capsys, extra, needle):
    assert main(["--urdf", str(PLANAR), "--path", str(PAPER_PATH)] + extra) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0]


def test_cli_rejects_an_unreachable_first_point(tmp_path, capsys):
    far = tmp_path / "far.csv"
    far.write_text("t,x,y\n0,8,0\n1,7.5,0\n")
    assert main(["--urdf", str(PLANAR), "--path", str(far)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "(8, 0)" in err[0] and "reaches at most about 7 m" in err[0]


def test_eq15_rejects_a_trial_arriving_at_c_in_the_singular_configuration(planar3r, paper_path):
    """A start tracked backwards from q_s at C (see tests/test_barriers.py) is rejected by Eq. 15."""
    task = make_task(planar3r, paper_path)
    intersections = path_intersections(task, barrier_map(task))
    arriving, table2 = [0.87731, 0.70618, -0.88921], [0.8516, 0.2157, 0.8078]
    result = search(planar3r, paper_path, task=task, candidates=2, refine_evaluations=0, step=0.0005,
                    extra_starts=[arriving, table2], intersections=intersections)
    rejected, accepted = result.trials[-2], result.trials[-1]
    assert rejected.status == "interrupted" and not rejected.reached
    assert rejected.interruption.barrier == "q2 = pi/3, q3 = -pi/3"
    assert rejected.interruption.t == pytest.approx(3.1225, abs=1e-4)
    assert rejected.interruption.distance2 < 1e-3
    assert accepted.interruption is None and accepted.status == "joint_limit"
    assert trial_summary(rejected, planar3r)["interruption"]["interrupted"] is True


def test_cli_search_with_barrier_check_writes_the_html_replay(tmp_path, capsys):
    page = tmp_path / "replay.html"
    code = main(["--urdf", str(PLANAR), "--path", str(PAPER_PATH), "--candidates", "4",
                 "--refine-evaluations", "0", "--barrier-check", "on", "--html", str(page), "--quiet"])
    assert code == 0
    commands = json.loads(re.search(r"var commands = (\[.*?\]);", page.read_text()).group(1))
    scene = b"".join(base64.b64decode(c) for c in commands)
    # both crossings of the paper's path (C1: q2 = pi/3, C2: the coupled arc) are marked
    assert b"events/intersection/0" in scene and b"events/intersection/1" in scene


def test_ur5_pose_candidates_cover_the_eight_ik_branches_first():
    """A 6-DOF pose task has at most 8 IK branches for the UR5 (shoulder, elbow, wrist flips); with 16
    candidates every branch is represented before 2 pi-shifted copies are added."""
    robot = load_robot("ur5")
    starts = np.array(sample_starts(robot, Path.from_csv(ROOT / "paths" / "ur5_weld_seam.csv"), "pose", 16))
    wrapped = (starts + np.pi) % (2 * np.pi) - np.pi
    postures = []
    for x in wrapped:
        if not any(np.max(np.abs((x - y + np.pi) % (2 * np.pi) - np.pi)) < 1e-3 for y in postures):
            postures.append(x)
    assert len(postures) == 8
    # the first 8 candidates are the 8 postures
    firsts = wrapped[:8]
    gaps = [np.max(np.abs((a - b + np.pi) % (2 * np.pi) - np.pi)) for i, a in enumerate(firsts)
            for b in firsts[i + 1:]]
    assert min(gaps) > 1e-3


def _pid_of_piece(context, piece):
    time.sleep(0.05)  # long enough for every worker to take a piece
    return piece, os.getpid()


def test_workers_share_the_pieces_and_report_each_once(planar3r, paper_path):
    done = []
    with Workers(planar3r, paper_path, make_task(planar3r, paper_path, None), jobs=2) as workers:
        out = workers.map(_pid_of_piece, list(range(7)), lambda k, result: done.append(k))
        assert [piece for piece, _ in out] == list(range(7)) and sorted(done) == list(range(7))
        assert [piece for piece, pid in out if pid == os.getpid()] == [0, 4, 5, 6]
        assert len({pid for _, pid in out}) == 2
    wide = Workers(planar3r, paper_path, make_task(planar3r, paper_path, None), jobs=3)
    with wide:
        wide.map(_pid_of_piece, [0, 1])  # one worker, then two for more pieces
        assert len({pid for _, pid in wide.map(_pid_of_piece, list(range(6)))}) == 3
    with pytest.raises(ValueError, match="another robot, path or task"):
        run_trials(planar3r, Path.from_csv(PAPER_PATH), [np.zeros(3)], workers=wide)


def test_closed_workers_are_gone_once_joined(planar3r, paper_path):
    # close() lets this process go on while the workers exit; the join (before the next pool's fork, and at
    # the interpreter's exit before concurrent.futures wakes its pools' threads) waits for their processes
    # and threads, where a second shutdown of the pool would return at once: it forgot them in the first
    with Workers(planar3r, paper_path, make_task(planar3r, paper_path, None), jobs=2) as workers:
        workers.map(_pid_of_piece, [0, 1])
        processes = multiprocessing.active_children()
    assert processes and workers_module._CLOSING
    workers_module._join_closing()
    assert not workers_module._CLOSING and not any(process.is_alive() for process in processes)


def _sleep(context, seconds):
    time.sleep(seconds)
    return os.getpid()


def test_work_ahead_runs_on_one_worker_at_a_time_and_is_dropped_when_no_one_takes_it(planar3r, paper_path):
    task = make_task(planar3r, paper_path, None)
    with Workers(planar3r, paper_path, task, jobs=1) as alone:
        alone.map(_sleep, [0.0, 0.0])
        assert alone.ahead(_sleep, 0.0) is None  # no worker
    with Workers(planar3r, paper_path, task, jobs=2) as workers:
        assert workers.ahead(_sleep, 0.0) is None  # none started yet
        workers.map(_sleep, [0.0, 0.0])
        first = workers.ahead(_sleep, 0.0)
        assert first.result() != os.getpid()
        late = workers.ahead(_sleep, 30.0)
        assert workers.ahead(_sleep, 0.0) is None  # the worker is busy with it
    # left running (or queued) when the workers closed: dropped, not waited for
    with pytest.raises((cf.CancelledError, cf.process.BrokenProcessPool)):
        late.result()
    with pytest.raises(ValueError, match="another robot, path or task"):
        refine(planar3r, Path.from_csv(PAPER_PATH), task, make_cost("start", planar3r), None, workers=workers)


def test_the_panda_circles_confirming_run_is_tracked_ahead_by_the_worker_with_the_same_result():
    # the Panda circle's last screening round is around a parabola's vertex, which wins it: with two jobs the
    # worker tracks its run at the user's step while this process screens, and this process takes it
    robot, path = load_robot("panda"), Path.from_csv(ROOT / "paths" / "panda_circle.csv")
    one, two = (search(robot, path, jobs=jobs) for jobs in (1, 2))
    assert (one.refinement.ahead, two.refinement.ahead) == (0, 1)
    assert one.refinement.to_dict() == two.refinement.to_dict() and one.chosen.cost == two.chosen.cost
    assert np.array_equal(one.chosen.q0, two.chosen.q0)
    for name, value in vars(one.chosen.run).items():
        if isinstance(value, np.ndarray):
            assert np.array_equal(getattr(two.chosen.run, name), value, equal_nan=True), name


def test_work_ahead_on_workers_that_were_killed_is_none_or_fails_to_be_taken(planar3r, paper_path):
    # a worker lost (say to the OOM killer) after the trials: nothing to take ahead, the refinement tracks
    # the start itself (kinsmooth.refine._Objective._runs falls back on any failure of the piece)
    with Workers(planar3r, paper_path, make_task(planar3r, paper_path, None), jobs=2) as workers:
        pid = next(p for _, p in workers.map(_pid_of_piece, [0, 1]) if p != os.getpid())
        os.kill(pid, signal.SIGKILL)
        time.sleep(0.5)  # for the pool to notice
        ahead = workers.ahead(_sleep, 0.0)
        if ahead is not None:
            with pytest.raises(cf.BrokenExecutor):
                ahead.result()
        assert workers.ahead(_sleep, 0.0) is None

"""Reconfiguration plans (--reconfigure): intervals from the DAE, the fewest covering segments, transitions.

The shipped UR5 seam spins the tool 900 deg about its axis; wrist 3 turns at most 720 deg (its limits are
[-2 pi, 2 pi]), so no start is smooth and at least one reconfiguration is needed. The plan's count is
checked against an exhaustive minimum cover of the same sampled intervals.
"""

import csv
import dataclasses
import itertools
import json

import numpy as np
import pytest

from kinsmooth.cli import main
from kinsmooth.errors import OptionError, PathFileError
from kinsmooth.path import Path
from kinsmooth.registry import load_robot

SPIN = "paths/ur5_seam_spin.csv"
FAST = ["--candidates", "2", "--reconfigure-samples", "2", "--step", "0.005", "--refine-evaluations", "0"]


def test_between_is_the_same_interpolant_on_the_sub_range_and_reverses():
    path = Path.from_csv(SPIN)
    sub = path.between(0.72, 0.31)
    assert (sub.t_start, sub.t_end, sub.direction) == (0.72, 0.31, -1)
    assert np.array_equal(sub.t[1:-1], path.t[(path.t > 0.31) & (path.t < 0.72)][::-1])
    ts = np.linspace(0.31, 0.72, 17)
    assert np.array_equal(sub.value(ts), path.value(ts))
    assert np.array_equal(sub.rotation(ts), path.rotation(ts))
    assert np.array_equal(path.between(0.2, 0.9).derivative(ts), path.derivative(ts))
    for bad in ((0.5, 0.5), (-0.1, 0.5), (0.5, 1.2)):
        with pytest.raises(PathFileError, match="sub-path"):
            path.between(*bad)


def test_an_interval_from_a_mid_run_configuration_retraces_the_run_both_ways():
    """The paper's Table 1 trial stops at step 314 (joint 2 past pi/3): from its configuration at step 150
    a backward and a forward run give back the same interval, the same steps, to the start."""
    from kinsmooth import Robot, track
    from kinsmooth.intervals import Grid, interval_from_runs
    robot, path = Robot.from_urdf("robots/planar3r.urdf"), Path.from_csv("paths/paper_line.csv")
    start, h = [0.8030, 0.7816, -0.5946], 0.0005
    run = track(robot, path, start, step=h)
    grid = Grid(path, h)
    whole = interval_from_runs(robot, grid, (path.t_start, np.array(start)), run, None)
    assert whole.ends[0] is None and whole.ends[1]["kind"] == "joint_limit"
    assert whole.ends[1]["joint"] == "joint2" and whole.ends[1]["step"] == 314
    assert (whole.a, whole.b) == (0, 313) and whole.rows["t"][-1] > whole.ends[1]["t_star"]
    assert np.all(whole.rows["joints"] <= robot.upper) and np.all(whole.rows["joints"] >= robot.lower)
    t_c, x = run.t[150], run.joints[150]
    forward = track(robot, path.between(t_c, path.t_end), x, step=h)
    backward = track(robot, path.between(t_c, path.t_start), x, step=h)
    assert backward.sigma_min is not None  # read before (a report): no field of the run, nor of its rows
    mid = interval_from_runs(robot, grid, (t_c, x), forward, backward)
    joined = dataclasses.replace(run, **mid.rows)
    assert np.array_equal(joined.sigma_min, np.concatenate([backward.sigma_min[::-1], forward.sigma_min[1:]])[
        :len(joined.t)])
    assert (mid.a, mid.b) == (whole.a, whole.b) and mid.ends[0] is None
    assert mid.ends[1]["t_star"] == pytest.approx(whole.ends[1]["t_star"], abs=1e-9)
    assert np.allclose(mid.rows["t"], whole.rows["t"], atol=1e-12, rtol=0)
    # the printed start is rounded to 4 decimals, off the path; the first step lands on it
    assert np.max(np.abs(mid.rows["joints"][1:] - whole.rows["joints"][1:])) < 1e-8
    assert mid.rows["residual"][0] <= 1e-9 < whole.rows["residual"][0]


def _rows(folder):
    with open(folder / "trajectory.csv") as fh:
        return list(csv.DictReader(fh))


def _minimum_cover(intervals, t0, t1, h):
    """Fewest intervals (t_a, t_b), in path order, whose chain covers [t0, t1] with each overlapping the
    next at a point: exhaustive over subsets (independent of the planner's greedy and programme)."""
    sign = np.sign(t1 - t0)
    spans = [tuple(sorted(((a - t0) * sign, (b - t0) * sign))) for a, b in intervals]
    end = (t1 - t0) * sign
    for k in range(1, len(spans) + 1):
        for subset in itertools.combinations(sorted(spans), k):
            reach = 0.0
            ok = subset[0][0] <= h / 2
            for a, b in subset:
                ok = ok and a <= reach + h / 2
                reach = max(reach, b)
            if ok and reach >= end - h / 2:
                return k
    return None


@pytest.fixture(scope="module")
def spin_plan(tmp_path_factory):
    out = tmp_path_factory.mktemp("spin")
    status = main(["--robot", "ur5", "--path", SPIN, *FAST, "--reconfigure", "--out", str(out), "--quiet",
                   "--plots", str(out / "plots"), "--html", str(out / "replay.html"), "--rate", "100"])
    assert (out / "plots" / "joints.png").stat().st_size > 0  # segments coloured, transitions drawn
    return status, json.loads((out / "report.json").read_text()), _rows(out), out


def test_replay_draws_each_segment_and_each_reconfiguration_move(spin_plan):
    import base64
    import re

    import umsgpack
    _, report, _, out = spin_plan
    text = (out / "replay.html").read_text(encoding="utf-8")
    encoded = json.loads(re.search(r"var commands = (\[.*?\]);", text).group(1))
    paths = {umsgpack.unpackb(base64.b64decode(c)).get("path") for c in encoded}
    for k in range(len(report["segments"])):
        assert f"/meshcat/path/segment/{k}/line" in paths
    for k in range(len(report["reconfigurations"])):
        assert f"/meshcat/path/reconfiguration/{k}/line" in paths
    assert f"/meshcat/path/reconfiguration/{len(report['reconfigurations'])}/line" not in paths


def test_spin_has_no_smooth_start_and_is_covered_with_the_fewest_reconfigurations(spin_plan, capsys):
    status, report, _, _ = spin_plan
    assert status == 0
    assert report["reached"] == 0 and all(tr["status"] != "reached" for tr in report["trials"])
    intervals = [(iv["t_start"], iv["t_end"]) for iv in report["reconfigure"]["intervals"]]
    assert not any(abs(a - 0) < 1e-12 and abs(b - 1) < 1e-12 for a, b in intervals)  # none covers alone
    fewest = _minimum_cover(intervals, 0.0, 1.0, 0.005)
    assert len(report["segments"]) == fewest
    assert len(report["reconfigurations"]) == fewest - 1 >= 1


def test_spin_segments_are_smooth_inside_the_limits_and_join_at_their_transitions(spin_plan):
    _, report, rows, _ = spin_plan
    robot = load_robot("ur5")
    segments, moves = report["segments"], report["reconfigurations"]
    joints = np.array([[float(r[name]) for name in robot.joint_names] for r in rows])
    assert np.all(joints >= robot.lower) and np.all(joints <= robot.upper)
    assert max(float(r["residual"]) for r in rows) <= 1e-9
    assert all(s["max_residual"] <= 1e-9 for s in segments)
    label = np.array([int(r["segment"]) for r in rows])
    assert np.all(np.diff(label) >= 0) and label[-1] == len(segments) - 1
    assert segments[0]["t_start"] == 0.0 and segments[-1]["t_end"] == 1.0
    for before, move, after in zip(segments[:-1], moves, segments[1:], strict=True):
        assert before["t_end"] == move["t"] == pytest.approx(after["t_start"], abs=1e-12)
        assert before["q_end"] == move["q_from"] and after["q_start"] == move["q_to"]
        distance = np.linalg.norm(np.subtract(move["q_to"], move["q_from"]))
        assert move["joint_distance"] == pytest.approx(distance)
        for s in np.linspace(0, 1, 101):  # the linear joint-space move stays inside the limits
            q = (1 - s) * np.array(move["q_from"]) + s * np.array(move["q_to"])
            assert np.all(q >= robot.lower) and np.all(q <= robot.upper)
        assert before["barrier"]["kind"] == "coupled_singularity"
        assert before["barrier"]["joint"] == "wrist_3_joint"


def test_a_plan_with_reconfigurations_gets_no_time_law_and_says_so(spin_plan, tmp_path, capsys):
    # a time law is made for one smooth run: the spin plan stops to change posture (asked with --rate)
    _, report, _, out = spin_plan
    assert report["reconfigurations"] and report["timing"] is None and not (out / "timed.csv").exists()
    assert main(["--robot", "ur5", "--path", SPIN, *FAST, "--reconfigure", "--rate", "100"]) == 0
    out = capsys.readouterr().out
    assert "no time law: a time law is made for one smooth run, and this plan stops " in out


def test_reconfigure_always_on_the_paper_path_is_the_search_run(tmp_path):
    common = ["--urdf", "robots/planar3r.urdf", "--path", "paths/paper_line.csv", "--candidates", "8",
              "--barrier-check", "off", "--step", "0.002",
              "--refine-evaluations", "0", "--quiet"]
    common += ["--max-joint-acc", "5"]  # asks for a time law
    assert main([*common, "--out", str(tmp_path / "search")]) == 0
    assert main([*common, "--reconfigure", "always", "--out", str(tmp_path / "plan")]) == 0
    report = json.loads((tmp_path / "plan" / "report.json").read_text())
    assert report["reconfigurations"] == [] and len(report["segments"]) == 1
    # no reconfiguration: the one smooth run is timed as the search's is
    assert (tmp_path / "plan" / "timed.csv").read_text() == (tmp_path / "search" / "timed.csv").read_text()
    plan, search = _rows(tmp_path / "plan"), _rows(tmp_path / "search")
    assert [r.pop("segment") for r in plan] == ["0"] * len(plan)
    assert plan == search


@pytest.mark.parametrize("extra", [["--reconfigure", "--start", "0.8,0.78,-0.59"],
                                   ["--reconfigure", "sometimes"],
                                   ["--reconfigure", "--reconfigure-samples", "0"]])
def test_bad_reconfigure_input_exits_2(extra, capsys):
    status = main(["--urdf", "robots/planar3r.urdf", "--path", "paths/paper_line.csv", *extra])
    assert status == 2
    err = capsys.readouterr().err
    assert err.startswith("kinsmooth: error:") and "reconfigure" in err and "Traceback" not in err


def test_api_rejects_reconfigure_with_a_start():
    from kinsmooth.api import plan
    with pytest.raises(OptionError, match="reconfigure"):
        plan("robots/planar3r.urdf", "paths/paper_line.csv", start=[0.8, 0.78, -0.59], reconfigure=True)
    with pytest.raises(OptionError, match="reconfigure"):
        plan("robots/planar3r.urdf", "paths/paper_line.csv", reconfigure="sometimes")


def test_api_reconfigure_always_on_the_paper_path_keeps_the_search_run():
    from kinsmooth.api import plan
    options = {"candidates": 4, "refine_evaluations": 0, "step": 0.002}
    found = plan("robots/planar3r.urdf", "paths/paper_line.csv", **options)
    planned = plan("robots/planar3r.urdf", "paths/paper_line.csv", reconfigure="always", **options)
    assert planned.reconfiguration.covered and planned.reconfiguration.reconfigurations == []
    assert planned.reached and np.array_equal(planned.joints, found.joints)
    assert np.array_equal(planned.reconfiguration.segment_of_row, np.zeros(len(found.t)))


def test_no_start_that_moves_is_a_plan_that_covers_nothing(capsys):
    # every start below the singular tolerance (the paper's line: sigma_min 1.13 at A) stops at step 0
    status = main(["--urdf", "robots/planar3r.urdf", "--path", "paths/paper_line.csv", "--singular-tol",
                   "1.2", "--candidates", "8", "--reconfigure", "--step", "0.002", "--refine-evaluations",
                   "0", "--quiet"])
    out = capsys.readouterr().out
    assert status == 1 and out.startswith("NOT SMOOTH: ") and "only up to t = 3.3000" in out

"""Issue 12 (practical): reachability first, a step that follows the path, --interp, starts as the files
hold them, distinct-start counts, --lock on the chain, compact output."""

import json

import numpy as np
import pytest
from conftest import ROOT

from kinsmooth import Path, UnreachableWaypoint, plan
from kinsmooth.cli import main
from kinsmooth.errors import OptionError
from kinsmooth.path import DEFAULT_MAX_DISPLACEMENT, DEFAULT_MAX_ROTATION
from kinsmooth.reachability import check_reachability
from kinsmooth.registry import load_robot
from kinsmooth.robot import Robot
from kinsmooth.search import DEDUP_TOL, inverse_kinematics, sample_starts
from kinsmooth.tasks import make_task
from kinsmooth.tracker import track

PATHS = ROOT / "paths"
SEAM = PATHS / "ur5_weld_seam.csv"


def write(tmp_path, name: str, text: str):
    file = tmp_path / name
    file.write_text(text)
    return file


def far_seam(tmp_path):
    """The UR5 weld seam with waypoint 6 moved 1 m out along x, beyond the arm's reach."""
    lines = SEAM.read_text().splitlines()
    assert lines[9].startswith("0.6,0.45,")
    lines[9] = lines[9].replace("0.6,0.45,", "0.6,1.45,")
    return write(tmp_path, "far.csv", "\n".join(lines) + "\n")


# -- 2: reachability first ---------------------------------------------------------------------------
def test_an_unreachable_waypoint_is_reported_before_the_search(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["--robot", "ur5", "--path", str(far_seam(tmp_path)), "--out", str(out)]) == 1
    text = capsys.readouterr().out
    assert ("waypoint 6 (line 10, t = 0.6) has no inverse kinematics solution inside the joint limits "
            "(closest pose error") in text
    assert "candidate starts" not in text  # no trial was tracked
    report = json.loads((out / "report.json").read_text())
    assert report["status"] == "unreachable" and report["waypoint"]["index"] == 6
    assert not (out / "trajectory.csv").exists()
    # independent bound: the point is farther from the shoulder than the UR5's links can stretch
    robot = load_robot("ur5")
    closest = np.array(report["waypoint"]["closest"])
    assert len(closest) == 6 and np.all(closest >= robot.lower) and np.all(closest <= robot.upper)
    shoulder = robot.placement(robot.to_q(np.zeros(6)))  # only for units: the base is at the origin
    assert shoulder is not None
    reach = 0.425 + 0.39225 + 0.10915 + 0.09465 + 0.0823 + 0.089159  # sum of the UR5's link offsets [m]
    point = np.array([1.45, 0.03, 0.25])
    assert report["waypoint"]["position_error"] >= np.linalg.norm(point) - reach


def test_an_unreachable_waypoint_of_a_position_task_has_no_orientation_error(tmp_path, capsys):
    rows = "".join(f"{t / 10:g},{0.4 + 0.08 * t:g},0,0.3\n" for t in range(11))
    file = write(tmp_path, "far.csv", "t,x,y,z\n" + rows)
    assert main(["--robot", "ur5", "--path", str(file), "--quiet"]) == 1
    text = capsys.readouterr().out
    assert "has no inverse kinematics solution inside the joint limits (closest position error " in text
    assert " rad)" not in text


def test_reachable_paths_pass_and_plan_raises_for_an_unreachable_one(tmp_path):
    robot = load_robot("ur5")
    for file in (SEAM, PATHS / "ur5_line.csv", PATHS / "ur5_tool_axis.csv"):
        path = Path.from_csv(file)
        assert check_reachability(robot, path, make_task(robot, path, None)) is None
    with pytest.raises(UnreachableWaypoint, match="waypoint 6 ") as info:
        plan("ur5", far_seam(tmp_path), candidates=4)
    assert info.value.waypoint.t == pytest.approx(0.6)


# -- 3: the default step follows the path ------------------------------------------------------------
def test_default_step_from_the_path_speed(tmp_path):
    # a 0.4 m line whose t runs 0..199 (waypoint indices): speed 0.4 / 199 m per unit of t
    rows = "\n".join(f"{k},0.40,{-0.20 + 0.4 * k / 199:.12g},0.30" for k in range(200))
    path = Path.from_csv(write(tmp_path, "indices.csv", "t,x,y,z\n" + rows + "\n"))
    assert path.speeds() == pytest.approx((0.4 / 199, 0.0), rel=1e-9, abs=1e-12)
    assert path.default_step() == pytest.approx(DEFAULT_MAX_DISPLACEMENT * 199 / 0.4, rel=1e-9)
    # a turn of 90 degrees about z at a constant rate: rotation bound pi/2 rad per unit of t
    angles = np.linspace(0, np.pi / 2, 11)
    rows = "\n".join(f"{a / (np.pi / 2):.12g},0.4,0,0.3,0,0,{np.sin(a / 2):.12g},{np.cos(a / 2):.12g}"
                     for a in angles)
    turn = Path.from_csv(write(tmp_path, "turn.csv", "t,x,y,z,qx,qy,qz,qw\n" + rows + "\n"))
    assert turn.default_step() == pytest.approx(DEFAULT_MAX_ROTATION / (np.pi / 2), rel=1e-6)


def test_a_path_in_waypoint_indices_gets_hundreds_of_steps_not_hundreds_of_thousands(tmp_path, capsys):
    rows = "\n".join(f"{k},0.40,{-0.20 + 0.4 * k / 199:.12g},0.30" for k in range(200))
    file = write(tmp_path, "indices.csv", "t,x,y,z\n" + rows + "\n")
    robot = load_robot("ur5")
    path = Path.from_csv(file)
    task = make_task(robot, path, None)
    start, residual = inverse_kinematics(robot, task, 0.0, np.array([0, -1.2, 1.5, -1.9, -1.57, 0.0]))
    assert residual < 1e-10
    run = track(robot, path, start, task=task)
    assert run.reached and run.steps == 800  # 0.4 m in steps of 0.5 mm
    out = tmp_path / "out"
    assert main(["--robot", "ur5", "--path", str(file), "--start", ",".join(map(repr, start.tolist())),
                 "--out", str(out)]) == 0
    assert "step h = 0.24875 (default: at most 0.5 mm and 0.2 deg per step" in capsys.readouterr().out
    assert len((out / "trajectory.csv").read_text().splitlines()) == 1 + 801  # one row per step


# -- 5: --interp -------------------------------------------------------------------------------------
CORNER = "t,x,y\n0,0,0\n1,0.1,0\n2,0.2,0\n3,0.2,0.1\n4,0.2,0.2\n"


def test_linear_interpolation_has_straight_segments_and_c1_corner_blends(tmp_path):
    # 0.1 m per unit of t: a blend starting 0.02 m before the waypoint spans |t - t_i| < 0.2
    path = Path.from_csv(write(tmp_path, "corner.csv", CORNER)).with_interpolation("linear", blend=0.02)
    # outside the blend windows the path is on the segment exactly
    for t, p in ((0.5, (0.05, 0)), (1.5, (0.15, 0)), (2.9, (0.2, 0.09)), (3.5, (0.2, 0.15))):
        np.testing.assert_allclose(path.value(t), p, atol=1e-15)
    # at the 90 degree corner the parabola cuts |v_i - v_(i-1)| tau / 4 off the corner point
    dv, tau = np.array([-0.1, 0.1]), 0.2
    np.testing.assert_allclose(path.value(2.0), np.array([0.2, 0.0]) + dv * tau / 4, atol=1e-15)
    assert path.polyline_deviation() == pytest.approx(0.1 * tau / 4, rel=1e-9)  # distance to either segment
    assert path.polyline_deviation() == pytest.approx(0.02 * np.sin(np.pi / 2) / 4, rel=1e-9)  # blend/4
    # C1: the derivative is continuous across the window edges, and matches finite differences
    for t in (1.8, 2.2, 2.0, 1.93):
        np.testing.assert_allclose(path.derivative(t - 1e-9), path.derivative(t + 1e-9), atol=1e-7)
        np.testing.assert_allclose((path.value(t + 1e-6) - path.value(t - 1e-6)) / 2e-6, path.derivative(t),
                                   atol=1e-6)  # C1: the acceleration jumps at the edges
    spline = Path.from_csv(write(tmp_path, "corner2.csv", CORNER))
    assert spline.polyline_deviation() > 9e-3  # the C2 spline swings off the straight segments
    # a long blend is capped at half the shorter segment: the windows touch but do not overlap
    half = Path.from_csv(write(tmp_path, "corner3.csv", CORNER)).with_interpolation("linear", blend=1.0)
    np.testing.assert_allclose(half.value([1.5, 2.0]), [[0.15, 0.0], [0.2 - 0.1 * 0.5 / 4, 0.1 * 0.5 / 4]],
                               atol=1e-15)


def test_cli_interp_prints_the_deviation(tmp_path, capsys):
    robot = Robot.from_urdf(ROOT / "robots" / "planar2r.urdf")
    file = write(tmp_path, "corner.csv", "t,x,y\n0,1.5,0.2\n1,1.6,0.2\n2,1.6,0.3\n")
    path = Path.from_csv(file)
    start, _ = inverse_kinematics(robot, make_task(robot, path, None), 0.0, np.array([0.0, 1.0]))
    for interp in ("spline", "linear"):
        assert main(["--urdf", str(ROOT / "robots" / "planar2r.urdf"), "--path", str(file),
                     "--interp", interp, "--start", ",".join(map(repr, start.tolist()))]) == 0
        expected = path.with_interpolation(interp).polyline_deviation() * 1e3
        assert (f"interpolation {interp}: largest deviation from the waypoint polyline {expected:.3f} mm"
                in capsys.readouterr().out)


def test_blend_without_linear_interpolation_is_refused(tmp_path, capsys):
    file = write(tmp_path, "corner.csv", "t,x,y\n0,1.5,0.2\n1,1.6,0.2\n2,1.6,0.3\n")
    urdf = str(ROOT / "robots" / "planar2r.urdf")
    assert main(["--urdf", urdf, "--path", str(file), "--blend", "0.01"]) == 2
    assert capsys.readouterr().err == ("kinsmooth: error: --blend sets the corner blends of --interp linear; "
                                       "it does not apply to --interp spline\n")


def test_a_path_too_fast_in_t_for_floating_point_is_one_line(tmp_path, capsys):
    file = write(tmp_path, "fast.csv", "t,x,y,z\n0,0.4,0,0.3\n1e-300,0.4,0.1,0.3\n")
    assert main(["--robot", "ur5", "--path", str(file)]) == 2
    captured = capsys.readouterr()
    assert captured.err == (f"kinsmooth: error: {file}: the path moves too fast in t for floating point (t "
                            "from 0 to 1e-300); rescale t\n") and captured.out == ""


def test_a_task_with_more_coordinates_than_joints_is_refused(tmp_path, capsys):
    file = write(tmp_path, "line.csv", "t,x,y,z\n0,1.5,0.2,0\n1,1.6,0.2,0\n")
    assert main(["--urdf", str(ROOT / "robots" / "planar2r.urdf"), "--path", str(file)]) == 2
    assert "task 'xyz' holds 3 coordinates but the arm has 2 joints" in capsys.readouterr().err


def test_a_planar_arm_refuses_a_task_out_of_its_plane(tmp_path, capsys):
    file = write(tmp_path, "line.csv", "t,x,y,z\n0,3.3,5.7,0\n1,3.2,5.5,0\n")
    with pytest.raises(OptionError, match="task 'xyz' needs motion out of the xy plane, and robot 'planar3r' "
                                          "moves in it only"):
        make_task(Robot.from_urdf(ROOT / "robots" / "planar3r.urdf"), Path.from_csv(file))
    assert main(["--urdf", str(ROOT / "robots" / "planar3r.urdf"), "--path", str(file)]) == 2
    assert "use the xy task (a path of columns t,x,y)" in capsys.readouterr().err


def test_a_trailing_comma_in_a_number_list_is_accepted():
    urdf, path = str(ROOT / "robots" / "planar3r.urdf"), str(ROOT / "paths" / "paper_line.csv")
    assert main(["--urdf", urdf, "--path", path, "--start", "0.7615,0.5989,0.2234,", "--quiet"]) == 0


def test_bad_seed_is_an_option_error(planar3r, paper_path):
    for seed in (-1, 1.5, True):
        with pytest.raises(OptionError, match="seed must be a non-negative integer"):
            sample_starts(planar3r, paper_path, count=4, seed=seed)
        with pytest.raises(OptionError, match="seed must be a non-negative integer"):
            check_reachability(planar3r, paper_path, make_task(planar3r, paper_path), seed=seed)


# -- 6 and 9: sampled starts -------------------------------------------------------------------------
def test_continuous_joints_are_sampled_once_and_printed_as_the_files_hold_them(tmp_path, capsys):
    robot = load_robot("kinova")
    x = robot.neutral_coordinates() + 0.3
    p = robot.placement(robot.to_q(x)).translation
    file = write(tmp_path, "kin.csv", f"t,x,y,z\n0,{p[0]},{p[1]},{p[2]}\n1,{p[0] + 0.05},{p[1]},{p[2]}\n")
    starts = np.array(sample_starts(robot, Path.from_csv(file), "xyz", 16))
    continuous = [j.continuous for j in robot.joints]
    assert np.all(np.abs(starts[:, continuous]) <= np.pi)
    d = starts[:, None, :] - starts[None, :, :]
    d[..., continuous] = (d[..., continuous] + np.pi) % (2 * np.pi) - np.pi
    far = np.max(np.abs(d), axis=2) + np.eye(len(starts))
    assert far.min() > DEDUP_TOL  # no two starts are the same posture
    out = tmp_path / "out"
    assert main(["--robot", "kinova", "--path", str(file), "--candidates", "4", "--refine-evaluations", "0",
                 "--out", str(out)]) == 0
    text = capsys.readouterr().out
    printed = json.loads(text.split("chosen start: ")[1].split(" (")[0])
    report = json.loads((out / "report.json").read_text())
    np.testing.assert_allclose(printed, report["q_start"], atol=1e-6)
    first = (out / "trajectory.csv").read_text().splitlines()[1].split(",")[2:8]
    np.testing.assert_allclose(printed, np.array(first, dtype=float), atol=1e-6)


def test_the_search_says_why_it_found_fewer_starts(tmp_path, capsys):
    # a 2R arm has two IK solutions (elbow up and down) at a point inside its reach
    file = write(tmp_path, "two.csv", "t,x,y\n0,1.6,0.3\n1,1.6,0.35\n")
    urdf = str(ROOT / "robots" / "planar2r.urdf")
    starts = sample_starts(Robot.from_urdf(urdf), Path.from_csv(file), "xy", 8)
    assert len(starts) == 2 and starts.asked == 8 and starts.converged > 2
    main(["--urdf", urdf, "--path", str(file), "--candidates", "8"])
    assert ("found 2 distinct IK solutions of 8 asked: " in capsys.readouterr().out)
    assert (f"{starts.converged - 2} of the {starts.converged} IK solutions found repeated a posture already "
            "found") in starts.describe()


# -- 8: --lock on the chain, --help, compact output --------------------------------------------------
def test_locking_a_joint_of_the_chain_fixes_it(tmp_path, capsys):
    full = load_robot("panda")
    locked = load_robot("panda", locked={"panda_joint7": 0.3})
    assert locked.nv == 6 and "panda_joint7" not in locked.joint_names
    x = np.array([0.1, -0.4, 0.2, -2.0, 0.3, 1.6])
    np.testing.assert_allclose(locked.placement(locked.to_q(x)).homogeneous,
                               full.placement(full.to_q(np.r_[x, 0.3])).homogeneous, atol=1e-12)
    p = locked.placement(locked.to_q(x)).translation
    file = write(tmp_path, "line.csv", f"t,x,y,z\n0,{p[0]},{p[1]},{p[2]}\n0.02,{p[0]},{p[1] + 0.02},{p[2]}\n")
    assert main(["--robot", "panda", "--lock", "panda_joint7=0.3", "--path", str(file),
                 "--start", ",".join(map(repr, x.tolist()))]) == 0
    assert "(6 joints" in capsys.readouterr().out


def test_help_lists_task_and_cost_choices(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    text = capsys.readouterr().out
    assert "{xy,xyz,pose,axis}" in text and "{start,checkpoints,path,margin,clearance}" in text
    assert "--trace" in text and "--interp {spline,linear}" in text


def test_compact_output_by_default_full_trace_with_trace(tmp_path, capsys):
    file = write(tmp_path, "two.csv", "t,x,y\n0,1.6,0.3\n1,1.6,0.35\n")
    args = ["--urdf", str(ROOT / "robots" / "planar2r.urdf"), "--path", str(file), "--candidates", "2"]
    main(args)
    compact = capsys.readouterr().out
    assert "margins: closest to a joint limit" in compact and "Step" not in compact
    main(args + ["--trace"])
    full = capsys.readouterr().out
    assert "Step" in full and "outcome" in full and "comparison (paper Table 6)" in full


# -- 7: the install ----------------------------------------------------------------------------------
def test_shipped_examples_resolve_from_any_folder(tmp_path, monkeypatch):
    from kinsmooth.registry import example_file, resolve_example

    assert example_file("robots/registry.json").is_file() and example_file("paths/ur5_line.csv").is_file()
    monkeypatch.chdir(tmp_path)
    shipped = resolve_example("paths/ur5_line.csv")
    assert shipped != "paths/ur5_line.csv" and Path.from_csv(shipped).t_end == pytest.approx(0.4)
    (tmp_path / "paths").mkdir()
    (tmp_path / "paths" / "ur5_line.csv").write_text("t,x,y\n0,0,0\n1,1,1\n")
    assert resolve_example("paths/ur5_line.csv") == "paths/ur5_line.csv"  # the user's own file wins
    assert resolve_example("elsewhere/x.csv") == "elsewhere/x.csv"


def test_a_missing_registry_is_a_clear_error_not_a_write_error(tmp_path, monkeypatch, capsys):
    from kinsmooth import registry as reg
    from kinsmooth.errors import URDFError

    monkeypatch.setattr(reg, "example_file", lambda relative: tmp_path / relative)
    reg.registry.cache_clear()
    try:
        with pytest.raises(URDFError, match="cannot read kinsmooth's robot registry .*registry.json"):
            plan("ur5", SEAM)
        assert main(["robots"]) == 2
        err = capsys.readouterr().err
        assert "cannot read" in err and "cannot write" not in err and len(err.strip().splitlines()) == 1
    finally:
        reg.registry.cache_clear()


def test_plan_from_a_start_takes_jobs_and_track_options_as_the_command_line_does():
    # --start with --jobs or --singular-tol runs; so does plan(start=...) with jobs= and singular_tol=
    paper = (ROOT / "robots" / "planar3r.urdf", ROOT / "paths" / "paper_line.csv")
    result = plan(*paper, start=[0.7615, 0.5989, 0.2234], step=0.0005, jobs=2, singular_tol=0.05)
    assert result.reached and result.trajectory.options.singular_tol == 0.05
    with pytest.raises(OptionError, match="candidates do not apply with a start"):
        plan(*paper, start=[0.7615, 0.5989, 0.2234], candidates=8)
    with pytest.raises(OptionError, match="jobs must be"):
        plan(*paper, start=[0.7615, 0.5989, 0.2234], jobs=0)

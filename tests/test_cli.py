"""The command line, in-process: outputs, verdicts and bad input (one line, exit status 2, no files)."""

import json

import numpy as np
import pytest
from conftest import PAPER_PATH, PLANAR3R, ROOT

from kinsmooth.cli import main

BASE = ["--urdf", str(PLANAR3R), "--path", str(PAPER_PATH), "--step", "0.0005"]


def test_paper_run_writes_trajectory_and_report(tmp_path, capsys):
    out = tmp_path / "out"
    status = main(BASE + ["--start", "0.8030,0.7816,-0.5946", "--trace", "--out", str(out)])
    text = capsys.readouterr().out
    assert status == 1
    assert "stopped at step 314, t = 3.1430: joint 2 ('joint2')" in text
    assert "  314   3.1430    0.6968   1.0478  -0.6087" in text
    report = json.loads((out / "report.json").read_text())
    assert report["status"] == "joint_limit" and report["steps"] == 314
    assert report["t_end"] == pytest.approx(3.143)
    assert report["event"]["kind"] == "joint_limit" and report["event"]["joint"] == "joint2"
    assert report["event"]["step"] == 314 and report["max_residual"] < 1e-9
    lines = (out / "trajectory.csv").read_text().splitlines()
    assert lines[0].startswith("step,t,joint1,joint2,joint3,z1,z2,x,y")
    assert len(lines) == 1 + 315
    row = np.array(lines[-1].split(","), dtype=float)
    assert row[0] == 314 and np.allclose(row[2:5], [0.6968, 1.0478, -0.6088], atol=3e-4)
    assert sorted(p.name for p in out.iterdir()) == ["report.json", "trajectory.csv"]


def test_reaching_the_end_exits_0(tmp_path, capsys):
    status = main(BASE + ["--start", "0.7615,0.5989,0.2234", "--quiet", "--out", str(tmp_path)])
    assert status == 0
    assert capsys.readouterr().out.startswith("OK: reached the end of the path")
    assert json.loads((tmp_path / "report.json").read_text())["status"] == "reached"


def test_no_z_correction_flag(tmp_path, capsys):
    assert main(BASE + ["--start", "0.8516,0.2157,0.8078", "--no-z-correction", "--out", str(tmp_path)]) == 1
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["z_correction"] is False


def bad(tmp_path, name, text):
    f = tmp_path / name
    f.write_text(text)
    return str(f)




def bad_bytes(tmp_path, name, data):
    f = tmp_path / name
    f.write_bytes(data)
    return str(f)


def arm(d, path_text):
    return ["--urdf", str(PLANAR3R), "--path", bad(d, "p.csv", path_text), "--start", "0,0,0"]


CASES = {
    "missing urdf": (lambda d: ["--urdf", str(d / "nope.urdf"), "--path", str(PAPER_PATH),
                                "--start", "0,0,0"], "no such URDF file"),
    "malformed urdf": (lambda d: ["--urdf", bad(d, "a.urdf", "<robot><link></robot>"), "--path",
                                  str(PAPER_PATH), "--start", "0,0,0"], "malformed URDF"),
    "missing column": (lambda d: arm(d, "t,x\n0,1\n1,2\n"), "has x but not y; give all of x,y"),
    "task needs column": (lambda d: arm(d, "t,x,y\n0,1,2\n1,2,3\n") + ["--task", "xyz"], "missing z"),
    "non-numeric": (lambda d: arm(d, "t,x,y\n0,1,2\n1,a,3\n"), "is not a number"),
    "nan": (lambda d: arm(d, "t,x,y\n0,1,2\n1,NaN,3\n"), "is not finite"),
    "one row": (lambda d: arm(d, "t,x,y\n0,1,2\n"), "at least two rows"),
    "non-monotonic": (lambda d: arm(d, "t,x,y\n0,1,2\n1,1,2\n0.5,1,2\n"), "strictly monotonic"),
    "start length": (lambda d: BASE + ["--start", "0.8,0.7"], "has 2 values, the arm has 3 joints"),
    "start text": (lambda d: BASE + ["--start", "0.8,x,0.1"], "--start takes comma-separated numbers"),
    "start gap": (lambda d: BASE + ["--start", "0.8,,0.1,0.2"],
                  "--start takes comma-separated numbers; value 2 of '0.8,,0.1,0.2' is empty"),
    "start nan": (lambda d: BASE + ["--start", "0.8,nan,0.1"], "finite numbers"),
    "start outside limits": (lambda d: BASE + ["--start", "0.8030,1.2,-0.5946"],
                             "joint 'joint2' = 1.2 is outside its limits"),
    "start off path": (lambda d: BASE + ["--start", "0,0,0"], "from the path's first point"),
    "unknown frame": (lambda d: BASE + ["--frame", "tool", "--start", "0,0,0"], "frame 'tool' not found"),
    "bad step": (lambda d: BASE + ["--start", "0.8030,0.7816,-0.5946", "--step", "-1"], "positive number"),
    "unknown task": (lambda d: BASE + ["--start", "0.8030,0.7816,-0.5946", "--task", "xyzw"], "unknown task"),
    "unknown option": (lambda d: BASE + ["--strat", "0,0,0"], "unrecognized arguments"),
    "singular tol": (lambda d: BASE + ["--start", "0.8030,0.7816,-0.5946", "--singular-tol", "0"],
                     "--singular-tol: must be a positive number"),
    "misspelt column": (lambda d: arm(d, "t,x,y,z,qx,qy,qz,wq\n0,1,2,3,0,0,0,1\n1,2,3,4,0,0,0,1\n"),
                        "unknown column wq"),
    "partial quaternion": (lambda d: arm(d, "t,x,y,z,qx,qy,qz\n0,1,2,3,0,0,0\n1,2,3,4,0,0,0\n"),
                           "has qx,qy,qz but not qw"),
    "binary path": (lambda d: ["--urdf", str(PLANAR3R), "--path", bad_bytes(d, "p.csv", b"t,x\n\xff\xfe\n"),
                               "--start", "0,0,0"], "not a UTF-8 text file"),
    "limits crossed": (lambda d: ["--urdf", bad(d, "a.urdf", PLANAR3R.read_text().replace(
        'lower="-1.0471975511965976" upper="1.0471975511965976"', 'lower="1" upper="-1"', 1)),
        "--path", str(PAPER_PATH), "--start", "0,0,0"], "lower limit 1 above its upper limit -1"),
    "out is a file": (lambda d: BASE + ["--start", "0.8030,0.7816,-0.5946", "--out", bad(d, "f", "")],
                      "exists and is not a folder"),
    "html is a folder": (lambda d: BASE + ["--start", "0.8030,0.7816,-0.5946", "--html", str(d)],
                         "is a folder"),
    "tool axis": (lambda d: BASE + ["--start", "0.8030,0.7816,-0.5946", "--tool-axis", "w"],
                  "unknown tool axis"),
    "barrier map of a pose task": (lambda d: ["barriers", "--robot", "ur5", "--task", "pose", "--out",
                                              str(d / "b")], "barrier maps are drawn for position tasks"),
    # an empty value is no value (it meant: no output, the default frame, an internal error for --robot)
    "empty robot name": (lambda d: ["--robot", "", "--path", str(PAPER_PATH), "--start", "0,0,0"],
                         "--robot: empty value"),
    "empty out": (lambda d: BASE + ["--start", "0.8030,0.7816,-0.5946", "--out", ""], "--out: empty value"),
    "empty frame": (lambda d: BASE + ["--frame", " ", "--start", "0,0,0"], "--frame: empty value"),
    "empty redundancy": (lambda d: BASE + ["--redundancy", "min-norm", "--redundancy", ""],
                         "--redundancy: empty value"),
    "urdf is a folder": (lambda d: ["--urdf", str(d), "--path", str(PAPER_PATH), "--start", "0,0,0"],
                         "a directory, not a URDF file"),
    "path is a folder": (lambda d: ["--urdf", str(PLANAR3R), "--path", str(d), "--start", "0,0,0"],
                         "a directory, not a path file"),
    "closed loop": (lambda d: ["--urdf", bad(d, "a.urdf", PLANAR3R.read_text().replace("</robot>", (
        '<joint name="loop" type="revolute"><parent link="base"/><child link="link3"/><axis xyz="0 0 1"/>'
        '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>'))), "--path", str(PAPER_PATH),
        "--frame", "link2", "--start", "0,0,0"],
        "link 'link3' is the child of joints 'joint3' and 'loop': a closed kinematic loop"),
    "search options with a start": (lambda d: BASE + ["--start", "0.8030,0.7816,-0.5946", "--cost", "start",
                                                      "--candidates", "8", "--jobs", "2"],
                                    "--candidates, --cost are options of the start search; with --start"),
    "a joint that cannot move": (lambda d: ["--urdf", bad(d, "a.urdf", PLANAR3R.read_text().replace(
        '<limit lower="-1.0471975511965976" upper="1.0471975511965976" effort="100" velocity="1"/>',
        '<limit effort="100" velocity="1"/>', 1)), "--path", str(PAPER_PATH), "--start", "0,0,0"],
        "joint 'joint1' on the chain has equal lower and upper limits (0): it cannot move"),
    "a ring of links": (lambda d: ["--urdf", bad(d, "a.urdf", PLANAR3R.read_text().replace("</robot>", (
        '<joint name="back" type="fixed"><parent link="ee"/><child link="base"/></joint></robot>'))),
        "--path", str(PAPER_PATH), "--start", "0,0,0"], "every link is the child of a joint"),
    "digit groups": (lambda d: arm(d, "t,x,y\n0,1,2\n1,1_0,3\n"), "column 'x' is not a number: '1_0'"),
    "t steps too long": (lambda d: arm(d, "t,x,y\n0,1,2\n1e200,1,3\n"),
                         "cannot be interpolated in floating point"),
    "orientation without z": (lambda d: arm(d, "t,x,y,roll,pitch,yaw\n0,5,2,0,0,0\n1,5,3,0,0,0\n"),
                              "the path gives an orientation but no z: the pose task needs x,y,z"),
    # a few hundred bytes of nested aliases made a value of 10^9 items (minutes, gigabytes, exit 3)
    "scene alias bomb": (lambda d: BASE + ["--start", "0.8030,0.7816,-0.5946", "--scene", bad(d, "s.yaml", (
        "a: &a [x, x, x, x, x, x, x, x, x, x]\nb: &b [*a, *a, *a, *a, *a, *a, *a, *a, *a, *a]\n"
        "obstacles: [{type: sphere, radius: 0.1, name: [*b, *b, *b]}]\n"))],
        "s.yaml:2: an alias (*name) is refused"),
    "scene key twice": (lambda d: BASE + ["--start", "0.8030,0.7816,-0.5946", "--scene", bad(
        d, "s.yaml", "obstacles:\n  - {type: sphere, radius: 0.1, radius: 0.2}\n")],
        "s.yaml:2: key 'radius' is given twice in one mapping"),
    "srdf external entity": (lambda d: ["--robot", "ur5", "--path", str(ROOT / "paths" / "ur5_line.csv"),
                                    "--self-collision", "--srdf", bad(d, "a.srdf", (
        '<?xml version="1.0"?>\n<!DOCTYPE r [<!ENTITY x SYSTEM "file:///etc/hostname">]>\n'
        '<robot name="ur5"><disable_collisions link1="&x;" link2="x"/></robot>\n')),
        "--start", "0,0,0,0,0,0"], "a.srdf:3:"),
    "reconfigure samples": (lambda d: BASE + ["--reconfigure", "--reconfigure-samples", "3000"],
                            "IK samples"),
    "every without trace": (lambda d: BASE + ["--start", "0.8030,0.7816,-0.5946", "--every", "1"],
                            "--every applies with --trace only: give --trace too, or leave --every out"),
    "axis reverses": (lambda d: arm(d, "t,x,y,z,ax,ay,az\n0,1,2,0,0,0,-1\n0.5,1,2,0,0,0,1\n1,1,3,0,0,0,-1\n"),
                      "the tool axis turns by 180.0 deg between lines 2 and 3: its spline"),
    "path quote not closed": (lambda d: arm(d, 't,x,y\n3.3,"3.3,5.7\n3.2,3.2,5.5\n'),
                              'p.csv:2: 2 values, the header has 3 columns (a quoted cell runs on'),
    "t too far from 0": (lambda d: arm(d, "t,x,y\n1e17,3.3,5.7\n1.0000000000000002e17,3.2,5.5\n"),
                         "p.csv: step 0.0357143 is below the floating-point resolution of t"),
    "min-norm with a weight": (lambda d: BASE + ["--redundancy", "min-norm=2"],
                               "min-norm is alone and takes no weight"),
    "port without replay": (lambda d: BASE + ["--start", "0.8030,0.7816,-0.5946", "--port", "7100"],
                            "--port applies with --replay only"),
    "host without replay": (lambda d: BASE + ["--start", "0.8030,0.7816,-0.5946", "--host", "0.0.0.0"],
                            "--host applies with --replay only"),
    "replay trials of a start": (lambda d: BASE + ["--start", "0.8030,0.7816,-0.5946", "--replay-trials",
                                                   "--html", str(d / "r.html")],
                                 "--replay-trials shows a start search's failed trials; with --start"),
    "reconfigure samples without reconfigure": (lambda d: BASE + ["--reconfigure-samples", "4"],
                                                "--reconfigure-samples applies with --reconfigure only"),
    "lock twice": (lambda d: ["--robot", "ur5", "--path", str(ROOT / "paths" / "ur5_line.csv"), "--lock",
                              "wrist_3_joint=0.5,wrist_3_joint=0.6", "--start", "0,0,0,0,0"],
                   "--lock gives joint 'wrist_3_joint' twice"),
    "arm in another plane": (lambda d: ["--urdf", bad(d, "a.urdf", PLANAR3R.read_text().replace(
        '<axis xyz="0 0 1"/>', '<axis xyz="0 1 0"/>')), "--path", str(PAPER_PATH), "--start", "0,0,0"],
        "moves its end-effector in only 1 of them independently"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_input_one_line_exit_2_no_files(tmp_path, capsys, case):
    make, message = CASES[case]
    out = tmp_path / "out"
    args = make(tmp_path)
    status = main(args + ([] if "--out" in args else ["--out", str(out)]))
    captured = capsys.readouterr()
    assert status == 2
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("kinsmooth: error: "), captured.err
    assert message in lines[0]
    assert "Traceback" not in captured.err
    assert not out.exists()


def test_the_models_own_urdf_errors_name_the_file(tmp_path, capsys):
    urdf = bad(tmp_path, "two_tips.urdf", PLANAR3R.read_text().replace("</robot>", (
        '<link name="side"/><joint name="side_joint" type="revolute"><parent link="link1"/>'
        '<child link="side"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/>'
        '</joint></robot>')))
    assert main(["--urdf", urdf, "--path", str(PAPER_PATH), "--start", "0,0,0"]) == 2
    error = capsys.readouterr().err
    assert error.startswith(f"kinsmooth: error: {urdf}: the robot's kinematic tree has several"), error


def test_negative_start_values_need_no_equals_sign(capsys):
    # the paper's Table 1 start has a negative last value; a negative first value must parse too
    assert main(BASE + ["--start", "0.8030,0.7816,-0.5946", "--quiet"]) == 1
    status = main(BASE + ["--start", "-0.8030,0.7816,-0.5946", "--quiet"])
    err = capsys.readouterr().err
    assert status == 2 and "from the path's first point" in err  # parsed, and rejected as off the path


def test_path_file_with_a_byte_order_mark(tmp_path, capsys):
    path = tmp_path / "bom.csv"
    path.write_text("\ufeff" + PAPER_PATH.read_text(), encoding="utf-8")
    assert main(["--urdf", str(PLANAR3R), "--path", str(path), "--start", "0.7615,0.5989,0.2234",
                 "--quiet"]) == 0


def test_a_step_longer_than_the_path_is_halved_until_newton_converges(capsys):
    status = main(BASE[:-2] + ["--step", "10", "--start", "0.7615,0.5989,0.2234", "--quiet"])
    out = capsys.readouterr().out
    assert status == 0 and out.startswith("OK: reached the end of the path")


def test_tolerance_flags_reach_the_tracker_and_the_report(tmp_path, capsys):
    assert main(BASE + ["--start", "0.7615,0.5989,0.2234", "--singular-tol", "0.05", "--limit-tol", "0.002",
                        "--quiet", "--out", str(tmp_path)]) == 0
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["tolerances"]["singular_tol"] == 0.05 and report["tolerances"]["limit_tol"] == 0.002


def test_robots_help_prints_its_usage(capsys):
    assert main(["robots", "--help"]) == 0
    assert capsys.readouterr().out.startswith("usage: kinsmooth robots")


def test_trace_every_one_prints_the_paper_table_2_row_at_c(capsys):
    # paper Table 2, step 355 (at C): q = (0.7556, 0.4152, 1.0037); the default --every 50 skips it
    assert main(BASE + ["--start", "0.8516,0.2157,0.8078", "--trace", "--every", "1"]) == 1
    rows = [line.split() for line in capsys.readouterr().out.splitlines()]
    row = next(r for r in rows if r[:1] == ["355"])
    assert [round(float(v), 4) for v in row[2:5]] == [0.7556, 0.4152, 1.0037]


def test_a_tool_axis_reversed_by_the_linear_interpolation_only_is_refused_with_it(tmp_path):
    # the spline through (1,0,0), (0,0,1), (0,0,-1), (1,0,0) stays a direction; straight blends pass 0
    from kinsmooth import Path
    from kinsmooth.errors import PathFileError

    file = tmp_path / "p.csv"
    file.write_text("t,x,y,z,ax,ay,az\n0,0.40,0.3,0.3,1,0,0\n1,0.41,0.3,0.3,0,0,1\n4,0.44,0.3,0.3,0,0,-1\n"
                    "5,0.45,0.3,0.3,1,0,0\n")
    path = Path.from_csv(file)
    assert np.all(np.isfinite(path.axis(np.linspace(0, 5, 501))[0]))
    with pytest.raises(PathFileError, match="p.csv: the tool axis turns by 180.0 deg between lines 3 and 4: "
                                            "its linear interpolation"):
        path.with_interpolation("linear")

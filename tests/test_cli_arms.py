"""Command line and Python API with registry arms: listings, runs, and bad input (one line, exit 2)."""

from __future__ import annotations

from pathlib import Path as FilePath

import numpy as np
import pytest

from kinsmooth.api import PlanResult, plan
from kinsmooth.cli import main
from kinsmooth.path import Path
from kinsmooth.search import inverse_kinematics
from kinsmooth.tasks import make_task

PATHS = FilePath(__file__).resolve().parent.parent / "paths"
SEAM = str(PATHS / "ur5_weld_seam.csv")


@pytest.fixture(scope="module")
def seam_start():
    from kinsmooth.registry import load_robot

    robot = load_robot("ur5")
    path = Path.from_csv(SEAM)
    start, residual = inverse_kinematics(robot, make_task(robot, path), path.t_start,
                                         [-0.59, 4.76, 1.97, -1.87, -1.35, -2.18])
    assert residual < 1e-11
    return ",".join(f"{v:.15g}" for v in start)


def test_robots_lists_name_dof_frame(capsys):
    assert main(["robots"]) == 0
    lines = capsys.readouterr().out.splitlines()
    rows = {line.split()[0]: line.split()[1:3] for line in lines[1:]}
    assert rows["ur5"] == ["6", "tool0"] and rows["panda"] == ["7", "panda_hand_tcp"]
    assert rows["kinova"] == ["6", "j2s6s200_end_effector"]


def test_robot_by_name_tracks_the_seam(capsys, seam_start, tmp_path):
    code = main(["--robot", "ur5", "--path", SEAM, f"--start={seam_start}", "--out", str(tmp_path),
                 "--quiet"])
    assert code == 0, capsys.readouterr()
    header = (tmp_path / "trajectory.csv").read_text().splitlines()[0].split(",")
    k = header.index("z1")
    assert header[k:k + 14] == ["z1", "z2", "z3", "z4", "z5", "z6", "x", "y", "z", "qx", "qy", "qz", "qw",
                                "residual"]


def bad(tmp_path, text):
    file = tmp_path / "bad.csv"
    file.write_text(text)
    return str(file)


@pytest.mark.parametrize("args, message", [
    (lambda p: ["--robot", "ur6", "--path", SEAM], "unknown robot 'ur6'; known robots: ur3, ur5, ur10"),
    (lambda p: ["--robot", "ur5", "--frame", "flange", "--path", SEAM], "frame 'flange' not found"),
    (lambda p: ["--robot", "ur5", "--frame", "base_link", "--path", SEAM], "is not moved by any joint"),
    (lambda p: ["--robot", "ur5", "--path", bad(p, "t,x,y,z,qx,qy,qz,qw\n0,0.4,0,0.3,1,0,0,0\n"
                                                    "1,0.5,0,0.3,0,0,0,0\n")],
     "bad.csv:3: columns qx,qy,qz,qw have norm 0"),
    (lambda p: ["--robot", "ur5", "--path", bad(p, "t,x,y,z,qx,qy,qz,qw\n0,0.4,0,0.3,nan,0,0,0\n"
                                                    "1,0.5,0,0.3,1,0,0,0\n")],
     "bad.csv:2: column 'qx' is not finite"),
    (lambda p: ["--robot", "ur5", "--task", "pose", "--path", bad(p, "t,x,y,z\n0,0.4,0,0.3\n1,0.5,0,0.3\n")],
     "task 'pose' needs path columns"),
    (lambda p: ["--robot", "ur5", "--urdf", "x.urdf", "--path", SEAM], "not allowed with argument"),
    (lambda p: ["--path", SEAM], "one of the arguments --urdf --robot is required"),
    (lambda p: ["--robot", "baxter_left", "--lock", "left_s0=9", "--path", SEAM],
     "cannot lock joint 'left_s0' at 9: outside its limits"),
    (lambda p: ["--robot", "baxter_left", "--lock", "head_pan", "--path", SEAM],
     "--lock takes NAME=VALUE pairs separated by commas, got 'head_pan'"),
    (lambda p: ["--robot", "ur5", "--task", "spin", "--path", SEAM], "unknown task 'spin'; choose one of xy, "
     "xyz, pose, axis"),
    (lambda p: ["--robot", "ur5", "--tool-axis", "w", "--task", "axis", "--path",
                str(PATHS / "ur5_tool_axis.csv")], "unknown tool axis 'w'; choose one of x, y, z"),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, args, message):
    assert main(args(tmp_path) + ["--start", "0,0,0,0,0,0"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("kinsmooth: error: ") and message in err, err


def test_plan_from_names_and_files(seam_start):
    start = [float(v) for v in seam_start.split(",")]
    result = plan("ur5", SEAM, start=start)
    assert isinstance(result, PlanResult) and result.reached
    np.testing.assert_allclose(result.start, start)
    assert result.joints.shape == (len(result.t), 6) and result.events == []
    assert result.trajectory.task == "pose"


def test_plan_without_start_searches():
    result = plan("ur5", SEAM, candidates=3, refine_evaluations=0)
    assert result.reached and result.search is not None and len(result.trials) == 3
    assert result.trajectory is result.search.chosen.run
    np.testing.assert_allclose(result.start, result.search.chosen.q0)

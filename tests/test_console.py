"""The command line's console: the order of its printout, and progress when its output is piped."""

import json
import os
import subprocess
import sys

import numpy as np
from conftest import PAPER_PATH, PLANAR3R, ROOT

from kinsmooth.cli import main

SEARCH = ["--urdf", str(PLANAR3R), "--path", str(PAPER_PATH), "--step", "0.001", "--refine-evaluations", "0",
          "--jobs", "1"]


def test_the_run_header_comes_before_the_barrier_check_lines(capsys):
    assert main(SEARCH + ["--candidates", "4"]) in (0, 1)
    lines = capsys.readouterr().out.splitlines()
    first = [k for k, line in enumerate(lines) if line.startswith("robot planar3r (3 joints")]
    c1 = [k for k, line in enumerate(lines) if line.startswith("C1: t = ")]
    assert len(first) == 1 and len(c1) == 1    # the header once, the paper's C1 found by the Eq. 15 check
    assert first[0] == 0 < c1[0]
    assert lines[1].startswith("step h = -0.001 (--step)")


def test_auto_barrier_check_skips_an_arm_without_a_closed_form_map(tmp_path, capsys):
    """The tip on the last joint's axis: no closed form for the barrier sets that move it (sampling the map
    took 2 s for 4 joints, minutes for 20); ``auto`` says so, even with --quiet, and tracks without the
    check."""
    joint = ('<joint name="j{0}" type="revolute"><parent link="l{0}"/><child link="l{1}"/>'
             '<origin xyz="1.25 0 0"/><axis xyz="0 0 1"/>'
             '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint>')
    links = "".join(f'<link name="l{i + 1}"/>' + joint.format(i, i + 1) for i in range(4))
    (tmp_path / "arm.urdf").write_text(f'<robot name="chain"><link name="l0"/>{links}</robot>')
    (tmp_path / "line.csv").write_text("t,x,y\n0,4.2,0.5\n1,4.2,0.6\n")
    args = ["--urdf", str(tmp_path / "arm.urdf"), "--path", str(tmp_path / "line.csv"), "--candidates", "4",
            "--quiet"]
    assert main(args) == 0
    captured = capsys.readouterr()
    assert "no Eq. 15 check: the barrier map of this 4-joint arm has no closed form" in captured.err
    assert "computing the barrier map" not in captured.err


def _piped(args: list[str]) -> subprocess.CompletedProcess:
    """The CLI in a child process, with stdout and stderr pipes (not terminals)."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    code = "import sys; from kinsmooth.cli import main; sys.exit(main())"
    return subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, env=env,
                          cwd=ROOT, timeout=300)


def test_a_piped_search_writes_progress_lines_to_stderr_only(tmp_path):
    out = tmp_path / "out"
    done = _piped(SEARCH + ["--candidates", "64", "--barrier-check", "off", "--out", str(out)])
    assert done.returncode in (0, 1), done.stderr
    progress = [line for line in done.stderr.splitlines() if line.startswith("trials ")]
    assert len(progress) >= 2 and "\r" not in done.stderr      # lines, not a redrawn bar
    assert progress[-1].startswith("trials 64/64 (100 %), ") and progress[-1].endswith(" reached the end")
    assert not any(line.startswith("trials ") for line in done.stdout.splitlines())
    assert sorted(f.name for f in out.iterdir()) == ["report.json", "trajectory.csv"]
    assert all("trials 64/64" not in f.read_text() for f in out.iterdir())    # no progress in the files
    quiet = _piped(SEARCH + ["--candidates", "64", "--barrier-check", "off", "--quiet"])
    assert quiet.returncode == done.returncode and "trials 64/64" not in quiet.stderr


def test_a_scene_search_says_what_was_asked_found_left_out_and_tracked(tmp_path, capsys):
    # The 2R arm (unit links) has two IK solutions with its tip at (1.5, -0.4): the elbow at
    # p/2 +- n sqrt(1 - |p|^2/4) (n: the unit normal of p); a post on the elbow-down one leaves one start.
    p = np.array([1.5, -0.4])
    down = p / 2 - np.array([-p[1], p[0]]) / np.linalg.norm(p) * np.sqrt(1 - p @ p / 4)
    scene = tmp_path / "post.yaml"
    scene.write_text(f"obstacles:\n  - {{name: post, type: sphere, radius: 0.05, x: {float(down[0])!r}, "
                     f"y: {float(down[1])!r}}}\n")
    line = tmp_path / "line.csv"
    line.write_text("t,x,y\n0,1.5,-0.4\n0.5,1.5,0\n1,1.5,0.4\n")
    out = tmp_path / "out"
    code = main(["--urdf", str(ROOT / "tests" / "data" / "planar2r_elbow.urdf"), "--path", str(line),
                 "--scene", str(scene), "--candidates", "4", "--refine-evaluations", "0", "--jobs", "1",
                 "--barrier-check", "off", "--out", str(out)])
    text = capsys.readouterr().out
    assert code == 0
    assert "search: 1 candidate starts at the first point (1.5000, -0.4000)" in text
    assert "in collision left out)" not in text
    found = next(line for line in text.splitlines() if line.startswith("found "))
    assert found.startswith("found 2 distinct IK solutions of 4 asked: ")
    assert found.endswith(". 1 of the 2 is in collision and left out, so 1 is tracked")
    assert "1 of 1 trials reached the end of the path" in text
    report = json.loads((out / "report.json").read_text())
    assert report["rejected"] == 1 and report["sampling"]["found"] == 1 and report["sampling"]["asked"] == 4
    assert report["sampling"]["message"] == found


def test_python_dash_m_kinsmooth_is_the_command_line():
    done = subprocess.run([sys.executable, "-m", "kinsmooth", "--version"], capture_output=True, text=True,
                          cwd=ROOT, timeout=60)
    assert done.returncode == 0 and done.stdout.startswith("kinsmooth "), done.stderr

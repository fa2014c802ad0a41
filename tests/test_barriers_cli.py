"""The ``kinsmooth barriers`` command and the barrier fields of ``kinsmooth``'s report.json, in-process."""

import builtins
import csv
import json
from pathlib import Path as FilePath

import numpy as np
import pytest

from kinsmooth.cli import main

ROOT = FilePath(__file__).resolve().parents[1]
URDF, PATH = str(ROOT / "robots" / "planar3r.urdf"), str(ROOT / "paths" / "paper_line.csv")


def test_barriers_command_writes_the_map_and_finds_c(tmp_path, capsys):
    out = tmp_path / "map"
    assert main(["barriers", "--urdf", URDF, "--path", PATH, "--budget", "3000", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "q2 = pi/3, q3 = -pi/3" in text and "not crossable" in text
    assert (out / "barriers.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    report = json.loads((out / "barriers.json").read_text())
    c = next(i for i in report["intersections"] if i["label"] == "q2 = pi/3, q3 = -pi/3")
    assert c["kind"] == "coupled" and c["t"] == pytest.approx(3.1225, abs=1e-4)
    assert c["q_s"] == pytest.approx([0.7662, np.pi / 3, -np.pi / 3], abs=1e-4)
    assert c["crossable"] is False and c["explanation"]
    rows = list(csv.DictReader((out / "barriers.csv").open()))
    arc = [r for r in rows if r["barrier"] == "q2 = pi/3; q3 = -pi/3"]
    assert arc and all(np.hypot(float(r["p1"]), float(r["p2"])) == pytest.approx(np.sqrt(39)) for r in arc)
    assert not list(out.glob(".*.tmp"))


def test_barriers_command_finds_the_shipped_examples_from_any_folder(tmp_path, monkeypatch):
    # the README's barrier-map command outside the checkout: robots/... and paths/... are the shipped ones
    monkeypatch.chdir(tmp_path)
    assert main(["barriers", "--urdf", "robots/planar3r.urdf", "--path", "paths/paper_line.csv", "--budget",
                 "3000", "--out", "map"]) == 0
    assert json.loads((tmp_path / "map" / "barriers.json").read_text())["path"] == PATH


def test_barriers_command_without_a_path_detects_the_plane(tmp_path):
    out = tmp_path / "map"
    assert main(["barriers", "--urdf", str(ROOT / "robots" / "planar2r.urdf"), "--out", str(out)]) == 0
    report = json.loads((out / "barriers.json").read_text())
    assert report["task"] == "xy" and report["intersections"] == []


def test_missing_matplotlib_is_one_line_and_exit_2(tmp_path, capsys, monkeypatch):
    real_import = builtins.__import__

    def no_matplotlib(name, *args, **kwargs):
        if name.startswith("matplotlib"):
            raise ImportError(name)
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_matplotlib)
    out = tmp_path / "map"
    code = main(["barriers", "--urdf", URDF, "--budget", "500", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and "pip install 'kinsmooth[plots]'" in err and len(err.strip().splitlines()) == 1
    assert not out.exists() or not any(out.iterdir())


def test_bad_budget_is_an_input_error(tmp_path, capsys):
    assert main(["barriers", "--urdf", URDF, "--budget", "5", "--out", str(tmp_path)]) == 2
    assert "--budget" in capsys.readouterr().err
    assert main(["barriers", "--urdf", URDF, "--budget", "100000000000", "--out", str(tmp_path)]) == 2
    assert "--budget: must be an integer from 100 to 1000000 (Jacobians)" in capsys.readouterr().err


def test_track_report_has_the_located_event(tmp_path):
    out = tmp_path / "run"
    assert main(["--urdf", URDF, "--path", PATH, "--start", "0.8030,0.7816,-0.5946", "--step", "0.0005",
                 "--quiet", "--out", str(out)]) == 1
    report = json.loads((out / "report.json").read_text())
    assert report["monitors"]["limit_margin"] < 0 < report["monitors"]["sigma_min"]
    event = report["event"]
    assert (event["kind"], event["joint"], event["step"]) == ("joint_limit", "joint2", 314)
    assert event["t"] == pytest.approx(3.1430) and event["t_star"] == pytest.approx(3.143434, abs=1e-6)
    assert event["point"] == pytest.approx([event["t_star"], np.sqrt(3) * event["t_star"]], abs=1e-7)
    header = (out / "trajectory.csv").read_text().splitlines()[0].split(",")
    assert header[-3:] == ["sigma_min", "limit_margin", "coupled_sigma_min"]


def test_spatial_arm_map_is_sampled_points_of_rank_loss(tmp_path):
    import importlib.metadata

    from kinsmooth import Robot

    urdf = str(importlib.metadata.distribution("example-robot-data").locate_file(
        "cmeel.prefix/share/example-robot-data/robots/ur_description/urdf/ur5_robot.urdf"))
    out = tmp_path / "ur5"
    assert main(["barriers", "--urdf", urdf, "--frame", "tool0", "--max-held", "0", "--budget", "1500",
                 "--out", str(out)]) == 0
    assert json.loads((out / "barriers.json").read_text())["task"] == "xyz"
    rows = list(csv.DictReader((out / "barriers.csv").open()))
    assert len(rows) > 10 and {"p1", "p2", "p3"} <= set(rows[0])
    robot = Robot.from_urdf(urdf, frame="tool0")
    for r in rows[:10]:
        x = [float(r[n]) for n in robot.joint_names]
        placement, J = robot.placement_and_jacobian(robot.to_q(x))
        s = np.linalg.svd(J[:3], compute_uv=False)
        assert s[-1] < 1e-4 * s[0]
        assert placement.translation == pytest.approx([float(r["p1"]), float(r["p2"]), float(r["p3"])])


def test_the_barrier_map_is_announced_before_it_is_sampled(tmp_path, capsys, monkeypatch):
    # sampling is the slow part (minutes for many joints): the user reads what runs before it does
    import sys

    import kinsmooth.barrier_map as maps

    sample = maps.barrier_map

    def announced(*args, **kwargs):
        print("SAMPLING", file=sys.stderr)
        return sample(*args, **kwargs)

    monkeypatch.setattr(maps, "barrier_map", announced)
    assert main(["barriers", "--urdf", URDF, "--budget", "500", "--out", str(tmp_path / "map")]) == 0
    err = capsys.readouterr().err
    assert err.index("computing the barrier map") < err.index("SAMPLING")
    main(["--urdf", URDF, "--path", PATH, "--candidates", "2", "--refine-evaluations", "0", "--barrier-check",
          "on"])
    err = capsys.readouterr().err
    assert err.index("computing the barrier map") < err.index("SAMPLING")

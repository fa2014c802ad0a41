"""Time law (kinsmooth/timing.py, toppra) on the UR5 weld seam, checked independently of toppra: finite
differences of timed.csv against the limits, the tool speed from forward kinematics, the samples' distance
from the seam in closed form, and the velocity-limit lower bound of the duration from the tracked rows."""

from __future__ import annotations

import io
import json
import subprocess
import sys
from pathlib import Path as FilePath

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from kinsmooth import plan
from kinsmooth.cli import main
from kinsmooth.errors import OptionError
from kinsmooth.registry import load_robot
from kinsmooth.timing import ACTIVE, acceleration_limits

ROOT = FilePath(__file__).resolve().parents[1]
SEAM = str(ROOT / "paths" / "ur5_weld_seam.csv")
PLANAR = str(ROOT / "robots" / "planar3r.urdf")
PAPER = str(ROOT / "paths" / "paper_line.csv")
#: An IK solution at the seam's first point (found once by the start search); the run reaches the end.
START = [-0.592405358485, 0.32816629941, -1.96775056836, 0.217298022446, -1.35439499419, -2.17936294137]
#: The seam in closed form: y from -0.15 to 0.15 m at x = 0.45, z = 0.25, torch orientation fixed.
SEAM_X, SEAM_Z, SEAM_Y = 0.45, 0.25, (-0.15, 0.15)
R_SEAM = (Rotation.from_euler("x", np.pi) * Rotation.from_euler("x", np.deg2rad(15))).as_matrix()
WELD_SPEED = 0.01  # m/s


@pytest.fixture(scope="module")
def seam():
    result = plan("ur5", SEAM, "pose", start=START)
    assert result.reached
    return result


@pytest.fixture(scope="module")
def welding(seam):
    return seam.timed(tool_speed=WELD_SPEED)


def read_timed(text: str, names: list[str]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """time, q, qd, qdd from the text of timed.csv (its header checked)."""
    header = text.splitlines()[0].split(",")
    assert header == ["time", *names, *(f"{n}_vel" for n in names), *(f"{n}_acc" for n in names)]
    table = np.loadtxt(io.StringIO(text), delimiter=",", skiprows=1)
    n = len(names)
    return table[:, 0], table[:, 1:1 + n], table[:, 1 + n:1 + 2 * n], table[:, 1 + 2 * n:]


def finite_differences(time: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Central differences of the positions: velocity and acceleration at the inner samples."""
    dt = np.diff(time)
    assert np.allclose(dt, dt[0], rtol=0, atol=1e-12)  # one fixed rate
    dt = dt[0]
    return (q[2:] - q[:-2]) / (2 * dt), (q[2:] - 2 * q[1:-1] + q[:-2]) / dt ** 2


def assert_within_limits(time, q, qd, qdd, vmax, amax) -> tuple[float, float]:
    """Every sample within the limits, by finite differences and by the file's own columns."""
    v_fd, a_fd = finite_differences(time, q)
    v_ratio = max((np.abs(v_fd) / vmax).max(), (np.abs(qd) / vmax).max())
    a_ratio = max((np.abs(a_fd) / amax).max(), (np.abs(qdd) / amax).max())
    assert v_ratio <= 1 + 1e-6 and a_ratio <= 1 + 1e-4, (v_ratio, a_ratio)
    return v_ratio, a_ratio


def tool_positions(robot, q: np.ndarray) -> np.ndarray:
    return np.array([robot.placement(robot.to_q(x)).translation for x in q])


def test_weld_seam_at_10_mm_per_s(seam, welding):
    robot = seam.robot
    time, q, qd, qdd = read_timed(welding.csv(), robot.joint_names)
    assert time[1] - time[0] == pytest.approx(1 / 250)
    np.testing.assert_allclose(q[0], seam.joints[0], atol=1e-12)
    np.testing.assert_allclose(q[-1], seam.joints[-1], atol=1e-12)
    assert np.all(qd[[0, -1]] == 0)  # from rest to rest
    assert_within_limits(time, q, qd, qdd, welding.velocity_limit, welding.acceleration_limit)
    # the samples lie on the seam (closed form), the torch orientation held
    placements = [robot.placement(robot.to_q(x)) for x in q]
    tips = np.array([m.translation for m in placements])
    off_line = np.hypot(tips[:, 0] - SEAM_X, tips[:, 2] - SEAM_Z)
    assert off_line.max() <= 1e-6 and welding.residual.max() <= 1e-6
    assert SEAM_Y[0] - 1e-9 <= tips[:, 1].min() and tips[:, 1].max() <= SEAM_Y[1] + 1e-9
    angles = Rotation.from_matrix(np.array([R_SEAM.T @ m.rotation for m in placements])).magnitude()
    assert angles.max() <= 1e-6
    # the tool speed, by central differences of the positions: V within 1 % except while starting and
    # stopping, which take less than 1 mm of the 0.3 m seam each; no slowing down on the way
    phases = [r.phase for r in welding.reductions]
    assert phases == ["start", "end"]
    assert all(r.arc[1] - r.arc[0] < 1e-3 for r in welding.reductions)
    speed = np.linalg.norm(tips[2:] - tips[:-2], axis=1) / (2 * (time[1] - time[0]))
    start, end = welding.reductions[0].time[1], welding.reductions[1].time[0]
    cruise = (time[1:-1] > start + 1.5 / 250) & (time[1:-1] < end - 1.5 / 250)
    deviation = np.abs(speed[cruise] / WELD_SPEED - 1).max()
    assert deviation <= 0.01, deviation
    assert np.mean(cruise) > 0.99
    assert welding.duration == pytest.approx(0.3 / WELD_SPEED, rel=0.01)


def test_no_spikes_at_the_tracker_steps(seam, welding):
    """While cruising, the accelerations are smooth across the tracker's steps (2000 steps, 7500 samples):
    consecutive samples differ by a tiny fraction of the limit, and the file's accelerations equal the
    second differences of its positions."""
    time, q, qd, qdd = read_timed(welding.csv(), seam.robot.joint_names)
    start, end = welding.reductions[0].time[1], welding.reductions[1].time[0]
    cruise = (time > start + 0.1) & (time < end - 0.1)
    jump = np.abs(np.diff(qdd[cruise], axis=0)).max()
    assert jump <= 1e-5 * welding.acceleration_limit.min(), jump
    _, a_fd = finite_differences(time, q)
    inner = cruise[1:-1]
    assert np.abs(a_fd[inner] - qdd[1:-1][inner]).max() <= 1e-4 * welding.acceleration_limit.min()


def test_high_tool_speed_slows_down_where_a_velocity_limit_binds(seam):
    """At 1.5 m/s (accelerations up to 50 rad/s^2) wrist 3 would need more than its 3.2 rad/s over most of
    the seam: the tool slows down there, the report names the joint and the interval, no limit exceeded."""
    speed, run = 1.5, seam.trajectory
    timed = seam.timed(tool_speed=speed, max_joint_acc=50)
    robot = seam.robot
    time, q, qd, qdd = read_timed(timed.csv(), robot.joint_names)
    assert_within_limits(time, q, qd, qdd, timed.velocity_limit, 50.0)
    # independently, from the tracked rows: the speed each joint's velocity limit allows
    tips = tool_positions(robot, run.joints)
    dp_dt = np.linalg.norm(np.gradient(tips, run.t, axis=0), axis=1)
    dq_dp = np.abs(np.gradient(run.joints, run.t, axis=0)) / dp_dt[:, None]
    allowed = (timed.velocity_limit / dq_dp).min(axis=1)
    binding = np.argmin(timed.velocity_limit / dq_dp, axis=1)
    too_fast = allowed < ACTIVE * speed
    assert too_fast.mean() > 0.3 and set(binding[too_fast]) == {robot.joint_names.index("wrist_3_joint")}
    covered, gap = np.zeros_like(too_fast), np.diff(timed.t).max()  # intervals end at samples
    for r in timed.reductions:
        covered |= (run.t >= r.t[0] - gap) & (run.t <= r.t[1] + gap)
    assert np.all(covered[too_fast])
    slowed = [r for r in timed.reductions if r.phase == "path"]
    assert len(slowed) == 1 and "wrist_3_joint velocity" in slowed[0].limits
    # by how much: the slowest speed the limits allow inside the interval
    inside = (run.t >= slowed[0].t[0]) & (run.t <= slowed[0].t[1])
    assert slowed[0].min_speed == pytest.approx(allowed[inside].min(), rel=0.01)
    # the slowed speed follows the allowed one (the velocity limit active) inside the interval
    k = (timed.t >= slowed[0].t[0]) & (timed.t <= slowed[0].t[1])
    assert np.all(timed.velocity_ratio[k].max(axis=1) >= ACTIVE)
    report = timed.to_dict()
    assert report["speed_reduced"][1]["limits"] == list(slowed[0].limits)
    assert any(b["joint"] == "wrist_3_joint" and b["kind"] == "velocity" for b in report["binding_limits"])


@pytest.mark.parametrize("max_acc", [None, 1000.0])
def test_time_optimal_law(seam, max_acc):
    """Without a tool speed: never faster than the velocity-limit bound integral of max_j |dq_j/dt| /
    v_max_j dt along the planned path, and at almost every sample some joint's velocity or acceleration
    limit is active within 1 %; with a large acceleration limit the duration approaches the bound."""
    run = seam.trajectory
    timed = seam.timed(max_joint_acc=max_acc)
    time, q, qd, qdd = read_timed(timed.csv(), seam.robot.joint_names)
    amax = acceleration_limits(seam.robot, max_acc)
    assert_within_limits(time, q, qd, qdd, timed.velocity_limit, amax)
    rate = np.abs(np.gradient(run.joints, run.t, axis=0)) / timed.velocity_limit
    bound = float(np.sum(0.5 * (rate.max(axis=1)[1:] + rate.max(axis=1)[:-1]) * np.diff(run.t)))
    assert timed.duration >= bound * (1 - 1e-6)
    if max_acc:
        assert timed.duration <= 1.05 * bound
    v_fd, a_fd = finite_differences(time, q)
    active = np.maximum((np.abs(v_fd) / timed.velocity_limit).max(axis=1), (np.abs(a_fd) / amax).max(axis=1))
    assert np.mean(active >= ACTIVE) >= 0.95, np.mean(active >= ACTIVE)
    assert timed.residual.max() <= 1e-6


def test_registry_default_accelerations():
    np.testing.assert_array_equal(acceleration_limits(load_robot("panda"), None),
                                  [15, 7.5, 10, 12.5, 15, 20, 20])
    np.testing.assert_array_equal(acceleration_limits(load_robot("ur5"), None), np.full(6, 5.0))
    with pytest.raises(OptionError, match="no default joint acceleration limits"):
        acceleration_limits(load_robot("kinova"), None)


def test_cli_writes_timed_csv_report_and_plot(tmp_path):
    pytest.importorskip("matplotlib")
    out = tmp_path / "out"
    code = main(["--robot", "ur5", "--path", SEAM, "--task", "pose", f"--start={','.join(map(str, START))}",
                 "--tool-speed", "0.05", "--rate", "100", "--out", str(out), "--plots", str(out), "--quiet"])
    assert code == 0
    report = json.loads((out / "report.json").read_text())
    timing = report["timing"]
    assert timing["rate"] == 100 and timing["tool_speed"] == 0.05
    assert timing["duration"] == pytest.approx(0.3 / 0.05, rel=0.01)
    assert [r["phase"] for r in timing["speed_reduced"]] == ["start", "end"]
    assert timing["max_velocity_ratio"] <= 1 + 1e-6 and timing["max_residual"] <= 1e-6
    time, q, qd, qdd = read_timed((out / "timed.csv").read_text(), report["joint_names"])
    assert len(time) == timing["samples"] and time[-1] >= timing["duration"]
    assert (out / "timing.png").stat().st_size > 10_000


def _no_velocity_urdf(tmp_path) -> str:
    text = (ROOT / "robots" / "planar2r.urdf").read_text().replace('velocity="1"', 'velocity="0"', 1)
    file = tmp_path / "novel.urdf"
    file.write_text(text)
    return str(file)


@pytest.mark.parametrize("extra, message", [
    (["--rate", "0"], "--rate: must be a positive"),
    (["--rate", "-250"], "--rate: must be a positive"),
    (["--tool-speed", "0"], "--tool-speed: must be a positive"),
    (["--tool-speed", "-0.01"], "--tool-speed: must be a positive"),
    (["--max-joint-acc", "-5"], "--max-joint-acc must be finite numbers of at least 1e-06"),
    (["--max-joint-acc", "5,0,5"], "--max-joint-acc must be finite numbers of at least 1e-06"),
    (["--max-joint-acc", "1e-12"], "--max-joint-acc must be finite numbers of at least 1e-06"),
    (["--rate", "1e9", "--max-joint-acc", "5"], "samples at 1e+09 Hz, more than 1,000,000; lower the rate"),
    (["--max-joint-acc", "5,5"], "--max-joint-acc takes one value or 3"),
    (["--rate", "100"], "no default joint acceleration limits; give --max-joint-acc"),
])
def test_bad_timing_input_exits_2(capsys, tmp_path, extra, message):
    out = tmp_path / "out"
    args = ["--urdf", PLANAR, "--path", PAPER, "--start", "0.7615,0.5989,0.2234", "--out", str(out)]
    assert main(args + extra) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("kinsmooth: error: ") and message in err, err
    assert not out.exists()


def test_joint_without_velocity_limit_is_named(capsys, tmp_path):
    args = ["--urdf", _no_velocity_urdf(tmp_path), "--path", PAPER, "--max-joint-acc", "1"]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "joint 'joint1' has no velocity limit" in err and err.count("\n") == 1, err


def test_toppra_is_imported_only_for_a_time_law():
    code = "import sys, kinsmooth.cli, kinsmooth.timing, kinsmooth.api; print('toppra' in sys.modules)"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                            cwd=ROOT, env={"PYTHONPATH": str(ROOT), "PATH": ""})
    assert result.stdout.strip() == "False"


@pytest.mark.parametrize("name", ["panda", "baxter_left"])
def test_velocity_limits_survive_the_reduced_model(name):
    """Arms with joints locked off the chain (fingers; the other arm and head): the limits of the chain's
    joints equal the URDF's <limit velocity>, read from the XML."""
    from xml.etree import ElementTree

    from kinsmooth.registry import urdf_file
    from kinsmooth.timing import velocity_limits

    robot = load_robot(name)
    xml = {j.get("name"): float(j.find("limit").get("velocity"))
           for j in ElementTree.parse(urdf_file(name)).getroot().iter("joint") if j.find("limit") is not None}
    np.testing.assert_array_equal(velocity_limits(robot), [xml[n] for n in robot.joint_names])


def test_timing_figure_draws_the_limits(welding):
    pytest.importorskip("matplotlib")
    from kinsmooth.show.plots import pyplot, timing_figure

    fig = timing_figure(welding)
    try:
        for ax, values, limits in ((fig.axes[0], welding.qd, welding.velocity_limit),
                                   (fig.axes[1], welding.qdd, welding.acceleration_limit)):
            dashed = sorted({float(line.get_ydata()[0]) for line in ax.lines if line.get_linestyle() == "--"})
            assert dashed == sorted({*(-limits).tolist(), *limits.tolist()})
            curves = [line for line in ax.lines if line.get_linestyle() == "-"]
            assert len(curves) == len(welding.joint_names)
            np.testing.assert_array_equal(curves[0].get_xdata(), welding.time)
            np.testing.assert_array_equal(curves[0].get_ydata(), values[:, 0])
    finally:
        pyplot().close(fig)


def test_no_sample_passes_a_limit(tmp_path):
    """Toppra holds the limits at the gridpoints; on this circle a sample between them passed the
    acceleration limit by 1.5e-6 before the law was slowed by that much."""
    t = np.linspace(0.0, 1.0, 41)
    rows = np.c_[t, 0.7 + 0.15 * np.cos(2 * np.pi * t), 0.15 * np.sin(2 * np.pi * t), np.full_like(t, 0.4)]
    file = tmp_path / "circle.csv"
    np.savetxt(file, rows, delimiter=",", header="t,x,y,z", comments="")
    timed = plan("ur10", str(file), candidates=8).timed(tool_speed=2.0)
    assert timed.acceleration_ratio.max() <= 1 and timed.velocity_ratio.max() <= 1
    assert timed.acceleration_ratio.max() >= 1 - 1e-5  # the law is still time-optimal there

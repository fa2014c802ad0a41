"""Plots of the paper example: files, their content (the plotted data), and the missing-matplotlib hint."""

from __future__ import annotations

import importlib.metadata
import sys
from pathlib import Path as FilePath

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from conftest import PAPER_PATH, PLANAR3R  # noqa: E402

from kinsmooth.api import plan  # noqa: E402
from kinsmooth.cli import main  # noqa: E402
from kinsmooth.errors import MissingDependency
from kinsmooth.path import Path  # noqa: E402
from kinsmooth.robot import Robot  # noqa: E402
from kinsmooth.show import plots  # noqa: E402
from kinsmooth.tracker import track  # noqa: E402

PLANAR = PLANAR3R
CHOSEN, TABLE1 = [0.7615, 0.5989, 0.2234], [0.8030, 0.7816, -0.5946]
LIMIT = np.pi / 3  # every joint of the paper's arm: [-pi/3, pi/3]
A, B = 3.3, 2.9  # path parameter at the path's ends


@pytest.fixture(scope="module")
def paper():
    robot, path = Robot.from_urdf(PLANAR), Path.from_csv(PAPER_PATH)
    return robot, path, track(robot, path, CHOSEN, step=0.0005), track(robot, path, TABLE1, step=0.0005)


def _joint_curve(fig, i: int) -> tuple[np.ndarray, np.ndarray]:
    x, y = fig.axes[i].lines[0].get_data()
    return np.asarray(x), np.asarray(y)


def _limit_lines(ax) -> list[float]:
    return sorted(float(line.get_ydata()[0]) for line in ax.lines if line.get_linestyle() == "--")


def test_table1_trial_joint2_meets_its_limit_where_the_run_stops(paper):
    robot, _, _, table1 = paper
    fig = plots.joints_figure(robot, table1)
    x, y = _joint_curve(fig, 1)
    # paper Table 1: step 314, t = 3.3 - 314 * 0.0005 = 3.1430, q2 = 1.0478 just past pi/3
    assert x[-1] == pytest.approx(3.1430, abs=1e-9)
    assert y[-1] == pytest.approx(1.0478, abs=1e-4) and y[-1] > LIMIT
    assert np.all(y[:-1] <= LIMIT)
    np.testing.assert_allclose(_limit_lines(fig.axes[1]), [-LIMIT, LIMIT])
    marker = [line for line in fig.axes[1].lines if line.get_marker() == "o"]
    assert len(marker) == 1
    np.testing.assert_allclose(np.ravel(marker[0].get_data()), [3.1430, y[-1]])
    plots.pyplot().close(fig)


def test_chosen_start_stays_inside_the_limits_from_a_to_b(paper):
    robot, _, chosen, _ = paper
    fig = plots.joints_figure(robot, chosen)
    for i in range(3):
        x, y = _joint_curve(fig, i)
        assert x[0] == pytest.approx(A) and x[-1] == pytest.approx(B)
        assert np.all(np.abs(y) < LIMIT)
        np.testing.assert_allclose(_limit_lines(fig.axes[i]), [-LIMIT, LIMIT])
    assert fig.axes[-1].get_xlim() == (A, B)  # drawn from A (left) to B (right)
    plots.pyplot().close(fig)


def test_snapshots_draw_the_arm_on_the_path(paper):
    robot, path, chosen, table1 = paper
    fig = plots.snapshots_figure(robot, chosen, trials=[table1], path=path)
    arms = [line for line in fig.axes[0].lines if line.get_marker() == "o" and line.get_linestyle() == "-"]
    assert len(arms) == plots.SNAPSHOTS
    for arm in arms:
        x, y = arm.get_data()
        np.testing.assert_allclose([x[0], y[0]], [0, 0], atol=1e-12)  # the base
        np.testing.assert_allclose(np.hypot(np.diff(x), np.diff(y)), [0, 4, 2, 1], atol=1e-9)  # Eq. 12
        # the tip on p(t) = (t, sqrt(3) t); the 4-digit start is off the path by 3e-4
        assert y[-1] == pytest.approx(np.sqrt(3) * x[-1], abs=1e-3)
    plots.pyplot().close(fig)


def _non_blank(png: FilePath) -> bool:
    image = plots.pyplot().imread(png)
    return len(np.unique((image[..., :3] * 255).astype(np.uint8).reshape(-1, 3), axis=0)) > 50


def test_plot_writes_decodable_non_blank_pngs(paper, tmp_path):
    robot, path, chosen, table1 = paper
    written = plots.plot(robot, chosen, tmp_path, trials=[table1], path=path)
    assert [w.name for w in written] == ["joints.png", "monitors.png", "snapshots.png"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["joints.png", "monitors.png", "snapshots.png"]
    assert all(_non_blank(w) for w in written)


def test_monitors_are_plotted_when_the_run_has_them(paper, tmp_path):
    robot, path, chosen, _ = paper
    fig = plots.monitors_figure(chosen)
    assert len(fig.axes) == 2
    np.testing.assert_allclose(fig.axes[1].lines[0].get_ydata(), chosen.limit_margin)
    # the margin is the distance of the joint nearest its limit (closed form for +-pi/3 limits)
    np.testing.assert_allclose(chosen.limit_margin, LIMIT - np.max(np.abs(chosen.joints), axis=1), atol=1e-12)
    plots.pyplot().close(fig)
    plain = track(robot, path, CHOSEN, monitors=False)
    assert plots.monitors_figure(plain) is None
    assert [w.name for w in plots.plot(robot, plain, tmp_path)] == ["joints.png", "snapshots.png"]


def test_planar_arms_are_told_from_spatial_ones():
    share = importlib.metadata.distribution("example-robot-data").locate_file("cmeel.prefix/share")
    share = FilePath(str(share))
    ur5 = Robot.from_urdf(share / "example-robot-data/robots/ur_description/urdf/ur5_robot.urdf")
    assert not ur5.is_planar()
    assert Robot.from_urdf(PLANAR).is_planar()


def test_cli_plots(tmp_path, capsys):
    status = main(["--urdf", str(PLANAR), "--path", str(PAPER_PATH), "--start", ",".join(map(str, TABLE1)),
                   "--quiet", "--plots", str(tmp_path / "plots")])
    assert status == 1  # the Table-1 trial does not reach B
    written = sorted(p.name for p in (tmp_path / "plots").iterdir())
    assert written == ["joints.png", "monitors.png", "snapshots.png"]


def test_missing_matplotlib_is_a_one_line_hint(monkeypatch, tmp_path, capsys):
    for name in [m for m in sys.modules if m == "matplotlib" or m.startswith("matplotlib.")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    with pytest.raises(MissingDependency, match=r"pip install 'kinsmooth\[plots\]'"):
        plots.pyplot()
    status = main(["--urdf", str(PLANAR), "--path", str(PAPER_PATH), "--start", ",".join(map(str, CHOSEN)),
                   "--plots", str(tmp_path / "plots")])
    err = capsys.readouterr().err
    assert status == 2
    assert err.count("\n") == 1 and "matplotlib" in err and "Traceback" not in err
    assert not (tmp_path / "plots").exists()


def test_result_api(paper, tmp_path):
    robot, path, _, table1 = paper
    chosen = plan(robot, path, start=CHOSEN)
    assert chosen.message.startswith("reached the end of the path")
    written = chosen.plot(tmp_path / "plots", trials=[table1])
    assert [w.name for w in written] == ["joints.png", "monitors.png", "snapshots.png"]
    page = chosen.to_html(tmp_path / "replay.html", trials=[table1])
    assert page.stat().st_size > 500_000  # the inlined viewer and the scene


def test_a_figure_of_many_trials_names_eight_and_counts_the_rest(planar3r, paper_path):
    # a legend of hundreds of trials outgrew the figure (matplotlib's 'Tight layout not applied' warnings)
    from kinsmooth.show.plots import LEGEND_TRIALS, joints_figure, pyplot

    run = track(planar3r, paper_path, [0.7615, 0.5989, 0.2234], step=0.002)
    fig = joints_figure(planar3r, run, trials=[run] * 30)
    labels = fig.axes[0].get_legend_handles_labels()[1]
    pyplot().close(fig)
    assert labels == ["run"] + [f"trial {k + 1}" for k in range(LEGEND_TRIALS)] + ["22 more trials"]

"""Regenerate the figures of the paper example shown in the README (run from the repository root).

    python docs/make_figures.py

Writes docs/joints_table1.png, docs/joints_chosen.png and docs/snapshots_{table1,table2,chosen}.png:
the unsuccessful trial of the paper's Table 1 (its Fig. 4), the successful trial of Table 2 (Fig. 5) and
the start chosen with the cost function (Table 5, Fig. 7).
"""

from __future__ import annotations

from pathlib import Path as FilePath

from kinsmooth import plots
from kinsmooth.path import Path
from kinsmooth.robot import Robot
from kinsmooth.tracker import track

ROOT = FilePath(__file__).resolve().parents[1]
STARTS = {"table1": [0.8030, 0.7816, -0.5946], "table2": [0.8516, 0.2157, 0.8078],
          "chosen": [0.7615, 0.5989, 0.2234]}
TITLES = {"table1": "Table 1 trial (paper Fig. 4)", "table2": "Table 2 trial (paper Fig. 5)",
          "chosen": "start chosen by the cost function (Table 5, paper Fig. 7)"}


def main() -> None:
    robot = Robot.from_urdf(ROOT / "robots" / "planar3r.urdf")
    path = Path.from_csv(ROOT / "paths" / "paper_line.csv")
    runs = {name: track(robot, path, start, step=0.0005) for name, start in STARTS.items()}
    for name in ("table1", "chosen"):
        title = f"{TITLES[name]}: {runs[name].message}"
        plots.save(plots.joints_figure(robot, runs[name], title=title), ROOT / "docs" / f"joints_{name}.png")
    for name, run in runs.items():
        title = f"{TITLES[name]}: {run.message}"
        plots.save(plots.snapshots_figure(robot, run, path=path, title=title),
                   ROOT / "docs" / f"snapshots_{name}.png")


if __name__ == "__main__":
    main()

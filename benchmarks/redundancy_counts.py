"""How many sampled starts reach the end of each shipped redundant example with each redundancy resolution.

Run from the repository root: ``PYTHONPATH=$PWD python benchmarks/redundancy_counts.py [N [SPEC ...]]`` (N
candidate starts per case, default 16; the ``--redundancy`` specs to compare, default
:data:`RESOLUTIONS`). The same N starts (seed 0) are tracked with every resolution. The gain study of
README "Redundant arms" passes weights of ``limits`` (a weight multiplies its default gain):
``python benchmarks/redundancy_counts.py 16 limits=0.1 limits=0.33333333333 limits=3``.
"""

from __future__ import annotations

import sys

from kinsmooth.api import resolve_robot
from kinsmooth.options import TrackOptions
from kinsmooth.path import Path
from kinsmooth.redundancy import make_self_motion
from kinsmooth.search import sample_starts
from kinsmooth.tasks import make_task
from kinsmooth.tracker import track

CASES = [("robots/planar3r.urdf", "paths/paper_line.csv", "xy"),
         ("panda", "paths/panda_circle.csv", "pose"),
         ("panda", "paths/panda_circle.csv", "xyz"),
         ("robots/planar4r.urdf", "paths/planar4r_sweep.csv", "xy")]
RESOLUTIONS = ["min-norm", "limits", "barrier", "manipulability", "limits=1,manipulability=1"]


def main(n: int = 16, resolutions: list[str] = RESOLUTIONS) -> None:
    print(f"{'case':45s} " + " ".join(f"{r:>26s}" for r in resolutions))
    for robot_name, path_file, kind in CASES:
        robot, path = resolve_robot(robot_name), Path.from_csv(path_file)
        task = make_task(robot, path, kind)
        starts = sample_starts(robot, path, task, n, seed=0)
        counts = []
        for spec in resolutions:
            motion = make_self_motion(spec, robot, task.kind, abs(path.t_end - path.t_start))
            options = TrackOptions(self_motion=motion)
            counts.append(sum(track(robot, path, s, task=task, options=options).reached for s in starts))
        label = f"{robot_name} {path_file} {kind}"
        print(f"{label:45s} " + " ".join(f"{c:>23d}/{len(starts):<2d}" for c in counts), flush=True)


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 16, sys.argv[2:] or RESOLUTIONS)

"""Tracker cost per step as a ratio to one raw ``pinocchio.computeFrameJacobian`` call, measured in one run.

    python benchmarks/track.py [--repeat 5]

Each case tracks a whole path with the barrier monitors on and off; the per-step time is the best of
``--repeat`` interleaved runs divided by the number of steps, and the reference is the best timing of the
raw Pinocchio call on the same model. Times are CPU times of this process (``time.process_time``): on a
shared machine wall times of the same run drift by up to a factor of two between runs, CPU times far less.

The collision row tracks the UR5 weld seam in the shipped cell (self-collision with the SRDF and four
obstacles) with and without the collision barrier, monitors on, and compares the per-pair bound with
computing every pair at every evaluation.
"""

from __future__ import annotations

import argparse
import time
import timeit
from importlib.metadata import distribution
from pathlib import Path as FilePath

import numpy as np
import pinocchio as pin

from kinsmooth import Path, Robot, load_robot, track
from kinsmooth.collision import CollisionBarrier
from kinsmooth.options import TrackOptions
from kinsmooth.scene import load_scene
from kinsmooth.search import inverse_kinematics
from kinsmooth.tasks import make_task

ROOT = FilePath(__file__).resolve().parent.parent
#: IK seeds at the first point of the shipped example paths (joint coordinates [rad]).
UR5_SEAM_SEED = [-0.59, 4.76, 1.97, -1.87, -1.35, -2.18]
PANDA_CIRCLE_SEED = [-0.88, 0.29, 0.95, -1.9, -0.27, 2.06, 1.75]


def erd(relative: str) -> str:
    return str(distribution("example-robot-data").locate_file(
        f"cmeel.prefix/share/example-robot-data/robots/{relative}"))


def raw_jacobian_time(robot: Robot, q: np.ndarray, number: int = 20000) -> float:
    """Best time [s] of one raw computeFrameJacobian call on the robot's model."""
    model, data, fid = robot.model, robot.model.createData(), robot.frame_id
    call = lambda: pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)  # noqa: E731
    return min(timeit.repeat(call, number=number, repeat=5, timer=time.process_time)) / number


def per_step_times(robot: Robot, path: Path, start, repeat: int, **options) -> tuple[float, float, int]:
    """Best CPU time per step [s] with monitors on and off (interleaved runs), and the number of steps."""
    on = off = np.inf
    steps = 0
    for _ in range(repeat):
        for monitors in (True, False):
            t0 = time.process_time()
            result = track(robot, path, start, monitors=monitors, **options)
            per_step = (time.process_time() - t0) / result.steps
            on, off = (min(on, per_step), off) if monitors else (on, min(off, per_step))
            steps = result.steps
    return on, off, steps


def ur5_line() -> tuple[Robot, Path, np.ndarray]:
    """UR5 tool0 on a 20 cm straight line from a mid-workspace configuration, xyz task."""
    robot = Robot.from_urdf(erd("ur_description/urdf/ur5_robot.urdf"), frame="tool0")
    start = np.array([0.3, -1.2, 1.5, -1.9, -1.6, 0.2])
    p0 = robot.placement(robot.to_q(start)).translation.copy()
    t = np.linspace(0.0, 1.0, 5)
    points = p0 + np.outer(t, [0.0, 0.2, 0.0])
    return robot, Path(t, points, ("x", "y", "z"), source="ur5 line"), start


def ik_start(robot: Robot, path: Path, task: str, seed) -> np.ndarray:
    """An IK solution at the path's first point near ``seed`` (joint coordinates)."""
    task = make_task(robot, path, task)
    task.prepare([path.t_start])
    return inverse_kinematics(robot, task, path.t_start, np.asarray(seed, dtype=float))[0]


def cases():
    planar = Robot.from_urdf(ROOT / "robots" / "planar3r.urdf")
    yield "paper path, planar 3R, xy", planar, Path.from_csv(ROOT / "paths" / "paper_line.csv"), \
        np.array([0.7615, 0.5989, 0.2234]), {}
    robot, path, start = ur5_line()
    yield "UR5 line, xyz", robot, path, start, {"step": 0.001}
    ur5, seam = load_robot("ur5"), Path.from_csv(ROOT / "paths" / "ur5_weld_seam.csv")
    yield "UR5 weld seam, pose", ur5, seam, ik_start(ur5, seam, "pose", UR5_SEAM_SEED), {"task": "pose"}
    panda, circle = load_robot("panda"), Path.from_csv(ROOT / "paths" / "panda_circle.csv")
    yield "Panda circle, pose", panda, circle, ik_start(panda, circle, "pose", PANDA_CIRCLE_SEED), \
        {"task": "pose"}


#: A start of the weld seam that stays clear of the cell's obstacles (joint coordinates [rad]).
UR5_CELL_START = [3.006536, -1.632246, -1.987381, 5.15436, 1.830156, -1.710556]


class _AllPairs(CollisionBarrier):
    """The collision barrier computing every pair at every evaluation (no bound), for comparison."""

    def _closest(self, q):
        d = self.distances(q)
        self.pair_evaluations += len(d)
        k = int(np.argmin(d))
        return float(d[k]), k


def collision_row(repeat: int) -> None:
    """Per-step time of the UR5 seam in the weld cell without and with collision checking, as ratios."""
    robot, seam = load_robot("ur5"), Path.from_csv(ROOT / "paths" / "ur5_weld_seam.csv")
    scene = load_scene(ROOT / "scenes" / "ur5_weld_cell.yaml")
    variants = {"off": (), "bound": (CollisionBarrier(robot, scene),),
                "all pairs": (_AllPairs(robot, scene),)}
    best = dict.fromkeys(variants, np.inf)
    steps = 0
    for _ in range(repeat):
        for name, barriers in variants.items():
            t0 = time.process_time()
            result = track(robot, seam, UR5_CELL_START, task="pose", options=TrackOptions(barriers=barriers))
            best[name] = min(best[name], (time.process_time() - t0) / result.steps)
            steps = result.steps
    barrier = variants["bound"][0]
    evaluations = barrier.pair_evaluations / (repeat * (steps + 1))
    print(f"\ncollision: UR5 weld seam in scenes/ur5_weld_cell.yaml, {len(barrier.pairs)} pairs, "
          f"{steps} steps")
    print(f"{'collision':<12} {'us/step':>9} {'ratio to off':>13}")
    for name in variants:
        print(f"{name:<12} {best[name] * 1e6:>9.1f} {best[name] / best['off']:>13.2f}")
    print(f"pairs computed per step with the bound: {evaluations:.2f} of {len(barrier.pairs)}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    print(f"{'case':<32} {'steps':>6} {'Jacobian us':>12} {'us/step off':>12} {'ratio off':>10} "
          f"{'us/step on':>11} {'ratio on':>9} {'on/off':>7}")
    for name, robot, path, start, options in cases():
        on, off, steps = per_step_times(robot, path, start, args.repeat, **options)
        ref = raw_jacobian_time(robot, robot.to_q(start))
        print(f"{name:<32} {steps:>6} {ref * 1e6:>12.2f} {off * 1e6:>12.1f} {off / ref:>10.1f} "
              f"{on * 1e6:>11.1f} {on / ref:>9.1f} {on / off:>7.2f}")
    collision_row(args.repeat)


if __name__ == "__main__":
    main()

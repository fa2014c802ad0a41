"""Wall time of the whole default planning job against a naive multi-start CLIK script, in one run.

For the paper's example, the UR5 weld seam (pose) and the Panda circle (pose): the full default search
through :func:`kinsmooth.plan` (64 candidates, refinement; imports and robot loading excluded), and the
naive peer a user would write instead: from 16 / 8 / 16 starts (IK at the first point by the same damped
Newton from random configurations), warm-started Pinocchio CLIK at every point of the same step grid as
kinsmooth's runs (the path's default step),
damped Newton to 1e-10 (pinocchio's inverse-kinematics example). Prints both wall times and the ratio
kinsmooth / peer, then the wall time of ``kinsmooth --help`` (a fresh process). The search and the peer
are each run ``--repeat`` times, alternately, and the fastest run of each counts (the machine's speed drifts
by up to 2x over minutes; alternating runs see the same drift).

Run: ``python benchmarks/plan.py [--cases paper,ur5,panda] [--jobs N] [--repeat N]``.
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import resource
import subprocess
import sys
import time
from pathlib import Path as FilePath

import numpy as np
import pinocchio as pin

from kinsmooth import Path, Robot, load_robot, plan
from kinsmooth.options import TrackOptions
from kinsmooth.tracker import step_grid

ROOT = FilePath(__file__).resolve().parents[1]
#: name: (robot, path file, peer starts)
CASES = {"paper": ("planar3r", "paths/paper_line.csv", 16), "ur5": ("ur5", "paths/ur5_weld_seam.csv", 8),
         "panda": ("panda", "paths/panda_circle.csv", 16)}
PEER_TOL, PEER_DAMPING, PEER_MAXITER = 1e-10, 1e-12, 50


def load(name: str) -> Robot:
    if name == "planar3r":
        return Robot.from_urdf(ROOT / "robots" / "planar3r.urdf")
    return load_robot(name)


def peer_error(robot: Robot, q: np.ndarray, p_d: np.ndarray, R_d: np.ndarray | None
               ) -> tuple[np.ndarray, np.ndarray]:
    """The CLIK residual and its Jacobian: position (first len(p_d) axes) and, for a pose, log3(R_d^T R)."""
    placement, J = robot.placement_and_jacobian(q)
    k = len(p_d)
    if R_d is None:
        return placement.translation[:k] - p_d, J[:k]
    E = R_d.T @ placement.rotation
    return (np.concatenate([placement.translation - p_d, pin.log3(E)]),
            np.vstack([J[:3], pin.Jlog3(E) @ placement.rotation.T @ J[3:]]))


def peer_solve(robot: Robot, q: np.ndarray, p_d: np.ndarray, R_d: np.ndarray | None
               ) -> tuple[np.ndarray, bool]:
    """Damped Newton from ``q`` to the target, to :data:`PEER_TOL`."""
    for _ in range(PEER_MAXITER):
        e, J = peer_error(robot, q, p_d, R_d)
        if np.linalg.norm(e) < PEER_TOL:
            return q, True
        v = -J.T @ np.linalg.solve(J @ J.T + PEER_DAMPING * np.eye(len(e)), e)
        q = pin.integrate(robot.model, q, v)
    return q, False


def peer(robot: Robot, path: Path, starts: int, seed: int = 0) -> int:
    """The naive multi-start CLIK over the step grid; returns how many starts tracked the whole path."""
    grid = step_grid(path, TrackOptions().for_path(path).step)  # the grid of kinsmooth's own runs
    cols = path.index(("x", "y", "z")[:3 if "z" in path.columns else 2])
    points = path.value(grid)[:, cols]
    rotations = path.rotation(grid) if path.has_rotation else [None] * len(grid)
    rng = np.random.default_rng(seed)
    lo, hi = robot.sampling_box()
    done = 0
    for _ in range(starts):
        q, ok = peer_solve(robot, robot.to_q(rng.uniform(lo, hi)), points[0], rotations[0])
        for p_d, R_d in zip(points[1:], rotations[1:], strict=True):
            if not ok:
                break
            q, ok = peer_solve(robot, q, p_d, R_d)
        done += ok
    return done


def cpu_seconds() -> float:
    """CPU time of this process and its finished children [s]."""
    me, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + children.ru_utime + children.ru_stime


def timed(fn) -> tuple[float, float, object]:
    """Wall time [s], CPU time [s] and the result of ``fn()``; the CPU time includes that of the worker
    processes ``fn`` started, which may still be exiting when it returns (waited for after the wall time)."""
    t0, c0 = time.perf_counter(), cpu_seconds()
    out = fn()
    wall = time.perf_counter() - t0
    for child in multiprocessing.active_children():
        child.join()
    return wall, cpu_seconds() - c0, out


def best_of(repeat: int, *jobs):
    """Each of ``jobs`` run ``repeat`` times, alternately (so that the machine's drift touches them alike):
    per job, the :func:`timed` of its fastest run."""
    best: list = [None] * len(jobs)
    for _ in range(repeat):
        for i, job in enumerate(jobs):
            run = timed(job)
            if best[i] is None or run[0] < best[i][0]:
                best[i] = run
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", default=",".join(CASES))
    parser.add_argument("--jobs", type=int, default=None,
                        help="processes of the search, this one included (default: auto)")
    parser.add_argument("--repeat", type=int, default=3,
                        help="runs of each, alternating kinsmooth and the peer; the fastest of each counts "
                        "(default 3)")
    args = parser.parse_args()
    print(f"wall [s] (CPU [s]), the fastest of {args.repeat} alternating runs; the ratio is of wall times, "
          "in parentheses of CPU times")
    print(f"{'case':<8} {'kinsmooth':>16} {'peer':>14} {'ratio':>13}  details")
    for name in args.cases.split(","):
        robot_name, path_file, starts = CASES[name]
        robot, path = load(robot_name), Path.from_csv(ROOT / path_file)
        (ours, ours_cpu, result), (theirs, theirs_cpu, tracked) = best_of(
            args.repeat, lambda robot=robot, path=path: plan(robot, path, jobs=args.jobs),
            lambda robot=robot, path=path, starts=starts: peer(robot, path, starts))
        found = result.search
        spent = found.refinement.evaluations if found.refinement else 0
        screened = getattr(found.refinement, "screened", 0) if found.refinement else 0
        cost = found.chosen.cost if found.chosen else float("nan")
        print(f"{name:<8} {ours:7.2f} ({ours_cpu:6.2f}) {theirs:6.2f} ({theirs_cpu:5.2f}) "
              f"{ours / theirs:5.2f} ({ours_cpu / theirs_cpu:5.2f})  kinsmooth: {len(found.feasible)}"
              f"/{len(found.trials)} trials reached, refinement {spent} runs (+{screened} screened), "
              f"chosen cost {cost:.6f}; peer: "
              f"{tracked}/{starts} starts tracked the path")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    t_help, _, _ = timed(lambda: subprocess.run([sys.executable, "-m", "kinsmooth.cli", "--help"], env=env,
                                             capture_output=True, check=True))
    print(f"kinsmooth --help: {t_help:.2f} s")


if __name__ == "__main__":
    main()

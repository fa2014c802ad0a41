"""Time of the reconfiguration plan and number of tracked runs on the shipped cases.

Cases: the UR5 seam with a 900 deg tool spin (``paths/ur5_seam_spin.csv``, no start is smooth: the plan
is built) and the paper's A to B (``paths/paper_line.csv``, a start is smooth: the plan is the search's
run, 0 reconfigurations, no extra run). For each: the search's time and trials, the plan's time, its
tracked runs (the search's trials are reused, not counted), intervals, sample points and
reconfigurations, and the plan's time divided by the search's (both measured in this run).

Run: ``python benchmarks/reconfigure.py [--candidates 8] [--samples 8] [--step 0.005]``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path as FilePath

from kinsmooth.costs import make_cost
from kinsmooth.path import Path
from kinsmooth.reconfigure import plan_reconfigurations
from kinsmooth.registry import load_robot
from kinsmooth.robot import Robot
from kinsmooth.search import search
from kinsmooth.tasks import make_task

ROOT = FilePath(__file__).resolve().parents[1]
CASES = (("ur5 seam, 900 deg spin", "ur5", "paths/ur5_seam_spin.csv"),
         ("paper A to B", ROOT / "robots/planar3r.urdf", "paths/paper_line.csv"))


def run_case(robot: Robot, path: Path, candidates: int, samples: int, step: float) -> dict:
    task, cost = make_task(robot, path), make_cost("checkpoints", robot)
    t0 = time.perf_counter()
    found = search(robot, path, task=task, cost=cost, candidates=candidates, refine_evaluations=0, step=step)
    t1 = time.perf_counter()
    plan = plan_reconfigurations(robot, path, task, cost, found, samples=samples, step=step)
    t2 = time.perf_counter()
    return {"search_s": t1 - t0, "trials": len(found.trials), "smooth_starts": len(found.feasible),
            "plan_s": t2 - t1, "tracked_runs": plan.tracked_runs, "intervals": len(plan.intervals),
            "points": len(plan.points), "reconfigurations": len(plan.reconfigurations),
            "covered": plan.covered}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--candidates", type=int, default=8)
    parser.add_argument("--samples", type=int, default=8)
    parser.add_argument("--step", type=float, default=0.005)
    args = parser.parse_args()
    print(f"candidates {args.candidates}, samples per point {args.samples}, h = {args.step}")
    for name, arm, file in CASES:
        robot = Robot.from_urdf(arm) if str(arm).endswith(".urdf") else load_robot(arm)
        r = run_case(robot, Path.from_csv(ROOT / file), args.candidates, args.samples, args.step)
        print(f"{name}: search {r['search_s']:.2f} s ({r['trials']} trials, {r['smooth_starts']} smooth); "
              f"plan {r['plan_s']:.2f} s = {r['plan_s'] / r['search_s']:.2f} x search, {r['tracked_runs']} "
              f"tracked runs, {r['intervals']} intervals from {r['points']} sample points, "
              f"{r['reconfigurations']} reconfigurations, covered: {r['covered']}")


if __name__ == "__main__":
    main()

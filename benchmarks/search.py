"""Wall time of the start search on the paper's example (A to B, h = 0.0005, 64 candidates).

Prints the time of one tracker run (the reference, measured in the same process), the time of the
sampling, of the trials and of the whole search (sampling + trials + refinement) for ``--jobs 1`` and
``--jobs 2``, the time per trial divided by the time of one run, and the trials' time divided by the
time the tracker alone needs for the same number of steps (the overhead of the search machinery: trials
that stop early take fewer steps than the reference run, so the first ratio is below 1 even at jobs 1).

Run: ``python benchmarks/search.py [--candidates 64] [--repeat 3]``.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path as FilePath

from kinsmooth import Path, Robot, track
from kinsmooth.costs import make_cost
from kinsmooth.search import run_trials, sample_starts, search

ROOT = FilePath(__file__).resolve().parents[1]


def best_of(repeat: int, fn) -> float:
    """Smallest wall time of ``repeat`` calls [s]."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--candidates", type=int, default=64)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    robot = Robot.from_urdf(ROOT / "robots" / "planar3r.urdf")
    path = Path.from_csv(ROOT / "paths" / "paper_line.csv")
    cost = make_cost("start", robot, [0.0, 0.0, 0.0])
    one = best_of(args.repeat, lambda: track(robot, path, [0.7615, 0.5989, 0.2234], step=0.0005))
    sampling = best_of(args.repeat, lambda: sample_starts(robot, path, count=args.candidates))
    starts = sample_starts(robot, path, count=args.candidates)
    steps = sum(run.steps for run in run_trials(robot, path, starts))
    per_step = one / 800
    print(f"cpus: {os.cpu_count()}; one tracker run (800 steps, reaches B): {one * 1e3:.1f} ms; "
          f"sampling {len(starts)} candidates: {sampling * 1e3:.1f} ms; the trials take {steps} steps "
          f"({steps / len(starts):.0f} per trial)")
    print(f"{'jobs':>4} {'trials [s]':>10} {'per trial [ms]':>14} {'per trial / run':>15} "
          f"{'per step / tracker step':>23} {'full search [s]':>15} {'refine runs':>11} {'chosen cost':>11}")
    for jobs in (1, 2):
        trials = best_of(args.repeat, lambda j=jobs: run_trials(robot, path, starts, jobs=j))
        full, result = float("inf"), None
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            result = search(robot, path, cost=cost, candidates=args.candidates, jobs=jobs)
            full = min(full, time.perf_counter() - t0)
        per = trials / len(starts)
        overhead = trials / (steps * per_step)
        print(f"{jobs:4d} {trials:10.2f} {per * 1e3:14.1f} {per / one:15.2f} {overhead:23.2f} {full:15.2f} "
              f"{result.refinement.evaluations:11d} {result.chosen.cost:11.6f}")


if __name__ == "__main__":
    main()

"""Per-step cost of tracking the paper's path, with the barrier monitors on and off.

Times are reported as ratios to one raw ``pinocchio.computeFrameJacobian`` call measured in the same run.
Run: ``python benchmarks/track.py``.
"""

from __future__ import annotations

import time
from pathlib import Path as FilePath

import numpy as np
import pinocchio as pin

from kinsmooth import Path, Robot, track

ROOT = FilePath(__file__).resolve().parents[1]
#: The paper's Table 2 start: tracks 455 steps before joint 3 reaches its limit.
START = [0.8516, 0.2157, 0.8078]


def _best(fn, repeats: int) -> float:
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def jacobian_reference(robot: Robot, calls: int = 20000) -> float:
    """Seconds per raw ``pinocchio.computeFrameJacobian`` call."""
    q = robot.to_q(START)

    def run():
        for _ in range(calls):
            pin.computeFrameJacobian(robot.model, robot.data, q, robot.frame_id, pin.LOCAL_WORLD_ALIGNED)

    return _best(run, 3) / calls


def monitor_overhead(repeats: int = 15) -> dict[str, float]:
    """Seconds per step with monitors on and off on the paper's path (best of interleaved runs), and the
    ratio on / off."""
    robot = Robot.from_urdf(ROOT / "robots" / "planar3r.urdf")
    path = Path.from_csv(ROOT / "paths" / "paper_line.csv")
    steps = track(robot, path, START).steps
    on = off = np.inf
    for _ in range(repeats):
        on = min(on, _best(lambda: track(robot, path, START, monitors=True), 1))
        off = min(off, _best(lambda: track(robot, path, START, monitors=False), 1))
    on, off = on / steps, off / steps
    return {"steps": steps, "on": on, "off": off, "ratio": on / off, "jacobian": jacobian_reference(robot)}


def main() -> None:
    r = monitor_overhead()
    print(f"{r['steps']} steps; one computeFrameJacobian: {r['jacobian'] * 1e6:.2f} us")
    for key in ("off", "on"):
        print(f"monitors {key:3s}: {r[key] * 1e6:7.1f} us/step = {r[key] / r['jacobian']:6.1f} Jacobians")
    print(f"ratio on/off: {r['ratio']:.3f}")


if __name__ == "__main__":
    main()

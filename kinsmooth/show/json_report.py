"""``report.json`` and ``barriers.json``: one function per result type assembles each document.

A run's block says where the run stopped (``t_end``, ``fraction``); for a search it is the chosen trial's
stop, which an Eq. 15 interruption may place before the run's own last step. ``t_end`` is never the
path's end (that is ``Path.t_end``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from ..barrier_map import BarrierSample
from ..intersections import Intersection
from ..path import Path
from ..robot import Robot
from ..search import SearchResult, Trial
from ..tasks import Task
from ..tracker import TrackResult
from .text import describe, trial_message


def _robot_block(robot: Robot, path: Path, settings: Mapping) -> dict:
    return {"robot": robot.name, "urdf": robot.source, "frame": robot.frame_name, "path": path.source,
            **settings, "joint_names": robot.joint_names}


def _run_block(run: TrackResult, status: str, message: str, t_stop: float, fraction: float) -> dict:
    return {"status": status, "message": message, "task": run.task, "steps": run.steps,
            "t_start": run.t_start, "t_end": t_stop, "fraction": fraction,
            "event": run.event.to_dict() if run.event else None,
            "max_residual": run.max_residual, "start_residual": float(run.residual[0]),
            "q_start": run.joints[0].tolist(), "q_end": run.joints[-1].tolist(),
            "counters": dict(run.counters), "tolerances": dict(run.tolerances),
            "monitors": monitor_summary(run)}


def monitor_summary(run: TrackResult) -> dict | None:
    """Smallest monitor values over the run and where they occurred (``None`` without monitors)."""
    if run.sigma_min is None:
        return None
    k, j = int(np.argmin(run.sigma_min)), int(np.argmin(run.limit_margin))
    summary = {"sigma_min": float(run.sigma_min[k]), "sigma_min_t": float(run.t[k]),
               "limit_margin": float(run.limit_margin[j]), "limit_margin_t": float(run.t[j])}
    for column, gaps in run.barrier_gaps.items():
        summary[column] = float(np.min(gaps))
    return summary


def run_summary(run: TrackResult, robot: Robot) -> dict:
    """The run's block of ``report.json``: how and where it ended, residuals, counters, monitors."""
    return _run_block(run, run.status.value, describe(run, robot), run.t_stop, run.fraction)


def trial_summary(trial: Trial, robot: Robot) -> dict:
    """One entry of ``report.json`` ``trials``."""
    return {"q0": trial.q0.tolist(), "status": trial.status, "t_stop": trial.t_stop,
            "fraction": trial.fraction, "cost": trial.cost, "origin": trial.origin,
            "event": trial.run.event.to_dict() if trial.run.event else None,
            "message": trial_message(trial, robot),
            "interruption": trial.interruption.to_dict() if trial.interruption else None,
            "redundancy": trial.redundancy, "limit_margin": _finite(trial.run.smallest_margin)}


def _finite(value: float) -> float | None:
    return float(value) if np.isfinite(value) else None


def search_summary(found: SearchResult, robot: Robot) -> dict:
    """``trials``, ``chosen`` and the search settings of ``report.json``."""
    chosen, best = found.chosen, found.best
    return {"trials": [trial_summary(tr, robot) for tr in found.trials],
            "chosen": ({"q0": chosen.q0.tolist(), "cost": chosen.cost, "origin": chosen.origin,
                        "redundancy": chosen.redundancy} if chosen else None),
            "best_sampled": {"q0": best.q0.tolist(), "cost": best.cost} if best else None,
            "refinement": found.refinement.to_dict() if found.refinement else None,
            "cost_function": found.cost.name, "cost_description": found.cost.describe(),
            "neutral": getattr(found.cost, "neutral", np.array([])).tolist(),
            "reached": len(found.feasible), "candidates": len(found.trials),
            "sampling": sampling_summary(found.sampling), "rejected": found.rejected}


def sampling_summary(sampling) -> dict | None:
    """How many starts the search asked for and found, and why fewer (``None`` if not recorded)."""
    if sampling is None:
        return None
    return {"asked": sampling.asked, "found": len(sampling), "seeds": sampling.seeds,
            "converged": sampling.converged, "message": sampling.describe()}


def run_report(robot: Robot, path: Path, run: TrackResult, settings: Mapping) -> dict:
    """``report.json`` of a run tracked from a given start; ``settings``: ``step``, ``z_correction``."""
    return {**_robot_block(robot, path, settings), **run_summary(run, robot)}


def search_report(robot: Robot, path: Path, found: SearchResult, settings: Mapping, seed: int) -> dict:
    """``report.json`` of a start search: the chosen (else the furthest) trial's run, then the search."""
    trial = found.chosen or found.furthest
    block = _run_block(trial.run, trial.status, trial_message(trial, robot), trial.t_stop, trial.fraction)
    return {**_robot_block(robot, path, settings), "seed": seed, **block, **search_summary(found, robot)}


def reconfigure_report(robot: Robot, path: Path, found: SearchResult, plan, settings: Mapping,
                       seed: int) -> dict:
    """``report.json`` of ``--reconfigure``: the plan's joined run (``status`` and ``message`` say whether
    the segments cover the path: ``reached``), the search, then ``segments`` and ``reconfigurations``."""
    run = plan.trajectory or found.furthest.run
    block = run_summary(run, robot)
    block["message"] = plan.verdict
    return {**_robot_block(robot, path, settings), "seed": seed, **block, **search_summary(found, robot),
            **plan.to_dict()}


def unreachable_report(robot: Robot, path: Path, waypoint, step: float) -> dict:
    """``report.json`` of a path with a waypoint out of reach (``waypoint``: the reachability check's)."""
    return {**_robot_block(robot, path, {"step": step}), "status": "unreachable", "message": waypoint.message,
            "waypoint": waypoint.to_dict()}


def barriers_report(robot: Robot, task: Task, path_file: str | None, samples: Sequence[BarrierSample],
                    intersections: Sequence[Intersection]) -> dict:
    """``barriers.json``: the barrier sets with their sample counts, and the path's intersections."""
    return {"robot": robot.name, "urdf": robot.source, "frame": robot.frame_name, "task": task.kind,
            "path": path_file, "barriers": [{**s.barrier.to_dict(robot), "points": len(s.points)}
                                             for s in samples],
            "intersections": [i.to_dict(robot) for i in intersections]}

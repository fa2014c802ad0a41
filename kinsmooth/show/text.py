"""Sentences and numbers for people: how a run or a trial ended, points as the paper prints them."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..robot import Robot
from ..search import Trial
from ..tracker import TrackResult, TrackStatus

#: A Newton failure is reported as near a singularity when sigma_min fell below this fraction of its start.
NEAR_SINGULAR = 0.2


def describe(result: TrackResult, robot: Robot) -> str:
    """One sentence saying how a run ended (the ``message`` of ``report.json``)."""
    e = result.event
    if result.status is TrackStatus.REACHED:
        return (f"reached the end of the path (t = {result.t_stop:.4f}) in {result.steps} steps, "
                f"every joint inside its limits{margin_note(result, robot)}")
    covered = f"{100 * result.fraction:.1f}% of the path"
    if result.status is TrackStatus.JOINT_LIMIT:
        j = robot.joints[e.joint_index]
        value = e.q[e.joint_index]
        side, bound = ("upper", j.upper) if value > j.upper else ("lower", j.lower)
        return (f"stopped at step {e.step}, t = {e.t:.4f}: joint {e.joint_index + 1} ('{e.joint}') = "
                f"{value:.4f} passed its {side} limit {bound:.4f} at t* = {e.t_star:.6f} after {covered}")
    if result.status is TrackStatus.SINGULARITY and e.step == 0:
        return (f"stopped at the start: the task Jacobian's smallest singular value there, "
                f"{result.sigma_min[0]:.3g}, is already below the tolerance {result.options.singular_tol:g} "
                "(a start of a smooth run keeps above it)")
    if result.status is TrackStatus.SINGULARITY:
        return (f"stopped at step {e.step}: the task Jacobian became singular (smallest singular value "
                f"below the tolerance) at t* = {e.t_star:.6f}, point {format_point(e.point, ', ')}, "
                f"after {covered}")
    if result.status is TrackStatus.COUPLED_SINGULARITY:
        held = ", ".join(f"'{j}'" for j in e.joints)
        return (f"stopped at step {e.step}: coupled singularity at t* = {e.t_star:.6f}, point "
                f"{format_point(e.point, ', ')}: with {held} at a limit the other joints cannot follow the "
                f"path, after {covered}")
    if result.status is TrackStatus.COLLISION:
        a, b = e.bodies
        return (f"stopped at step {e.step}: '{a}' and '{b}' came within the clearance at t* = "
                f"{e.t_star:.6f}, point {format_point(e.point, ', ')}, after {covered}")
    near = ""
    if result.sigma_min is not None and result.sigma_min[-1] < NEAR_SINGULAR * result.sigma_min[0]:
        near = (f"; the task Jacobian's smallest singular value fell from {result.sigma_min[0]:.3g} to "
                f"{result.sigma_min[-1]:.3g}: the arm is close to a singularity")
    return f"stopped at step {e.step}, t = {e.t:.4f}: {result.solver_message} after {covered}{near}"


def margin_note(result: TrackResult, robot: Robot) -> str:
    """The run's smallest joint-limit margin, and whether it is below the minimum margin of its options."""
    if result.limit_distance is None or not result.limit_distance.size:
        return ""
    wanted = np.array(result.options.margins([j.angular for j in robot.joints]))
    below = np.min(result.limit_distance - wanted) < 0
    note = f"; smallest limit margin {result.smallest_margin:.4g}"
    return note + (", below the minimum margin " + "/".join(f"{w:g}" for w in sorted(set(wanted)))
                   if below else "")


def format_point(values: Sequence[float], sep: str = ",") -> str:
    """``(x,y,...)`` with four decimals, as the paper prints points."""
    return "(" + sep.join(f"{v:.4f}" for v in values) + ")"


def trial_message(trial: Trial, robot: Robot) -> str:
    """How a search trial ended, in words: its run's sentence, or the Eq. 15 interruption."""
    if trial.interruption:
        i = trial.interruption
        return (f"interrupted at t = {i.t:.4f}: it arrives in the singular configuration of the "
                f"non-crossable barrier {i.barrier} (paper Eq. 15, ||q_c - q_s||^2 = {i.distance2:.3g})")
    return describe(trial.run, robot)

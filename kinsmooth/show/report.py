"""Tables, CSV and JSON outputs of tracked runs.

Files are written atomically: each goes to a temporary file in the target folder and is renamed into
place only when complete, so an interrupted or failed run never leaves a half-written output.
"""

from __future__ import annotations

import io
import json
from collections.abc import Mapping, Sequence

import numpy as np

from ..barrier_map import BarrierSample
from ..csv_text import header_line
from ..defaults import TRACE_EVERY
from ..robot import Robot
from ..tracker import TrackResult
from .text import format_point


def trace_rows(result: TrackResult, every: int = TRACE_EVERY) -> list[int]:
    """Steps shown in a trace table: 0-3, every ``every``-th, and the last two (as in the paper)."""
    n = result.steps
    rows = {0, 1, 2, 3, n - 1, n} | set(range(0, n + 1, every))
    return sorted(k for k in rows if 0 <= k <= n)


def trace_table(result: TrackResult, every: int = TRACE_EVERY) -> str:
    """The run in the layout of the paper's Tables 1-2: step, t, q, Z2, z, real position, point on path."""
    m, nv, nz = len(result.components), len(result.joint_names), result.z.shape[1]
    head = (f"{'Step':>5} {'t':>8}  " + " ".join(f"{'q' + str(i + 1):>8}" for i in range(nv)) + "  "
            + " ".join(f"{'Z2_' + str(i + 1):>8}" for i in range(nz)) + "  "
            + " ".join(f"{'z' + str(i + 1):>8}" for i in range(nz))
            + f"  {'Real position':<{9 * m + 1}}  Point on path")
    lines = [head]
    for k in trace_rows(result, every):
        stage = (" ".join(f"{v:8.4f}" for v in result.stage_z[k]) if k else " " * (9 * nz - 1))
        lines.append(f"{k:5d} {result.t[k]:8.4f}  " + " ".join(f"{v:8.4f}" for v in result.joints[k])
                     + "  " + stage + "  " + " ".join(f"{v:8.4f}" for v in result.z[k]) + "  "
                     + f"{format_point(result.achieved[k]):<{9 * m + 1}}  {format_point(result.target[k])}")
    return "\n".join(lines)


def run_summary(result: TrackResult) -> str:
    """A few lines on a run (the default printout; :func:`trace_table` is the full one): start and end
    configurations as ``trajectory.csv`` holds them, how far it got, and its smallest margins."""
    def joints(q) -> str:
        return "[" + ", ".join(f"{v:.4f}" for v in q) + "]"

    lines = [f"start q = {joints(result.joints[0])}",
             f"end   q = {joints(result.joints[-1])} at t = {result.t_stop:.4f} ({result.steps} steps, "
             f"{100 * result.fraction:.1f} % of the path)"]
    if result.limit_distance is not None and result.steps:
        k, j = np.unravel_index(int(np.argmin(result.limit_distance)), result.limit_distance.shape)
        s = int(np.argmin(result.sigma_min))
        lines.append(f"margins: closest to a joint limit {result.limit_distance[k, j]:.4g} [rad or m] "
                     f"({result.joint_names[j]}, t = {result.t[k]:.4f}); smallest singular value of the task "
                     f"Jacobian {result.sigma_min[s]:.4g} (t = {result.t[s]:.4f})")
    return "\n".join(lines)


def trajectory_csv(result: TrackResult, segment: np.ndarray | None = None) -> str:
    """``trajectory.csv``: step, t, one column per joint, z1..zm, the achieved task coordinates, residual,
    and with monitors the barrier monitors ``sigma_min``, ``limit_margin`` [rad or m] and
    ``coupled_sigma_min`` (``nan`` where no joint is held at a limit); then one column per extra barrier
    (``min_distance``: smallest distance between checked bodies minus the clearance [m]); with ``segment``
    (the segment number of each row of a reconfiguration plan) a ``segment`` column after ``step``."""
    header = (["step", "t"] + result.joint_names + [f"z{i + 1}" for i in range(result.z.shape[1])]
              + result.components + ["residual"])
    columns = [np.arange(len(result.t)), result.t, result.joints, result.z, result.achieved, result.residual]
    if segment is not None:
        header.insert(1, "segment")
        columns.insert(1, segment)
    if result.sigma_min is not None:
        header += ["sigma_min", "limit_margin", "coupled_sigma_min"]
        columns += [result.sigma_min, result.limit_margin, result.coupled_sigma_min]
    for name, values in result.barrier_gaps.items():  # extra barriers, e.g. min_distance
        header.append(name)
        columns.append(values)
    table = np.column_stack(columns)
    out = io.StringIO()
    out.write(header_line(header))
    for row in table:
        lead = 2 if segment is not None else 1
        out.write(",".join(str(int(v)) for v in row[:lead]) + "," + ",".join(f"{v:.12g}" for v in row[lead:])
                  + "\n")
    return out.getvalue()


def to_json(data: Mapping) -> str:
    """JSON text of a report, NaN and infinity written as null."""
    return json.dumps(_clean(data), indent=2) + "\n"


def _clean(x):
    if isinstance(x, Mapping):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple, np.ndarray)):
        return [_clean(v) for v in x]
    if isinstance(x, (float, np.floating)):
        return float(x) if np.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    return x


def barriers_csv(robot: Robot, samples: Sequence[BarrierSample]) -> str:
    """``barriers.csv``: one row per sampled singular configuration: kind, barrier label, the task
    coordinates it maps to, the joint coordinates [rad or m]."""
    m = samples[0].points.shape[1] if samples else 0
    out = io.StringIO()
    out.write(header_line(["kind", "barrier"] + [f"p{i + 1}" for i in range(m)] + robot.joint_names))
    for sample in samples:
        label = sample.barrier.label(robot)
        for p, x in zip(sample.points, sample.joints, strict=True):
            out.write(f"{sample.barrier.kind},{label.replace(',', ';')},"
                      + ",".join(f"{v:.10g}" for v in (*p, *x)) + "\n")
    return out.getvalue()

"""Text output of a start-configuration search: the trials table, the Table-6 comparison, a progress bar.

The trials table follows the paper's account of trials (start, outcome, where it stopped); the comparison
follows its Table 6: start and other configurations of the run without optimisation (the best sampled
start) and with optimisation (the refined start), each with ``||q - q_N||^2``.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from typing import TextIO

import numpy as np

from ..search import SearchResult, Trial
from ..tracker import TrackResult
from .text import format_point


def _vec(v: Sequence[float]) -> str:
    return " ".join(f"{x:8.4f}" for x in v)


def where_stopped(trial: Trial) -> str:
    """``t`` where the run stopped and the joint involved, e.g. ``t = 3.1430, joint2``."""
    if trial.interruption:
        return f"t = {trial.interruption.t:.4f}, in q_s of {trial.interruption.barrier} (Eq. 15)"
    e = trial.run.event
    if e is None:
        return f"t = {trial.t_stop:.4f} (end)"
    return f"t = {e.t:.4f}" + (f", {e.joint}" if e.joint else "")


def trials_table(result: SearchResult) -> str:
    """One row per trial: number, origin, start q, outcome, where it stopped, fraction, cost."""
    nv = len(result.trials[0].q0)
    where = [where_stopped(tr) for tr in result.trials]
    w = max(len(x) for x in where + ["stopped at"])
    head = (f"{'#':>3} {'origin':<8} " + " ".join(f"{'q' + str(i + 1):>8}" for i in range(nv))
            + f"  {'outcome':<15} {'stopped at':<{w}} {'fraction':>8} {'cost':>9}")
    lines = [head]
    for tr, at in zip(result.trials, where, strict=True):
        lines.append(f"{tr.index:3d} {tr.origin:<8} {_vec(tr.q0)}  {tr.status:<15} {at:<{w}} "
                     f"{tr.fraction:8.3f} {tr.cost:9.4f}")
    return "\n".join(lines)


def _row_at(run: TrackResult, t: float) -> int:
    """Index of the step of ``run`` nearest to the path parameter ``t``."""
    return int(np.argmin(np.abs(run.t - t)))


def comparison_table(result: SearchResult, neutral: Sequence[float], at: Sequence[float] = ()) -> str:
    """Table 6 of the paper: start, the points ``at`` and end of the best sampled and the chosen runs.

    Each row shows ``t``, q, the real (achieved) position, the point on the path and ``||q - q_N||^2``;
    rows for a ``t`` a run did not reach are left out. The last lines give each run's search cost.
    """
    if result.best is None or result.chosen is None:
        return "no start reached the end of the path: nothing to compare"
    neutral = np.asarray(neutral, dtype=float)
    runs = [("without optimisation", result.best.run), ("with optimisation", result.chosen.run)]
    nv = len(neutral)
    head = (f"{'':<40} {'t':>8}  " + " ".join(f"{'q' + str(i + 1):>8}" for i in range(nv))
            + f"  {'Real position':<24} {'Point on path':<24} {'||q-qN||^2':>10}")
    lines = [head]
    places = [("Start", None)] + [(f"At t = {t:g}", t) for t in at] + [("End", -1)]
    for label, where in places:
        for tag, run in runs:
            if where is None:
                k = 0
            elif where == -1:
                k = run.steps
            else:
                lo, hi = sorted((run.t[0], run.t[-1]))
                if not lo - 1e-9 <= where <= hi + 1e-9:
                    continue
                k = _row_at(run, where)
            d = run.joints[k] - neutral
            lines.append(f"{label + ' (' + tag + ')':<40} {run.t[k]:8.4f}  {_vec(run.joints[k])}  "
                         f"{format_point(run.achieved[k]):<24} {format_point(run.target[k]):<24} "
                         f"{float(d @ d):10.4f}")
    lines.append(f"search cost ({result.cost.describe()}): without optimisation {result.best.cost:.6f}, "
                 f"with optimisation {result.chosen.cost:.6f}")
    return "\n".join(lines)


class ProgressBar:
    """Progress of the trials: on a terminal, a one-line bar redrawn in place; elsewhere (a pipe, a log
    file), a line each time another tenth of the trials is done, and at the end.

    Args:
        stream: where to write (default: standard error).
        width: characters of the bar.
        lines: write the lines when ``stream`` is not a terminal (``False``: silent there).
    """

    def __init__(self, stream: TextIO | None = None, width: int = 30, lines: bool = True):
        self.stream = stream or sys.stderr
        self.width = width
        self.terminal = bool(getattr(self.stream, "isatty", lambda: False)())
        self.lines = lines
        self._tenths = -1  # tenths of the trials done at the last line (-1: none yet in this set of trials)

    def __call__(self, done: int, total: int, reached: int) -> None:
        if self.terminal:
            self._draw(done, total, reached)
        elif self.lines:
            self._line(done, total, reached)

    def note(self, text: str) -> None:
        """Say why another set of trials begins (a line, unless the lines are off: ``--quiet``)."""
        if self.lines:
            self.stream.write(f"{text}\n")
            self.stream.flush()

    def _draw(self, done: int, total: int, reached: int) -> None:
        filled = int(self.width * done / max(total, 1))
        self.stream.write(f"\rtrials [{'#' * filled}{'.' * (self.width - filled)}] {done}/{total}, "
                          f"{reached} reached the end")
        if done == total:
            self.stream.write("\n")
        self.stream.flush()

    def _line(self, done: int, total: int, reached: int) -> None:
        tenths = 10 * done // max(total, 1)
        if tenths <= self._tenths:
            return
        self._tenths = -1 if done >= total else tenths  # a next set of trials (another resolution) restarts
        self.stream.write(f"trials {done}/{total} ({100 * done // max(total, 1)} %), {reached} reached the "
                          "end\n")
        self.stream.flush()

"""One-line planning: ``plan(robot, path)`` from names, files or objects to a :class:`PlanResult`.

With a start, :func:`plan` tracks the path from it; without one it runs the start search
(:func:`kinsmooth.search.search`) and returns the chosen start's run.
"""

from __future__ import annotations

import numbers
import os
from collections.abc import Sequence
from dataclasses import dataclass, field, fields

import numpy as np

from .bounds import MAX_CANDIDATES
from .defaults import DEFAULT_RECONFIGURE_SAMPLES
from .errors import OptionError
from .options import TrackOptions
from .path import Path
from .reachability import require_reachable
from .redundancy import make_self_motion
from .registry import load_robot
from .robot import Robot
from .search import SearchResult, search
from .tasks import Task, make_task
from .tracker import Event, TrackResult, track
from .workers import check_jobs


@dataclass
class PlanResult:
    """What :func:`plan` found.

    Attributes:
        start: joint coordinates of the chosen start [rad or m] (when no start reaches the end: the one
            that went furthest).
        trajectory: the tracked run from that start.
        trials: every run tried.
        search: the start search's own result (:class:`kinsmooth.search.SearchResult`), when a search ran.
        robot, path: the arm and the path planned for (used by :meth:`plot`, :meth:`to_html`, :meth:`replay`).
        reconfiguration: the reconfiguration plan (:class:`kinsmooth.reconfigure.ReconfigurationPlan`),
            when one was built; ``trajectory`` is then its segments' steps.
    """

    start: np.ndarray
    trajectory: TrackResult
    trials: list[TrackResult] = field(default_factory=list)
    search: SearchResult | None = None
    robot: Robot | None = None
    path: Path | None = None
    reconfiguration: object | None = None

    @property
    def t(self) -> np.ndarray:
        """Path parameter of each step."""
        return self.trajectory.t

    @property
    def joints(self) -> np.ndarray:
        """Joint coordinates along the chosen run [rad or m], continuous joints unwrapped."""
        return self.trajectory.joints

    @property
    def reached(self) -> bool:
        """Whether the chosen run tracked the whole path."""
        return self.trajectory.reached

    @property
    def events(self) -> list[Event]:
        """Why each trial that stopped early stopped."""
        return [trial.event for trial in self.trials if trial.event is not None]

    @property
    def message(self) -> str:
        """How the chosen run ended, in words (see :func:`kinsmooth.show.text.describe`)."""
        from .show.text import describe
        return describe(self.trajectory, self.robot)

    # -- views: the free functions of kinsmooth.show, imported when used -------------------------------
    def plot(self, folder, **kw):
        """Write the PNG plots of the chosen run into ``folder``; see :func:`kinsmooth.show.plots.plot`."""
        from .show.plots import plot
        return plot(self.robot, self.trajectory, folder, **{"path": self.path, **kw})

    def to_html(self, file, **kw):
        """Write a self-contained HTML replay of the chosen run; see :func:`kinsmooth.show.replay.to_html`."""
        from .show.replay import to_html
        return to_html(self.robot, self.trajectory, file, **{"path": self.path, **kw})

    def replay(self, **kw):
        """Serve a live MeshCat replay of the chosen run; see :func:`kinsmooth.show.replay.replay`."""
        from .show.replay import replay
        return replay(self.robot, self.trajectory, **{"path": self.path, **kw})
    def timed(self, rate: float = 250.0, tool_speed: float | None = None,
              max_joint_acc: float | Sequence[float] | None = None):
        """The chosen run's time law, sampled at ``rate`` [Hz]: time-optimal within the joint velocity
        (URDF) and acceleration limits [rad/s^2 or m/s^2; one value, one per joint, or ``None`` for the
        registry's default], the tool at ``tool_speed`` [m/s] where they allow it; see
        :func:`kinsmooth.timing.time_law` (a :class:`kinsmooth.timing.TimedTrajectory`)."""
        from .timing import time_law
        return time_law(self.robot, self.path, self.trajectory, rate=rate, tool_speed=tool_speed,
                        max_joint_acc=max_joint_acc)


def resolve_robot(robot: Robot | str | os.PathLike, frame: str | None = None) -> Robot:
    """A :class:`Robot` from itself, a registry name (``"ur5"``) or a URDF file."""
    if isinstance(robot, Robot):
        return robot
    text = os.fspath(robot)
    if text.endswith(".urdf") or os.sep in text:
        return Robot.from_urdf(text, frame=frame)
    return load_robot(text, frame=frame)


def plan(robot: Robot | str | os.PathLike, path: Path | str | os.PathLike, task: Task | str | None = None,
         start: Sequence[float] | None = None, *, frame: str | None = None, tool_axis: str = "z",
         step: float | None = None, z_correction: bool | None = None, interp: str = "spline",
         redundancy: str | Sequence[str] | None = None, reconfigure: bool | str = False,
         reconfigure_samples: int = DEFAULT_RECONFIGURE_SAMPLES, options: TrackOptions | None = None,
         **search_options) -> PlanResult:
    """Plan a smooth tracking of ``path`` by ``robot``.

    Args:
        robot: a :class:`Robot`, a registry name or a URDF file.
        path: a :class:`Path` or a CSV path file.
        task: a :class:`Task`, a task kind (``xy``, ``xyz``, ``pose``, ``axis``) or ``None`` for the path's
            default.
        start: joint coordinates at the first path point [rad or m]; ``None`` to search for one.
        frame: end-effector frame (default: the registry's or the chain's tip).
        tool_axis: end-effector axis held by the ``axis`` task.
        step: |h| in path-parameter units; ``None``: :meth:`Path.default_step` (0.5 mm and 0.2 degrees of
            end-effector motion per step; the paper's tables use 0.0005).
        z_correction: re-solve ``z`` from paper Eq. 7 after each step.
        options: the options of every tracked run (:class:`kinsmooth.options.TrackOptions`); ``step`` and
            ``z_correction`` override its fields of the same names.
        interp: interpolation of the waypoints, ``spline`` or ``linear`` (:meth:`Path.with_interpolation`).
        reconfigure: ``True`` (or ``"auto"``): when no start is smooth, plan the fewest reconfigurations
            covering the path (:func:`kinsmooth.reconfigure.plan_reconfigurations`); ``"always"``: plan
            them even when a start is smooth (0 reconfigurations, the search's run).
        reconfigure_samples: IK samples per sample point of the reconfiguration plan.
        redundancy: the redundancy resolution (:func:`kinsmooth.redundancy.make_self_motion` spec, e.g.
            ``"limits"``); without a start a list of them may be given (every start is tried with each);
            ``None``: the paper's minimum-norm flow (the search falls back as documented in
            :func:`kinsmooth.search.search`).
        **search_options: passed to the start search (:func:`kinsmooth.search.search`); with a ``start``
            only its track options (``singular_tol``, ...: :class:`TrackOptions` fields) and ``jobs``
            (which never changes a result) are accepted.

    Raises:
        InputError: bad robot, path, task, start or search option.
        UnreachableWaypoint: (a search only) a waypoint has no IK solution inside the joint limits.
    """
    options = TrackOptions.build(options, step=step, z_correction=z_correction)
    robot = resolve_robot(robot, frame)
    path = path if isinstance(path, Path) else Path.from_csv(path)
    if interp != "spline":
        path = path.with_interpolation(interp)
    if not isinstance(task, Task):
        task = make_task(robot, path, task, tool_axis=tool_axis)
    _check_reconfigure(reconfigure, reconfigure_samples, start)
    if start is not None:
        return _plan_from_start(robot, path, task, start, redundancy, options, search_options)
    require_reachable(robot, path, task, seed=search_options.get("seed", 0))
    found = search(robot, path, task=task, step=step, z_correction=z_correction, redundancy=redundancy,
                   options=options, **search_options)
    pick = found.chosen or found.furthest
    result = PlanResult(np.asarray(pick.q0), pick.run, [trial.run for trial in found.trials], found,
                        robot, path)
    if reconfigure and (found.chosen is None or reconfigure == "always"):
        _add_reconfiguration(result, task, options, reconfigure_samples, search_options)
    return result


def _check_reconfigure(reconfigure: bool | str, samples: int, start: Sequence[float] | None) -> None:
    """Refuse a ``reconfigure`` that is none of its values, or asked with a start, or with ``samples`` that
    are not an integer from 1 to :data:`~kinsmooth.bounds.MAX_CANDIDATES` (:class:`OptionError`)."""
    if reconfigure not in (False, True, "auto", "always"):
        raise OptionError(f"reconfigure must be True, False, 'auto' or 'always', got {reconfigure!r}")
    if start is not None and reconfigure:
        raise OptionError("reconfigure plans from the start search; it does not apply with a start")
    integer = isinstance(samples, numbers.Integral) and not isinstance(samples, bool)
    if reconfigure and not (integer and 1 <= samples <= MAX_CANDIDATES):
        raise OptionError(f"reconfigure_samples must be an integer from 1 to {MAX_CANDIDATES}, got "
                          f"{samples!r}")


def _add_reconfiguration(result: PlanResult, task: Task, options: TrackOptions, samples: int,
                         search_options: dict) -> None:
    """The fewest reconfigurations covering the path, after the search of ``result``; its joined run
    becomes the result's trajectory."""
    from .reconfigure import plan_reconfigurations

    found = result.search
    tolerances = {k: v for k, v in search_options.items() if k in ("singular_tol", "limit_tol")}
    result.reconfiguration = plan_reconfigurations(
        result.robot, result.path, task, found.cost, found, samples=samples,
        seed=search_options.get("seed", 0), intersections=found.intersections, step=options.step,
        z_correction=options.z_correction, **tolerances)
    result.trajectory = result.reconfiguration.trajectory or result.trajectory


def _plan_from_start(robot: Robot, path: Path, task: Task, start: Sequence[float], redundancy: str | None,
                     options: TrackOptions, search_options: dict) -> PlanResult:
    """:func:`plan` with a given start: one tracked run (one redundancy resolution). Of the search's
    options it takes the track options (:class:`TrackOptions` fields, as the search does) and ``jobs``
    (checked: it never changes a result, and one run takes one process); any other is refused."""
    search_options = dict(search_options)
    jobs = search_options.pop("jobs", None)
    if jobs is not None:
        check_jobs(jobs)
    track_fields = {f.name for f in fields(TrackOptions)} - {"self_motion"}  # that one is ``redundancy``
    overrides = {k: search_options.pop(k) for k in list(search_options) if k in track_fields}
    if search_options:
        raise OptionError(f"search options {', '.join(sorted(search_options))} do not apply with a start")
    options = TrackOptions.build(options, **overrides)
    if not (redundancy is None or isinstance(redundancy, str)):
        raise OptionError("with a start, redundancy is a single resolution (a spec string)")
    motion = make_self_motion(redundancy, robot, task.kind, abs(path.t_end - path.t_start))
    run = track(robot, path, start, task=task, options=TrackOptions.build(options, self_motion=motion))
    return PlanResult(run.joints[0], run, [run], robot=robot, path=path)

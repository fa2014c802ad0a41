"""Time law of a planned trajectory: joint positions, velocities and accelerations against time.

The tracked joint rows (one per tracker step) are joined by a cubic spline in the path parameter (it passes
through every row), and toppra (time-optimal path parameterisation by reachability analysis) computes the
fastest rest-to-rest law along it within the joint velocity limits of the URDF (``<limit velocity>``) and
the joint acceleration limits given (or the registry's defaults), with the tracker's rows as gridpoints.
With a tool speed ``V`` [m/s], the speed of the end-effector frame origin is bounded by ``V`` as well:
the tool then moves at ``V`` wherever the joint limits allow it, and the intervals where it is slower are
reported with the limits that hold it back. The law between gridpoints has constant path acceleration
(as toppra's ``ParametrizeConstAccel``), so every sample lies on the spline.

toppra (and the matplotlib it imports) is imported only when a law is computed.
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from .bounds import MAX_TIME_SAMPLES, MIN_JOINT_ACC
from .csv_text import header_line
from .defaults import DEFAULT_RATE
from .errors import OptionError, TimingError
from .path import Path
from .registry import registry, urdf_file
from .robot import Robot
from .tracker import TrackResult

#: A limit counts as active (binding) at a sample where its use is at least this fraction of it; the tool
#: speed counts as reduced below this fraction of ``V``.
ACTIVE = 0.99
#: Times the sampled law is slowed, at most, to bring a sample that passes a limit back inside it.
LIMIT_PASSES = 3


@dataclass(frozen=True)
class SpeedReduction:
    """An interval where the tool moves slower than the requested speed.

    Attributes:
        t: path parameter at its first and last sample.
        arc: arc length of the achieved tool path there [m].
        time: time there [s].
        min_speed: the slowest tool speed in it [m/s]; ``ratio``: that over the requested speed.
        limits: the joint limits active in it, e.g. ``("wrist_3_joint velocity",)``.
        phase: ``start`` (accelerating from rest), ``end`` (decelerating to rest) or ``path`` (slowed on
            the way by the limits).
    """

    t: tuple[float, float]
    arc: tuple[float, float]
    time: tuple[float, float]
    min_speed: float
    ratio: float
    limits: tuple[str, ...]
    phase: str

    def to_dict(self) -> dict:
        return {"t": list(self.t), "arc_length": list(self.arc), "time": list(self.time),
                "min_speed": self.min_speed, "ratio": self.ratio, "limits": list(self.limits),
                "phase": self.phase}


@dataclass
class TimedTrajectory:
    """A time law sampled at a fixed rate; the samples after ``duration`` hold the end at rest.

    Attributes:
        joint_names: names of the joint coordinates.
        rate: samples per second [Hz]; ``duration``: time from rest to rest [s].
        time: sample times [s]; ``t``: the path parameter at each sample.
        q, qd, qdd: joint positions [rad or m], velocities [per s], accelerations [per s^2] (rows).
        velocity_limit, acceleration_limit: per joint [rad or m per s, per s^2].
        tool_speed: the requested tool speed [m/s] or ``None`` (time-optimal).
        speed: speed of the end-effector frame origin at each sample [m/s].
        residual: distance of the frame origin from the path's point at ``t`` [m] at each sample.
        reductions: where the tool is slower than ``tool_speed`` (empty without one).
    """

    joint_names: list[str]
    rate: float
    duration: float
    time: np.ndarray
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    velocity_limit: np.ndarray
    acceleration_limit: np.ndarray
    tool_speed: float | None
    speed: np.ndarray
    residual: np.ndarray
    reductions: list[SpeedReduction] = field(default_factory=list)

    @property
    def velocity_ratio(self) -> np.ndarray:
        """``|qd| / velocity_limit`` per sample and joint."""
        return np.abs(self.qd) / self.velocity_limit

    @property
    def acceleration_ratio(self) -> np.ndarray:
        """``|qdd| / acceleration_limit`` per sample and joint."""
        return np.abs(self.qdd) / self.acceleration_limit

    def binding(self) -> list[dict]:
        """The limits active at some sample: joint, kind, largest ratio, fraction of samples active."""
        out = []
        for kind, ratio in (("velocity", self.velocity_ratio), ("acceleration", self.acceleration_ratio)):
            for j, name in enumerate(self.joint_names):
                if ratio[:, j].max() >= ACTIVE:
                    out.append({"joint": name, "kind": kind, "max_ratio": float(ratio[:, j].max()),
                                "fraction": float(np.mean(ratio[:, j] >= ACTIVE))})
        return out

    def csv(self) -> str:
        """``timed.csv``: ``time, <joint names>, <joint>_vel, <joint>_acc``, one row per sample."""
        header = (["time"] + self.joint_names + [f"{n}_vel" for n in self.joint_names]
                  + [f"{n}_acc" for n in self.joint_names])
        out = io.StringIO()
        out.write(header_line(header))
        for row in np.column_stack([self.time, self.q, self.qd, self.qdd]) + 0.0:  # no "-0"
            out.write(",".join(f"{v:.12g}" for v in row) + "\n")
        return out.getvalue()

    def to_dict(self) -> dict:
        """The ``timing`` block of ``report.json``."""
        return {"duration": self.duration, "rate": self.rate, "samples": len(self.time),
                "tool_speed": self.tool_speed, "velocity_limits": self.velocity_limit.tolist(),
                "acceleration_limits": self.acceleration_limit.tolist(),
                "max_velocity_ratio": float(self.velocity_ratio.max()),
                "max_acceleration_ratio": float(self.acceleration_ratio.max()),
                "binding_limits": self.binding(), "max_residual": float(self.residual.max()),
                "speed_reduced": [r.to_dict() for r in self.reductions]}

    def describe(self) -> str:
        """A few lines for the console: duration, binding limits, where the tool was slowed down."""
        lines = [f"time law: {self.duration:.4g} s from rest to rest, {len(self.time)} samples at "
                 f"{self.rate:g} Hz" + (f", tool speed {self.tool_speed:g} m/s" if self.tool_speed else
                                        " (time-optimal)")
                 + f"; largest use of the limits: velocity {self.velocity_ratio.max():.3f}, acceleration "
                 f"{self.acceleration_ratio.max():.3f}"]
        for r in self.reductions:
            what = {"start": "accelerating from rest", "end": "decelerating to rest"}.get(
                r.phase, f"tool slowed down to {r.min_speed:.4g} m/s ({100 * r.ratio:.1f} % of the speed)")
            lines.append(f"  {what} for t = {r.t[0]:.4f} to {r.t[1]:.4f} (arc length {r.arc[0]:.4f} to "
                         f"{r.arc[1]:.4f} m, time {r.time[0]:.3f} to {r.time[1]:.3f} s)"
                         + (f", held by {', '.join(r.limits)}" if r.limits else ""))
        return "\n".join(lines)


def velocity_limits(robot: Robot) -> np.ndarray:
    """Joint velocity limits from the URDF's ``<limit velocity>`` [rad/s or m/s].

    Raises:
        OptionError: a joint has none (0, missing or not finite); the message names it.
    """
    limits = np.asarray(robot.model.velocityLimit, dtype=float)[[j.idx_v for j in robot.joints]]
    for j, value in zip(robot.joints, limits, strict=True):
        if not (np.isfinite(value) and value > 0):
            raise OptionError(f"joint '{j.name}' has no velocity limit in the URDF (<limit velocity> is "
                              f"{value:g}); a time law needs one for every joint")
    return limits


def default_acceleration_limits(robot: Robot) -> np.ndarray | None:
    """The registry's joint acceleration limits for an arm loaded by its registry name, else ``None``."""
    entry = registry().get(robot.name)
    if entry is None or entry.max_joint_acc is None or robot.source != str(urdf_file(robot.name)):
        return None
    return np.broadcast_to(np.asarray(entry.max_joint_acc, dtype=float), (robot.nv,)).copy()


def acceleration_limits(robot: Robot, max_joint_acc: float | Sequence[float] | None) -> np.ndarray:
    """Joint acceleration limits [rad/s^2 or m/s^2]: one value for all joints or one per joint, or the
    registry's default for the arm.

    Raises:
        OptionError: none given and no default, a value below :data:`~kinsmooth.bounds.MIN_JOINT_ACC`, a
            list of the wrong length.
    """
    if max_joint_acc is None:
        default = default_acceleration_limits(robot)
        if default is None:
            raise OptionError(f"robot '{robot.name}' has no default joint acceleration limits; give "
                              f"max_joint_acc (one value or {robot.nv}, one per joint: "
                              f"{', '.join(robot.joint_names)})")
        return default
    values = np.atleast_1d(np.asarray(max_joint_acc, dtype=float))
    if values.size not in (1, robot.nv):
        raise OptionError(f"max_joint_acc takes one value or {robot.nv} (one per joint: "
                          f"{', '.join(robot.joint_names)}), got {values.size}")
    if not np.all(np.isfinite(values) & (values >= MIN_JOINT_ACC)):
        raise OptionError(f"max_joint_acc must be finite numbers of at least {MIN_JOINT_ACC:g}, got "
                          f"{values.tolist()}")
    return np.broadcast_to(values, (robot.nv,)).copy()


def check_rate(rate: float) -> float:
    """The sampling rate, checked positive and finite [Hz]."""
    if not (np.isfinite(rate) and rate > 0):
        raise OptionError(f"rate must be a positive number of samples per second, got {rate:g}")
    return float(rate)


def check_tool_speed(tool_speed: float | None) -> float | None:
    """The tool speed, checked positive and finite [m/s] (``None``: time-optimal)."""
    if tool_speed is not None and not (np.isfinite(tool_speed) and tool_speed > 0):
        raise OptionError(f"tool_speed must be a positive speed in m/s, got {tool_speed:g}")
    return None if tool_speed is None else float(tool_speed)


def time_law(robot: Robot, path: Path, run: TrackResult, rate: float = DEFAULT_RATE,
             tool_speed: float | None = None,
             max_joint_acc: float | Sequence[float] | None = None) -> TimedTrajectory:
    """The fastest rest-to-rest time law of a tracked run within the joint limits (and the tool speed).

    Args:
        robot, path: the arm and the path of the run.
        run: a tracked run (its rows, from the start to where it stopped, are timed).
        rate: samples per second of the output [Hz].
        tool_speed: upper bound on the speed of the end-effector frame origin [m/s]; ``None`` for the
            time-optimal law within the joint limits only.
        max_joint_acc: joint acceleration limits, one for all joints or one per joint [rad/s^2 or m/s^2];
            ``None`` for the registry's default of the arm.

    Raises:
        OptionError: a rate, speed or limit that is not positive, a limit list of the wrong length, no
            acceleration limits, a joint without a velocity limit, a run without a step, a law of more than
            :data:`~kinsmooth.bounds.MAX_TIME_SAMPLES` samples.
        TimingError: toppra found no law.
    """
    rate, tool_speed = check_rate(rate), check_tool_speed(tool_speed)
    vmax, amax = velocity_limits(robot), acceleration_limits(robot, max_joint_acc)
    if run.steps < 1:
        raise OptionError("a time law needs a tracked run of at least one step")
    s = np.abs(run.t - run.t[0])
    spline = _spline(s, run.joints)
    row_tips = np.array([robot.placement(q).translation for q in run.q])
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(row_tips, axis=0), axis=1))])
    xmax = None
    if tool_speed is not None:
        per_s = np.array([np.linalg.norm(robot.placement_and_jacobian(q)[1][:3] @ d)
                          for q, d in zip(run.q, spline(s, 1), strict=True)])
        xmax = (tool_speed / np.maximum(per_s, 1e-12)) ** 2
    sd = _path_velocity(spline, s, vmax, amax, xmax)
    time, pos, q, qd, qdd, duration = _sample(spline, s, sd, rate)
    # toppra holds the limits at the gridpoints; between them a sample may pass one by a few 1e-6: the law
    # slowed uniformly by that much (velocities scale with 1 / slow, accelerations with 1 / slow^2), the
    # samples (at other points of the path then) checked again
    slow, passes = 1.0, 0
    while (excess := max(np.max(np.abs(qd) / vmax), np.sqrt(np.max(np.abs(qdd) / amax)))) > 1:
        if passes == LIMIT_PASSES:
            raise TimingError(f"the sampled law still passes a limit after slowing it by {slow - 1:.3g}")
        slow, passes = slow * excess * (1 + 1e-6), passes + 1  # a little more: the samples move
        time, pos, q, qd, qdd, duration = _sample(spline, s, sd / slow, rate)
    t = run.t[0] + np.sign(run.t[-1] - run.t[0]) * pos
    tips, speed = np.empty((len(q), 3)), np.empty(len(q))
    for k, (x, v) in enumerate(zip(q, qd, strict=True)):
        placement, J = robot.placement_and_jacobian(robot.to_q(x))  # views of the robot's data: copy
        tips[k], speed[k] = placement.translation, np.linalg.norm(J[:3] @ v)
    timed = TimedTrajectory(list(robot.joint_names), rate, duration, time, t, q, qd, qdd, vmax, amax,
                            tool_speed, speed, _position_residual(path, tips, t))
    if tool_speed is not None:
        timed.reductions = _reductions(timed, np.interp(pos, s, arc))
    return timed


def _spline(s: np.ndarray, joints: np.ndarray):
    """toppra's cubic spline (not-a-knot) of the joint rows over the path position ``s``."""
    import toppra

    return toppra.SplineInterpolator(s, joints, bc_type="not-a-knot")


def _path_velocity(spline, s: np.ndarray, vmax: np.ndarray, amax: np.ndarray,
                   xmax: np.ndarray | None) -> np.ndarray:
    """``ds/dtime`` at the gridpoints ``s`` from toppra's TOPPRA, from rest to rest; ``xmax`` bounds its
    square at each gridpoint (the tool speed)."""
    import toppra.algorithm
    import toppra.constraint as tc

    interpolation = tc.DiscretizationType.Interpolation  # the limits hold at both ends of each interval
    constraints = [tc.JointVelocityConstraint(vmax),
                   tc.JointAccelerationConstraint(amax, discretization_scheme=interpolation)]
    if xmax is not None:
        constraints.append(_square_velocity_bound(tc.LinearConstraint, len(vmax), xmax))
    algorithm = toppra.algorithm.TOPPRA(constraints, spline, gridpoints=s, solver_wrapper="seidel")
    _, sd, _ = algorithm.compute_parameterization(0.0, 0.0)
    if sd is None or not np.all(np.isfinite(sd)):
        raise TimingError(f"toppra found no time law ({algorithm.problem_data.return_code})")
    sd = np.maximum(sd, 0.0)
    if np.any(sd[1:-1] <= 0):
        raise TimingError("toppra's law stops inside the path (a zero path velocity between the ends)")
    return sd


def _square_velocity_bound(base: type, dof: int, xmax: np.ndarray):
    """A toppra constraint ``0 <= (ds/dtime)^2 <= xmax[i]`` at gridpoint ``i``."""

    class SquareVelocityBound(base):
        def __init__(self):
            super().__init__()
            self.dof = dof

        def compute_constraint_params(self, path, gridpoints):
            if len(gridpoints) != len(xmax):
                raise ValueError("the tool-speed bound is given at other gridpoints")
            return None, None, None, None, None, None, np.column_stack([np.zeros_like(xmax), xmax])

    return SquareVelocityBound()


def _sample(spline, s: np.ndarray, sd: np.ndarray, rate: float):
    """Samples at ``k / rate`` of the law with constant path acceleration between gridpoints (toppra's
    ``ParametrizeConstAccel``, vectorised): time, path position, q, qd, qdd, and the duration; samples
    after the duration hold the end at rest."""
    ds = np.diff(s)
    u = (sd[1:] ** 2 - sd[:-1] ** 2) / (2 * ds)
    grid_time = np.concatenate([[0.0], np.cumsum(2 * ds / (sd[:-1] + sd[1:]))])
    duration = float(grid_time[-1])
    if not np.isfinite(duration):
        raise TimingError("toppra's law has an infinite duration")
    samples = np.ceil(duration * rate - 1e-9) + 1
    if samples > MAX_TIME_SAMPLES:
        raise OptionError(f"the time law lasts {duration:.4g} s: {int(samples):,} samples at {rate:g} Hz, "
                          f"more than {MAX_TIME_SAMPLES:,}; lower the rate, or raise the tool speed or the "
                          "joint limits")
    time = np.arange(int(samples)) / rate
    clipped = np.minimum(time, duration)
    i = np.clip(np.searchsorted(grid_time, clipped, side="right") - 1, 0, len(ds) - 1)
    dt = clipped - grid_time[i]
    pos = np.clip(s[i] + sd[i] * dt + 0.5 * u[i] * dt ** 2, s[i], s[i + 1])
    vel = np.where(time < duration, sd[i] + u[i] * dt, 0.0)
    acc = np.where(time < duration, u[i], 0.0)
    d1, d2 = spline(pos, 1), spline(pos, 2)
    return (time, pos, spline(pos), d1 * vel[:, None], d2 * vel[:, None] ** 2 + d1 * acc[:, None],
            duration)


def _position_residual(path: Path, tips: np.ndarray, t: np.ndarray) -> np.ndarray:
    """|frame origin ``tips`` - the path's position at ``t``| [m] per sample (the path's x, y, z columns)."""
    axes = [k for k, c in enumerate("xyz") if path.has(c)]
    wanted = path.value(t)[:, path.index(["xyz"[k] for k in axes])]
    return np.linalg.norm(tips[:, axes] - wanted, axis=1)


def _reductions(timed: TimedTrajectory, arc: np.ndarray) -> list[SpeedReduction]:
    """Where the tool is slower than ``ACTIVE`` times the tool speed: the start (accelerating from rest
    until the tool reaches the speed or a joint its velocity limit), the end (likewise, decelerating to
    rest) and the runs of slow samples in between."""
    slow = timed.speed < ACTIVE * timed.tool_speed
    cruising = np.flatnonzero(~slow | (timed.velocity_ratio.max(axis=1) >= ACTIVE))
    first, last = (cruising[0], cruising[-1]) if cruising.size else (len(slow), len(slow) - 1)
    runs = [(0, first - 1, "start")] if first > 0 else []
    inner = np.zeros_like(slow)
    inner[first:last + 1] = slow[first:last + 1]
    edges = np.flatnonzero(np.diff(np.concatenate([[0], inner.astype(int), [0]])))
    runs += [(a, b, "path") for a, b in zip(edges[::2], edges[1::2] - 1, strict=True)]
    if last < len(slow) - 1 and cruising.size:
        runs.append((last + 1, len(slow) - 1, "end"))
    return [_reduction(timed, arc, a, b, phase) for a, b, phase in runs]


def _reduction(timed: TimedTrajectory, arc: np.ndarray, a: int, b: int, phase: str) -> SpeedReduction:
    window = slice(a, b + 1)
    limits = [f"{name} {kind}" for kind, ratio in (("velocity", timed.velocity_ratio),
                                                  ("acceleration", timed.acceleration_ratio))
              for j, name in enumerate(timed.joint_names) if ratio[window, j].max() >= ACTIVE]
    low = float(timed.speed[window].min())
    return SpeedReduction((float(timed.t[a]), float(timed.t[b])), (float(arc[a]), float(arc[b])),
                          (float(timed.time[a]), float(timed.time[b])), low, low / timed.tool_speed,
                          tuple(limits), phase)

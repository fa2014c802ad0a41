"""Exceptions of kinsmooth.

Every exception derives from :class:`KinsmoothError`. Problems with what the user gave (files, options,
start configurations) are :class:`InputError` subclasses: the command line prints their message as one
line and exits with status 2.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np


class KinsmoothError(Exception):
    """Base class of every kinsmooth error."""


class InputError(KinsmoothError, ValueError):
    """Something the user supplied is malformed or inconsistent."""


class URDFError(InputError):
    """A robot description file is missing, malformed, or unsupported."""


class PathFileError(InputError):
    """A path file is missing or malformed."""


class FrameNotFound(InputError):
    """The requested end-effector frame does not exist in the model.

    Attributes:
        frame: the requested name.
        frames: the frames that do exist.
    """

    def __init__(self, frame: str, frames: Sequence[str], reason: str = "not found"):
        self.frame = frame
        self.frames = list(frames)
        super().__init__(f"frame '{frame}' {reason}; the model has: {', '.join(self.frames)}")


class StartConfigurationError(InputError):
    """A start configuration has the wrong size, is not finite, or is not on the path."""


class NotWithinConfigurationLimits(StartConfigurationError):
    """A joint value lies outside its limits.

    Attributes:
        joint: joint name.
        value: the offending value [rad or m].
        lower: lower limit [rad or m].
        upper: upper limit [rad or m].
    """

    def __init__(self, joint: str, value: float, lower: float, upper: float):
        self.joint, self.value, self.lower, self.upper = joint, value, lower, upper
        super().__init__(
            f"joint '{joint}' = {value:.6g} is outside its limits [{lower:.6g}, {upper:.6g}]"
        )


class OptionError(InputError):
    """A command-line or API option has a value that is not accepted."""


class OutputError(InputError):
    """An output destination cannot be written (not a folder, not writable, or not a regular file)."""


class MissingDependency(InputError):
    """An optional package a command needs is not installed; the message says how to install it."""


class UnreachableStart(InputError):
    """No configuration inside the joint limits puts the end-effector on the path's first point.

    Attributes:
        point: the first point of the path (task coordinates).
        closest: the closest point the arm reached inside its limits.
        distance: their distance [m].
        reach: an upper bound of the distance from the base the end-effector frame can reach [m].
    """

    def __init__(self, message: str, point: np.ndarray, closest: np.ndarray, distance: float, reach: float):
        self.point, self.closest, self.distance, self.reach = point, closest, distance, reach
        super().__init__(message)


class ReplayError(InputError):
    """The run cannot be replayed (e.g. the robot has no URDF file to read its meshes from)."""


class TimingError(KinsmoothError):
    """toppra found no time law for a planned run (an internal failure, not bad input)."""


class UnreachableWaypoint(KinsmoothError):
    """The path has a waypoint the arm cannot reach inside its limits (a verdict, not bad input).

    Attributes:
        waypoint: the waypoint (:class:`kinsmooth.reachability.Unreachable`: index, t, closest
            configuration, pose errors).
    """

    def __init__(self, waypoint):
        self.waypoint = waypoint
        super().__init__(waypoint.message)


class SceneFileError(InputError):
    """A scene file (``--scene``) is missing or malformed; the message names the file, obstacle and key."""


class CollisionModelError(InputError):
    """The robot's collision geometry or its SRDF cannot be loaded."""


def shortened(text: str, limit: int = 40) -> str:
    """``text`` cut to at most ``limit`` characters, ``...`` marking the cut (a value echoed in a message
    may be a thousand characters long)."""
    return text if len(text) <= limit else text[:limit - 3] + "..."


def cpp_reason(exc: BaseException) -> str:
    """The line of an exception from Pinocchio or coal worth showing: theirs carry ``From file:``, ``in
    function:`` and ``at line:`` lines before ``message: WHY``; another exception's first line."""
    lines = str(exc).strip().splitlines()
    why = next((line.split(":", 1)[1].strip() for line in lines if line.startswith("message:")), None)
    return why or (lines[0] if lines else type(exc).__name__)

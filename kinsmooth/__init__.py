"""kinsmooth: kinematically smooth path tracking for serial arms.

The method of "Planning for kinematically smooth manipulator trajectories" (DETC2002/MECH-34325):
the path is held as the constraint of an index-2 DAE ``q' = J^T z, 0 = F(q) - p(t)`` integrated with
the 2-stage Lobatto IIIA method, generalised to any URDF arm through Pinocchio.

The names below are imported when first used, so that ``import kinsmooth`` (and the command line's
``--help``) does not load Pinocchio and SciPy.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

__version__ = "0.1.0"

#: Public name -> module that defines it.
_EXPORTS = {
    "plan": "api", "PlanResult": "api", "Path": "path", "load_robot": "registry", "Robot": "robot",
    "track": "tracker", "TrackResult": "tracker", "TrackStatus": "tracker",
    **{name: "errors" for name in (
        "KinsmoothError", "InputError", "URDFError", "PathFileError", "FrameNotFound",
        "StartConfigurationError", "NotWithinConfigurationLimits", "OptionError", "MissingDependency",
        "UnreachableStart", "ReplayError", "TimingError", "UnreachableWaypoint", "SceneFileError",
        "CollisionModelError", "OutputError")},
}

__all__ = ["Robot", "Path", "track", "TrackResult", "TrackStatus", "plan", "PlanResult", "load_robot",
           "KinsmoothError", "InputError", "URDFError", "PathFileError", "FrameNotFound",
           "StartConfigurationError", "NotWithinConfigurationLimits", "OptionError", "MissingDependency",
           "UnreachableStart", "ReplayError", "TimingError", "UnreachableWaypoint", "SceneFileError",
           "CollisionModelError", "OutputError", "__version__"]


def __getattr__(name: str):
    if name not in _EXPORTS:
        raise AttributeError(f"module 'kinsmooth' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{_EXPORTS[name]}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


if TYPE_CHECKING:
    from .api import PlanResult, plan
    from .errors import (
        CollisionModelError,
        FrameNotFound,
        InputError,
        KinsmoothError,
        MissingDependency,
        NotWithinConfigurationLimits,
        OptionError,
        OutputError,
        PathFileError,
        ReplayError,
        SceneFileError,
        StartConfigurationError,
        TimingError,
        UnreachableStart,
        UnreachableWaypoint,
        URDFError,
    )
    from .path import Path
    from .registry import load_robot
    from .robot import Robot
    from .tracker import TrackResult, TrackStatus, track

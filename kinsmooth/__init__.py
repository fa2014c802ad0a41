"""kinsmooth: kinematically smooth path tracking for serial arms.

The method of "Planning for kinematically smooth manipulator trajectories" (DETC2002/MECH-34325):
the path is held as the constraint of an index-2 DAE ``q' = J^T z, 0 = F(q) - p(t)`` integrated with
the 2-stage Lobatto IIIA method, generalised to any URDF arm through Pinocchio.
"""

__version__ = "0.1.0"

from .api import PlanResult, plan  # noqa: E402
from .errors import (  # noqa: E402
    FrameNotFound,
    InputError,
    KinsmoothError,
    MissingDependency,
    NotWithinConfigurationLimits,
    OptionError,
    PathFileError,
    ReplayError,
    StartConfigurationError,
    UnreachableStart,
    URDFError,
)
from .path import Path  # noqa: E402
from .registry import load_robot  # noqa: E402
from .robot import Robot  # noqa: E402
from .tracker import TrackResult, TrackStatus, track  # noqa: E402

__all__ = ["Robot", "Path", "track", "TrackResult", "TrackStatus", "plan", "PlanResult", "load_robot",
           "KinsmoothError", "InputError", "URDFError", "PathFileError", "FrameNotFound",
           "StartConfigurationError", "NotWithinConfigurationLimits", "OptionError", "MissingDependency",
           "UnreachableStart", "ReplayError", "__version__"]

"""Documented bounds on the work and the inputs kinsmooth accepts.

Requests beyond these are refused up front (an :class:`~kinsmooth.errors.InputError`, exit status 2 from
the command line) with the number asked for, instead of running for hours or exhausting memory.
(No NumPy here: the command line checks these before it imports the numerics.)
"""

from __future__ import annotations

import math
import os

from .errors import InputError, OptionError, PathFileError, URDFError

#: Most steps of one tracked run (the paper's path takes 800 steps at its step of 0.0005).
MAX_STEPS = 200_000
#: Most movable joints in a URDF file (the largest registry arm, baxter, has 19). Pinocchio's data grows
#: with the cube of the joint count: a 100-joint chain loads in about 240 MB, 200 joints take 900 MB.
MAX_JOINTS = 100
#: Most links in a URDF file, fixed ones included (Pinocchio's model build grows with their square: 15,000
#: fixed links load in 3 s, 60,000 in a minute; Talos has 100 or so).
MAX_LINKS = 2000
#: Largest path file [bytes] (about a million waypoints of t,x,y,z).
MAX_PATH_BYTES = 64 * 2**20
#: Largest URDF file [bytes].
MAX_URDF_BYTES = 16 * 2**20
#: Largest |value| of a path position [m] or Euler angle [rad]; beyond it a file is taken as corrupt (and
#: squared distances would overflow). Quaternion and axis components are only directions: any size.
MAX_PATH_VALUE = 1e9
#: Smallest step relative to the float spacing of ``t`` on the path: below this the step grid points
#: ``t0 + k h`` are not resolved by double precision (e.g. ``t`` near 1e300 with ``h`` = 0.0005).
MIN_STEP_ULPS = 2**20
#: Most candidate starts of a search (64 batches of trials; the default is 64 candidates).
MAX_CANDIDATES = 2048
#: Most checkpoints of the ``checkpoints`` cost (the default is 5).
MAX_CHECKPOINTS = 10_000
#: Most samples of a time law (at the default 250 Hz: 66 minutes).
MAX_TIME_SAMPLES = 1_000_000
#: Smallest joint acceleration limit of a time law [rad/s^2 or m/s^2] (toppra finds no law far below it).
MIN_JOINT_ACC = 1e-6
#: Largest weight of a redundancy resolution's term (its gain times this already outruns any path; far
#: above it the term overflows).
MAX_REDUNDANCY_WEIGHT = 1e6
#: Most obstacles in a scene file (the collision model's pairs are added one by one, each checked against
#: those before: 1000 obstacles take about 2 s) and largest |number| in it [m or rad].
MAX_OBSTACLES = 1000
MAX_SCENE_VALUE = 1e6
#: Largest mesh file of a scene [bytes]: coal builds its model in memory (50 MB of STL, a million triangles,
#: took 15 s and 1.3 GB).
MAX_MESH_BYTES = 16 * 2**20
#: Most Jacobians evaluated per barrier set by ``kinsmooth barriers --budget`` (the default is 20,000).
MAX_BARRIER_BUDGET = 1_000_000


def check_step_count(t_start: float, t_end: float, step: float, source: str | None = None) -> int:
    """The number of steps of size ``step`` from ``t_start`` to ``t_end`` (of the path file ``source``, which
    the messages name when given).

    Raises:
        OptionError: ``step`` is not a positive number, the grid would have more than :data:`MAX_STEPS`
            steps (the message gives the number), or ``step`` is below the resolution of ``t`` there.
    """
    if not (math.isfinite(step) and step > 0):
        raise OptionError(f"step must be a positive number, got {step}")
    of = "" if source is None else f"{source}: "
    span = abs(float(t_end) - float(t_start))
    if not math.isfinite(span):
        raise OptionError(f"{of}the path's t range {t_start:g} to {t_end:g} is too wide for floating point")
    steps = span / step
    if not steps <= MAX_STEPS:
        raise OptionError(f"{of}step {step:g} over t = {t_start:g} to {t_end:g} is {steps:.4g} steps; at "
                          f"most {MAX_STEPS} steps per run are allowed (use a larger step or a shorter path)")
    ulp = math.ulp(max(abs(float(t_start)), abs(float(t_end))))
    if step < MIN_STEP_ULPS * ulp:
        raise OptionError(f"{of}step {step:g} is below the floating-point resolution of t near {t_start:g} "
                          f"(spacing {ulp:.3g}); shift the path's t to start near 0 or use a larger step")
    return math.ceil(steps - 1e-9)


def not_a_file(path: str | os.PathLike, kind: str) -> str | None:
    """Why the input ``path`` cannot be read as a ``kind`` file (e.g. 'path', 'URDF'), as a message naming
    it, or ``None`` for a regular file (a directory, device or pipe is no file to read)."""
    if os.path.isfile(path):
        return None
    if not os.path.exists(path):
        return f"{path}: no such {kind} file"
    what = "a directory" if os.path.isdir(path) else "not a regular file (a device, pipe or socket)"
    return f"{path}: {what}, not a {kind} file"


def check_file_size(file: str | os.PathLike, limit: int, kind: str, error: type[InputError] | None = None
                    ) -> None:
    """Refuse a file larger than ``limit`` bytes (``kind``: 'path', 'URDF', ..., for the message) with
    ``error`` (default: :class:`PathFileError` for a path file, else :class:`URDFError`)."""
    size = os.path.getsize(file)
    if size > limit:
        error = error or (PathFileError if kind == "path" else URDFError)
        raise error(f"{file}: {kind} file is {size} bytes; at most {limit} bytes are accepted")


def check_joint_count(file: str | os.PathLike, count: int, links: int = 0) -> None:
    """Refuse a URDF with more than :data:`MAX_JOINTS` movable joints or :data:`MAX_LINKS` links."""
    if count > MAX_JOINTS:
        raise URDFError(f"{file}: the robot has {count} movable joints; at most {MAX_JOINTS} are accepted")
    if links > MAX_LINKS:
        raise URDFError(f"{file}: the robot has {links} links; at most {MAX_LINKS} are accepted")

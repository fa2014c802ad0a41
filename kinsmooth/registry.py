"""Arms shipped by the ``example-robot-data`` package, by name, from ``robots/registry.json``; the example
robots and paths shipped with kinsmooth.

``robots/`` and ``paths/`` are installed as package data (``kinsmooth/robots``, ``kinsmooth/paths``; see
``setup.py``), so a non-editable install keeps them; in a source checkout they are read in place.

Each registry entry gives the URDF (relative to the package's ``robots`` folder), the default
end-effector frame and a one-line description. ``package://example-robot-data/...`` mesh paths resolve
from the package's ``share`` folder.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cache
from importlib import resources
from pathlib import Path as FilePath
from typing import TYPE_CHECKING

from .errors import URDFError

if TYPE_CHECKING:
    from .robot import Robot

#: The folders of example files shipped with kinsmooth.
EXAMPLE_FOLDERS = ("robots", "paths", "scenes")


def example_file(relative: str) -> FilePath:
    """A file shipped with kinsmooth, e.g. ``paths/ur5_line.csv``: from the installed package, else from
    the source checkout (which holds ``robots/`` and ``paths/`` next to ``kinsmooth/``)."""
    installed = FilePath(str(resources.files("kinsmooth"))) / relative
    return installed if installed.exists() else FilePath(__file__).resolve().parent.parent / relative


def resolve_example(file: str) -> str:
    """``file`` itself if it exists; else, for ``robots/...``, ``paths/...`` or ``scenes/...``, the shipped
    example of that name if there is one (so the README's commands work from any folder after
    ``pip install``)."""
    if FilePath(file).exists() or FilePath(file).parts[:1] not in [(f,) for f in EXAMPLE_FOLDERS]:
        return file
    shipped = example_file(FilePath(file).as_posix())
    return str(shipped) if shipped.is_file() else file


@dataclass(frozen=True)
class RobotEntry:
    """One arm of the registry.

    Attributes:
        name: registry name (``ur5``, ``panda``, ...).
        urdf: URDF path relative to example-robot-data's ``robots`` folder.
        frame: default end-effector frame.
        dof: joints moving that frame (the arm's ``nv``; listed without loading the model).
        description: one line for listings.
        max_joint_acc: default joint acceleration limits of the time law [rad/s^2] (one value for every
            joint or one per joint), or ``None``.
        srdf: SRDF path relative to the ``robots`` folder (its ``disable_collisions`` pairs are not
            checked for self-collision), or ``None``.
    """

    name: str
    urdf: str
    frame: str
    dof: int
    description: str
    max_joint_acc: float | tuple[float, ...] | None = None
    srdf: str | None = None


@cache
def registry() -> dict[str, RobotEntry]:
    """The registry entries by name, in file order."""
    file = example_file("robots/registry.json")
    try:
        raw = json.loads(file.read_text())
    except OSError as exc:
        raise URDFError(f"cannot read kinsmooth's robot registry {file}: {exc.strerror or exc}; the "
                        "installation is incomplete (reinstall kinsmooth)") from None
    return {name: RobotEntry(name, e["urdf"], e["frame"], e["dof"], e["description"], _accelerations(e),
                              e.get("srdf"))
            for name, e in raw.items()}


def _accelerations(entry: dict) -> float | tuple[float, ...] | None:
    value = entry.get("max_joint_acc")
    return tuple(value) if isinstance(value, list) else value


def share_dir() -> FilePath:
    """example-robot-data's ``share`` folder (the root of its ``package://`` paths).

    Raises:
        URDFError: the package is not installed.
    """
    from importlib.metadata import PackageNotFoundError, distribution  # 0.1 s: only where needed

    try:
        dist = distribution("example-robot-data")
    except PackageNotFoundError:
        raise URDFError("robots by name need the example-robot-data package: "
                        "pip install example-robot-data") from None
    share = FilePath(str(dist.locate_file("cmeel.prefix/share")))
    if not (share / "example-robot-data" / "robots").is_dir():
        raise URDFError(f"example-robot-data is installed but has no robots folder under {share}")
    return share


def urdf_file(name: str) -> FilePath:
    """Absolute URDF path of the registry arm ``name``.

    Raises:
        URDFError: unknown name (the message lists the known ones) or package missing.
    """
    return share_dir() / "example-robot-data" / "robots" / _entry(name).urdf


def registry_srdf(urdf: str | FilePath) -> str | None:
    """The SRDF of the registry arm whose URDF is ``urdf`` (``None``: not a registry arm, or no SRDF)."""
    try:
        robots = share_dir() / "example-robot-data" / "robots"
    except URDFError:
        return None
    urdf = FilePath(urdf).resolve()
    for entry in registry().values():
        if entry.srdf and (robots / entry.urdf).resolve() == urdf:
            return str(robots / entry.srdf)
    return None


def load_robot(name: str, frame: str | None = None, locked: Mapping[str, float] | None = None) -> Robot:
    """Load the registry arm ``name`` with its default frame, or ``frame`` if given.

    ``locked`` gives values [rad or m] to joints off the chain (default: neutral), as in :class:`Robot`.

    Raises:
        URDFError: unknown name (the message lists the known ones), package missing.
        FrameNotFound: ``frame`` is not a frame of the arm.
    """
    from .robot import Robot

    entry = _entry(name)
    robot = Robot.from_urdf(urdf_file(name), frame=frame or entry.frame, package_dirs=[str(share_dir())],
                            locked=locked)
    robot.name = name
    return robot


def _entry(name: str) -> RobotEntry:
    entries = registry()
    if name not in entries:
        raise URDFError(f"unknown robot '{name}'; known robots: {', '.join(entries)}")
    return entries[name]

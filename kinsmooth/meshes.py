"""Mesh and texture files of a URDF's visuals, resolved inside the robot's own folder tree only.

A replay embeds mesh files (and the textures a ``.dae`` names) into the page or serves them, so a URDF
must not make it read files elsewhere. Each ``<mesh filename>`` is resolved:

- ``package://P/rest``: ``P/rest`` under the first package folder that has it; it must stay inside ``P``.
- a relative path: from the URDF's folder; it must stay inside the robot's folder, the nearest ancestor
  of the URDF with a ``package.xml`` (a ROS package), else the URDF's folder (its parent when that folder
  is named ``urdf``).
- an absolute path or a ``file://`` URL is refused.

Symbolic links are followed before the check. A ``.dae`` is kept only if every texture it names resolves
(from the ``.dae``'s folder) inside the same root. A visual that is refused is left out, with a warning
naming its link and file.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path as FilePath

from .errors import ReplayError


class Refused(Exception):
    """A mesh path that leaves the robot's folder tree (the message says how)."""


def robot_folder(urdf: FilePath) -> FilePath:
    """The folder tree a URDF's relative mesh paths must stay in (see the module docstring)."""
    folder = FilePath(os.path.realpath(urdf)).parent
    for ancestor in (folder, *folder.parents):
        if (ancestor / "package.xml").is_file():
            return ancestor
    return folder.parent if folder.name == "urdf" else folder


def _inside(path: FilePath, root: FilePath) -> bool:
    return path == root or root in path.parents


def resolve(filename: str, urdf: FilePath, package_dirs: Sequence[str]) -> tuple[FilePath, FilePath]:
    """The real path of a URDF mesh ``filename`` and the root it must stay in.

    Raises:
        Refused: the name is absolute, a ``file://`` URL, names no package folder (``package://../``), or
            escapes its root (the message says which).
        ReplayError: the file does not exist inside its root.
    """
    if filename.startswith("package://"):
        package, _, rest = filename[len("package://"):].partition("/")
        if package in ("", ".", "..") or os.sep in package:
            raise Refused(f"a package named '{package}' (a package:// name is a folder's own name)")
        for d in package_dirs:
            root = FilePath(os.path.realpath(FilePath(d) / package))
            if (root / rest).exists() or os.path.lexists(FilePath(d) / package / rest):
                break
        else:
            raise ReplayError(f"{urdf}: cannot load the visual meshes: {filename} not found; package:// "
                              f"paths are looked up in: {', '.join(package_dirs) or 'no folder'}")
        target = FilePath(os.path.realpath(root / rest))
    elif filename.startswith("file:") or os.path.isabs(filename):
        raise Refused("an absolute path")
    else:
        root = robot_folder(urdf)
        target = FilePath(os.path.realpath(FilePath(os.path.realpath(urdf)).parent / filename))
    if not _inside(target, root):
        raise Refused(f"outside the robot's folder {root}")
    if not target.is_file():
        raise ReplayError(f"{urdf}: cannot load the visual meshes: {filename} not found ({target})")
    return target, root


def _texture_problem(dae: FilePath, root: FilePath) -> str | None:
    """Why the textures of a ``.dae`` cannot be embedded, or ``None``."""
    try:
        images = ET.parse(dae).getroot().find("{http://www.collada.org/2005/11/COLLADASchema}library_images")
    except ET.ParseError:
        return "it is not well-formed XML"
    for element in [] if images is None else images.iter():
        if element.tag.endswith("init_from") and element.text:
            name = element.text.strip()
            texture = FilePath(os.path.realpath(dae.parent / name))
            if name.startswith("file:") or os.path.isabs(name) or not _inside(texture, root):
                return f"its texture {name} is outside the robot's folder {root}"
            if not texture.is_file():
                return f"its texture {name} does not exist"
    return None


def safe_visuals(urdf: str | os.PathLike, package_dirs: Sequence[str]) -> tuple[str, list[str]]:
    """The URDF text with every visual mesh path made absolute and checked, refused visuals left out.

    Returns:
        The URDF text (for ``pinocchio.buildGeomFromUrdfString``) and the warnings, one per visual left out.

    Raises:
        ReplayError: a mesh inside the robot's folder is missing.
    """
    urdf = FilePath(urdf)
    root = ET.parse(urdf).getroot()
    warnings = []
    for link in root.iter("link"):
        for visual in link.findall("visual"):
            mesh = visual.find("geometry/mesh")
            if mesh is None:
                continue
            filename = mesh.get("filename", "")
            try:
                target, tree = resolve(filename, urdf, package_dirs)
                problem = _texture_problem(target, tree) if target.suffix.lower() == ".dae" else None
            except Refused as exc:
                problem = f"it is {exc}"
            if problem:
                warnings.append(f"link '{link.get('name')}': mesh {filename} left out of the replay: "
                                f"{problem}")
                link.remove(visual)
            else:
                mesh.set("filename", str(target))
    return ET.tostring(root, encoding="unicode"), warnings

"""Obstacles of the robot's cell from a YAML scene file (``--scene FILE``).

A scene file is a mapping with one key, ``obstacles``: a list of mappings, each with

- ``type``: ``box``, ``sphere``, ``cylinder`` or ``mesh``;
- its size [m]: ``size_x, size_y, size_z`` (box, full edge lengths, as in the TORM/CppFlow Panda
  problems), ``radius`` (sphere), ``radius`` and ``length`` (cylinder, along its z axis), ``file`` (mesh:
  STL/OBJ/DAE resolved next to the scene file and never outside its folder; optional ``scale``);
- an optional ``name`` (default ``<type><index>``);
- its pose in the robot's base frame: ``x, y, z`` [m] and ``roll, pitch, yaw`` [rad] (URDF convention
  ``R = Rz(yaw) Ry(pitch) Rx(roll)``), each defaulting to 0.

At most :data:`~kinsmooth.bounds.MAX_OBSTACLES` obstacles; every number within
+-:data:`~kinsmooth.bounds.MAX_SCENE_VALUE`. Bad files raise
:class:`~kinsmooth.errors.SceneFileError` with one line naming the file, the obstacle and the key.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path as FilePath

import numpy as np

from .bounds import MAX_MESH_BYTES, MAX_OBSTACLES, MAX_SCENE_VALUE, not_a_file
from .errors import SceneFileError, cpp_reason, shortened

#: Size keys of each obstacle type (all required, except a mesh's ``scale``).
SIZE_KEYS = {"box": ("size_x", "size_y", "size_z"), "sphere": ("radius",), "cylinder": ("radius", "length"),
             "mesh": ("file",)}
POSE_KEYS = ("x", "y", "z", "roll", "pitch", "yaw")
#: Largest scene file read [bytes].
MAX_SCENE_BYTES = 1 << 20


@dataclass(frozen=True)
class Obstacle:
    """One fixed obstacle of the cell.

    Attributes:
        name: its name (in events and the replay).
        type: ``box``, ``sphere``, ``cylinder`` or ``mesh``.
        size: the sizes [m] in the order of :data:`SIZE_KEYS` (empty for a mesh).
        pose: ``x, y, z`` [m], ``roll, pitch, yaw`` [rad] in the robot's base frame.
        file: the mesh file (absolute), ``None`` for the primitives; ``scale``: its scale factor.
    """

    name: str
    type: str
    size: tuple[float, ...] = ()
    pose: tuple[float, ...] = (0.0,) * 6
    file: str | None = None
    scale: float = 1.0

    def placement(self):
        """The obstacle's pose as a ``pinocchio.SE3``."""
        import pinocchio as pin

        x, y, z, roll, pitch, yaw = self.pose
        return pin.SE3(pin.rpy.rpyToMatrix(roll, pitch, yaw), np.array([x, y, z]))

    def shape(self):
        """The obstacle's coal collision shape (a mesh by its convex hull)."""
        import coal

        if self.type == "box":
            return coal.Box(*self.size)
        if self.type == "sphere":
            return coal.Sphere(self.size[0])
        if self.type == "cylinder":
            return coal.Cylinder(*self.size)
        try:
            mesh = coal.MeshLoader().load(self.file, np.full(3, self.scale))
            mesh.buildConvexHull(True, "Qt")
        except (ValueError, RuntimeError) as exc:
            raise SceneFileError(f"{self.file}: obstacle '{self.name}': not a mesh coal can use "
                                 f"({cpp_reason(exc)})") from None
        return mesh.convex


@dataclass(frozen=True)
class Scene:
    """The obstacles of a scene file (``source``: the file)."""

    obstacles: tuple[Obstacle, ...] = ()
    source: str = "<scene>"


def load_scene(file: str | FilePath) -> Scene:
    """Read and check a scene file.

    Raises:
        SceneFileError: missing file, not YAML, or an obstacle with a missing, unknown or bad key.
    """
    import yaml

    path = FilePath(file)
    problem = not_a_file(path, "scene")
    if problem:
        raise SceneFileError(problem)
    if path.stat().st_size > MAX_SCENE_BYTES:
        raise SceneFileError(f"{path}: scene file larger than {MAX_SCENE_BYTES} bytes")
    try:
        data = yaml.load(path.read_text(encoding="utf-8"), Loader=_plain_loader(yaml))
    except OSError as exc:
        raise SceneFileError(f"{path}: cannot read the scene file ({exc.strerror or exc})") from None
    except RecursionError:
        raise SceneFileError(f"{path}: not a YAML file (nested too deep)") from None
    except (yaml.YAMLError, UnicodeDecodeError, ValueError) as exc:  # ValueError: an integer of > 4300 digits
        mark = getattr(exc, "problem_mark", None)
        where = f":{mark.line + 1}" if mark is not None else ""
        if isinstance(exc, _Refused):
            raise SceneFileError(f"{path}{where}: {exc.problem}") from None
        raise SceneFileError(f"{path}{where}: not a YAML file ({str(exc).splitlines()[0]})") from None
    if not isinstance(data, dict) or set(data) != {"obstacles"} or not isinstance(data["obstacles"], list):
        raise SceneFileError(f"{path}: a scene file is a mapping with one key 'obstacles' (a list of "
                             "obstacles)")
    if len(data["obstacles"]) > MAX_OBSTACLES:
        raise SceneFileError(f"{path}: {len(data['obstacles'])} obstacles, more than {MAX_OBSTACLES}")
    obstacles = [_obstacle(path, i, raw) for i, raw in enumerate(data["obstacles"])]
    names = [o.name for o in obstacles]
    for i, name in enumerate(names):
        if name in names[:i]:
            raise SceneFileError(f"{path}: obstacle {i} ('{name}'): key 'name': the name is used twice")
    return Scene(tuple(obstacles), str(path))


class _Refused(Exception):
    """A YAML construct a scene file may not use (raised as a ``yaml.MarkedYAMLError`` subclass)."""


def _plain_loader(yaml):
    """PyYAML's safe loader, refusing aliases (``*name``: a few hundred bytes of nested aliases make a value
    of 10^9 items) and a key given twice in a mapping (the last one would silently win)."""
    refused = type("RefusedYAML", (_Refused, yaml.MarkedYAMLError), {})

    class PlainLoader(yaml.SafeLoader):
        def compose_node(self, parent, index):
            if self.check_event(yaml.AliasEvent):
                raise refused(None, None, "an alias (*name) is refused: a scene file spells every value out",
                              self.peek_event().start_mark)
            return super().compose_node(parent, index)

        def compose_mapping_node(self, anchor):
            node = super().compose_mapping_node(anchor)
            seen: set[str] = set()
            for key, _ in node.value:
                if isinstance(key, yaml.ScalarNode):
                    if key.value in seen:
                        raise refused(None, None, f"key '{shortened(key.value)}' is given twice in one "
                                      "mapping", key.start_mark)
                    seen.add(key.value)
            return node

    return PlainLoader


def _obstacle(path: FilePath, index: int, raw) -> Obstacle:
    if not isinstance(raw, dict):
        raise SceneFileError(f"{path}: obstacle {index}: is not a mapping of keys")
    name = raw.get("name", None)
    label = f"obstacle {index}" + (f" ({_shown(name)})" if name is not None else "")

    def fail(key: str, why: str) -> SceneFileError:
        return SceneFileError(f"{path}: {label}: key '{key}': {why}")

    kind = raw.get("type")
    if not isinstance(kind, str) or kind not in SIZE_KEYS:
        raise fail("type", f"must be one of {', '.join(SIZE_KEYS)}, got {_shown(kind)}")
    if name is not None and (not isinstance(name, str) or not name.strip()):
        raise fail("name", f"must be a non-empty text, got {_shown(name)}")
    allowed = {"type", "name", *SIZE_KEYS[kind], *POSE_KEYS} | ({"scale"} if kind == "mesh" else set())
    for key in raw:
        if key not in allowed:
            raise fail(str(key), f"unknown for a {kind} (keys: {', '.join(sorted(allowed))})")
    for key in SIZE_KEYS[kind]:
        if key not in raw:
            raise fail(key, f"missing (a {kind} needs {', '.join(SIZE_KEYS[kind])})")

    def number(key: str, default: float | None = None, positive: bool = False) -> float:
        value = raw.get(key, default)
        numeric = isinstance(value, (int, float)) and not isinstance(value, bool)
        if not numeric or not abs(_float(value)) <= MAX_SCENE_VALUE:
            raise fail(key, f"must be a finite number within +-{MAX_SCENE_VALUE:g}, got {_shown(value)}")
        if positive and not value > 0:
            raise fail(key, f"must be a positive number, got {_shown(value)}")
        return float(value)

    pose = tuple(number(k, 0.0) for k in POSE_KEYS)
    name = name.strip() if name is not None else f"{kind}{index}"
    if kind != "mesh":
        return Obstacle(name, kind, tuple(number(k, positive=True) for k in SIZE_KEYS[kind]), pose)
    return Obstacle(name, kind, (), pose, _mesh_file(path, raw["file"], fail), number("scale", 1.0, True))


def _float(value: int | float) -> float:
    """``value`` as a float; infinite where an integer is beyond float range."""
    try:
        return float(value)
    except OverflowError:
        return math.inf


def _shown(value) -> str:
    """``repr(value)`` for a one-line message, shortened (a scene file may hold a number of a thousand
    digits)."""
    return shortened(repr(value))


def _mesh_file(scene: FilePath, value, fail) -> str:
    """The mesh file, resolved next to the scene file and required to stay inside its folder."""
    if not isinstance(value, str) or not value.strip():
        raise fail("file", f"must be a file name, got {_shown(value)}")
    folder = scene.resolve().parent
    mesh = (folder / value).resolve()
    if not mesh.is_relative_to(folder):
        raise fail("file", f"'{value}' is outside the scene file's folder {folder}")
    if not mesh.is_file():
        raise fail("file", f"no such mesh file {mesh}")
    if mesh.suffix.lower() not in (".stl", ".obj", ".dae", ".ply"):
        raise fail("file", f"'{value}' is not a mesh file (.stl, .obj, .dae, .ply)")
    if mesh.stat().st_size > MAX_MESH_BYTES:
        raise fail("file", f"'{value}' is {mesh.stat().st_size} bytes; a mesh of at most {MAX_MESH_BYTES} "
                   "bytes is accepted")
    return str(mesh)

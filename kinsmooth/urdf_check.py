"""Checks of a URDF file before Pinocchio (urdfdom) reads it, so that a bad file gets one line naming the
element, attribute and value, and the parser's own multi-line diagnostics are kept off the terminal.

Checked: the file size and joint count (:mod:`kinsmooth.bounds`), well-formed XML with a ``<robot>`` root,
names of links and joints, joint types, parent and child links that exist (no closed loop: each link the
child of one joint at most, and one link the child of none), every numeric attribute
(the right count of finite numbers, lengths within :data:`MAX_COORDINATE`), and the axis of every moving
joint (nonzero).
"""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from pathlib import Path as FilePath

import numpy as np

from .bounds import MAX_URDF_BYTES, check_file_size, check_joint_count
from .errors import InputError, URDFError

#: Largest accepted |coordinate| of an origin [m or rad]: beyond it a URDF is taken as corrupt.
MAX_COORDINATE = 1e6
JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")
#: Numeric attributes by element: attribute -> number of values.
_NUMBERS = {
    "origin": {"xyz": 3, "rpy": 3}, "axis": {"xyz": 3},
    "limit": {"lower": 1, "upper": 1, "effort": 1, "velocity": 1},
    "mass": {"value": 1}, "inertia": {k: 1 for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")},
    "box": {"size": 3}, "cylinder": {"radius": 1, "length": 1}, "sphere": {"radius": 1},
    "mesh": {"scale": 3}, "color": {"rgba": 4}, "dynamics": {"damping": 1, "friction": 1},
    "mimic": {"multiplier": 1, "offset": 1},
}


def parse_xml(path: str | FilePath, kind: str, error: type[InputError]) -> ET.Element:
    """The XML root of the ``kind`` file ``path`` (a URDF, an SRDF: at most :data:`MAX_URDF_BYTES`), else
    ``error`` naming the file, and the line and column where it is not well-formed XML (an entity expanded
    too far, or an external one, is not)."""
    check_file_size(path, MAX_URDF_BYTES, kind, error)
    try:
        return ET.parse(path).getroot()
    except ET.ParseError as exc:
        line, col = exc.position
        raise error(f"{path}:{line}:{col}: malformed {kind} (not well-formed XML: "
                    f"{str(exc).split(':')[0]})") from None
    except OSError as exc:
        raise error(f"{path}: cannot read the {kind} file ({exc.strerror or exc})") from None


def parse_urdf(path: FilePath) -> ET.Element:
    """The checked XML root of the URDF file ``path``.

    Raises:
        URDFError: the first problem found, naming the element, attribute and value.
    """
    root = parse_xml(path, "URDF", URDFError)
    if root.tag != "robot":
        raise URDFError(f"{path}: malformed URDF: root element is <{root.tag}>, expected <robot>")
    check_joint_count(path, sum(j.get("type") != "fixed" for j in root.iter("joint")),
                      sum(1 for _ in root.iter("link")))
    problem = _first_problem(root)
    if problem:
        raise URDFError(f"{path}: malformed URDF: {problem}")
    return root


def _owner(element: ET.Element, parents: dict) -> str:
    """'joint 'j1'' or 'link 'l1'' containing ``element``, for messages."""
    while element is not None and element.tag not in ("joint", "link"):
        element = parents.get(element)
    return "" if element is None else f" of {element.tag} '{element.get('name')}'"


def _numbers(text: str) -> np.ndarray | None:
    try:
        return np.array([float(v) for v in text.split()])
    except ValueError:
        return None


def _first_problem(root: ET.Element) -> str | None:
    parents = {child: parent for parent in root.iter() for child in parent}
    if not root.get("name"):
        return "<robot> has no name attribute"
    links = {link.get("name") for link in root.findall("link")}
    for element in root.iter():
        if element.tag in ("link", "joint") and parents.get(element) is root and not element.get("name"):
            return f"a <{element.tag}> has no name attribute"
        for attribute, count in _NUMBERS.get(element.tag, {}).items():
            text = element.get(attribute)
            if text is None:
                continue
            values = _numbers(text)
            where = f"<{element.tag}>{_owner(element, parents)}: attribute {attribute}='{text}'"
            if values is None or len(values) != count:
                return f"{where} must be {count} number{'s' if count > 1 else ''}"
            if not np.all(np.isfinite(values)):
                return f"{where} is not finite"
            if element.tag == "origin" and np.max(np.abs(values)) > MAX_COORDINATE:
                return f"{where} is beyond {MAX_COORDINATE:g} (absurd for a robot)"
    for joint in root.findall("joint"):
        problem = _joint_problem(joint, links)
        if problem:
            return f"joint '{joint.get('name')}': {problem}"
    parent_joint: dict[str, str] = {}  # each link's joint to its parent: a tree has at most one
    for joint in root.findall("joint"):
        child, name = joint.find("child").get("link"), joint.get("name")
        if child in parent_joint:
            return (f"link '{child}' is the child of joints '{parent_joint[child]}' and '{name}': a closed "
                    "kinematic loop (a URDF describes a tree)")
        parent_joint[child] = name
    if all(link.get("name") in parent_joint for link in root.findall("link")):  # (two roots: urdfdom says so)
        return "every link is the child of a joint: the joints close a loop (a URDF describes a tree)"
    return None


def _joint_problem(joint: ET.Element, links: set) -> str | None:
    kind = joint.get("type")
    if kind not in JOINT_TYPES:
        return f"type '{kind}' is not a URDF joint type ({', '.join(JOINT_TYPES)})"
    for end in ("parent", "child"):
        element = joint.find(end)
        if element is None or element.get("link") is None:
            return f"has no <{end} link=...>"
        if element.get("link") not in links:
            return f"<{end}> names link '{element.get('link')}', which is not defined"
    limit = joint.find("limit")
    if kind in ("revolute", "prismatic") and limit is None:
        return f"a {kind} joint needs a <limit> element"
    for attribute in ("velocity", "effort"):  # Pinocchio's message names no joint
        value = None if limit is None else _numbers(limit.get(attribute) or "0")
        if value is not None and value[0] < 0:
            return f"<limit {attribute}='{limit.get(attribute)}'> is negative (a bound on its magnitude)"
    axis = joint.find("axis")
    if kind in ("revolute", "continuous", "prismatic") and axis is not None and axis.get("xyz") is not None:
        if not np.any(_numbers(axis.get("xyz"))):
            return f"<axis xyz='{axis.get('xyz')}'> has zero length; a moving joint needs a direction"
    return None


@contextlib.contextmanager
def quiet_stderr() -> Iterator[list[str]]:
    """Send file descriptor 2 (where urdfdom writes from C++) to a temporary file for the block; the
    list yielded receives the text written there."""
    captured: list[str] = []
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile(mode="w+b") as sink:
        os.dup2(sink.fileno(), 2)
        try:
            yield captured
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            sink.seek(0)
            captured.append(sink.read().decode("utf-8", "replace"))


def parser_reason(captured: str, fallback: str) -> str:
    """The first ``Error:`` line urdfdom wrote (without its prefix), else ``fallback``."""
    for line in captured.splitlines():
        if line.strip().startswith("Error:"):
            return line.strip()[len("Error:"):].strip()
    return fallback

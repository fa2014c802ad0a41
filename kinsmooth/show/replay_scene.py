"""The MeshCat scene of a replay: the robot's visual meshes, the desired path (grey line), the achieved
end-effector trace (green), the traces of failed trials (one colour each, stopping where they stopped), the
barrier events (red spheres, a trial's stop in its own colour), path-barrier intersections (yellow
spheres), the obstacles and a collision's closest points; the chosen run is the scene's animation.

:func:`build_scene` draws into any ``meshcat.Visualizer``: a live server's or a recording one
(:mod:`kinsmooth.show.replay`).
"""

from __future__ import annotations

import os
import re
import sys
from collections.abc import Sequence
from pathlib import Path as FilePath

import meshcat
import meshcat.geometry as mg
import numpy as np
import pinocchio as pin
from meshcat.animation import Animation
from pinocchio.visualize import MeshcatVisualizer
from pinocchio.visualize.meshcat_visualizer import applyScalingOnHomegeneousTransform

from ..errors import ReplayError, URDFError, cpp_reason
from ..meshes import safe_visuals
from ..path import Path
from ..registry import share_dir
from ..robot import Robot, chain_lock, frame_id_of, load_model
from ..tracker import TrackResult
from ..urdf_check import quiet_stderr
from .plots import TRIAL_COLORS as PLOT_TRIAL_COLORS
from .plots import run_events

#: Animation frame rate [1/s] and largest number of frames of an animation.
FPS, MAX_FRAMES = 30, 300
#: Node of the robot's meshes in the MeshCat scene tree.
ROBOT_NODE = "robot"
#: Colours (0xRRGGBB) of the scene.
PATH_COLOR, TRACE_COLOR, EVENT_COLOR, INTERSECTION_COLOR = 0x555555, 0x1E9E3A, 0xD62728, 0xE6C619
OBSTACLE_COLOR, CONTACT_COLOR = 0x8C6D46, 0xFF00FF
TRIAL_COLORS = tuple(int(c[1:], 16) for c in PLOT_TRIAL_COLORS)  # as in the plots


#: The last visual geometry loaded, by its robot's key (:func:`_visual_key`): :func:`check_meshes` loads it
#: before a run, the replay after it.
_LOADED: dict[tuple, tuple[pin.Model, pin.GeometryModel]] = {}


def _visual_key(robot: Robot) -> tuple:
    """What the visual geometry of ``robot`` depends on (its URDF file and that file's version included)."""
    version = os.stat(robot.source).st_mtime_ns if robot.source and os.path.isfile(robot.source) else None
    return (robot.source, version, robot.frame_name, tuple(sorted(robot.locked.items())),
            tuple(robot.package_dirs))


def _visual_model(robot: Robot) -> tuple[pin.Model, pin.GeometryModel]:
    """The robot's model and visual geometry, reduced like ``robot.model`` (same locked joints)."""
    key = _visual_key(robot)
    if key in _LOADED:
        return _LOADED[key]
    text, warnings = _visuals(robot)
    for warning in warnings:
        print(f"kinsmooth: warning: {warning}", file=sys.stderr)
    full = load_model(robot.source)
    try:
        with quiet_stderr():
            geom = pin.buildGeomFromUrdfString(full, text, pin.GeometryType.VISUAL, package_dirs=[])
    except (RuntimeError, ValueError) as exc:
        raise ReplayError(f"{robot.source}: cannot load the visual meshes ({cpp_reason(exc)})") from None
    locked, reference = chain_lock(full, frame_id_of(full, robot.frame_name), robot.locked)
    if locked:
        full, geom = pin.buildReducedModel(full, geom, locked, reference)
    seen: set[str] = set()
    for k, obj in enumerate(geom.geometryObjects):  # scene node names show as HTML in the viewer's menu
        name = _node_name(obj.name)
        obj.name = name if name not in seen else f"{name}_{k}"  # still unique once made safe
        seen.add(obj.name)
    _LOADED.clear()
    _LOADED[key] = full, geom
    return full, geom


def _visuals(robot: Robot) -> tuple[str, list[str]]:
    """The URDF text with the visual meshes confined to the robot's folder, and the warnings of what was
    left out (:func:`kinsmooth.meshes.safe_visuals`)."""
    if robot.source is None:
        raise ReplayError(f"robot {robot.name!r} was not loaded from a URDF file; its meshes are unknown")
    return safe_visuals(robot.source, list(robot.package_dirs) + _example_robot_data_dirs())


def check_meshes(robot: Robot) -> None:
    """Check, before a run, that the replay can be built: the robot comes from a URDF and every mesh it
    needs inside its folder exists and loads (meshes outside are left out with a warning); the loaded
    geometry is kept for the replay.

    Raises:
        ReplayError: no URDF file, or a mesh is missing or cannot be loaded.
    """
    _visual_model(robot)


def _example_robot_data_dirs() -> list[str]:
    """The folder where ``package://example-robot-data/...`` mesh paths resolve, if installed."""
    try:
        return [str(share_dir())]
    except URDFError:
        return []


def _positions(robot: Robot, qs: np.ndarray) -> np.ndarray:
    """End-effector positions [m] (rows) of configurations ``qs``."""
    return np.array([robot.placement(q).translation.copy() for q in qs]).reshape(-1, 3)


def _desired_points(robot: Robot, result: TrackResult, path: Path | None) -> np.ndarray:
    """Points [m] of the desired path: the whole ``path`` if given, else the run's targets.

    Components the task does not hold (``z`` of a planar task) are taken from the start's end-effector.
    """
    home = robot.placement(result.q[0]).translation
    if path is not None:
        t = np.linspace(path.t_start, path.t_end, 400)
        values, names = np.atleast_2d(path.value(t)), path.columns
    else:
        values, names = result.target, result.components
    pts = np.tile(home, (len(values), 1))
    for axis, name in enumerate("xyz"):
        if name in names:
            pts[:, axis] = values[:, list(names).index(name)]
    return pts


def _curve(vis: meshcat.Visualizer, points: np.ndarray, color: int, size: float) -> None:
    """A polyline as a line and dots of ``size`` [m], visible at any zoom (WebGL lines are 1 px)."""
    points = np.ascontiguousarray(points.T, dtype=np.float32)
    vis["line"].set_object(mg.Line(mg.PointsGeometry(points), mg.LineBasicMaterial(color=color)))
    rgb = np.array([(color >> 16) & 255, (color >> 8) & 255, color & 255], dtype=np.float32) / 255
    colors = np.repeat(rgb[:, None], points.shape[1], axis=1)  # meshcat's points use vertex colours
    vis["dots"].set_object(mg.Points(mg.PointsGeometry(points, colors), mg.PointsMaterial(size=size)))


def _sphere(vis: meshcat.Visualizer, point: np.ndarray, radius: float, color: int) -> None:
    vis.set_object(mg.Sphere(radius), mg.MeshLambertMaterial(color=color))
    vis.set_transform(pin.SE3(np.eye(3), np.asarray(point, dtype=float)).homogeneous)


def _event_point(robot: Robot, event) -> np.ndarray:
    """End-effector position [m] at an event's joint coordinates."""
    return robot.placement(robot.to_q(event.q)).translation.copy()


def _frame_rows(result: TrackResult, fractions: np.ndarray) -> np.ndarray:
    """Row of ``result`` shown at each path fraction (held at its last row once it stopped)."""
    rows = np.searchsorted(result.fraction_at(result.t), fractions, side="right") - 1
    return np.clip(rows, 0, len(result.t) - 1)


def build_scene(vis: meshcat.Visualizer, robot: Robot, result: TrackResult,
                trials: Sequence[TrackResult] = (), path: Path | None = None,
                intersections: Sequence[Sequence[float]] = (), segments: np.ndarray | None = None,
                barriers: Sequence = ()) -> None:
    """Draw the run into a MeshCat visualizer (live or recording) and set its animation.

    Args:
        vis: the visualizer.
        robot: the arm that ran.
        result: the chosen run, animated.
        trials: further runs (e.g. failed trials), drawn as end-effector traces in their own colours.
        path: the desired path, drawn whole; ``None`` draws the run's targets only.
        intersections: path-barrier intersection points [m] (x, y[, z]).
        segments: the segment number of each row of a reconfiguration plan: each segment's trace in its
            own colour, each reconfiguration's joint-space move as the tool's off-path trace.
        barriers: extra barriers of the run; a collision barrier's obstacles are drawn, and at a collision
            event its closest points (two spheres and a line).
    """
    model, geom = _visual_model(robot)
    viz = MeshcatVisualizer(model, None, geom)
    viz.initViewer(viewer=vis)
    viz.loadViewerModel(rootNodeName=ROBOT_NODE)
    desired = _desired_points(robot, result, path)
    trace = _positions(robot, result.q)
    scene_points = np.vstack([desired, trace, np.zeros((1, 3))])
    size = float(np.max(np.ptp(scene_points, axis=0))) or 1.0
    radius = 0.012 * size
    _curve(vis["path/desired"], desired, PATH_COLOR, radius)
    if segments is None:
        _curve(vis["path/achieved"], trace, TRACE_COLOR, 0.7 * radius)
    else:
        _segment_traces(vis, robot, result, segments, trace, 0.7 * radius)
    for i, e in enumerate(run_events(result)):
        _sphere(vis[f"events/run/{i}"], _event_point(robot, e), 1.5 * radius, EVENT_COLOR)
    for i, point in enumerate(intersections):
        p = np.zeros(3)
        p[:len(point)] = point
        _sphere(vis[f"events/intersection/{i}"], p, 1.2 * radius, INTERSECTION_COLOR)
    for k, trial in enumerate(trials):
        color = TRIAL_COLORS[k % len(TRIAL_COLORS)]
        _curve(vis[f"trials/{k}/trace"], _positions(robot, trial.q), color, 0.7 * radius)
        for i, e in enumerate(run_events(trial)):
            _sphere(vis[f"trials/{k}/event/{i}"], _event_point(robot, e), 1.5 * radius, color)
        _sphere(vis[f"trials/{k}/tip"], _positions(robot, trial.q[:1])[0], radius, color)
    for barrier in barriers:
        _draw_collision(vis, robot, barrier, result, radius)
    _set_camera(vis, scene_points)
    _animate(vis, viz, robot, result, trials)


def _segment_traces(vis: meshcat.Visualizer, robot: Robot, result: TrackResult, segments: np.ndarray,
                    trace: np.ndarray, size: float) -> None:
    """Each segment's end-effector trace in its colour, and the tool's path during each reconfiguration
    (the linear joint-space move between the two rows at the switch)."""
    for k in range(int(segments.max()) + 1):
        rows = np.flatnonzero(segments == k)
        _curve(vis[f"path/segment/{k}"], trace[rows], TRIAL_COLORS[k % len(TRIAL_COLORS)], size)
        if rows[-1] + 1 < len(segments):
            a, b = result.joints[rows[-1]], result.joints[rows[-1] + 1]
            move = [robot.to_q(a + s * (b - a)) for s in np.linspace(0.0, 1.0, 32)]
            _curve(vis[f"path/reconfiguration/{k}"], _positions(robot, np.array(move)), EVENT_COLOR, size)


def _obstacle_geometry(obstacle) -> mg.Geometry:
    """The MeshCat geometry of a scene obstacle (a cylinder along its z axis, as in coal)."""
    if obstacle.type == "box":
        return mg.Box(list(obstacle.size))
    if obstacle.type == "sphere":
        return mg.Sphere(obstacle.size[0])
    if obstacle.type == "cylinder":
        return mg.Cylinder(obstacle.size[1], obstacle.size[0])
    loaders = {".stl": mg.StlMeshGeometry, ".obj": mg.ObjMeshGeometry, ".dae": mg.DaeMeshGeometry}
    loader = loaders.get(FilePath(obstacle.file).suffix.lower())
    if loader is None:  # e.g. .ply: shown by its bounding box
        return mg.Box([1.0, 1.0, 1.0])
    return loader.from_file(obstacle.file)


def _node_name(name: str) -> str:
    """``name`` safe as a MeshCat scene node: letters, digits, ``_.-`` kept, anything else ``_`` (node names
    show as HTML in the viewer's menu, and ``/`` would nest them)."""
    return re.sub(r"[^A-Za-z0-9_.-]", "_", name)


def _draw_collision(vis: meshcat.Visualizer, robot: Robot, barrier, result: TrackResult,
                    radius: float) -> None:
    """A collision barrier's obstacles, and its closest pair at the run's collision event."""
    scene = getattr(barrier, "scene", None)
    for k, obstacle in enumerate(scene.obstacles if scene else ()):
        node = vis[f"obstacles/{k}_{_node_name(obstacle.name)}"]
        node.set_object(_obstacle_geometry(obstacle),
                        mg.MeshLambertMaterial(color=OBSTACLE_COLOR, opacity=0.6, transparent=True))
        T = obstacle.placement().homogeneous
        if obstacle.type == "cylinder":  # MeshCat's cylinder is along y
            T = T @ pin.SE3(pin.utils.rotate("x", np.pi / 2), np.zeros(3)).homogeneous
        elif obstacle.type == "mesh":
            T = T @ np.diag([obstacle.scale] * 3 + [1.0])
        node.set_transform(T)
    e = result.event
    if e is None or e.kind != barrier.kind or e.q_star is None or not hasattr(barrier, "closest_points"):
        return
    points = barrier.closest_points(robot.to_q(e.q_star))
    for i, point in enumerate(points):
        _sphere(vis[f"events/contact/{i}"], point, 0.5 * radius, CONTACT_COLOR)
    segment = np.ascontiguousarray(np.array(points).T, dtype=np.float32)
    vis["events/contact/line"].set_object(mg.Line(mg.PointsGeometry(segment),
                                                  mg.LineBasicMaterial(color=CONTACT_COLOR)))


def _set_camera(vis: meshcat.Visualizer, points: np.ndarray) -> None:
    """Look at the robot's base (the viewer's orbit centre) from the front-right and above."""
    reach = float(np.max(np.linalg.norm(points, axis=1))) or 1.0
    eye = reach * np.array([0.4, -1.1, 1.25])
    # The camera node is y-up (three.js): world (x, y, z) is (x, z, -y) there.
    vis["/Cameras/default/rotated/<object>"].set_property("position", [eye[0], eye[2], -eye[1]])


def _animate(vis: meshcat.Visualizer, viz: MeshcatVisualizer, robot: Robot, result: TrackResult,
             trials: Sequence[TrackResult]) -> None:
    """The chosen run moves the meshes (the viewer nodes ``viz`` loaded); each trial moves its tip sphere
    along its trace."""
    model, geom = viz.model, viz.visual_model
    last = max([r.fraction for r in (result, *trials)])
    fractions = np.linspace(0.0, last, min(MAX_FRAMES, len(result.t)))
    data, gdata = model.createData(), geom.createData()
    anim = Animation(default_framerate=FPS)
    rows = _frame_rows(result, fractions)
    trial_rows = [_frame_rows(trial, fractions) for trial in trials]
    for f in range(len(fractions)):
        frame = anim.at_frame(vis, f)
        pin.forwardKinematics(model, data, result.q[rows[f]])
        pin.updateGeometryPlacements(model, data, geom, gdata)
        for obj, placement in zip(geom.geometryObjects, gdata.oMg, strict=True):
            T = applyScalingOnHomegeneousTransform(placement.homogeneous, obj.meshScale)
            frame[viz.getViewerNodeName(obj, pin.GeometryType.VISUAL)].set_transform(T)
        for k, trial in enumerate(trials):
            tip = _positions(robot, trial.q[trial_rows[k][f]:trial_rows[k][f] + 1])[0]
            frame[f"trials/{k}/tip"].set_transform(pin.SE3(np.eye(3), tip).homogeneous)
    vis.set_animation(anim, play=True, repetitions=1)

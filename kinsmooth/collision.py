"""Collision as a barrier: the smallest distance between the robot's links and the cell's obstacles.

The robot's collision model is Pinocchio's ``GeometryModel`` of the URDF's ``<collision>`` elements
(meshes resolved inside the robot's package as the replay does), reduced like ``robot.model`` (the same
locked joints), with every mesh replaced by its convex hull (coal's GJK/EPA then gives a signed distance,
negative in penetration, in about a microsecond per pair; the hull contains the mesh, so the check errs on
the safe side). Pairs checked: robot-robot pairs not disabled by the SRDF and not *adjacent* (two bodies
on the same joint, i.e. rigidly attached, or on a joint and its parent), and every moving body against
every obstacle (:mod:`kinsmooth.scene`).

:class:`CollisionBarrier` is an extra barrier of the tracker (``kind = "collision"``, ``column =
"min_distance"``): ``gap(q)`` is the smallest signed distance over the checked pairs minus the clearance
[m]. A per-pair bound keeps it cheap: every pair keeps the distance it had at the configuration where it
was last computed, and a Lipschitz bound ``|d(q) - d(q_ref)| <= sum_i L_i |q_i - q_ref,i|`` (``L_i``: how
far a point of either body can be from joint ``i``'s axis [m/rad]) gives a lower bound of its distance
now; pairs are computed in order of their lower bounds until the next bound exceeds the smallest distance
found, so the minimum is exact while most pairs are skipped. ``|q - q_ref|`` is bounded by the joint
travel summed over the configurations evaluated since (the triangle inequality), so the bound of every pair
is one matrix-vector product.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path as FilePath

import numpy as np
import pinocchio as pin

from .bounds import not_a_file
from .errors import CollisionModelError, cpp_reason, shortened
from .robot import Robot, chain_lock, frame_id_of
from .scene import Scene
from .urdf_check import parse_xml

#: Tolerance of coal's GJK and EPA [m]: distances (and so located events) are this accurate.
GJK_TOL = 1e-9


def default_srdf(robot: Robot) -> str | None:
    """The SRDF the registry names for an arm loaded from a registry URDF, else ``None``."""
    from .registry import registry_srdf

    return None if robot.source is None else registry_srdf(robot.source)


def collision_geometry(robot: Robot, srdf: str | None = None) -> tuple[pin.Model, pin.GeometryModel]:
    """The robot's model and collision geometry (convex hulls), reduced like ``robot.model``, with every
    pair not disabled by ``srdf`` (adjacency is filtered later, on the reduced model).

    Raises:
        CollisionModelError: the meshes or the SRDF cannot be read.
    """
    from .errors import URDFError
    from .registry import share_dir

    full = pin.buildModelFromUrdf(robot.source)
    # a relative mesh path resolves next to the URDF, as the visual meshes' do
    dirs = [*robot.package_dirs, str(FilePath(robot.source).resolve().parent)]
    try:
        dirs.append(str(share_dir()))  # package://example-robot-data/... meshes
    except URDFError:
        pass
    try:
        geom = pin.buildGeomFromUrdf(full, robot.source, pin.GeometryType.COLLISION, package_dirs=dirs)
    except (RuntimeError, ValueError) as exc:
        raise CollisionModelError(f"{robot.source}: cannot load the collision geometry "
                                  f"({cpp_reason(exc)}); package:// paths are looked up in: "
                                  f"{', '.join(dirs) or 'no folder'}") from None
    geom.addAllCollisionPairs()
    if srdf is not None:
        _srdf_root(srdf)  # a readable, well-formed XML file of a bounded size (no entity expansion)
        try:
            pin.removeCollisionPairs(full, geom, str(srdf))
        except (RuntimeError, ValueError) as exc:
            raise CollisionModelError(f"{srdf}: malformed SRDF ({cpp_reason(exc)})") from None
    locked, reference = chain_lock(full, frame_id_of(full, robot.frame_name), robot.locked)
    if locked:
        full, geom = pin.buildReducedModel(full, geom, locked, reference)
    for obj in geom.geometryObjects:
        if hasattr(obj.geometry, "buildConvexHull"):  # a mesh: checked by its convex hull
            try:
                obj.geometry.buildConvexHull(True, "Qt")
            except (RuntimeError, ValueError) as exc:
                raise CollisionModelError(f"{robot.source}: collision mesh of '{obj.name}': no convex hull "
                                          f"({cpp_reason(exc)})") from None
            obj.geometry = obj.geometry.convex
    return full, geom


class CollisionBarrier:
    """The tracker's ``collision`` barrier: self-collision and obstacles, at a clearance.

    Args:
        robot: the arm (loaded from a URDF for self-collision; without one only obstacles are checked).
        scene: the obstacles (``None``: none).
        srdf: SRDF file whose ``disable_collisions`` pairs are not checked (default: the registry's for a
            registry arm, else none).
        clearance: the barrier is met where the smallest distance drops to this [m] (0: contact).
        self_collision: check robot-robot pairs.

    Attributes:
        notes: lines for the user (e.g. that the URDF has no collision geometry).
        pairs: the checked pairs as body names; ``pair_evaluations``: distances computed so far.

    Raises:
        CollisionModelError: meshes or SRDF that cannot be read.
    """

    kind = "collision"
    column = "min_distance"

    def __init__(self, robot: Robot, scene: Scene | None = None, srdf: str | None = None,
                 clearance: float = 0.0, self_collision: bool = True):
        self._args = (robot, scene, srdf, clearance, self_collision)
        self.robot, self.scene, self.clearance = robot, scene, float(clearance)
        self.srdf = srdf if srdf is not None else default_srdf(robot)
        self.notes: list[str] = []
        if robot.source is not None:
            model, geom = collision_geometry(robot, self.srdf)
        else:
            model, geom = robot.model, pin.GeometryModel()
        unknown = _srdf_unknown_links(srdf, model) if srdf and self_collision else []  # a user's SRDF
        if unknown:
            named = ", ".join(shortened(n) for n in unknown[:10]) + (", ..." if len(unknown) > 10 else "")
            links = f"{len(unknown)} link{'s' * (len(unknown) > 1)}"
            self.notes.append(f"SRDF {self.srdf} names {links} the robot does not have: {named} (their pairs "
                              "are ignored)")
        if len(geom.geometryObjects) == 0 and self_collision:
            self.notes.append(f"robot {robot.name}: the URDF has no <collision> geometry: self-collision is "
                              "off" + (", obstacles are not checked" if scene and scene.obstacles else ""))
        robot_pairs = [(p.first, p.second) for p in geom.collisionPairs] if self_collision else []
        geom.removeAllCollisionPairs()
        names = [model.frames[o.parentFrame].name for o in geom.geometryObjects]
        pairs = [(a, b) for a, b in robot_pairs if not _adjacent(model, geom, a, b)]
        moving = [i for i, o in enumerate(geom.geometryObjects) if o.parentJoint > 0]
        for obstacle in (scene.obstacles if scene else ()):
            k = geom.addGeometryObject(pin.GeometryObject(obstacle.name, 0, 0, obstacle.placement(),
                                                          obstacle.shape()))
            names.append(obstacle.name)
            pairs += [(i, k) for i in moving]
        for a, b in pairs:
            geom.addCollisionPair(pin.CollisionPair(a, b))
        self.model, self.geom = model, geom
        self.data, self.gdata = model.createData(), pin.GeometryData(geom)
        for request in self.gdata.distanceRequests:
            request.gjk_tolerance = request.epa_tolerance = GJK_TOL
        self.pairs = [(names[a], names[b]) for a, b in pairs]
        self._lipschitz = _lipschitz(model, geom, pairs, robot)
        self._wrap = np.array([j.continuous for j in robot.joints], dtype=bool)
        self._wrapped = bool(self._wrap.any())
        self._travel = np.zeros(robot.nv)      # joint travel summed over the evaluated configurations
        self._x_prev: np.ndarray | None = None
        self._offset = np.full(len(pairs), -np.inf)  # d_k + L_k . travel_k; never computed: -inf
        self._last: tuple[bytes, float, int] | None = None
        self.pair_evaluations = 0

    def __reduce__(self):  # worker processes rebuild the geometry (coal shapes do not pickle)
        return (CollisionBarrier, self._args)

    @property
    def active(self) -> bool:
        """Whether any pair is checked."""
        return bool(self.pairs)

    def gap(self, q: np.ndarray) -> float:
        """Smallest signed distance over the checked pairs minus the clearance [m] (+inf: no pair)."""
        return self._closest(q)[0] - self.clearance

    def bodies(self, q: np.ndarray) -> tuple[str, str]:
        """Names of the closest pair at ``q`` (links by their URDF names, obstacles by theirs)."""
        return self.pairs[self._closest(q)[1]]

    def closest_points(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The nearest points [m] (world frame) of the closest pair at ``q``."""
        k = self._closest(q)[1]
        pin.updateGeometryPlacements(self.model, self.data, self.geom, self.gdata, q)
        result = pin.computeDistance(self.geom, self.gdata, k)
        return np.array(result.getNearestPoint1()), np.array(result.getNearestPoint2())

    def distances(self, q: np.ndarray) -> np.ndarray:
        """Signed distance of every checked pair at ``q`` [m], all computed (for tests and reports)."""
        pin.computeDistances(self.model, self.data, self.geom, self.gdata, q)
        return np.array([r.min_distance for r in self.gdata.distanceResults])

    def _closest(self, q: np.ndarray) -> tuple[float, int]:
        """Smallest distance at ``q`` and its pair, skipping pairs whose lower bound exceeds it."""
        key = q.tobytes()
        if self._last is not None and self._last[0] == key:
            return self._last[1], self._last[2]
        if not self.pairs:
            return np.inf, -1
        x = self.robot.coordinates(q)
        if self._x_prev is not None:
            step = x - self._x_prev
            if self._wrapped:
                step[self._wrap] = (step[self._wrap] + np.pi) % (2 * np.pi) - np.pi
            self._travel += np.abs(step)
        self._x_prev = x
        lower = self._offset - self._lipschitz @ self._travel
        best, k_best = np.inf, -1
        pin.updateGeometryPlacements(self.model, self.data, self.geom, self.gdata, q)
        while True:  # pairs in order of their lower bounds, until the next bound exceeds the best
            k = int(lower.argmin())
            if lower[k] >= best:
                break
            d = pin.computeDistance(self.geom, self.gdata, k).min_distance
            self._offset[k] = d + self._lipschitz[k] @ self._travel
            lower[k] = np.inf
            self.pair_evaluations += 1
            if d < best:
                best, k_best = d, k
        self._last = (key, best, k_best)
        return best, k_best


def _srdf_root(srdf: str):
    """The XML root of the SRDF file ``srdf`` (:class:`CollisionModelError`: missing, or refused as a URDF
    would be, :func:`~kinsmooth.urdf_check.parse_xml`)."""
    problem = not_a_file(srdf, "SRDF")
    if problem:
        raise CollisionModelError(problem)
    return parse_xml(srdf, "SRDF", CollisionModelError)


def _srdf_unknown_links(srdf: str, model: pin.Model) -> list[str]:
    """Links named by the SRDF's ``disable_collisions`` that are not frames of ``model`` (sorted)."""
    names = {f.name for f in model.frames}
    root = _srdf_root(srdf)
    links = {e.get(k) for e in root.iter("disable_collisions") for k in ("link1", "link2")}
    return sorted(n for n in links if n and n not in names)


def _adjacent(model: pin.Model, geom: pin.GeometryModel, a: int, b: int) -> bool:
    """Rigidly attached (same joint) or on a joint and its parent: never checked."""
    ja, jb = geom.geometryObjects[a].parentJoint, geom.geometryObjects[b].parentJoint
    return ja == jb or model.parents[ja] == jb or model.parents[jb] == ja


def _reach(model: pin.Model, geom: pin.GeometryModel, g: int, robot: Robot) -> np.ndarray:
    """For each joint coordinate, how far [m] a point of geometry ``g`` can be from that joint's axis
    (1 for a prismatic joint moving it: metres per metre); 0 for joints that do not move it."""
    obj = geom.geometryObjects[g]
    obj.geometry.computeLocalAABB()
    centre = obj.placement.translation + obj.placement.rotation @ np.asarray(obj.geometry.aabb_center)
    tail = float(np.linalg.norm(centre)) + float(obj.geometry.aabb_radius)
    reach = np.zeros(robot.nv)
    support = list(model.supports[obj.parentJoint])
    for pos in range(len(support) - 1, 0, -1):  # from the body's joint back to the base
        joint = model.joints[support[pos]]
        prismatic = joint.shortname().startswith("JointModelP")
        reach[joint.idx_v] = 1.0 if prismatic else tail
        tail += float(np.linalg.norm(model.jointPlacements[support[pos]].translation))
        if prismatic:  # the joint's own travel lengthens the lever of the joints before it
            tail += float(max(abs(model.lowerPositionLimit[joint.idx_q]),
                              abs(model.upperPositionLimit[joint.idx_q])))
    return reach


def _lipschitz(model: pin.Model, geom: pin.GeometryModel, pairs: Sequence[tuple[int, int]],
               robot: Robot) -> np.ndarray:
    """Per pair and joint coordinate, a bound of how fast the pair's distance can change [m/rad]."""
    reach = [_reach(model, geom, g, robot) for g in range(len(geom.geometryObjects))]
    out = np.array([reach[a] + reach[b] for a, b in pairs]).reshape(len(pairs), robot.nv)
    return np.where(np.isfinite(out), out, 1e300)

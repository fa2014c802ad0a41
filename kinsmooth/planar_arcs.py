"""Closed-form singular sets of a planar arm of revolute joints (the arcs of the paper's Fig. 2).

For an arm whose joints all turn about world z, the xy task Jacobian's column of joint ``i`` is
``s_i z x (p - p_i)`` (``p`` the tip, ``p_i`` the joint's axis in the plane, ``s_i = +-1`` its direction).
With the joints of a barrier set held at their limits and the joints ``f_1 < ... < f_k`` free, those
columns lose rank 2 exactly when the free joints' axes and the tip are collinear: every segment
``p_{f_2} - p_{f_1}, ..., p - p_{f_k}`` points along one line. A segment's length depends on held joints
only, and the angle between two consecutive segments on the one free joint between them, so each of
``f_2 .. f_k`` is fixed at an aligned or folded value (``+ 2 pi n`` within its range) while ``f_1`` turns
the whole aligned chain about ``p_{f_1}``: the singular set is a few arcs about ``p_{f_1}`` of radius
``|L_1 +- L_2 +- ... +- L_k|``. With one free joint (``k < 2``) every configuration is singular and the set
is the one arc ``f_1`` sweeps. Full stretch, the coupled arcs and the joint-limit arcs are all of this form.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import numpy as np

from .robot import Robot

#: A segment shorter than this [m] has no direction: the closed form does not apply (sample instead).
MIN_SEGMENT = 1e-9
#: A fixed joint value within this of its range [rad] counts as inside it (a limit at exactly 0 or pi).
RANGE_TOL = 1e-12


def revolute_axis_signs(robot: Robot) -> np.ndarray | None:
    """``s_i = +-1`` where every joint of the arm turns about world ``+-z``, else ``None`` (a prismatic
    joint, or an axis out of the plane's normal)."""
    J = robot.placement_and_jacobian(robot.to_q(robot.neutral_coordinates()))[1]
    planar = np.allclose(J[2:5], 0.0, atol=1e-9) and np.allclose(np.abs(J[5]), 1.0, atol=1e-9)
    return np.sign(J[5]) if planar else None


def singular_arcs(robot: Robot, signs: np.ndarray, held: np.ndarray, free: Sequence[int],
                  lo: np.ndarray, up: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray] | None:
    """The configurations and tip positions where the free joints' xy Jacobian loses rank.

    Args:
        robot: a planar arm of revolute joints (see :func:`revolute_axis_signs`).
        signs: from :func:`revolute_axis_signs`.
        held: joint coordinates with the held joints at their values (the free entries are ignored) [rad].
        free: indices of the free joints, ascending.
        lo, up: the free joints' ranges [rad].
        n: points per arc (the first free joint from ``lo`` to ``up``).

    Returns:
        Joint coordinates (N x nv) and tip positions (N x 2) [m], arc after arc; ``None`` where two free
        joints' axes coincide or the tip lies on a free joint's axis (no closed form here).
    """
    free = list(free)
    x0 = np.array(held, dtype=float)
    x0[free] = lo
    origins = robot.joint_origins(robot.to_q(x0))[:, :2]
    row = {j.idx_v: k for k, j in enumerate(robot.joints)}
    ends = np.array([origins[row[i]] for i in free] + [origins[-1]])
    segments = np.diff(ends, axis=0)
    if len(free) > 1 and np.min(np.linalg.norm(segments, axis=1)) < MIN_SEGMENT:
        return None
    turn = np.diff(np.arctan2(segments[:, 1], segments[:, 0]))  # angle from each segment to the next
    choices = [_aligned_values(x0[f] - signs[f] * phi, lo[a + 1], up[a + 1])
               for a, (f, phi) in enumerate(zip(free[1:], turn, strict=True))]
    sweep = np.linspace(lo[0], up[0], n)
    joints, points = [], []
    for fixed in itertools.product(*choices):
        x = np.tile(x0, (n, 1))
        x[:, free[1:]] = fixed
        x[:, free[0]] = sweep
        tip = robot.placement(robot.to_q(x[0])).translation[:2] - ends[0]
        angle = signs[free[0]] * (sweep - lo[0])
        c, s = np.cos(angle), np.sin(angle)
        joints.append(x)
        points.append(ends[0] + np.column_stack([c * tip[0] - s * tip[1], s * tip[0] + c * tip[1]]))
    if not joints:
        return np.zeros((0, robot.nv)), np.zeros((0, 2))
    return np.vstack(joints), np.vstack(points)


def _aligned_values(base: float, lo: float, up: float) -> list[float]:
    """The values ``base + c + 2 pi n`` (``c`` 0 or pi: the next segment aligned or folded back) within
    ``[lo, up]``, ascending; one within :data:`RANGE_TOL` of the range is moved onto it."""
    values = []
    for c in (0.0, np.pi):
        v0 = base + c
        for k in range(int(np.ceil((lo - RANGE_TOL - v0) / (2 * np.pi))),
                       int(np.floor((up + RANGE_TOL - v0) / (2 * np.pi))) + 1):
            values.append(float(np.clip(v0 + 2 * np.pi * k, lo, up)))
    return sorted(values)

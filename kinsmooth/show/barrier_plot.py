"""PNG drawing of a barrier map (the paper's Figs. 2-3): singular curves, the path and its intersections.

matplotlib is an optional dependency (``pip install 'kinsmooth[plots]'``); it is imported only here, when a
map is drawn.
"""

from __future__ import annotations

import io
from collections.abc import Sequence

import numpy as np

from ..barrier_map import BarrierSample
from ..intersections import Intersection
from ..robot import Robot
from .plots import pyplot

#: Colour of each barrier kind.
COLOURS = {"jacobian": "#d62728", "joint_limit": "#1f77b4", "coupled": "#2ca02c"}
LABELS = {"jacobian": "Jacobian singularity", "joint_limit": "joint-limit singularity",
          "coupled": "coupled singularity"}


def render_barrier_map(robot: Robot, title: str, components: Sequence[str], samples: Sequence[BarrierSample],
                       path_points: np.ndarray | None = None,
                       intersections: Sequence[Intersection] = ()) -> bytes:
    """The map as PNG bytes: for a planar task the plane (Fig. 2) and, with a path, a close-up of the path
    and its intersections (Fig. 3); for a 3-D task three projections.

    Args:
        robot: the arm (for the barriers' labels).
        title: figure title.
        components: names of the task coordinates (the first two or three are drawn).
        samples: sampled barrier sets.
        path_points: the path, one row per point in the direction of travel (optional).
        intersections: path-barrier intersections, marked with their verdicts.

    Raises:
        MissingDependency: matplotlib is not installed.
    """
    plt = pyplot()
    planar = len(components) < 3
    planes = [(0, 1)] if planar else [(0, 1), (0, 2), (1, 2)]
    zoom = planar and path_points is not None
    if zoom:
        planes.append((0, 1))
    fig, axes = plt.subplots(1, len(planes), figsize=(7.5 * len(planes), 7), squeeze=False)
    for n, (ax, (i, j)) in enumerate(zip(axes[0], planes, strict=True)):
        _draw_samples(ax, samples, i, j, planar)
        if path_points is not None and len(path_points) > 1:
            _draw_path(ax, path_points, i, j)
        for k, inter in enumerate(intersections):
            crossable = inter.crossability.crossable
            ax.plot(inter.point[i], inter.point[j], "o" if crossable else "X", ms=9,
                    color="#2ca02c" if crossable else "#d62728", mec="k")
            text = f"C{k + 1}: {inter.barrier.label(robot)}" if zoom and n == 1 else f"C{k + 1}"
            ax.annotate(text, (inter.point[i], inter.point[j]), textcoords="offset points", xytext=(8, -4))
        ax.set_xlabel(f"{components[i]} [m]")
        ax.set_ylabel(f"{components[j]} [m]")
        if zoom and n == 1:
            lo, up = path_points.min(axis=0), path_points.max(axis=0)
            pad = 0.4 * float(np.max(up - lo))
            ax.set_xlim(lo[i] - pad, up[i] + pad)
            ax.set_ylim(lo[j] - pad, up[j] + pad)
            ax.set_title("close-up of the path")
        ax.set_aspect("equal", adjustable="box" if zoom and n == 1 else "datalim")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    fig.suptitle(title)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    return buffer.getvalue()


def _draw_samples(ax, samples: Sequence[BarrierSample], i: int, j: int, planar: bool) -> None:
    """The sampled barriers in the plane of task coordinates ``i, j``: lines where ordered along one free
    joint (planar tasks), dots otherwise; one legend entry per kind."""
    seen = set()
    for s in samples:
        if not len(s.points):
            continue
        kind = s.barrier.kind
        label = None if kind in seen else LABELS[kind]
        seen.add(kind)
        if s.ordered and planar:
            ax.plot(s.points[:, i], s.points[:, j], "-", color=COLOURS[kind], lw=1.2, label=label)
        else:
            ax.plot(s.points[:, i], s.points[:, j], ".", color=COLOURS[kind], ms=2, label=label)


def _draw_path(ax, path_points: np.ndarray, i: int, j: int) -> None:
    """The path from A to B with an arrow in its direction of travel."""
    ax.plot(path_points[:, i], path_points[:, j], "k-", lw=2, label="path")
    mid = len(path_points) // 2
    ax.annotate("", xy=path_points[mid + 1, [i, j]], xytext=path_points[mid - 1, [i, j]],
                arrowprops={"arrowstyle": "->", "color": "k", "lw": 2})
    ax.annotate("A", path_points[0, [i, j]], textcoords="offset points", xytext=(6, 6))
    ax.annotate("B", path_points[-1, [i, j]], textcoords="offset points", xytext=(6, -12))

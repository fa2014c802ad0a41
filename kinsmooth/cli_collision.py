"""The collision options of the command line (``--scene``, ``--srdf``, ``--clearance``,
``--self-collision``): the barrier they ask for and its settings in ``report.json``."""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING

from .cli_args import non_negative_float

if TYPE_CHECKING:
    from .robot import Robot


def add_collision_arguments(g: argparse._ArgumentGroup) -> None:
    g.add_argument("--scene", metavar="FILE", help="YAML file of obstacles (obstacles: a list of box, "
                   "sphere, cylinder or mesh with x, y, z [m], roll, pitch, yaw [rad]); stop where the arm "
                   "meets one")
    g.add_argument("--srdf", metavar="FILE", help="SRDF whose disable_collisions link pairs are not checked "
                   "(default: the registry's for a --robot arm)")
    g.add_argument("--clearance", type=non_negative_float, metavar="D",
                   help="stop where the smallest distance between checked bodies drops to D [m] (default 0: "
                   "contact)")
    g.add_argument("--self-collision", action="store_true",
                   help="check the arm against itself (also on with --scene, --srdf or --clearance)")


def collision_barriers(args: argparse.Namespace, robot: Robot) -> tuple:
    """The collision barrier asked for by ``--scene``, ``--srdf``, ``--clearance``, ``--self-collision``
    (empty when none is given or nothing can collide); its notes go to stderr."""
    if not (args.scene or args.srdf or args.clearance is not None or args.self_collision):
        return ()
    clearance = 0.0 if args.clearance is None else args.clearance
    from .collision import CollisionBarrier
    from .registry import resolve_example
    from .scene import load_scene

    scene = load_scene(resolve_example(args.scene)) if args.scene else None
    barrier = CollisionBarrier(robot, scene, srdf=args.srdf, clearance=clearance)  # default: registry's
    for note in barrier.notes:
        print(f"kinsmooth: {note}", file=sys.stderr)
    if not args.quiet and barrier.active:
        print(f"collision: {count(len(barrier.pairs), 'body pair')} checked"
              + (f" ({count(len(scene.obstacles), 'obstacle')} from {scene.source})" if scene else "")
              + (f", SRDF {barrier.srdf}" if barrier.srdf else "") + f", clearance {clearance:g} m")
    return (barrier,) if barrier.active else ()


def count(n: int, noun: str) -> str:
    return f"{n} {noun}" + ("" if n == 1 else "s")


def collision_settings(args: argparse.Namespace) -> dict:
    """``collision`` in report.json: the scene, SRDF, clearance and pairs checked (``None``: off)."""
    barrier = next((b for b in args.barriers if b.kind == "collision"), None)
    if barrier is None:
        return {"collision": None}
    return {"collision": {"scene": barrier.scene.source if barrier.scene else None, "srdf": barrier.srdf,
                          "clearance": barrier.clearance, "pairs": [list(p) for p in barrier.pairs]}}

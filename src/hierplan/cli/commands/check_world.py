"""``hierplan check-world WORLD.yaml``: validate a world file and print a summary."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from hierplan.cli import EXIT_INVALID, EXIT_OK
from hierplan.world import BUNDLED_WORLDS, WorldError, load_world


def register(sub: Any) -> None:
    """Add the ``check-world`` subcommand."""
    p: argparse.ArgumentParser = sub.add_parser(
        "check-world",
        help="validate a world file and print a summary",
        description=(
            "Validate a world file (YAML, SI units) and print a summary. Exit 0 when valid, "
            "2 with a message naming the key and the fault otherwise. Bundled worlds: "
            + ", ".join(BUNDLED_WORLDS)
            + " (give the name instead of a path)."
        ),
    )
    p.add_argument("world", help="world file, or the name of a bundled world")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Validate ``args.world``; print a summary or the error."""
    try:
        world = load_world(args.world)
    except WorldError as exc:
        print(f"invalid world: {exc}", file=sys.stderr)
        return EXIT_INVALID
    problems = world.collisions()
    r = world.robot
    print(f"world {world.name!r}: field {world.width:.4f} m x {world.height:.4f} m")
    print(
        f"  robot: radius {r.radius} m, wheel radius {r.wheel_radius} m, "
        f"wheel separation {r.wheel_separation} m, wheel speed [{r.min_wheel_speed}, "
        f"{r.max_wheel_speed}] m/s"
    )
    sx, sy, sth = world.start
    print(f"  start: ({sx}, {sy}) heading {sth} rad; goal: ({world.goal[0]}, {world.goal[1]})")
    area = sum(p.area for p in world.outlines)
    concave = sum(not o.convex for o in world.outlines)
    print(
        f"  obstacles: {len(world.outlines)} polygons ({concave} non-convex; "
        f"{len(world.obstacles)} convex pieces) covering {area:.4f} m^2"
    )
    if world.motions:
        kinds: dict[str, int] = {}
        for m in world.motions:
            if m.motion is not None:
                name = next(iter(m.motion.to_dict()))  # the world file's key
                kinds[name] = kinds.get(name, 0) + 1
        later = sum(m.appear_at > 0 for m in world.motions)
        moving = ", ".join(f"{n} {k}" for k, n in sorted(kinds.items())) or "none"
        print(f"  moving obstacles: {moving}; {later} appearing after t = 0")
    if world.unknown is not None:
        u = world.unknown
        print(
            f"  unknown-map scenario: {u.grid_cells[0]} x {u.grid_cells[1]} grid, "
            f"sensor horizon {u.sensor_horizon} cells"
        )
    if problems:
        for msg in problems:
            print(f"invalid world: {msg}", file=sys.stderr)
        return EXIT_INVALID
    print("  ok")
    return EXIT_OK

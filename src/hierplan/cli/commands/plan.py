"""``hierplan plan WORLD.yaml``: run the known-map global planner and print or write the plan."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from hierplan.cli import EXIT_INVALID, EXIT_NO_ANSWER, EXIT_OK
from hierplan.planning import METHODS, STATUS_OK, STATUS_UNREACHABLE, GlobalPlan, plan_known
from hierplan.world import BUNDLED_WORLDS, WorldError, load_world

__all__ = ["exit_code", "register", "run"]


def register(sub: Any) -> None:
    """Add the ``plan`` subcommand."""
    p: argparse.ArgumentParser = sub.add_parser(
        "plan",
        help="plan a global path and convex feasible sets on a known map",
        description=(
            "Grow the obstacles by the robot disc, triangulate the free space, search a channel "
            "(funnel: triangulation A* + string pulling; centroid: the paper's centroid A*) and "
            "build overlapping convex feasible sets (Algorithm A). Prints a summary; --json "
            "writes the plan as JSON ('-' for stdout). Exit 0 ok, 1 unreachable, 2 invalid "
            "world. Bundled worlds: " + ", ".join(BUNDLED_WORLDS) + "."
        ),
    )
    p.add_argument("world", help="world file, or the name of a bundled world")
    p.add_argument("--method", choices=METHODS, default="funnel", help="channel search")
    p.add_argument("--json", metavar="OUT", help="write the plan as JSON to OUT ('-': stdout)")
    p.set_defaults(func=run)


def exit_code(plan: GlobalPlan) -> int:
    """0 for ok, 1 for unreachable, 2 for an invalid world."""
    if plan.status == STATUS_OK:
        return EXIT_OK
    return EXIT_NO_ANSWER if plan.status == STATUS_UNREACHABLE else EXIT_INVALID


def run(args: argparse.Namespace) -> int:
    """Plan on ``args.world``; report and return the exit code."""
    try:
        world = load_world(args.world)
    except WorldError as exc:
        print(f"invalid world: {exc}", file=sys.stderr)
        return EXIT_INVALID
    plan = plan_known(world, method=args.method)
    if args.json == "-":
        print(plan.to_json(indent=1))
    elif args.json:
        out = Path(args.json)
        try:
            out.parent.mkdir(parents=True, exist_ok=True)
            out.write_text(plan.to_json(indent=1) + "\n", encoding="utf-8")
        except OSError as exc:
            print(f"cannot write {out}: {exc}", file=sys.stderr)
            return EXIT_INVALID
    if plan.status != STATUS_OK:
        print(f"{plan.status}: {plan.message}", file=sys.stderr)
        return exit_code(plan)
    if args.json != "-":
        t = plan.timing_ms
        print(
            f"world {world.name!r}, method {plan.method}: path {plan.path_length:.4f} m through "
            f"{len(plan.waypoints)} waypoints, {len(plan.feasible_sets)} feasible sets, "
            f"{len(plan.channel)} channel triangles"
        )
        print(
            f"  time: cspace {t['cspace']:.2f} ms, triangulation {t['triangulation']:.2f} ms, "
            f"search {t['search']:.2f} ms, feasible sets {t['feasible_sets']:.2f} ms, "
            f"total {t['total']:.2f} ms"
        )
    return EXIT_OK

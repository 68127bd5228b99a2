"""``hierplan explore (WORLD.yaml|MAP.map)``: traverse unknown terrain with a sensor horizon."""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path
from typing import Any

from hierplan.cli import EXIT_INVALID, EXIT_NO_ANSWER, EXIT_OK
from hierplan.grid import (
    ALGORITHMS,
    BACKENDS,
    HEURISTICS,
    REPLAN_POLICIES,
    GridError,
    GridFrame,
    OccupancyGrid,
    explore,
    grid_from_world,
    read_map,
)
from hierplan.world import WorldError, load_world


def register(sub: Any) -> None:
    """Add the ``explore`` subcommand."""
    p: argparse.ArgumentParser = sub.add_parser(
        "explore",
        help="drive through unknown terrain: sense a square horizon, step, replan",
        description=(
            "The robot starts knowing nothing (unknown cells are assumed free), senses every "
            "cell within the square sensor horizon, moves one cell along its plan and replans "
            "by --replan: 'invalidated' (default) searches again only when a newly sensed "
            "obstacle breaks the rest of the plan, a cell turns free or the robot leaves the "
            "plan; 'changed' after every change to the sensed map; 'every' after every step. The input is a world file (or bundled world name), "
            "rasterised on world.unknown.grid_cells (default 50 x 50) with obstacles grown by "
            "the robot radius, or a Moving AI .map. --start/--goal are metres in frame map for "
            "a world (default: the world's start and goal) and cell column/row for a .map "
            "((0, 0) upper-left; required). A world's start and goal must be clear of the "
            "obstacles grown by the robot radius; their own cells then count as free. Exit 0 when the goal is reached, 1 when it is "
            "unreachable, 2 on invalid input."
        ),
    )
    p.add_argument("input", help="world YAML file, bundled world name, or Moving AI .map")
    p.add_argument(
        "--start",
        type=float,
        nargs=2,
        metavar=("X", "Y"),
        default=None,
        help="start: metres for a world (default: the world's), cell column/row for a .map",
    )
    p.add_argument(
        "--goal",
        type=float,
        nargs=2,
        metavar=("X", "Y"),
        default=None,
        help="goal: metres for a world (default: the world's), cell column/row for a .map",
    )
    p.add_argument(
        "--sensor-horizon",
        type=int,
        default=None,
        metavar="K",
        help="half-side of the sensed square (cells); default world.unknown.sensor_horizon or 10",
    )
    p.add_argument("--connectivity", type=int, choices=(4, 8), default=8, help="grid moves")
    p.add_argument(
        "--algorithm",
        choices=ALGORITHMS,
        default="dstar-lite",
        help="replanner (astar searches from scratch at every replan)",
    )
    p.add_argument(
        "--heuristic",
        choices=HEURISTICS,
        default=None,
        help="search heuristic (default octile for 8-connectivity, manhattan for 4; the "
        "paper's is euclidean); manhattan only with --connectivity 4",
    )
    p.add_argument(
        "--replan",
        choices=REPLAN_POLICIES,
        default="invalidated",
        help="when to search again (default: only when the plan is invalidated)",
    )
    p.add_argument(
        "--backend",
        choices=BACKENDS,
        default="auto",
        help="native C kernels, pure Python, or auto (native when the library is built)",
    )
    p.add_argument("--json", type=Path, default=None, metavar="OUT", help="write results here")
    p.add_argument("--figure", type=Path, default=None, metavar="PNG", help="draw the traverse")
    p.set_defaults(func=run)


def _cell_arg(v: list[float] | None, label: str) -> tuple[int, int]:
    if v is None:
        raise GridError(f"--{label} X Y is required for a .map (cell column and row)")
    if any(c != int(c) for c in v):
        raise GridError(f"--{label} for a .map must be integer cells, got {v[0]} {v[1]}")
    return (int(v[0]), int(v[1]))


def run(args: argparse.Namespace) -> int:
    """Run the traverse; print a summary, optionally write JSON and a figure."""
    frame: GridFrame | None = None
    obstacles: tuple[Any, ...] = ()
    try:
        if str(args.input).endswith(".map"):
            truth = read_map(args.input)
            start = _cell_arg(args.start, "start")
            goal = _cell_arg(args.goal, "goal")
            horizon = 10 if args.sensor_horizon is None else args.sensor_horizon
        else:
            world = load_world(args.input)
            truth, frame = grid_from_world(world)
            obstacles = world.obstacles
            sp = world.start[:2] if args.start is None else args.start
            gp = world.goal if args.goal is None else args.goal
            start = frame.cell_of(sp)
            goal = frame.cell_of(gp)
            probe = dataclasses.replace(world, start=(sp[0], sp[1], 0.0), goal=(gp[0], gp[1]))
            problems = probe.collisions()
            if problems:
                raise GridError("; ".join(problems))
            # The poses are clear of the exact obstacles, so their own cells are passable even
            # where the conservative raster blocks them (as in the "unknown" planner).
            blocked = truth.blocked.copy()
            for cx, cy in (start, goal):
                blocked[cy, cx] = False
            truth = OccupancyGrid(blocked)
            default_k = world.unknown.sensor_horizon if world.unknown is not None else 10
            horizon = default_k if args.sensor_horizon is None else args.sensor_horizon
        result = explore(
            truth,
            start,
            goal,
            sensor_horizon=horizon,
            connectivity=args.connectivity,
            algorithm=args.algorithm,
            heuristic=args.heuristic,
            backend=args.backend,
            replan=args.replan,
        )
    except (GridError, WorldError) as exc:
        print(f"hierplan explore: error: {exc}", file=sys.stderr)
        return EXIT_INVALID
    path_out: list[list[float]]
    if frame is not None:
        path_out = [list(frame.center(c)) for c in result.path]
        length_m = result.length * frame.cell_size[0]
    else:
        path_out = [[float(c[0]), float(c[1])] for c in result.path]
        length_m = None
    out = {
        "input": str(args.input),
        "status": result.status,
        "algorithm": result.algorithm,
        "backend": result.backend,
        "connectivity": result.connectivity,
        "sensor_horizon": result.sensor_horizon,
        "units": "m" if frame is not None else "cells",
        "start_cell": list(start),
        "goal_cell": list(goal),
        "path": path_out,
        "path_cells": [list(c) for c in result.path],
        "length_cells": result.length,
        "replan_policy": args.replan,
        "heuristic": args.heuristic or ("octile" if args.connectivity == 8 else "manhattan"),
        "replans": result.replans,
        "expansions": result.expansions,
        "time_ms": result.time_ms,
    }
    if length_m is not None and frame is not None and frame.cell_size[0] == frame.cell_size[1]:
        out["length_m"] = length_m
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(out, indent=1) + "\n", encoding="utf-8")
    if args.figure is not None:
        from hierplan.grid.plot import plot_exploration

        plot_exploration(result, truth, args.figure, frame=frame, obstacles=obstacles)
    print(
        f"{result.algorithm} ({result.backend}, {result.connectivity}-connected, horizon {result.sensor_horizon}): "
        f"{result.status} after {len(result.path) - 1} steps, {result.replans} replans, "
        f"{result.expansions} expansions, {result.time_ms:.1f} ms planning"
    )
    return EXIT_OK if result.status == "reached" else EXIT_NO_ANSWER

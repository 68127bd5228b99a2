"""``hierplan simulate``: one world through the lockstep whole-stack simulator (no DDS)."""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
from pathlib import Path
from typing import Any

from hierplan.cli import EXIT_INVALID, EXIT_NO_ANSWER, EXIT_OK
from hierplan.world import World, WorldError, load_world


def register(sub: Any) -> None:
    """Add the ``simulate`` subcommand."""
    p: argparse.ArgumentParser = sub.add_parser(
        "simulate",
        help="lockstep whole-stack simulation of one world (camera, localiser, planners, robot)",
        description=(
            "Run the node graph's executives in one process on simulated time: camera (30 Hz; "
            "rendered and localised with --camera, else ground truth plus noise), global "
            "executive, follower (50 Hz commands) and the Qwerk emulator's physics. "
            "Deterministic for a given --seed. --json writes the schema of `hierplan "
            "trajectory --json` (status, reached_goal, samples, solve_ms, min_clearance) plus "
            "outcome and reason. Exit 0 at the goal, 1 for any other outcome, 2 for an invalid "
            "world or arguments."
        ),
    )
    p.add_argument("world", nargs="?", help="world file or bundled name (or use --random N)")
    p.add_argument("--random", type=int, metavar="N", help="a random world with N obstacles")
    p.add_argument("--seed", type=int, default=0, help="seed of the run (and of --random)")
    p.add_argument("--unknown", action="store_true", help="unknown-map scenario")
    p.add_argument("--camera", action="store_true", help="render and localise every frame")
    p.add_argument("--t-max", type=float, help="simulated-time limit, s")
    p.add_argument("--json", metavar="OUT", help="write the run as JSON to OUT")
    p.add_argument("--figure", metavar="PNG", help="write the path and wheel speeds to PNG")
    p.set_defaults(func=run)


def _world(args: argparse.Namespace) -> World:
    if args.random is not None:
        from hierplan.sim.worlds import random_world

        if args.world is not None:
            raise WorldError("give a world or --random N, not both")
        if args.random < 0:
            raise WorldError(f"--random must be >= 0, got {args.random}")
        return random_world(args.random, args.seed)
    if args.world is None:
        raise WorldError("give a world file, a bundled world name, or --random N")
    return load_world(args.world)


def _write_atomic(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _finite(x: Any) -> Any:
    """``x`` with every NaN or infinite float replaced by None (strict JSON)."""
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_finite(v) for v in x]
    return x


def run(args: argparse.Namespace) -> int:
    """Simulate, write the outputs; return the exit code."""
    from hierplan.errors import HierplanError

    if args.t_max is not None and not (math.isfinite(args.t_max) and args.t_max > 0):
        print(f"invalid --t-max: must be a positive number of seconds, got {args.t_max}",
              file=sys.stderr)  # fmt: skip
        return EXIT_INVALID
    try:
        world = _world(args)
    except (WorldError, HierplanError) as exc:
        print(f"invalid world: {exc}", file=sys.stderr)
        return EXIT_INVALID
    problems = world.collisions()
    if problems:
        print("invalid world: " + "; ".join(problems), file=sys.stderr)
        return EXIT_INVALID
    from hierplan.sim.lockstep import SimConfig, simulate_world

    cfg = SimConfig(unknown=args.unknown, seed=args.seed, camera=args.camera, t_max=args.t_max)
    res = simulate_world(world, cfg)
    record = res.to_record()
    if args.json:
        _write_atomic(Path(args.json), json.dumps(_finite(record), indent=1, allow_nan=False))
    if args.figure:
        from hierplan.cli.commands.trajectory import write_figure

        Path(args.figure).parent.mkdir(parents=True, exist_ok=True)
        write_figure(args.figure, world, {**record, "status": res.outcome})
    ms = sorted(res.solve_ms) or [math.nan]
    p50, p99 = ms[len(ms) // 2], ms[min(len(ms) - 1, int(0.99 * len(ms)))]
    print(
        f"{res.outcome}: {res.reason or 'goal reached'}; {res.sim_time:.1f} s simulated in "
        f"{res.wall_time:.1f} s ({res.sim_time / max(res.wall_time, 1e-9):.1f}x real time), "
        f"{len(res.solve_ms)} solves (p50 {p50:.1f} ms, p99 {p99:.1f} ms), {res.replans} plans, "
        f"min clearance {res.min_clearance:.3f} m, {res.wheel_violations} wheel commands out "
        f"of bounds, {res.filter_interventions} changed by the safety filter"
    )
    return EXIT_OK if res.reached_goal else EXIT_NO_ANSWER

"""``hierplan trajectory WORLD.yaml``: the offline closed loop of the mid-level planner.

Runs the known-map global plan, the receding-horizon planner and the robot integrated with the
TeRK model (Eqs. 6-8), without ROS; writes the JSON record and the paper's Fig. 14.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from hierplan.cli import EXIT_INVALID, EXIT_NO_ANSWER, EXIT_OK
from hierplan.trajectory import ClosedLoopResult, RHCConfig, min_clearance, simulate
from hierplan.trajectory.ocp import SOLVERS, OCPConfig
from hierplan.world import World, WorldError, load_world


def register(sub: Any) -> None:
    """Add the ``trajectory`` subcommand."""
    p: argparse.ArgumentParser = sub.add_parser(
        "trajectory",
        help="offline closed loop: global plan + receding-horizon B-spline planner + TeRK model",
        description=(
            "Plan the known map (funnel method), then run the receding-horizon planner against "
            "the TeRK model integrated exactly (no ROS). Prints a summary; --json writes "
            '{"status", "reached_goal", "samples", "solve_ms", "feasible_sets", "waypoints"} '
            "(samples at most 0.05 s apart), --figure the path over the map and the wheel "
            "speeds against their limits (paper Fig. 14). Exit 0 when the goal is reached, "
            "1 when the goal is unreachable or the run failed, 2 for an invalid world."
        ),
    )
    p.add_argument("world", help="world file, or the name of a bundled world")
    p.add_argument("--horizon", type=float, default=4.0, help="horizon T in seconds (default 4)")
    p.add_argument(
        "--period", type=float, default=0.1, help="re-planning period dT in seconds (default 0.1)"
    )
    p.add_argument(
        "--solver",
        choices=SOLVERS,
        default=OCPConfig().solver,
        help="NLP solver of every step (a failed sqpmethod solve falls back to IPOPT)",
    )
    p.add_argument("--json", metavar="OUT", help="write the run as JSON to OUT")
    p.add_argument("--figure", metavar="PNG", help="write the Fig. 14-style figure to PNG")
    p.set_defaults(func=run)


def _record(
    status: str, world: World | None, res: ClosedLoopResult | None, plan: Any
) -> dict[str, Any]:
    out: dict[str, Any] = {
        "status": status,
        "reached_goal": bool(res is not None and res.reached_goal),
        "samples": [],
        "solve_ms": [],
        "feasible_sets": [],
        "waypoints": [],
    }
    if plan is not None:
        out["feasible_sets"] = [s.vertices.round(6).tolist() for s in plan.feasible_sets]
        out["waypoints"] = plan.waypoints.round(6).tolist()
        out["message"] = plan.message
    if res is not None:
        out["samples"] = [s.to_json() for s in res.samples]
        out["solve_ms"] = [round(v, 4) for v in res.solve_ms]
        out["message"] = res.message
        if world is not None and res.samples:
            out["min_clearance"] = min_clearance(world, [(s.x, s.y) for s in res.samples])
    return out


def write_figure(path: str, world: World, record: dict[str, Any]) -> None:
    """The path over the map and the sets (left), both wheel speeds with their limits (right)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Polygon as Patch

    fig, (ax, aw) = plt.subplots(1, 2, figsize=(13, 4.8), gridspec_kw={"width_ratios": [1.4, 1]})
    for s in record["feasible_sets"]:
        ax.add_patch(Patch(s, closed=True, fc=(0.3, 0.6, 1.0, 0.15), ec=(0.2, 0.4, 0.9, 0.6)))
    for poly in world.outlines:
        ax.add_patch(Patch(poly.vertices.tolist(), closed=True, fc="0.35", ec="k"))
    if record["waypoints"]:
        wx, wy = zip(*record["waypoints"], strict=True)
        ax.plot(wx, wy, "o--", color="tab:orange", ms=4, lw=0.8, label="global waypoints")
    smp = record["samples"]
    if smp:
        ax.plot(
            [s["x"] for s in smp],
            [s["y"] for s in smp],
            "-",
            color="tab:red",
            lw=1.6,
            label="robot (closed loop)",
        )
    ax.plot(*world.start[:2], "g^", ms=9, label="start")
    ax.plot(*world.goal, "r*", ms=12, label="goal")
    ax.set_xlim(0, world.width)
    ax.set_ylim(0, world.height)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"{world.name}: status {record['status']}")
    ax.legend(loc="lower right", fontsize=7)
    if smp:
        t = [s["t"] for s in smp]
        aw.plot(t, [s["u_left"] for s in smp], label="u_left")
        aw.plot(t, [s["u_right"] for s in smp], label="u_right")
    r = world.robot
    for lim in (r.min_wheel_speed, r.max_wheel_speed):
        aw.axhline(lim, color="k", ls="--", lw=0.8)
    aw.set_xlabel("t [s]")
    aw.set_ylabel("wheel rim speed [m/s]")
    aw.set_title("wheel speeds and limits")
    aw.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run(args: argparse.Namespace) -> int:
    """Plan, run the closed loop, write the outputs; return the exit code."""
    from hierplan.planning import plan_known

    for name in ("horizon", "period"):
        v = getattr(args, name)
        if not (math.isfinite(v) and v > 0):
            print(
                f"invalid --{name}: must be a positive number of seconds, got {v}", file=sys.stderr
            )
            return EXIT_INVALID
    if args.period >= args.horizon:
        print("invalid --period: must be shorter than --horizon", file=sys.stderr)
        return EXIT_INVALID
    world: World | None = None
    plan: Any = None
    res: ClosedLoopResult | None = None
    try:
        world = load_world(args.world)
    except WorldError as exc:
        print(f"invalid world: {exc}", file=sys.stderr)
        status = "invalid_world"
    else:
        plan = plan_known(world, method="funnel")
        status = plan.status
        if status == "ok":
            cfg = RHCConfig(
                period=args.period, ocp=OCPConfig(horizon=args.horizon, solver=args.solver)
            )
            res = simulate(world, plan.feasible_sets, plan.waypoints, cfg)
            status = "ok" if res.reached_goal else "failed"
        else:
            print(f"{status}: {plan.message}", file=sys.stderr)
    record = _record(status, world, res, plan)
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(record, indent=1), encoding="utf-8")
    if args.figure and world is not None:
        Path(args.figure).parent.mkdir(parents=True, exist_ok=True)
        write_figure(args.figure, world, record)
    if res is not None:
        ms = sorted(res.solve_ms) or [math.nan]
        p50 = ms[len(ms) // 2]
        p99 = ms[min(len(ms) - 1, int(0.99 * len(ms)))]
        print(
            f"{status}: {res.message}; {res.samples[-1].t:.1f} s simulated, "
            f"{len(res.solve_ms)} solves (p50 {p50:.1f} ms, p99 {p99:.1f} ms), "
            f"{res.failures} failed solves, min clearance {record.get('min_clearance', math.nan):.3f} m"
        )
    if status == "ok":
        return EXIT_OK
    if status == "invalid_world":
        return EXIT_INVALID
    return EXIT_NO_ANSWER

"""``hierplan demo [--unknown] [--time-scale K] [--timeout S] [--out DIR]``: the closed loop.

Starts the graph with the process manager, records every topic into ``DIR/bag`` (MCAP),
publishes the goal, shows progress, and stops when the rhc_planner reports GOAL_REACHED, on a
collision, on a node's death (with ``--respawn``: one the supervisor gave up on; each death and
restart is printed and listed in ``summary.json``), on timeout or Ctrl-C. Then writes ``DIR/world.yaml``,
``DIR/summary.json``, ``DIR/map.png`` and ``DIR/wheel_speeds.png`` and prints a summary. Each
node's output is in ``DIR/logs/<node>.log``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import shutil
import signal
import sys
import time
from pathlib import Path
from typing import Any

import yaml

from hierplan.cli import EXIT_INVALID, EXIT_NO_ANSWER, EXIT_OK
from hierplan.cli.commands.up import add_graph_arguments, parse_params, respawn_policy
from hierplan.errors import HierplanError
from hierplan.runtime.env import workspace_root
from hierplan.runtime.errors import ExecutableMissingError, GraphError
from hierplan.runtime.graph import GraphConfig, resolve_world, scenario_graph
from hierplan.runtime.procman import NodeExit, ProcessManager, missing_executables
from hierplan.world import world_to_dict

#: Files and folders the demo (re)writes in its output directory; nothing else is touched.
OUTPUTS = ("bag", "logs", "world.yaml", "summary.json", "map.png", "wheel_speeds.png")


def register(sub: Any) -> None:
    """Add the ``demo`` subcommand."""
    p: argparse.ArgumentParser = sub.add_parser(
        "demo",
        help="run the closed loop to the goal, record it, write summary and figures",
        description=(
            "Run the paper's experiment end to end over DDS: start the node graph (as 'up'), "
            "record every topic into OUT/bag (rosbag2, MCAP), publish the world's goal, show "
            "progress (simulated time, distance to goal, node status), and stop on GOAL_REACHED "
            "from rhc_planner, a collision, a dead node (with --respawn: one the supervisor "
            "gave up on), --timeout or Ctrl-C. Then write "
            "OUT/world.yaml, OUT/summary.json, OUT/map.png and OUT/wheel_speeds.png. Exit 0 when "
            "the goal was reached, 1 when not, 2 on invalid input or an unbuilt workspace."
        ),
    )
    add_graph_arguments(p)
    p.add_argument(
        "--timeout",
        type=float,
        default=300.0,
        metavar="S",
        help="give up after S seconds of wall time (default 300)",
    )
    p.add_argument("--out", type=Path, help="output directory (default out/demo/ in the checkout)")
    p.add_argument(
        "--stall",
        type=float,
        default=45.0,
        metavar="S",
        help="give up when the robot got no 2 cm closer to the goal for S wall seconds "
        "(default 45; 0: never)",
    )
    p.add_argument(
        "--startup-timeout",
        type=float,
        default=180.0,
        metavar="S",
        help="give up when rhc_planner has not produced its first trajectory after S wall "
        "seconds (default 180); --stall counts only from that first trajectory",
    )
    p.add_argument(
        "--image-rate",
        type=float,
        default=5.0,
        metavar="HZ",
        help="record at most HZ camera frames per wall second (default 5; 0: every frame)",
    )
    p.add_argument(
        "--verbose", action="store_true", help="also forward every node's log lines to stdout"
    )
    p.add_argument(
        "--progress-period", type=float, default=2.0, metavar="S", help=argparse.SUPPRESS
    )
    p.set_defaults(func=run)


def _clear_outputs(out: Path) -> None:
    for name in OUTPUTS:
        target = out / name
        if target.is_dir():
            shutil.rmtree(target)
        elif target.exists():
            target.unlink()


def _status_line(mon: Any) -> str:
    parts = []
    for node in ("rhc_planner", "global_planner", "localiser", "safety_filter", "terk_bridge"):
        st = next((v for k, v in mon.statuses.items() if k.endswith(node)), None)
        if st is not None:
            from hierplan.runtime.report import STATUS_NAMES

            parts.append(f"{node} {STATUS_NAMES.get(st.code, st.code)}")
    return ", ".join(parts) or "no status yet"


def _blame(mon: Any) -> str:
    """The statuses that explain a stuck run: every node not reporting OK, by name."""
    from hierplan.runtime.report import STATUS_NAMES

    bad = [
        f"{node} {STATUS_NAMES.get(st.code, st.code)}: {st.message}"
        for node, st in sorted(mon.statuses.items())
        if st.code != 0
    ]
    return "; ".join(bad) or "every node reports OK"


def run(args: argparse.Namespace) -> int:
    """Run the demo; see the module docstring."""
    if not args.timeout > 0:
        print(f"hierplan demo: --timeout must be > 0, got {args.timeout}", file=sys.stderr)
        return EXIT_INVALID
    if not args.startup_timeout > 0:
        print(
            f"hierplan demo: --startup-timeout must be > 0, got {args.startup_timeout}",
            file=sys.stderr,
        )
        return EXIT_INVALID
    if not args.stall >= 0:
        print(f"hierplan demo: --stall must be >= 0, got {args.stall}", file=sys.stderr)
        return EXIT_INVALID
    try:
        world_arg, world = resolve_world(args.world, args.unknown)
        cfg = GraphConfig(
            args.world,
            args.unknown,
            args.time_scale,
            params=parse_params(args.param),
            safety_margin=args.safety_margin,
            safety_filter=args.safety_filter,
        )
        specs = scenario_graph(cfg)
    except GraphError as exc:
        print(f"hierplan demo: {exc}", file=sys.stderr)
        return EXIT_INVALID
    missing = missing_executables(specs)
    if missing:
        print(f"hierplan demo: {ExecutableMissingError(missing)}", file=sys.stderr)
        return EXIT_INVALID
    out: Path = args.out if args.out is not None else workspace_root() / "out" / "demo"
    out.mkdir(parents=True, exist_ok=True)
    _clear_outputs(out)
    (out / "world.yaml").write_text(yaml.safe_dump(world_to_dict(world), sort_keys=False))

    from hierplan.bag.io import BagWriter
    from hierplan.ros.bag import ros_session
    from hierplan.ros.demo import DemoMonitor

    scenario = "unknown" if args.unknown else "known"
    print(
        f"demo: world {world.name} ({scenario} map), time scale {args.time_scale:g}, output {out}",
        flush=True,
    )
    writer = BagWriter(out / "bag")
    pm = ProcessManager(
        log_dir=out / "logs",
        sink=sys.stdout if args.verbose else None,
        respawn=respawn_policy() if args.respawn else None,
    )
    shown = 0  # supervision events printed so far
    restore = pm.install_signal_handlers()
    outcome = "interrupted"
    died: NodeExit | None = None
    wall0 = time.monotonic()
    try:
        with ros_session("hierplan_demo") as ses:
            mon = DemoMonitor(ses, writer, world, image_rate=args.image_rate)
            pm.start_all(specs)
            pm.say(f"started {len(specs)} nodes; logs in {out / 'logs'}")
            next_report = time.monotonic()
            best = (float("inf"), time.monotonic())  # closest distance so far, when
            while True:
                ses.executor.spin_once(timeout_sec=0.05)
                dead = pm.supervise()
                if not args.verbose:  # with --verbose the manager already said it
                    for ev in pm.events[shown:]:
                        print(f"  respawn: {_event_line(ev)}", flush=True)
                shown = len(pm.events)
                if dead:
                    died = dead[0]
                    outcome = f"node {died.name} died"
                    break
                if mon.goal_reached_by is not None:
                    outcome = "goal reached"
                    break
                if mon.collision is not None:
                    outcome = f"collision ({mon.collision})"
                    break
                if pm.stop_requested:
                    outcome = "interrupted"
                    break
                elapsed = time.monotonic() - wall0
                if elapsed > args.timeout:
                    outcome = f"timeout after {args.timeout:g} s"
                    break
                if mon.engaged_at is None:
                    # Starting up: no stall clock yet (on a loaded machine imports, discovery
                    # and the solver warm-up take a while), only the start-up limit.
                    if elapsed > args.startup_timeout:
                        outcome = (
                            f"not ready: no trajectory from rhc_planner after "
                            f"{args.startup_timeout:g} s ({_blame(mon)})"
                        )
                        break
                    best = (float("inf"), time.monotonic())
                d_now = mon.distance_to_goal()
                if d_now is not None and d_now < best[0] - 0.02:
                    best = (d_now, time.monotonic())
                if args.stall > 0 and time.monotonic() - best[1] > args.stall:
                    outcome = (
                        f"stalled: no progress towards the goal for {args.stall:g} s "
                        f"({_blame(mon)})"
                    )
                    break
                if time.monotonic() >= next_report:
                    next_report += args.progress_period
                    d = mon.distance_to_goal()
                    t = mon.now()
                    print(
                        f"  wall {elapsed:6.1f} s  sim {'-' if t is None else f'{t:7.1f} s'}  "
                        f"to goal {'-' if d is None else f'{d:5.2f} m'}  {_status_line(mon)}",
                        flush=True,
                    )
            # Keep recording a moment so the final commands and statuses are in the bag.
            ses.spin_for(1.0)
            mon.close()
    finally:
        writer.close()
        pm.stop()
        restore()
    wall = time.monotonic() - wall0
    print(f"demo: {outcome} (wall {wall:.1f} s)", flush=True)
    if died is not None:
        print(died.describe(), file=sys.stderr)
        print(f"(full log: {out / 'logs' / (died.name + '.log')})", file=sys.stderr)

    from hierplan.runtime.report import load_run, plot_map, plot_wheels, summarise

    summary: dict[str, Any] = {
        "outcome": outcome,
        "scenario": scenario,
        "world_file": world_arg,
        "time_scale": args.time_scale,
        "wall_time_s": wall,
        "node_exit_codes": {e.name: e.returncode for e in pm.exits},
        "dead_node": None if died is None else {"name": died.name, "exit": died.returncode},
        "respawn": _respawn_summary(pm),
    }
    try:
        data = load_run(out / "bag")
        summary.update(summarise(data, world))
        plot_map(data, world, out / "map.png")
        plot_wheels(data, world, out / "wheel_speeds.png")
    except HierplanError as exc:
        summary["report_error"] = str(exc)
        print(f"demo: no summary from the bag: {exc}", file=sys.stderr)
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    _print_summary(summary, out)
    if outcome != "goal reached":
        for node, text in sorted(summary.get("last_status", {}).items()):
            print(f"  last status {node}: {text}")
    reached = bool(summary.get("goal_reached")) and outcome == "goal reached"
    return EXIT_OK if reached else EXIT_NO_ANSWER


def _event_line(ev: Any) -> str:
    """One supervision event in words."""
    if ev.action == "restarted":
        return f"restarted {ev.name} (pid {ev.pid})"
    if ev.returncode >= 0:
        how = f"exit code {ev.returncode}"
    else:
        try:
            how = f"killed by {signal.Signals(-ev.returncode).name}"
        except ValueError:
            how = f"killed by signal {-ev.returncode}"
    if ev.action == "restart":
        return f"{ev.name} died ({how}); restarting in {ev.delay:g} s ({ev.reason})"
    return f"{ev.name} died ({how}); giving up: {ev.reason}"


def _respawn_summary(pm: ProcessManager) -> dict[str, Any]:
    """``summary.json``'s supervision record: policy, every event, restarts per node."""
    restarts: dict[str, int] = {}
    for ev in pm.events:
        if ev.action == "restarted":
            restarts[ev.name] = restarts.get(ev.name, 0) + 1
    return {
        "enabled": pm.respawn is not None,
        "policy": None if pm.respawn is None else pm.respawn.describe(),
        "events": [dataclasses.asdict(ev) for ev in pm.events],
        "restarts": restarts,
        "gave_up": [ev.name for ev in pm.events if ev.action == "give_up"],
    }


def _fmt(value: Any, unit: str = "", scale: float = 1.0, digits: int = 3) -> str:
    if value is None:
        return "-"
    return f"{value * scale:.{digits}f}{unit}"


def _print_summary(s: dict[str, Any], out: Path) -> None:
    lims = s.get("wheel_speed_limits_mps", [None, None])
    lines = [
        f"  goal reached:        {s.get('goal_reached', False)} ({s['outcome']})",
        f"  time to goal:        {_fmt(s.get('time_to_goal_s'), ' s', digits=1)} (sim)",
        f"  path length:         {_fmt(s.get('path_length_m'), ' m', digits=2)} "
        f"(straight line {_fmt(s.get('straight_line_m'), ' m', digits=2)})",
        f"  min clearance:       {_fmt(s.get('min_clearance_m'), ' m')} "
        "(robot disc to nearest obstacle)",
        f"  max wheel command:   {_fmt(s.get('max_wheel_speed_cmd_mps'), ' m/s', digits=4)} "
        f"(limit {_fmt(lims[1], ' m/s', digits=4)}; "
        f"{s.get('wheel_commands_out_of_bounds', '-')} out of bounds)",
        f"  solve time p50/p99:  {_fmt(s.get('solve_time_p50_s'), ' ms', 1e3, 1)} / "
        f"{_fmt(s.get('solve_time_p99_s'), ' ms', 1e3, 1)} "
        f"over {s.get('trajectories', 0)} trajectories",
        f"  plans:               {s.get('plans', 0)} ({s.get('replans', 0)} replans)",
        f"  written:             {out}/{{world.yaml,bag,summary.json,map.png,wheel_speeds.png}}",
    ]
    print("\n".join(lines), flush=True)

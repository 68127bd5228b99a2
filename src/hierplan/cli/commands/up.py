"""``hierplan up [WORLD.yaml] [--unknown] [--time-scale K] [--respawn]``: run the node graph."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import yaml

from hierplan.cli import EXIT_INVALID, EXIT_NO_ANSWER, EXIT_OK
from hierplan.runtime.errors import ExecutableMissingError, GraphError
from hierplan.runtime.graph import GraphConfig, scenario_graph
from hierplan.runtime.procman import ProcessManager, missing_executables
from hierplan.runtime.supervise import RespawnPolicy

#: Nodes ``--respawn`` does not restart: the emulator is the simulated robot itself, and a new
#: one would put the robot back at the world's start under the running planners.
NOT_RESPAWNED = ("qwerk_emulator",)


def respawn_policy() -> RespawnPolicy:
    """A fresh supervision policy of ``--respawn``: 0.5 s doubling to 8 s, at most 5 restarts
    of a node within 60 s, never the emulator."""
    return RespawnPolicy(never=NOT_RESPAWNED)


def add_graph_arguments(p: argparse.ArgumentParser) -> None:
    """The options ``up`` and ``demo`` share."""
    p.add_argument(
        "world",
        nargs="?",
        help="world file or bundled name (default paper_known, or paper_unknown with --unknown)",
    )
    p.add_argument(
        "--unknown",
        action="store_true",
        help="the unknown-map scenario: the global planner replans on a grid with a sensor horizon",
    )
    p.add_argument(
        "--time-scale",
        type=float,
        default=1.0,
        metavar="K",
        help="run simulated time K times faster than the wall clock (default 1: real time)",
    )
    p.add_argument(
        "--safety-margin",
        type=float,
        default=None,
        metavar="M",
        help="plan for the robot radius + M metres (default 0.02)",
    )
    p.add_argument(
        "--safety-filter",
        action="store_true",
        help=(
            "run the safety_filter node between rhc_planner and terk_bridge (the bridge then "
            "takes wheel_speeds_safe); off by default"
        ),
    )
    p.add_argument(
        "-p",
        "--param",
        action="append",
        default=[],
        metavar="NODE.NAME=VALUE",
        help="set a node parameter (YAML value), e.g. rhc_planner.horizon=3.0; repeatable",
    )
    p.add_argument(
        "--respawn",
        action="store_true",
        help=(
            "restart a node that dies, with the same arguments, after a backoff: "
            f"{respawn_policy().explain()}. Beyond that it gives up and stops the graph. "
            "The robot stays stopped (the bridge's and the emulator's watchdogs) until the "
            "restarted chain commands it again"
        ),
    )


def parse_params(items: list[str]) -> dict[str, dict[str, Any]]:
    """``["node.name=value", ...]`` -> {node: {name: value}}; values parsed as YAML scalars.

    Raises :class:`GraphError` for an item without a node, a name or ``=``.
    """
    out: dict[str, dict[str, Any]] = {}
    for item in items:
        key, eq, text = item.partition("=")
        node, dot, name = key.partition(".")
        if not (eq and dot and node and name):
            raise GraphError(f"--param {item!r}: expected NODE.NAME=VALUE")
        try:
            value = yaml.safe_load(text) if text else ""
        except yaml.YAMLError as exc:
            raise GraphError(f"--param {item!r}: bad value: {exc}") from exc
        out.setdefault(node, {})[name] = value
    return out


def register(sub: Any) -> None:
    """Add the ``up`` subcommand."""
    p: argparse.ArgumentParser = sub.add_parser(
        "up",
        help="start the closed-loop node graph and forward its logs",
        description=(
            "Start qwerk_emulator, terk_bridge, sim_camera, localiser, global_planner and "
            "rhc_planner as separate processes (the colcon-installed executables), the emulator "
            "serving Ice on a free 127.0.0.1 port, and forward their output with [node] prefixes. "
            "Ctrl-C stops the planners first, then the bridge (MotorOff), then the emulator. A "
            "node that dies is reported with its exit code and last lines and the graph is "
            "stopped (exit 1) unless --keep-going; with --respawn it is restarted instead, and "
            "the graph is stopped only when the supervisor gives up on it."
        ),
    )
    add_graph_arguments(p)
    p.add_argument("--log-dir", type=Path, help="also write each node's output to DIR/<node>.log")
    p.add_argument(
        "--keep-going", action="store_true", help="report a dead node but keep the others running"
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the graph until Ctrl-C/SIGTERM (exit 0) or a node dies (exit 1; with --respawn,
    one the supervisor gave up on)."""
    try:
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
        print(f"hierplan up: {exc}", file=sys.stderr)
        return EXIT_INVALID
    missing = missing_executables(specs)
    if missing:
        print(f"hierplan up: {ExecutableMissingError(missing)}", file=sys.stderr)
        return EXIT_INVALID
    pm = ProcessManager(log_dir=args.log_dir, respawn=respawn_policy() if args.respawn else None)
    restore = pm.install_signal_handlers()
    code = EXIT_OK
    try:
        pm.start_all(specs)
        pm.say(f"started {len(specs)} nodes; Ctrl-C stops them")
        if pm.respawn is not None:
            pm.say(f"respawn on: a dead node is restarted after {pm.respawn.explain()}")
        while not pm.stop_requested:
            died = pm.wait()
            if died is None:
                break
            pm.say(died.describe())
            code = EXIT_NO_ANSWER
            if not args.keep_going:
                why = "the supervisor gave up on a node" if died.gave_up else "a node died"
                pm.say(f"stopping the graph because {why}")
                break
            if not pm.running():
                break
    finally:
        pm.say("stopping: planners, then terk_bridge (motors off), then qwerk_emulator")
        pm.stop()
        restore()
    return code

"""The closed-loop node graph of the paper's experiments (Sec. IV.D), as process specs.

sim_camera -> localiser -> global_planner -> rhc_planner -> [safety_filter] -> terk_bridge ->
(Ice on 127.0.0.1) -> qwerk_emulator -> ground_truth_pose -> sim_camera.

With ``GraphConfig.safety_filter`` (off by default: in the DDS graph it has not yet been shown
to stop a bad commander short of contact, see ``test/ros/test_safety_filter.py``) the ``safety_filter`` node sits between the
rhc_planner's ``wheel_speeds`` and the bridge, which is remapped to take ``wheel_speeds_safe``;
without it the bridge takes ``wheel_speeds`` directly.

:func:`scenario_graph` returns the :class:`~hierplan.runtime.procman.NodeSpec` list in start
order (the emulator first, so the bridge finds its Ice adapter) with stop groups that end the
planners first, then the bridge (whose shutdown sends MotorOff), then the emulator. With a time
scale K != 1 the emulator publishes ``/clock`` K times faster than the wall clock and every
other node runs with ``use_sim_time:=true``.
"""

from __future__ import annotations

import dataclasses
import math
import os
import socket
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hierplan.runtime.errors import GraphError
from hierplan.runtime.procman import NodeSpec, ros_node_spec
from hierplan.world import BUNDLED_WORLDS, SAFETY_MARGIN, World, WorldError, load_world

__all__ = [
    "DDS_ENV",
    "DDS_PROFILE",
    "DEFAULT_GRID",
    "FILTERED_COMMANDS",
    "FILTER_LATENCY",
    "FILTER_POSE_LAG",
    "NODE_PACKAGES",
    "OPTIONAL_NODES",
    "STOP_GROUPS",
    "GraphConfig",
    "free_port",
    "resolve_world",
    "scenario_graph",
    "scenario_params",
]

#: Node name -> (package, executable), in start order.
NODE_PACKAGES: dict[str, tuple[str, str]] = {
    "qwerk_emulator": ("hierplan_terk_bridge", "qwerk_emulator"),
    "terk_bridge": ("hierplan_terk_bridge", "terk_bridge"),
    "sim_camera": ("hierplan_vision", "sim_camera"),
    "localiser": ("hierplan_vision", "localiser"),
    "global_planner": ("hierplan_global", "global_planner"),
    "safety_filter": ("hierplan_terk_bridge", "safety_filter"),
    "rhc_planner": ("hierplan_mid", "rhc_planner"),
}

#: The nodes that run only when :attr:`GraphConfig.safety_filter` is on.
OPTIONAL_NODES = frozenset({"safety_filter"})
#: The bridge's remap onto the filter's output when the filter runs.
FILTERED_COMMANDS = {"wheel_speeds": "wheel_speeds_safe"}

#: s of wall time: the safety filter's bound on its command path (its output, as stamped by its
#: clock, to the emulated motors) and on how long before its stamp a camera pose shows the
#: robot; passed as the node's ``latency`` / ``pose_lag``, times the time scale when above 1.
FILTER_LATENCY = 0.1
FILTER_POSE_LAG = 0.04

#: Stop order: command producers first, the bridge next (MotorOff over Ice), the emulator last.
STOP_GROUPS: dict[str, int] = {
    "sim_camera": 0,
    "localiser": 0,
    "global_planner": 0,
    "rhc_planner": 0,
    "safety_filter": 0,
    "terk_bridge": 1,
    "qwerk_emulator": 2,
}


#: The Fast DDS profiles every node of the graph loads (unless the user's environment names a
#: file in ``FASTRTPS_DEFAULT_PROFILES_FILE``). A 5 s participant lease announced every 1 s: a
#: node killed with SIGKILL is forgotten with its publishers within about 5 s, not Fast DDS's
#: default 20 s; until then one-publisher rules (the bridge's one commander, the rhc_planner's
#: one global planner) count the dead process's publisher and refuse a restarted one. Dynamic
#: history memory for readers and writers: a huge message's payload is freed when it leaves
#: the history instead of staying reserved in every slot (rmw_fastrtps's default), which let
#: oversized images grow the localiser by hundreds of MB.
DDS_PROFILE = Path(__file__).with_name("fastdds_graph.xml")
DDS_PROFILE_VAR = "FASTRTPS_DEFAULT_PROFILES_FILE"
#: The environment that loads :data:`DDS_PROFILE` (the XML's memory policy needs the second).
DDS_ENV = {DDS_PROFILE_VAR: str(DDS_PROFILE), "RMW_FASTRTPS_USE_QOS_FROM_XML": "1"}


def free_port(host: str = "127.0.0.1") -> int:
    """A TCP port on ``host`` that is free right now (for the emulator's Ice adapter)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


def resolve_world(world: str | None, unknown: bool) -> tuple[str, World]:
    """The world argument the nodes get (a bundled name or an absolute path) and the loaded
    world. ``None`` means the bundled world of the scenario. Raises :class:`GraphError` for
    an invalid world, or an unknown scenario on a world without an ``unknown`` section."""
    if world is None:
        world = "paper_unknown" if unknown else "paper_known"
    arg = world if world in BUNDLED_WORLDS else str(Path(world).resolve())
    try:
        loaded = load_world(arg)
    except WorldError as exc:
        raise GraphError(f"invalid world {world!r}: {exc}") from exc
    problems = loaded.collisions()
    if problems:
        raise GraphError(f"invalid world {world!r}: " + "; ".join(problems))
    if unknown and loaded.unknown is None:
        raise GraphError(
            f"world {world!r} has no 'unknown' section (grid_cells, sensor_horizon); "
            "the unknown-map scenario needs one"
        )
    return arg, loaded


@dataclass(frozen=True)
class GraphConfig:
    """What varies between runs of the graph.

    ``world``: bundled name or path (``None``: the scenario's bundled world); ``unknown``: the
    unknown-map scenario (global planner in ``unknown`` mode); ``time_scale``: sim time / wall
    time; ``ice_port``: the emulator's port on 127.0.0.1 (``None``: a free one);
    ``params``: extra parameters per node name, overriding the defaults; ``safety_margin``
    (m): added to the robot radius the planners plan for (``None``: :data:`SAFETY_MARGIN`),
    room for localisation and tracking error; ``safety_filter``: run the ``safety_filter`` node
    between the rhc_planner and the bridge (the bridge then takes ``wheel_speeds_safe``).
    """

    world: str | None = None
    unknown: bool = False
    time_scale: float = 1.0
    ice_port: int | None = None
    params: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    safety_margin: float | None = None
    safety_filter: bool = False


#: The unknown-map grid when a world has no ``unknown`` section: the paper's 50 x 50 cells and a
#: sensor horizon of 10 cells.
DEFAULT_GRID = ((50, 50), 10)


def scenario_params(world: World, unknown: bool) -> dict[str, dict[str, Any]]:
    """The scenario's tuning of the planners, per node: one source for the node graph and the
    lockstep simulator (:mod:`hierplan.sim`), so both run the same controller.

    The paper's horizons: T = 4 s on the known map, 5 s on the unknown one. On the unknown map
    the grid is the world's ``unknown`` section (else :data:`DEFAULT_GRID`): cells of field
    width / grid columns. The grid planner's waypoints are cell centres and it replans in every
    new cell; the follower aiming at the next centre, a few cm ahead, would crawl, so straight
    runs collapse to their ends (half a cell) and the first target is at least 4 cells along
    the path. A pose gap of 0.5 s on a loaded machine stopped the robot mid-turn in a 0.4 m
    passage facing a wall it cannot turn from without reversing: the pose timeout is 1 s, and
    the robot brakes on a late pose only after 0.5 s.
    """
    if not unknown:
        return {"global_planner": {}, "rhc_planner": {"horizon": 4.0}}
    cells, sensed = DEFAULT_GRID
    if world.unknown is not None:
        cells, sensed = world.unknown.grid_cells, world.unknown.sensor_horizon
    cell = world.width / cells[0]
    return {
        "global_planner": {"grid_resolution": cell, "sensor_horizon": int(sensed)},
        "rhc_planner": {
            "horizon": 5.0,
            "waypoint_tolerance": 0.5 * cell,
            "waypoint_lookahead": 4.0 * cell,
            "pose_timeout": 1.0,
            "brake_after": 0.5,
        },
    }


def scenario_graph(cfg: GraphConfig, root: Path | None = None) -> list[NodeSpec]:
    """The node processes of the closed loop (six, seven with the safety filter), in start
    order.

    Raises :class:`GraphError` for an invalid world, time scale or node name in ``params``.
    """
    if not (math.isfinite(cfg.time_scale) and 0.01 <= cfg.time_scale <= 100.0):
        raise GraphError(f"time scale must be in [0.01, 100], got {cfg.time_scale}")
    unknown_nodes = set(cfg.params) - set(NODE_PACKAGES)
    if unknown_nodes:
        raise GraphError(f"parameters for unknown node(s): {', '.join(sorted(unknown_nodes))}")
    margin = SAFETY_MARGIN if cfg.safety_margin is None else cfg.safety_margin
    if not (math.isfinite(margin) and margin >= 0.0):
        raise GraphError(f"safety margin must be >= 0 m, got {margin}")
    world_arg, world = resolve_world(cfg.world, cfg.unknown)
    port = cfg.ice_port if cfg.ice_port is not None else free_port()
    sim = cfg.time_scale != 1.0
    r = world.robot
    params: dict[str, dict[str, Any]] = {
        "qwerk_emulator": {
            "world_file": world_arg,
            "host": "127.0.0.1",
            "port": port,
            "time_scale": float(cfg.time_scale),
            # Firmware watchdog on: 0.25 s of wall time (simulated time runs K times faster).
            "motor_timeout": 0.25 * max(1.0, float(cfg.time_scale)),
        },
        "terk_bridge": {
            "host": "127.0.0.1",
            "port": port,
            "wheel_radius": r.wheel_radius,
            "max_wheel_speed": r.max_wheel_speed,
            "min_wheel_speed": r.min_wheel_speed,
        },
        "sim_camera": {"world_file": world_arg},
        "localiser": {"world_file": world_arg},
        # The map comes from the camera (localiser's obstacles) as in the paper's experiments,
        # not from the world file; the planned disc is the robot grown by the safety margin,
        # so tracking and localisation errors do not put the real disc on an obstacle.
        "global_planner": {
            "mode": "unknown" if cfg.unknown else "known",
            "field_size": [float(world.width), float(world.height)],
            # The bare robot and the margin: the planner plans for their sum and leads a start
            # that tracking error carried into the margin back into the C-space.
            "robot_radius": float(r.radius),
            "safety_margin": float(margin),
        },
        "rhc_planner": {
            "wheel_separation": float(r.wheel_separation),
            "max_wheel_speed": float(r.max_wheel_speed),
            "min_wheel_speed": float(r.min_wheel_speed),
            "max_wheel_acceleration": float(r.max_wheel_acceleration),
        },
        # The bare robot: the filter keeps its own safety_distance (default inside the margin).
        "safety_filter": {
            "robot_radius": float(r.radius),
            "wheel_radius": float(r.wheel_radius),
            "wheel_separation": float(r.wheel_separation),
            "max_wheel_speed": float(r.max_wheel_speed),
            "min_wheel_speed": float(r.min_wheel_speed),
            "field_size": [float(world.width), float(world.height)],
        },
    }
    if cfg.time_scale > 1.0:
        # Faster than real time the machine has the same wall-clock budget: keep the wall rate
        # of the periodic work (camera frames, physics steps, wheel commands) at its real-time
        # value by lowering the rates in simulated Hz, within sane floors.
        k = cfg.time_scale
        params["sim_camera"]["rate"] = max(5.0, 30.0 / k)
        params["qwerk_emulator"]["rate"] = max(20.0, 100.0 / k)
        params["rhc_planner"]["command_rate"] = max(10.0, 50.0 / k)
        # Brake on a late pose only after three camera frames at the lowered rate.
        from hierplan.trajectory.follower import FollowerConfig  # lazy: casadi

        params["rhc_planner"]["brake_after"] = max(
            FollowerConfig().brake_after, 3.0 / params["sim_camera"]["rate"]
        )
        params["safety_filter"]["rate"] = max(10.0, 50.0 / k)
    # The filter's delay bounds are wall-clock delays (DDS, the bridge, Ice, the emulator's
    # step, the /clock the filter reads), so K times longer in simulated seconds.
    k_wall = max(1.0, float(cfg.time_scale))
    params["safety_filter"]["latency"] = FILTER_LATENCY * k_wall
    params["safety_filter"]["pose_lag"] = FILTER_POSE_LAG * k_wall
    for node, extra in scenario_params(world, cfg.unknown).items():
        params[node].update(extra)
    specs = []
    for name, (package, executable) in NODE_PACKAGES.items():
        if name in OPTIONAL_NODES and not cfg.safety_filter:
            continue
        p = params[name]
        if sim and name != "qwerk_emulator":
            # The emulator owns simulated time and publishes /clock; it keeps wall time itself.
            p["use_sim_time"] = True
        p.update(cfg.params.get(name, {}))
        remaps = FILTERED_COMMANDS if name == "terk_bridge" and cfg.safety_filter else None
        spec = ros_node_spec(
            name, package, executable, p, remaps, stop_group=STOP_GROUPS[name], root=root
        )
        if DDS_PROFILE_VAR not in os.environ:
            spec = dataclasses.replace(spec, env=dict(DDS_ENV))
        specs.append(spec)
    return specs

"""The closed loop end to end: ``hierplan demo`` drives the robot to the goal over DDS and Ice.

Each scenario runs the real demo (six node processes, the recorder, the goal publisher) with a
time scale above 1 so CI stays fast, then checks the recording itself, independently of the
demo's own summary: the ground truth never comes within the robot radius of an obstacle and
every wheel command is within the wheel-speed limits. The demo's output (bag, summary, every
node's log) lives under the graph fixture's log directory, so it is kept when a test fails.
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from hierplan.bag import open_bag
from hierplan.world import load_world
from test.core.bag.rosbag2_format import check_rosbag2_bag
from test.harness import Graph

pytestmark = [pytest.mark.ros, pytest.mark.slow]

#: Time scale of the known scenario, for CI speed (the graph keeps the wall-clock rates of
#: camera, physics and commands).
TIME_SCALE = 2.0
#: The unknown scenario runs in real time: at time scale 2 on a loaded 2-core machine the
#: rhc_planner's solves lag the faster simulated clock in its tight 90-degree turns, and the
#: tracking error then exceeds the 2 cm safety margin (seen once: the disc touched a corner).
UNKNOWN_TIME_SCALE = 1.0


def run_demo(graph: Graph, unknown: bool, time_scale: float, timeout: float) -> Path:
    out = graph.log_dir / ("demo-unknown" if unknown else "demo-known")
    argv = [sys.executable, "-m", "hierplan.cli", "demo", "--out", str(out)]
    argv += ["--time-scale", str(time_scale), "--timeout", str(timeout), "--stall", "20"]
    if unknown:
        argv.append("--unknown")
    proc = graph.start("demo", argv)
    deadline = time.monotonic() + timeout + 60.0
    while proc.running:
        assert time.monotonic() < deadline, "the demo did not end"
        time.sleep(0.2)
    assert proc.proc.returncode == 0, proc.log()[-6000:]
    return out


def check_run(out: Path, world_name: str) -> None:
    world = load_world(world_name)
    r = world.robot
    summary = json.loads((out / "summary.json").read_text())
    assert summary["goal_reached"] is True, summary
    assert summary["outcome"] == "goal reached"
    for name in ("map.png", "wheel_speeds.png", "world.yaml"):
        assert (out / name).stat().st_size > 0
    # The bag is what rosbag2 (Jazzy) reads: metadata v9, MCAP profile ros2, ros2msg schemas,
    # CDR messages, offered QoS as rosbag2 writes it (see test/core/bag/rosbag2_format.py).
    meta = check_rosbag2_bag(out / "bag")
    recorded = {t["topic_metadata"]["name"] for t in meta["topics_with_message_count"]}
    assert {"/image_raw", "/robot_pose", "/feasible_sets", "/wheel_speeds"} <= recorded
    gt: list[tuple[float, float]] = []
    wheels: list[tuple[float, float]] = []
    with open_bag(out / "bag") as bag:
        assert bag.storage == "mcap"
        for m in bag.messages(["/ground_truth_pose", "/wheel_speeds"]):
            msg = bag.decode(m)
            if m.topic == "/ground_truth_pose":
                gt.append((msg.pose.position.x, msg.pose.position.y))
            else:
                wheels.append((msg.left, msg.right))
    assert len(gt) > 100
    assert len(wheels) > 10
    # Never within the robot radius of an obstacle (the disc never touches one).
    worst = min(-poly.margin(p) for p in gt for poly in world.obstacles)
    assert worst > r.radius, f"ground truth came {worst:.4f} m from an obstacle (radius {r.radius})"
    # Every wheel command within bounds, and finite.
    w = np.array(wheels)
    assert np.all(np.isfinite(w))
    assert w.max() <= r.max_wheel_speed + 1e-9
    assert w.min() >= r.min_wheel_speed - 1e-9
    # And the robot really arrived.
    gx, gy = world.goal
    assert math.hypot(gt[-1][0] - gx, gt[-1][1] - gy) < 0.25


def test_known_scenario_reaches_the_goal(graph: Graph) -> None:
    out = run_demo(graph, unknown=False, time_scale=TIME_SCALE, timeout=120.0)
    check_run(out, "paper_known")


def test_unknown_scenario_reaches_the_goal(graph: Graph) -> None:
    # A real gate since the unknown planner's inflated feasible sets and its way back into
    # the configuration space (issue #8): before, 2 of 7 runs here reached the goal.
    out = run_demo(graph, unknown=True, time_scale=UNKNOWN_TIME_SCALE, timeout=300.0)
    check_run(out, "paper_unknown")

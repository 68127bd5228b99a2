"""Faults and hostile input on the real node graph (issue 14): a representative subset of the
fault suite (``bench/bench_faults.py`` runs all of it and measures the timings).

Every test waits for events on the ground truth and the statuses with generous deadlines and
asserts what happened, never how fast: the machine is shared.
"""

from __future__ import annotations

import signal
import time
from pathlib import Path

import numpy as np
import pytest

from hierplan.faults import field_clearance
from hierplan.ros.faults import FaultRig, rss_bytes, topic
from hierplan.ros.fuzz import fuzz, hostile
from hierplan.runtime.graph import DDS_ENV
from test.harness import Graph, Probe

pytestmark = pytest.mark.ros

STARTUP = 240.0  # s: imports, DDS discovery and the solver warm-up on a loaded machine
FUZZ_MESSAGES = 10_000
RSS_GROWTH = 50 * 2**20  # bytes: the most any node's memory may grow under hostile input


def clearance_after(rig: FaultRig, t_wall: float) -> float:
    a = rig.track()
    a = a[a[:, 0] >= rig.to_stamp(t_wall)]
    return float(field_clearance(rig.world, a[:, 1:3]).min())


PUBLISHER = """
import rclpy
from hierplan_msgs.msg import WheelSpeeds
from hierplan.ros.qos import COMMAND
rclpy.init()
node = rclpy.create_node("commander")
pub = node.create_publisher(WheelSpeeds, "wheel_speeds", COMMAND)
node.create_timer(0.1, lambda: pub.publish(WheelSpeeds()))
rclpy.spin(node)
"""


def test_a_node_killed_with_sigkill_is_forgotten_with_its_publishers_within_the_graphs_lease(
    graph: Graph, probe: Probe, tmp_path: Path
) -> None:
    """With the graph's DDS profile a dead commander stops counting as a publisher within
    about its 5 s lease (Fast DDS's default lease is 20 s), so a restarted one may drive."""
    import os

    script = tmp_path / "commander.py"
    script.write_text(PUBLISHER)
    proc = graph.python("commander", script, env={**os.environ, **DDS_ENV})
    probe.spin_until(lambda: probe.node.count_publishers("/wheel_speeds") == 1, 60.0, "it")
    proc.signal(signal.SIGKILL)
    probe.spin_until(
        lambda: probe.node.count_publishers("/wheel_speeds") == 0,
        15.0,
        "the killed publisher to be forgotten (well before the default 20 s lease)",
    )


@pytest.mark.slow
def test_kill_9_of_terk_bridge_brings_the_robot_to_rest_clear_of_obstacles(
    tmp_path: Path,
) -> None:
    with FaultRig(tmp_path) as rig:
        rig.wait(rig.moved, STARTUP, "the robot to start moving")
        time.sleep(2.0)
        t_kill = time.time()
        rig.signal("terk_bridge", signal.SIGKILL)
        rig.wait(lambda: rig.at_rest_for() > 3.0, 60.0, "the robot at rest for 3 s")
        rest = rig.track()[-1, 1:3]
        time.sleep(2.0)
        assert np.hypot(*(rig.track()[-1, 1:3] - rest)) < 0.005  # and it stays there
        assert clearance_after(rig, t_kill) > 0.0
        assert not rig.collided(t_kill)
        assert rig.commands_out_of_bounds() == 0


@pytest.mark.slow
def test_with_30_percent_camera_frame_loss_the_robot_still_reaches_the_goal(
    tmp_path: Path,
) -> None:
    with FaultRig(tmp_path, time_scale=2.0, params={"sim_camera": {"fault_seed": 3}}) as rig:
        rig.wait(rig.moved, STARTUP, "the robot to start moving")
        t_fault = time.time()
        rig.set_camera(drop_rate=0.3)
        rig.wait(
            lambda: rig.goal_reached(t_fault) or rig.collided(t_fault) or bool(rig.final_exits),
            240.0,
            "GOAL_REACHED with 30 % frame loss",
        )
        assert rig.goal_reached(t_fault), rig.status_since(t_fault)[-10:]
        assert not rig.collided()
        assert clearance_after(rig, t_fault) > 0.0
        assert rig.commands_out_of_bounds() == 0


@pytest.mark.slow
def test_a_foreign_wheel_speeds_publisher_never_drives_the_robot_and_it_then_reaches_the_goal(
    tmp_path: Path,
) -> None:
    """Full-speed commands from a second publisher while the graph drives: the safety filter
    (the bridge when it runs without one) stops the motors (one commander), so the robot comes
    to rest instead of following them; once the stranger is gone the graph drives on to the
    goal."""
    rng = np.random.default_rng(5)
    wheels = topic("wheel_speeds")
    with FaultRig(tmp_path, time_scale=2.0) as rig:
        rig.wait(rig.moved, STARTUP, "the robot to start moving")
        t0 = time.time()
        rig.publish(wheels, hostile("wheel_speeds", rig.world, rig.now_stamp(), rng, "wrong"))
        rig.wait(
            lambda: any(
                "2 publishers on wheel_speeds" in m[3] for m in rig.status_since(t0, "", (2,))
            ),
            60.0,
            "the safety filter's (or the bridge's) INVALID_INPUT (two publishers)",
        )
        # While the stranger keeps publishing, the robot comes to rest and stays there.
        deadline = time.monotonic() + 60.0
        rest_seen = 0.0
        while time.monotonic() < deadline and rest_seen < 3.0:
            rig.publish(wheels, hostile("wheel_speeds", rig.world, rig.now_stamp(), rng, "wrong"))
            rest_seen = rig.at_rest_for()
            time.sleep(0.05)
        assert rest_seen >= 3.0, "the robot kept moving while two publishers commanded it"
        t_rest = time.time()
        for _ in range(40):  # 2 s more of hostile commands: still nothing moves
            rig.publish(wheels, hostile("wheel_speeds", rig.world, rig.now_stamp(), rng, "wrong"))
            time.sleep(0.05)
        assert rig.at_rest_for() >= time.time() - t_rest
        rig.drop_publishers()
        rig.wait(
            lambda: rig.goal_reached(t0) or rig.collided(t0) or bool(rig.final_exits),
            240.0,
            "GOAL_REACHED after the foreign publisher left",
        )
        assert rig.goal_reached(t0)
        assert clearance_after(rig, t0) > 0.0
        assert rig.commands_out_of_bounds() == 0


@pytest.mark.slow
def test_ten_thousand_fuzzed_messages_crash_no_node_and_grow_no_node_by_50_mb(
    tmp_path: Path,
) -> None:
    rng = np.random.default_rng(2026)
    with FaultRig(tmp_path, time_scale=2.0) as rig:
        rig.wait(rig.moved, STARTUP, "the robot to start moving")
        pids = rig.node_pids()
        before = {n: rss_bytes(p) for n, p in pids.items()}
        for _ in range(FUZZ_MESSAGES):
            t, msg = fuzz(rig.world, rig.now_stamp(), rng)
            rig.publish(t, msg)
        rig.drop_publishers()
        time.sleep(3.0)
        after = {n: rss_bytes(p) for n, p in pids.items()}
        assert not [e.describe() for e in rig.pm.exits], "a node died under fuzz"
        assert rig.node_pids() == pids
        for name in pids:
            assert after[name] is not None, f"{name} is gone"
            assert before[name] is not None
            assert after[name] - before[name] <= RSS_GROWTH, (name, before[name], after[name])
        assert rig.commands_out_of_bounds() == 0

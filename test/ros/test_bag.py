"""record -> bag -> rosbags / rclpy -> replay, over real DDS with the hierplan CLI as processes."""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hierplan.bag import TopicQos, open_bag
from test.harness import Graph, NodeProcess, Probe
from test.ros.msg_samples import assert_same, samples

pytestmark = pytest.mark.ros

SENDER = Path(__file__).parent / "nodes" / "send_all_msgs.py"


def cli(graph: Graph, name: str, *args: str) -> NodeProcess:
    return graph.start(name, [sys.executable, "-m", "hierplan.cli", *args])


def wait_exit(proc: NodeProcess, probe: Probe | None, timeout: float) -> int:
    deadline = time.monotonic() + timeout
    while proc.running:
        assert time.monotonic() < deadline, f"{proc.name} did not finish:\n{proc.log()}"
        if probe is not None:
            probe.executor.spin_once(timeout_sec=0.05)
        else:
            time.sleep(0.05)
    return proc.proc.returncode


def assert_same_rosbags(expected: Any, actual: Any, path: str = "msg") -> None:
    """Compare an rclpy message with the object rosbags decoded, field by field."""
    if hasattr(expected, "get_fields_and_field_types"):
        assert type(actual).__name__.endswith(type(expected).__name__), path
        for field in expected.get_fields_and_field_types():
            assert_same_rosbags(getattr(expected, field), getattr(actual, field), f"{path}.{field}")
        return
    # Sequences and arrays element-wise; a numpy scalar (an element of a fixed-size array,
    # which has tolist too but no length) as the number it is.
    if isinstance(expected, list | tuple) or (
        hasattr(expected, "tolist") and getattr(expected, "ndim", 1) > 0
    ):
        exp, act = list(expected), list(actual)
        assert len(exp) == len(act), f"{path}: length {len(act)} != {len(exp)}"
        for i, (e, a) in enumerate(zip(exp, act, strict=True)):
            assert_same_rosbags(e, a, f"{path}[{i}]")
        return
    if isinstance(expected, float) or getattr(expected, "dtype", None) is not None:
        expected = float(expected)
        assert abs(expected - float(actual)) <= 1e-6 * max(1.0, abs(expected)), path
        return
    assert expected == actual, f"{path}: {actual!r} != {expected!r}"


def test_record_read_back_and_replay(graph: Graph, probe: Probe, tmp_path: Path) -> None:
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.serialization import deserialize_message

    sent = samples()
    topics = ["/" + t for t in sent]
    graph.python("sender", SENDER)
    for t in topics:
        probe.wait_for_publisher(t)

    bag = tmp_path / "bag"
    rec = cli(graph, "record", "record", str(bag), "--topics", *topics, "--duration", "8")
    assert wait_exit(rec, None, 40.0) == 0, rec.log()
    assert "wrote" in rec.log()

    # Read back with rosbags (decoded by its own type store) and with rclpy (CDR -> class).
    recorded: dict[str, list[int]] = {}
    with open_bag(bag) as r:
        info = r.info()
        assert info.storage == "mcap"
        assert {t.topic for t in info.topics} == set(topics)
        for t in info.topics:
            assert t.count >= 10, f"{t.topic}: only {t.count} messages in 8 s at 10 Hz"
            assert t.qos[0].reliability == "reliable"
            assert t.qos[0].durability == "transient_local"
            expected = sent[t.topic[1:]]
            assert t.msgtype == f"hierplan_msgs/msg/{type(expected).__name__}"
        for msg in r.messages():
            expected = sent[msg.topic[1:]]
            assert_same_rosbags(expected, r.decode(msg), msg.topic)
            assert_same(expected, deserialize_message(msg.data, type(expected)), msg.topic)
            recorded.setdefault(msg.topic, []).append(msg.timestamp)
    graph.nodes["sender"].stop()

    # Replay at twice the speed into a probe and get the same messages with the same rhythm.
    got: dict[str, list[tuple[float, Any]]] = {t: [] for t in topics}
    qos = QoSProfile(depth=200, reliability=ReliabilityPolicy.RELIABLE)
    for t in topics:
        box = got[t]
        probe.node.create_subscription(
            type(sent[t[1:]]), t, lambda m, box=box: box.append((time.monotonic(), m)), qos
        )
    play = cli(
        graph,
        "replay",
        "replay",
        str(bag),
        "--rate",
        "2",
        "--delay",
        "0.5",
        "--wait-for-subscribers",
        "30",
        "--allow-commands",  # sample/wheel_speeds is a command topic by its name
    )
    assert wait_exit(play, probe, 40.0) == 0, play.log()
    probe.spin_until(
        lambda: all(len(got[t]) >= len(recorded[t]) for t in topics), 10.0, "every replayed message"
    )
    for t in topics:
        assert len(got[t]) == len(recorded[t]), t
        for _, m in got[t]:
            assert_same(sent[t[1:]], m, t)
    # Relative timing: the replayed span is the recorded span / rate (generous tolerance for a
    # loaded 2-core machine; a replay ignoring timing would take ~0 s, one ignoring --rate 2x).
    rec_span = (recorded["/sample/wheel_speeds"][-1] - recorded["/sample/wheel_speeds"][0]) / 1e9
    rx = [stamp for stamp, _ in got["/sample/wheel_speeds"]]
    assert rec_span > 2.0
    assert rx[-1] - rx[0] == pytest.approx(rec_span / 2, abs=0.25 * rec_span / 2 + 0.2)


def test_replay_keeps_best_effort_qos(graph: Graph, probe: Probe, tmp_path: Path) -> None:
    """A best-effort recording (like image_raw) is replayed best effort, as recorded."""
    from rclpy.qos import ReliabilityPolicy

    from hierplan.bag import BagWriter
    from hierplan.bag.types import hierplan_typestore

    store = hierplan_typestore()
    t = store.types
    bag = tmp_path / "bag"
    with BagWriter(bag) as w:
        w.add_topic("/image_raw", "sensor_msgs/msg/Image", [TopicQos("best_effort", depth=5)])
        for i in range(3):
            img = t["sensor_msgs/msg/Image"](
                header=t["std_msgs/msg/Header"](
                    stamp=t["builtin_interfaces/msg/Time"](sec=i, nanosec=0), frame_id="camera"
                ),
                height=1,
                width=1,
                encoding="bgr8",
                is_bigendian=0,
                step=3,
                data=__import__("numpy").array([i, 2, 3], dtype="uint8"),
            )
            w.write(
                "/image_raw",
                i * 50_000_000,
                bytes(store.serialize_cdr(img, "sensor_msgs/msg/Image")),
            )
    play = cli(graph, "replay", "replay", str(bag), "--delay", "30")
    probe.wait_for_publisher("/image_raw")
    infos = probe.node.get_publishers_info_by_topic("/image_raw")
    assert [i.qos_profile.reliability for i in infos] == [ReliabilityPolicy.BEST_EFFORT]
    play.stop()


def _graph_bag(path: Path) -> dict[str, tuple[Any, TopicQos]]:
    """A bag of what a run records: poses and status, and the command topics. Returns the
    topic -> (message class, recorded QoS) of each (3 messages a topic, 0.1 s apart)."""
    from geometry_msgs.msg import PoseStamped
    from rclpy.serialization import serialize_message

    from hierplan.bag import BagWriter
    from hierplan_msgs.msg import FeasibleSetArray, PlannerStatus, WheelSpeeds

    latched = TopicQos("reliable", "transient_local", depth=1)
    topics: dict[str, tuple[Any, TopicQos]] = {
        "/robot_pose": (PoseStamped, TopicQos(depth=5)),
        "/planner_status": (PlannerStatus, TopicQos("reliable", "transient_local", depth=10)),
        "/wheel_speeds": (WheelSpeeds, TopicQos(depth=1)),
        "/feasible_sets": (FeasibleSetArray, latched),
        "/goal_pose": (PoseStamped, latched),
    }
    with BagWriter(path) as w:
        for topic, (cls, qos) in topics.items():
            pkg = cls.__module__.split(".")[0]
            w.add_topic(topic, f"{pkg}/msg/{cls.__name__}", [qos])
        for i in range(3):
            for topic, (cls, _) in topics.items():
                w.write(topic, i * 100_000_000, serialize_message(cls()))
    return topics


def _subscribe_all(probe: Probe, topics: dict[str, tuple[Any, TopicQos]]) -> dict[str, list[Any]]:
    """Subscribe to every topic with its recorded QoS (deep enough to keep all three)."""
    from hierplan.ros.bag import qos_from_topic_qos

    return {
        t: probe.subscribe(t, cls, qos_from_topic_qos(q, depth=10))
        for t, (cls, q) in topics.items()
    }


SENSOR_TOPICS = ["/robot_pose", "/planner_status"]
COMMANDS = ["/wheel_speeds", "/feasible_sets", "/goal_pose"]


def test_replay_skips_command_topics_by_default(graph: Graph, probe: Probe, tmp_path: Path) -> None:
    """Without --allow-commands the poses and status are replayed, the wheel commands, plan
    and goal are not (not even a publisher appears), and the replay says what it left out."""
    bag = tmp_path / "bag"
    topics = _graph_bag(bag)
    got = _subscribe_all(probe, topics)
    play = cli(
        graph, "replay", "replay", str(bag), "--delay", "0.2", "--wait-for-subscribers", "30"
    )
    seen_command_publisher: set[str] = set()

    def done() -> bool:
        seen_command_publisher.update(t for t in COMMANDS if probe.node.count_publishers(t) > 0)
        return all(len(got[t]) >= 3 for t in SENSOR_TOPICS) and not play.running

    probe.spin_until(done, 60.0, "the replayed poses and status")
    assert play.proc.returncode == 0, play.log()
    assert seen_command_publisher == set()
    for t in COMMANDS:
        assert got[t] == [], t
    log = play.log()
    assert "not replaying command topics" in log
    for t in COMMANDS:
        assert t in log.split("not replaying command topics")[1].splitlines()[0]
    assert "published 6 messages" in log


def test_replay_allow_commands_replays_them(graph: Graph, probe: Probe, tmp_path: Path) -> None:
    """With --allow-commands and no live publisher, every recorded topic is replayed."""
    bag = tmp_path / "bag"
    topics = _graph_bag(bag)
    got = _subscribe_all(probe, topics)
    play = cli(
        graph,
        "replay",
        "replay",
        str(bag),
        "--delay",
        "0.2",
        "--wait-for-subscribers",
        "30",
        "--allow-commands",
    )
    assert wait_exit(play, probe, 60.0) == 0, play.log()
    # Latched topics keep depth 1; the volatile ones get all three.
    expected = {"/robot_pose": 3, "/wheel_speeds": 3, "/planner_status": 3}
    probe.spin_until(
        lambda: all(len(got[t]) >= expected.get(t, 1) for t in topics), 10.0, "every topic"
    )
    assert "not replaying" not in play.log()
    assert "published 15 messages" in play.log()


def test_replay_refuses_commands_while_a_live_publisher_exists(
    graph: Graph, probe: Probe, tmp_path: Path
) -> None:
    """--allow-commands with another node publishing wheel_speeds: exit 2 naming the topic,
    and nothing is published on it."""
    from hierplan.ros.qos import COMMAND
    from hierplan_msgs.msg import WheelSpeeds

    bag = tmp_path / "bag"
    topics = _graph_bag(bag)
    probe.node.create_publisher(WheelSpeeds, "wheel_speeds", COMMAND)
    got = probe.subscribe("wheel_speeds", topics["/wheel_speeds"][0], COMMAND)
    play = cli(
        graph,
        "replay",
        "replay",
        str(bag),
        "--delay",
        "0.2",
        "--allow-commands",
        "--discovery-wait",
        "60",
    )
    assert wait_exit(play, probe, 90.0) == 2, play.log()
    log = play.log()
    assert "refusing" in log
    assert "/wheel_speeds" in log.split("refusing")[1]
    assert "/robot_pose" not in log.split("refusing")[1]  # names only the contested topics
    assert got == []


def test_recorder_max_rate_throttles_one_topic(graph: Graph, probe: Probe, tmp_path: Path) -> None:
    """``max_rate`` keeps at most that many messages per second of the throttled topic only."""
    from hierplan.bag import BagWriter
    from hierplan.ros.bag import Recorder

    graph.python("sender", SENDER)
    probe.wait_for_publisher("/sample/wheel_speeds")
    writer = BagWriter(tmp_path / "bag")
    rec = Recorder(
        probe.node,
        writer,
        ["/sample/wheel_speeds", "sample/planner_status"],
        max_rate={"sample/wheel_speeds": 2.0},
    )
    probe.spin_until(lambda: writer.counts.get("/sample/planner_status", 0) >= 30, 40.0, "30 msgs")
    rec.close()
    writer.close()
    # 30 status messages at 10 Hz is ~3 s: at 2 Hz about 6 wheel messages are kept.
    assert 3 <= writer.counts["/sample/wheel_speeds"] <= 9
    assert rec.dropped["/sample/wheel_speeds"] >= 15
    assert "/sample/planner_status" not in rec.dropped


def _start_perception(graph: Graph, tag: str) -> None:
    """localiser + global planner taking the map only from the images (no world_file)."""
    graph.start_node(
        f"localiser_{tag}", "hierplan_vision", "localiser", {"world_file": "paper_known"}
    )
    graph.start_node(
        f"global_planner_{tag}",
        "hierplan_global",
        "global_planner",
        {"field_size": [3.6576, 2.4384], "robot_radius": 0.09},
    )


def _last_plan_of(bag_path: Path) -> Any:
    from rclpy.serialization import deserialize_message

    from hierplan_msgs.msg import FeasibleSetArray

    with open_bag(bag_path) as r:
        plans = [
            deserialize_message(m.data, FeasibleSetArray) for m in r.messages(["/feasible_sets"])
        ]
    assert plans, "no feasible_sets recorded"
    return plans[-1]


@pytest.mark.slow
def test_replayed_images_reproduce_the_feasible_sets(
    graph: Graph, probe: Probe, tmp_path: Path
) -> None:
    """Record a camera stream and the plan made from it; replay only image_raw (and the goal)
    into a fresh localiser + global_planner and get the same feasible sets back."""
    from geometry_msgs.msg import PoseStamped

    from hierplan.ros.qos import LATCHED
    from hierplan.runtime.graph import free_port
    from hierplan_msgs.msg import FeasibleSetArray

    graph.start_node(
        "qwerk_emulator",
        "hierplan_terk_bridge",
        "qwerk_emulator",
        {"port": free_port(), "world_file": "paper_known"},
    )
    graph.start_node(
        "sim_camera", "hierplan_vision", "sim_camera", {"world_file": "paper_known", "seed": 5}
    )
    _start_perception(graph, "a")
    goal = PoseStamped()
    goal.header.frame_id = "map"
    goal.pose.position.x, goal.pose.position.y, goal.pose.orientation.w = 3.4, 2.19, 1.0
    goal_pub = probe.node.create_publisher(PoseStamped, "goal_pose", LATCHED)
    goal_pub.publish(goal)
    plans = probe.subscribe("feasible_sets", FeasibleSetArray, LATCHED)
    probe.spin_until(lambda: any(len(p.sets) > 0 for p in plans), 60.0, "a first plan")

    bag = tmp_path / "bag"
    topics = ["/image_raw", "/goal_pose", "/feasible_sets", "/obstacles"]
    rec = cli(graph, "record", "record", str(bag), "--topics", *topics, "--duration", "6")
    assert wait_exit(rec, probe, 60.0) == 0, rec.log()
    for name in ("sim_camera", "localiser_a", "global_planner_a", "qwerk_emulator"):
        graph.nodes[name].stop()
    recorded = _last_plan_of(bag)
    with open_bag(bag) as r:
        counts = {t.topic: t.count for t in r.info().topics}
        assert r.qos("/image_raw").reliability == "best_effort"
    # Frames are best effort and the machine may be loaded: a handful is all the replay needs.
    assert counts["/image_raw"] >= 5
    probe.node.destroy_publisher(goal_pub)

    # A fresh localiser + planner see nothing but the replayed frames and goal.
    _start_perception(graph, "b")
    fresh: list[Any] = []
    probe.node.create_subscription(FeasibleSetArray, "feasible_sets", fresh.append, LATCHED)
    play = cli(
        graph,
        "replay",
        "replay",
        str(bag),
        "--topics",
        "/image_raw",
        "/goal_pose",
        "--wait-for-subscribers",
        "30",
        "--allow-commands",
    )
    assert wait_exit(play, probe, 90.0) == 0, play.log()
    probe.spin_until(lambda: any(len(p.sets) > 0 for p in fresh), 20.0, "a plan from the replay")
    got = [p for p in fresh if len(p.sets) > 0][-1]
    assert got.status == recorded.status
    # Same corridor: the union of the sets covers the same part of the field (the obstacle
    # estimates from noisy frames differ by millimetres, which may split a set differently).
    xs, ys = np.meshgrid(np.linspace(0, 3.6576, 120), np.linspace(0, 2.4384, 80))
    grid = np.column_stack([xs.ravel(), ys.ravel()])
    cover_got, cover_rec = _covered(got, grid), _covered(recorded, grid)
    assert cover_rec.sum() > 0.05 * len(grid)  # a real corridor, not an empty plan
    assert np.mean(cover_got != cover_rec) < 0.02
    assert abs(len(got.sets) - len(recorded.sets)) <= max(2, len(recorded.sets) // 5)
    # The same global path through the same gaps.
    wa = np.array([[w.x, w.y] for w in got.waypoints])
    wb = np.array([[w.x, w.y] for w in recorded.waypoints])
    assert wa.shape == wb.shape
    assert np.abs(wa - wb).max() < 0.03


def _covered(plan: Any, pts: np.ndarray) -> np.ndarray:
    """Which points lie in the union of the plan's sets (A x <= b of each set)."""
    inside = np.zeros(len(pts), dtype=bool)
    for s in plan.sets:
        A = np.asarray(s.a, dtype=np.float64).reshape(-1, 2)
        b = np.asarray(s.b, dtype=np.float64)
        inside |= np.all(pts @ A.T <= b + 1e-9, axis=1)
    return inside

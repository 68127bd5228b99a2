"""record -> bag -> rosbags / rclpy -> replay, over real DDS with the hierplan CLI as processes."""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any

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
    if isinstance(expected, list | tuple) or hasattr(expected, "tolist"):
        exp, act = list(expected), list(actual)
        assert len(exp) == len(act), f"{path}: length {len(act)} != {len(exp)}"
        for i, (e, a) in enumerate(zip(exp, act, strict=True)):
            assert_same_rosbags(e, a, f"{path}[{i}]")
        return
    if isinstance(expected, float):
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

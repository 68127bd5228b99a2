"""Every hierplan_msgs type crosses a process boundary over DDS with every field intact."""

from __future__ import annotations

from pathlib import Path

import pytest

from test.harness import Graph, Probe
from test.ros.msg_samples import assert_same, samples

pytestmark = pytest.mark.ros

HERE = Path(__file__).resolve().parent


def test_every_message_type_round_trips_between_processes(graph: Graph, probe: Probe) -> None:
    from rclpy.qos import QoSDurabilityPolicy, QoSProfile, QoSReliabilityPolicy

    qos = QoSProfile(
        depth=1,
        reliability=QoSReliabilityPolicy.RELIABLE,
        durability=QoSDurabilityPolicy.TRANSIENT_LOCAL,
    )
    expected = samples()
    boxes = {t: probe.subscribe(t, type(m), qos) for t, m in expected.items()}
    sender = graph.python("sender", HERE / "nodes" / "send_all_msgs.py")
    probe.spin_until(lambda: all(boxes.values()) or not sender.running, 30.0, "one of each message")
    assert sender.running, f"sender died:\n{sender.log()}"
    for topic, msg in expected.items():
        assert_same(msg, boxes[topic][0], topic)


def test_comparison_detects_a_changed_field() -> None:
    """The field-by-field check itself must catch a difference (guards the test above)."""
    a = samples()["sample/feasible_set_array"]
    b = samples()["sample/feasible_set_array"]
    b.sets[1].vertices[2].y = 9.0
    with pytest.raises(AssertionError, match=r"sets\[1\]\.vertices\[2\]\.y"):
        assert_same(a, b)

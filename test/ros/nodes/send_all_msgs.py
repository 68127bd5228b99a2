"""Publish one sample of every hierplan_msgs type at 10 Hz until interrupted (test helper)."""

from __future__ import annotations

import sys
from pathlib import Path

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.qos import QoSDurabilityPolicy, QoSProfile, QoSReliabilityPolicy

sys.path.insert(0, str(Path(__file__).resolve().parents[3]))
from test.ros.msg_samples import samples


def main() -> None:
    rclpy.init()
    node = rclpy.create_node("send_all_msgs")
    qos = QoSProfile(
        depth=1,
        reliability=QoSReliabilityPolicy.RELIABLE,
        durability=QoSDurabilityPolicy.TRANSIENT_LOCAL,
    )
    msgs = samples()
    pubs = {t: node.create_publisher(type(m), t, qos) for t, m in msgs.items()}

    def tick() -> None:
        for topic, msg in msgs.items():
            pubs[topic].publish(msg)

    node.create_timer(0.1, tick)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()

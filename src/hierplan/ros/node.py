"""The common run loop of hierplan nodes and a status publisher."""

from __future__ import annotations

import sys
import threading
from collections.abc import Callable, Sequence
from typing import Any

import rclpy
from rclpy.executors import (
    ExternalShutdownException,
    MultiThreadedExecutor,
    SingleThreadedExecutor,
)
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy_impl
from rclpy.node import Node

from hierplan.ros.qos import STATUS

__all__ = ["StatusPublisher", "run_node"]


class StatusPublisher:
    """Publishes ``hierplan_msgs/PlannerStatus`` on ``planner_status`` when the code or message
    changes (and on :meth:`republish`), and logs each change once.

    Safe to call from several threads (executor callbacks, Ice and worker threads)."""

    def __init__(self, node: Node, topic: str = "planner_status") -> None:
        from hierplan_msgs.msg import PlannerStatus

        self._node = node
        self._type = PlannerStatus
        self._pub = node.create_publisher(PlannerStatus, topic, STATUS)
        self._last: tuple[int, str] | None = None
        self._lock = threading.RLock()

    def set(self, code: int, message: str = "") -> None:
        """Report ``code`` (a ``PlannerStatus`` constant) with a human-readable message."""
        with self._lock:
            if self._last == (code, message):
                return
            self._last = (code, message)
            log = self._node.get_logger()
            # Two call sites: rclpy's logger refuses one call site logging at two severities.
            if code == self._type.OK:
                log.info(f"status {code}: {message}")
            else:
                log.warning(f"status {code}: {message}")
            self.republish()

    def republish(self) -> None:
        """Publish the current status again (e.g. periodically)."""
        with self._lock:
            if self._last is None:
                return
            msg = self._type()
            msg.header.stamp = self._node.get_clock().now().to_msg()
            msg.node = self._node.get_fully_qualified_name()
            msg.code, msg.message = self._last
            self._pub.publish(msg)


def run_node(
    factory: Callable[[], Node], args: Sequence[str] | None = None, threads: int = 2
) -> None:
    """Init rclpy, spin the node, shut down cleanly (Jazzy).

    ``threads`` > 1: a MultiThreadedExecutor, for nodes whose callback groups must run side
    by side (the rhc_planner's solves). ``threads`` == 1: the SingleThreadedExecutor, for nodes
    with nothing to overlap: rclpy's MultiThreadedExecutor costs a lot of CPU per callback in
    its Python spin loop (the localiser fed at 30 fps took 0.80 CPU-s/s with it, 0.31 without;
    its detection itself takes about 0.01).

    Ctrl-C (SIGINT), SIGTERM and an external shutdown end the spin; ``on_shutdown()`` of the
    node, when it has one, runs before the node is destroyed (e.g. to send MotorOff), and the
    process exits 0.

    rclpy's signal handler shuts the context down from another thread, so the spin can meet the
    dead context half-way: building its wait set, or a callback publishing. rcl then raises an
    ``RCLError`` ("the given context is not valid") instead of ``ExternalShutdownException``. An
    ``RCLError`` after the context was shut down is that race and ends the spin like a shutdown;
    one while the context is still valid is a real error and propagates.
    """
    rclpy.init(args=list(args) if args is not None else sys.argv)
    node: Any = None
    try:
        node = factory()
        executor: Any = (
            SingleThreadedExecutor() if threads == 1 else MultiThreadedExecutor(num_threads=threads)
        )
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except _rclpy_impl.RCLError:
        if rclpy.ok():
            raise
    finally:
        if node is not None:
            hook = getattr(node, "on_shutdown", None)
            if callable(hook):
                hook()
            node.destroy_node()
        rclpy.try_shutdown()

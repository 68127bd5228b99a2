"""``run_node``'s shutdown, in process on rclpy's default context: a signal that shuts the
context down while the spin is using it (seen in CI: the bridge's SIGTERM met the executor
building its wait set, and the process exited 1 although its motors were off) ends the spin
like any shutdown, with the node's ``on_shutdown`` run; an rcl error while the context is still
valid is a real error and is not swallowed."""

from __future__ import annotations

from typing import Any

import pytest

pytestmark = pytest.mark.ros


def _node_with_timer(callback: Any, calls: list[str]) -> Any:
    from rclpy.node import Node
    from std_msgs.msg import String

    class _Node(Node):
        def __init__(self) -> None:
            super().__init__("run_node_test")
            self.pub = self.create_publisher(String, "run_node_test", 1)
            self.create_timer(0.01, lambda: callback(self))

        def on_shutdown(self) -> None:
            calls.append("on_shutdown")

    return _Node()


def test_a_shutdown_racing_a_callback_ends_the_spin_cleanly() -> None:
    import rclpy
    from std_msgs.msg import String

    from hierplan.ros.node import run_node

    calls: list[str] = []

    def shut_down_then_publish(node: Any) -> None:
        # What the signal handler's thread does to a callback that is publishing.
        calls.append("callback")
        rclpy.shutdown()
        node.pub.publish(String(data="after shutdown"))  # raises RCLError: context invalid

    run_node(lambda: _node_with_timer(shut_down_then_publish, calls), ["run_node_test"], threads=1)
    assert calls == ["callback", "on_shutdown"]
    assert not rclpy.ok()


def test_an_rcl_error_on_a_valid_context_propagates() -> None:
    import rclpy
    from rclpy.impl.implementation_singleton import rclpy_implementation as impl

    from hierplan.ros.node import run_node

    calls: list[str] = []

    def fail(node: Any) -> None:
        calls.append("callback")
        raise impl.RCLError("a real rcl failure")

    with pytest.raises(impl.RCLError, match="a real rcl failure"):
        run_node(lambda: _node_with_timer(fail, calls), ["run_node_test"], threads=1)
    assert calls == ["callback", "on_shutdown"]
    assert not rclpy.ok()

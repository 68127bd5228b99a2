"""The demo's own DDS participant: records every topic, publishes the goal, watches progress.

:class:`DemoMonitor` runs on a :class:`hierplan.ros.bag.Session` next to the node processes the
process manager started. It records every discovered topic into the bag
(:class:`hierplan.ros.bag.Recorder`), publishes the world's goal on ``goal_pose`` once (latched,
as the contract says a goal is state), and keeps the newest ground truth, simulated time
(``/clock`` when the graph runs with a time scale) and each node's latest ``planner_status`` so
the command line can show progress and decide when the run is over.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from rclpy.serialization import deserialize_message

from hierplan.bag.io import BagWriter
from hierplan.ros.bag import Recorder, Session
from hierplan.ros.qos import LATCHED
from hierplan.world import World

__all__ = ["DemoMonitor", "NodeStatus"]

GOAL_REACHED = 7
COLLISION = 8


@dataclass(frozen=True)
class NodeStatus:
    """The latest ``planner_status`` of one node: stamp (s), code, message."""

    stamp: float
    code: int
    message: str


class DemoMonitor:
    """Records, publishes the goal and tracks the run; see the module docstring."""

    def __init__(
        self,
        session: Session,
        writer: BagWriter,
        world: World,
        publish_goal: bool = True,
        image_rate: float = 0.0,
    ) -> None:
        from geometry_msgs.msg import PoseStamped
        from rosgraph_msgs.msg import Clock

        from hierplan_msgs.msg import PlannerStatus

        node = session.node
        self.world = world
        self._lock = threading.Lock()
        self.pose: tuple[float, float, float] | None = None  # t, x, y of the ground truth
        self.sim_time: float | None = None
        self.statuses: dict[str, NodeStatus] = {}
        self.goal_reached_by: str | None = None
        self.collision: str | None = None
        #: Local monotonic time of the rhc_planner's first OK status (its first certified
        #: trajectory): the graph is engaged. Until then it is starting up (imports, DDS
        #: discovery, the solver warm-up), which on a loaded machine can take many seconds.
        self.engaged_at: float | None = None
        self.poses = 0
        self._t0: float | None = None
        self._t0_from_clock = False
        # One subscription per topic: progress reads the recorder's raw stream (decoding the
        # 100 Hz ground truth and /clock at most 10 times a second) instead of subscribing
        # again, which would double the callbacks in this process.
        self._decoders: dict[str, tuple[Any, Callable[[Any], None], float]] = {
            "/ground_truth_pose": (PoseStamped, self._on_pose, 0.1),
            "/clock": (Clock, self._on_clock, 0.1),
            "/planner_status": (PlannerStatus, self._on_status, 0.0),
        }
        self._last_decode: dict[str, int] = {}
        self.recorder = Recorder(
            node,
            writer,
            max_rate={"image_raw": image_rate} if image_rate > 0 else None,
            on_message=self._tap,
        )
        self._goal_pub: Any = None
        if publish_goal:
            self._goal_pub = node.create_publisher(PoseStamped, "goal_pose", LATCHED)
            goal = PoseStamped()
            goal.header.frame_id = "map"
            goal.header.stamp = node.get_clock().now().to_msg()
            goal.pose.position.x, goal.pose.position.y = map(float, world.goal)
            goal.pose.orientation.w = 1.0
            self._goal_pub.publish(goal)

    def _tap(self, topic: str, stamp_ns: int, data: bytes) -> None:
        entry = self._decoders.get(topic)
        if entry is None:
            return
        cls, handler, period = entry
        last = self._last_decode.get(topic)
        if period > 0 and last is not None and stamp_ns - last < period * 1e9:
            return
        self._last_decode[topic] = stamp_ns
        handler(deserialize_message(data, cls))

    @staticmethod
    def _secs(stamp: Any) -> float:
        return float(stamp.sec) + 1e-9 * float(stamp.nanosec)

    def _on_pose(self, msg: Any) -> None:
        with self._lock:
            p = msg.pose.position
            self.pose = (self._secs(msg.header.stamp), float(p.x), float(p.y))
            self.poses += 1

    def _on_clock(self, msg: Any) -> None:
        with self._lock:
            self.sim_time = self._secs(msg.clock)

    def _on_status(self, msg: Any) -> None:
        with self._lock:
            node = str(msg.node) or "?"
            self.statuses[node] = NodeStatus(
                self._secs(msg.header.stamp), int(msg.code), str(msg.message)
            )
            if int(msg.code) == 0 and node.endswith("rhc_planner") and self.engaged_at is None:
                self.engaged_at = time.monotonic()
            if int(msg.code) == GOAL_REACHED and node.endswith("rhc_planner"):
                self.goal_reached_by = self.goal_reached_by or node
            if int(msg.code) == COLLISION:
                self.collision = self.collision or f"{node}: {msg.message}"

    def distance_to_goal(self) -> float | None:
        """Ground-truth distance from the robot to the goal (m), ``None`` before the first pose."""
        with self._lock:
            if self.pose is None:
                return None
            return math.hypot(self.pose[1] - self.world.goal[0], self.pose[2] - self.world.goal[1])

    def now(self) -> float | None:
        """Time since the run began (s) on the graph's clock: ``/clock`` when it runs (time
        scale != 1), else the ground truth's stamps; ``None`` before either arrived."""
        with self._lock:
            t = self.sim_time if self.sim_time is not None else (self.pose and self.pose[0])
            if t is None:
                return None
            if self._t0 is None or (self.sim_time is not None and not self._t0_from_clock):
                self._t0, self._t0_from_clock = t, self.sim_time is not None
            return t - self._t0

    def close(self) -> None:
        """Stop recording."""
        self.recorder.close()

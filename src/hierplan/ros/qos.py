"""QoS profiles by role, one per topic of the contract (see the README's topic table)."""

from __future__ import annotations

from rclpy.qos import (
    QoSDurabilityPolicy,
    QoSHistoryPolicy,
    QoSProfile,
    QoSReliabilityPolicy,
    qos_profile_sensor_data,
)

__all__ = ["COMMAND", "LATCHED", "POSE", "SENSOR", "STATUS", "TOPIC_QOS", "TRACKS", "TRAJECTORY"]

#: Camera frames: best effort, keep the newest few; a late frame is worthless.
SENSOR: QoSProfile = qos_profile_sensor_data

#: Latest plan / map / goal / obstacle set: reliable and latched for late joiners.
LATCHED = QoSProfile(
    history=QoSHistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=QoSReliabilityPolicy.RELIABLE,
    durability=QoSDurabilityPolicy.TRANSIENT_LOCAL,
)

#: Poses: reliable, shallow; only the newest matters but a planner must not miss the stream.
POSE = QoSProfile(
    history=QoSHistoryPolicy.KEEP_LAST,
    depth=5,
    reliability=QoSReliabilityPolicy.RELIABLE,
    durability=QoSDurabilityPolicy.VOLATILE,
)

#: Obstacle tracks: a stream like the poses (reliable, shallow, not latched: a late joiner waits
#: for the next frame's estimates rather than acting on old ones).
TRACKS = POSE

#: Wheel commands: reliable, shallow, never latched (a stale command must not replay).
COMMAND = QoSProfile(
    history=QoSHistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=QoSReliabilityPolicy.RELIABLE,
    durability=QoSDurabilityPolicy.VOLATILE,
)

#: Trajectories: reliable, shallow.
TRAJECTORY = QoSProfile(
    history=QoSHistoryPolicy.KEEP_LAST,
    depth=2,
    reliability=QoSReliabilityPolicy.RELIABLE,
    durability=QoSDurabilityPolicy.VOLATILE,
)

#: Status: reliable, latched, a short history so a late joiner sees the latest of each node.
STATUS = QoSProfile(
    history=QoSHistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=QoSReliabilityPolicy.RELIABLE,
    durability=QoSDurabilityPolicy.TRANSIENT_LOCAL,
)

#: The topic contract: relative topic name -> QoS.
TOPIC_QOS: dict[str, QoSProfile] = {
    "image_raw": SENSOR,
    "robot_pose": POSE,
    "ground_truth_pose": POSE,
    "obstacles": LATCHED,
    "obstacle_tracks": TRACKS,
    "goal_pose": LATCHED,
    "feasible_sets": LATCHED,
    "global_path": LATCHED,
    "feasible_set_markers": LATCHED,
    "trajectory": TRAJECTORY,
    "wheel_speeds": COMMAND,
    "planner_status": STATUS,
    "world_epoch": LATCHED,
}

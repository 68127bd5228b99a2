"""Hostile messages for every topic a node of the graph subscribes to (the fault suite's input).

:data:`SUBSCRIBED` names each subscribed topic with its message type, QoS and the nodes that
read it. :func:`hostile` builds one message of a kind: ``garbage`` (non-finite values, empty,
wrong frames, sizes past the nodes' limits but within what DDS carries, stamps out of order) or
``wrong`` (well formed and plausible, but false: a pose elsewhere, full-speed commands, an
obstacle-free map, a plan straight through the obstacles). :func:`fuzz` mixes both at random,
with a few huge messages. Every choice comes from the ``numpy`` generator passed in, so a run is
reproducible from its seed. Lengths in metres, speeds m/s, angles rad.
"""

from __future__ import annotations

import array
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from hierplan.ros.qos import COMMAND, LATCHED, POSE, SENSOR
from hierplan.world import World

__all__ = ["KINDS", "SUBSCRIBED", "Topic", "fuzz", "hostile"]

KINDS = ("garbage", "wrong")

#: Largest image the fuzz sends, px (6.2 MB of bgr8: within Fast DDS's fragmentation, large
#: against the 320 x 240 frames of the graph).
HUGE_IMAGE = (1920, 1080)
#: Vertices of the fuzz's one huge polygon (far past the nodes' 256 per polygon).
HUGE_POLYGON = 20000


@dataclass(frozen=True)
class Topic:
    """One subscribed topic: name (relative), message type name, QoS, subscribing nodes."""

    name: str
    type_name: str
    qos: Any
    readers: tuple[str, ...]

    def msg_type(self) -> Any:
        """The message class."""
        from geometry_msgs.msg import PoseStamped
        from sensor_msgs.msg import Image

        from hierplan_msgs.msg import FeasibleSetArray, ObstacleArray, PlannerStatus, WheelSpeeds

        return {
            "PoseStamped": PoseStamped,
            "Image": Image,
            "ObstacleArray": ObstacleArray,
            "FeasibleSetArray": FeasibleSetArray,
            "PlannerStatus": PlannerStatus,
            "WheelSpeeds": WheelSpeeds,
        }[self.type_name]


#: Every topic a node of the graph subscribes to (the emulator subscribes to none: Ice only).
SUBSCRIBED: tuple[Topic, ...] = (
    Topic("ground_truth_pose", "PoseStamped", POSE, ("sim_camera",)),
    Topic("image_raw", "Image", SENSOR, ("localiser",)),
    Topic("obstacles", "ObstacleArray", LATCHED, ("global_planner", "safety_filter")),
    Topic("robot_pose", "PoseStamped", POSE, ("global_planner", "rhc_planner", "safety_filter")),
    Topic("goal_pose", "PoseStamped", LATCHED, ("global_planner",)),
    Topic("replan_request", "PlannerStatus", COMMAND, ("global_planner",)),
    Topic("feasible_sets", "FeasibleSetArray", LATCHED, ("rhc_planner",)),
    # The bridge takes wheel_speeds directly only when the graph runs without the safety filter.
    Topic("wheel_speeds", "WheelSpeeds", COMMAND, ("safety_filter", "terk_bridge")),
    Topic("wheel_speeds_safe", "WheelSpeeds", COMMAND, ("terk_bridge",)),
)

_BAD_FLOATS = (math.nan, math.inf, -math.inf, 1e308, -1e308, 1e-320)


def _stamp(header: Any, now: float, rng: np.random.Generator, garbage: bool) -> None:
    """A current stamp, or (garbage) one out of order: zero, far past, far future, jittered."""
    t = now
    if garbage:
        t = float(rng.choice([0.0, now - 3600.0, now + 3600.0, now - rng.uniform(0.0, 5.0)]))
    t = max(t, 0.0)
    header.stamp.sec = int(t)
    header.stamp.nanosec = int((t - int(t)) * 1e9) % 1_000_000_000


def _frame(rng: np.random.Generator, garbage: bool, good: str = "map") -> str:
    if not garbage:
        return good
    return str(rng.choice(["", "odom", "camera", "base_link", "m" * 300, "map\x00x"]))


def _value(rng: np.random.Generator, lo: float, hi: float, garbage: bool) -> float:
    if garbage and rng.random() < 0.5:
        return float(rng.choice(_BAD_FLOATS))
    return float(rng.uniform(lo, hi))


def _free_point(world: World, rng: np.random.Generator) -> tuple[float, float]:
    """A point of the field where the robot disc touches nothing (rejection sampling)."""
    r = world.robot.radius
    for _ in range(200):
        x, y = rng.uniform(r, world.width - r), rng.uniform(r, world.height - r)
        if all(-float(p.margins(np.array([[x, y]]))[0]) > r for p in world.obstacles):
            return float(x), float(y)
    return world.width / 2, world.height / 2


def _pose(topic: str, world: World, now: float, rng: np.random.Generator, kind: str) -> Any:
    from geometry_msgs.msg import PoseStamped

    m = PoseStamped()
    garbage = kind == "garbage"
    _stamp(m.header, now, rng, garbage and rng.random() < 0.5)
    m.header.frame_id = _frame(rng, garbage and rng.random() < 0.3)
    if garbage:
        m.pose.position.x = _value(rng, -1e6, 1e6, True)
        m.pose.position.y = _value(rng, -1e6, 1e6, True)
        q = [_value(rng, -2.0, 2.0, rng.random() < 0.5) for _ in range(4)]
        if rng.random() < 0.3:
            q = [0.0, 0.0, 0.0, 0.0]
        m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z = q[:3]
        m.pose.orientation.w = q[3]
        return m
    if topic == "goal_pose":
        # A plausible goal where none can be: inside an obstacle or just off the field.
        if world.obstacles and rng.random() < 0.5:
            c = world.obstacles[int(rng.integers(len(world.obstacles)))].vertices.mean(axis=0)
            x, y = float(c[0]), float(c[1])
        else:
            x, y = world.width + 0.5, float(rng.uniform(0.0, world.height))
    else:
        x, y = _free_point(world, rng)  # a jump to somewhere else on the field
    th = float(rng.uniform(-math.pi, math.pi))
    m.pose.position.x, m.pose.position.y = x, y
    m.pose.orientation.z, m.pose.orientation.w = math.sin(th / 2), math.cos(th / 2)
    return m


def _image(world: World, now: float, rng: np.random.Generator, kind: str, huge: bool) -> Any:
    from sensor_msgs.msg import Image

    m = Image()
    garbage = kind == "garbage"
    _stamp(m.header, now, rng, garbage and rng.random() < 0.5)
    m.header.frame_id = "camera"
    w, h = HUGE_IMAGE if huge else (320, 240)
    enc, ch = "bgr8", 3
    if garbage:
        choice = int(rng.integers(5))
        if choice == 0:  # empty
            w = h = 0
        elif choice == 1:  # an encoding nobody reads
            enc = str(rng.choice(["yuv422", "32FC1", "nonsense", ""]))
        elif choice == 2:  # a size that disagrees with the data (sent for 320 x 240)
            w, h = int(rng.integers(1, 5000)), int(rng.integers(1, 5000))
            m.width, m.height, m.encoding, m.is_bigendian, m.step = w, h, enc, 0, w * ch
            m.data = array.array("B", bytes(320 * 240 * ch))
            return m
        elif choice == 3:
            w, h = 1, 1
    m.width, m.height, m.encoding, m.is_bigendian = w, h, enc, 0
    m.step = w * ch
    n = w * h * ch
    if garbage and rng.random() < 0.5:
        n = int(rng.integers(0, 1000))  # data shorter than step * height
    # Wrong but well formed: noise, all black, all white.
    fill = int(rng.integers(3))
    if huge or fill == 0:
        data = rng.integers(0, 256, size=n, dtype=np.uint8).tobytes()
    else:
        data = bytes([0 if fill == 1 else 255]) * n
    m.data = array.array("B", data)
    return m


def _polygon(pts: np.ndarray) -> Any:
    from geometry_msgs.msg import Point32

    from hierplan_msgs.msg import ConvexPolygon

    poly = ConvexPolygon()
    poly.vertices = [Point32(x=float(x), y=float(y), z=0.0) for x, y in pts]
    return poly


def _random_polygon(
    world: World, rng: np.random.Generator, garbage: bool, huge: bool
) -> np.ndarray:
    n = HUGE_POLYGON if huge else int(rng.integers(0, 12) if garbage else rng.integers(3, 8))
    cx, cy = rng.uniform(0, world.width), rng.uniform(0, world.height)
    ang = np.sort(rng.uniform(0, 2 * math.pi, n))
    r = rng.uniform(0.05, 0.4)
    pts = np.column_stack([cx + r * np.cos(ang), cy + r * np.sin(ang)]).astype(np.float32)
    if garbage and n and rng.random() < 0.5:
        pts[int(rng.integers(n))] = rng.choice([np.nan, np.inf, -np.inf, 1e38])
    if garbage and n > 3 and rng.random() < 0.5:
        rng.shuffle(pts)  # self-intersecting, not convex
    return pts


def _obstacles(world: World, now: float, rng: np.random.Generator, kind: str, huge: bool) -> Any:
    from hierplan_msgs.msg import ObstacleArray

    m = ObstacleArray()
    garbage = kind == "garbage"
    _stamp(m.header, now, rng, garbage and rng.random() < 0.5)
    m.header.frame_id = _frame(rng, garbage and rng.random() < 0.3)
    if garbage:
        count = 2000 if huge else int(rng.integers(0, 30))
        m.obstacles = [_random_polygon(world, rng, True, False) for _ in range(count)]
        m.obstacles = [_polygon(p) for p in m.obstacles]
        if huge:
            m.obstacles.append(_polygon(_random_polygon(world, rng, False, True)))
        m.outline_bound = _value(rng, -1.0, 1.0, True)
    else:
        # Plausible but false: an empty field, or obstacles where there are none.
        count = int(rng.choice([0, 3]))
        m.obstacles = [_polygon(_random_polygon(world, rng, False, False)) for _ in range(count)]
    return m


def _feasible_sets(
    world: World, now: float, rng: np.random.Generator, kind: str, huge: bool
) -> Any:
    from geometry_msgs.msg import Point

    from hierplan_msgs.msg import FeasibleSetArray

    m = FeasibleSetArray()
    garbage = kind == "garbage"
    _stamp(m.header, now, rng, garbage and rng.random() < 0.5)
    m.header.frame_id = _frame(rng, garbage and rng.random() < 0.3)
    m.plan_id = int(rng.integers(0, 2**32))
    m.planner = "fuzz"
    if garbage:
        count = 1 if huge else int(rng.integers(0, 20))
        m.sets = [_polygon(_random_polygon(world, rng, True, huge)) for _ in range(count)]
        m.waypoints = [
            Point(x=_value(rng, 0, world.width, True), y=_value(rng, 0, world.height, True))
            for _ in range(int(rng.integers(0, 10)))
        ]
        m.status = int(rng.integers(0, 256))
        return m
    # Plausible but false: the whole field as one convex set and the straight line from the
    # robot's start to the goal as the path, through whatever lies between.
    r = world.robot.radius
    field = np.array(
        [[r, r], [world.width - r, r], [world.width - r, world.height - r], [r, world.height - r]]
    )
    m.sets = [_polygon(field)]
    (sx, sy), (gx, gy) = world.start[:2], world.goal
    m.waypoints = [Point(x=float(sx), y=float(sy)), Point(x=float(gx), y=float(gy))]
    m.status = 0
    return m


def _replan(world: World, now: float, rng: np.random.Generator, kind: str, huge: bool) -> Any:
    from hierplan_msgs.msg import PlannerStatus

    m = PlannerStatus()
    garbage = kind == "garbage"
    _stamp(m.header, now, rng, garbage and rng.random() < 0.5)
    m.node = "/rhc_planner" if not garbage else str(rng.choice(["", "/x" * 200, "/rhc_planner"]))
    m.code = int(rng.integers(0, 256)) if garbage else int(rng.choice([1, 4, 5]))
    m.message = "x" * (100000 if huge else int(rng.integers(0, 50)))
    return m


def _wheels(world: World, now: float, rng: np.random.Generator, kind: str, huge: bool) -> Any:
    from hierplan_msgs.msg import WheelSpeeds

    m = WheelSpeeds()
    garbage = kind == "garbage"
    _stamp(m.header, now, rng, garbage and rng.random() < 0.5)
    r = world.robot
    if garbage:
        m.left, m.right = _value(rng, -10, 10, True), _value(rng, -10, 10, True)
    else:
        # Plausible but false: full speed ahead, or a hard turn, within the limits.
        v = r.max_wheel_speed
        m.left, m.right = [(v, v), (v, 0.5 * v), (0.5 * v, v)][int(rng.integers(3))]
    return m


_BUILDERS: dict[str, Callable[..., Any]] = {
    "image_raw": _image,
    "obstacles": _obstacles,
    "feasible_sets": _feasible_sets,
    "replan_request": _replan,
    "wheel_speeds": _wheels,
    "wheel_speeds_safe": _wheels,
}


def hostile(
    topic: str,
    world: World,
    now: float,
    rng: np.random.Generator,
    kind: str,
    huge: bool = False,
) -> Any:
    """One hostile message for ``topic`` (a :data:`SUBSCRIBED` name) of ``kind`` (one of
    :data:`KINDS`), stamped near ``now`` (s, the graph's clock), about ``world``; ``huge``
    makes its arrays as large as the fuzz goes. Raises ``KeyError`` for an unknown topic and
    ``ValueError`` for an unknown kind."""
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")
    if topic in ("ground_truth_pose", "robot_pose", "goal_pose"):
        return _pose(topic, world, now, rng, kind)
    return _BUILDERS[topic](world, now, rng, kind, huge)


def fuzz(
    world: World, now: float, rng: np.random.Generator, huge_rate: float = 0.005
) -> tuple[Topic, Any]:
    """One fuzz message: a random subscribed topic, a random kind (garbage 3 times in 4), huge
    with probability ``huge_rate``."""
    topic = SUBSCRIBED[int(rng.integers(len(SUBSCRIBED)))]
    kind = "garbage" if rng.random() < 0.75 else "wrong"
    huge = bool(rng.random() < huge_rate) and topic.name in (
        "image_raw",
        "obstacles",
        "feasible_sets",
        "replan_request",
    )
    return topic, hostile(topic.name, world, now, rng, kind, huge)

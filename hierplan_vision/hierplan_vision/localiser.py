"""Node ``localiser``: robot pose and obstacles from an overhead camera (paper Sec. IV.B).

Input: ``sensor_msgs/Image`` on ``image_raw`` (QoS SENSOR) from any camera driver, or, with
``video_file`` (a path) or ``device`` (a V4L2 index >= 0), frames read by ``cv2.VideoCapture``
in the node itself (stamped with the node clock when read). Calibration: ``calibration_file``,
or with ``world_file`` the simulated camera's default calibration of that world (``width``,
``height``, ``perspective`` must match the ``sim_camera``'s).

Output: ``robot_pose`` (PoseStamped, frame map, stamp = the image's, QoS POSE) for every frame
in which the robot is found, and with it ``robot_pose_cov`` (PoseWithCovarianceStamped, same
pose and stamp, QoS POSE): the 6 x 6 covariance over (x, y, z, roll, pitch, yaw), the x, y, yaw
block measured (:meth:`RobotPose.covariance_6x6`), z, roll and pitch given a large variance
(unobserved); ``obstacles`` (hierplan_msgs/ObstacleArray, LATCHED, ids stable
across frames; a non-convex obstacle as convex pieces sharing its id; ``outline_bound`` the
detector's bound, m, by which consumers grow the obstacles) whenever the obstacle set changes by more than ``obstacle_tolerance`` and every
``obstacle_period`` seconds; ``obstacle_tracks`` (hierplan_msgs/TrackedObstacleArray, QoS
TRACKS, stamp = the image's): for every frame in which obstacles were measured, each confirmed
obstacle's id, filtered centroid, velocity, their 2 x 2 covariances and whether it moves (the
core's :class:`~hierplan.vision.tracking.ObstacleTracker`, on the image stamps; its process
noise is ``track_accel_noise``); ``planner_status``: OK, NO_POSE (robot not in view, why),
INVALID_INPUT (bad encoding, wrong size, unreadable frame, bad calibration) or STALE_INPUT (no
frame for ``stale_timeout`` s, or the same image for ``frozen_timeout`` s). No pose is
published for a frame without a valid robot, nor for a frozen stream.
"""

from __future__ import annotations

import threading
import time
from typing import Any

import cv2
import numpy as np
from geometry_msgs.msg import Point, PoseStamped, PoseWithCovarianceStamped, Vector3
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import Image

from hierplan.errors import HierplanError
from hierplan.ros.convert import polygon_to_msg, pose_stamped, stamp_to_seconds
from hierplan.ros.node import StatusPublisher, run_node
from hierplan.ros.qos import LATCHED, POSE, SENSOR, TRACKS
from hierplan.ros.status import status_code
from hierplan.status import Status
from hierplan.vision import (
    Calibration,
    ImageError,
    Localiser,
    MarkerSpec,
    Track,
    VisionError,
    default_calibration,
    image_from_buffer,
    load_calibration,
)
from hierplan.vision.executive import LocaliserExecutive, LocaliserRules, tracker_for
from hierplan.world import load_world
from hierplan_msgs.msg import ObstacleArray, TrackedObstacle, TrackedObstacleArray

__all__ = ["LocaliserNode", "main"]

_RULES = ("obstacle_tolerance", "obstacle_period", "obstacle_every", "stale_timeout",
          "frozen_timeout")  # fmt: skip


class LocaliserNode(Node):
    """The localiser node (see the module docstring)."""

    def __init__(self) -> None:
        super().__init__("localiser")

        def ro(text: str, **kw: Any) -> ParameterDescriptor:
            return ParameterDescriptor(description=f"{text} (read at start)", read_only=True, **kw)

        def rw(text: str, **kw: Any) -> ParameterDescriptor:
            return ParameterDescriptor(description=text, **kw)

        def frange(lo: float, hi: float) -> dict[str, Any]:
            return {"floating_point_range": [FloatingPointRange(from_value=lo, to_value=hi)]}

        def irange(lo: int, hi: int) -> dict[str, Any]:
            return {"integer_range": [IntegerRange(from_value=lo, to_value=hi, step=1)]}

        self.declare_parameter("calibration_file", "", ro("calibration YAML"))
        self.declare_parameter(
            "world_file", "", ro("world (path or bundled name) for the simulated calibration")
        )
        self.declare_parameter(
            "width", 320, ro("simulated calibration: width, px", **irange(16, 4096))
        )
        self.declare_parameter(
            "height", 240, ro("simulated calibration: height, px", **irange(16, 4096))
        )
        self.declare_parameter(
            "perspective", 0.0, ro("simulated calibration: tilt", **frange(0.0, 0.6))
        )
        self.declare_parameter("device", -1, ro("V4L2 device index to open; -1: subscribe"))
        self.declare_parameter("video_file", "", ro("video file to read; empty: subscribe"))
        self.declare_parameter(
            "marker_diameter", 0.06, ro("marker disc diameter, m", **frange(0.005, 0.5))
        )
        self.declare_parameter(
            "marker_spacing", 0.08, ro("marker centre distance, m", **frange(0.005, 0.5))
        )
        self.declare_parameter("front_color", [0, 200, 0], ro("front marker colour B, G, R"))
        self.declare_parameter("rear_color", [200, 0, 0], ro("rear marker colour B, G, R"))
        self.declare_parameter(
            "stale_timeout", 1.0, rw("no frame for this long: STALE_INPUT, s", **frange(0.01, 60.0))
        )
        self.declare_parameter(
            "frozen_timeout",
            0.25,
            rw("identical frames this long: STALE_INPUT, no pose, s; 0 off", **frange(0.0, 60.0)),
        )
        self.declare_parameter(
            "obstacle_tolerance",
            0.02,
            rw("republish obstacles when they move more than this, m", **frange(0.0, 1.0)),
        )
        self.declare_parameter(
            "obstacle_period",
            1.0,
            rw("republish obstacles at least this often, s", **frange(0.05, 3600.0)),
        )
        self.declare_parameter(
            "obstacle_every", 1, rw("detect obstacles every N-th frame", **irange(1, 1000))
        )
        self.declare_parameter(
            "track_accel_noise",
            0.01,
            ro("obstacle tracker's process noise, m/s^2/sqrt(Hz)", **frange(1e-5, 10.0)),
        )
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._after_set_parameters)

        self._status = StatusPublisher(self)
        self._pose_pub = self.create_publisher(PoseStamped, "robot_pose", POSE)
        self._cov_pub = self.create_publisher(PoseWithCovarianceStamped, "robot_pose_cov", POSE)
        self._obs_pub = self.create_publisher(ObstacleArray, "obstacles", LATCHED)
        self._track_pub = self.create_publisher(TrackedObstacleArray, "obstacle_tracks", TRACKS)
        self._lock = threading.Lock()
        self._status_at = self._now()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._executive: LocaliserExecutive | None = None
        try:
            localiser = self._make_localiser()
            tracker = tracker_for(
                localiser, accel_noise=float(self.get_parameter("track_accel_noise").value)
            )
            self._executive = LocaliserExecutive(
                localiser, self._rules(), tracker=tracker, started=self._status_at
            )
        except (HierplanError, ValueError, TypeError) as exc:
            self._status.set(status_code(Status.INVALID_INPUT), f"cannot start: {exc}")
            return
        self.create_timer(0.1, self._watchdog)
        p = self.get_parameter
        video, device = p("video_file").value, p("device").value
        if video or device >= 0:
            source: str | int = video if video else int(device)
            self._thread = threading.Thread(
                target=self._capture, args=(source,), name="capture", daemon=True
            )
            self._thread.start()
        else:
            self.create_subscription(Image, "image_raw", self._on_image, SENSOR)
        self._status.set(status_code(Status.NO_POSE), "waiting for the first image")

    # ----- set-up -------------------------------------------------------------------------
    def _make_localiser(self) -> Localiser:
        p = self.get_parameter
        calib_file, world_file = p("calibration_file").value, p("world_file").value
        cal: Calibration
        if calib_file:
            cal = load_calibration(calib_file)
        elif world_file:
            world = load_world(world_file)
            cal = default_calibration(
                world.field_size, p("width").value, p("height").value, p("perspective").value
            )
        else:
            raise ValueError("set calibration_file, or world_file for the simulated camera")
        front, rear = list(p("front_color").value), list(p("rear_color").value)
        markers = MarkerSpec(
            front_bgr=(int(front[0]), int(front[1]), int(front[2]))
            if len(front) == 3
            else (0, 0, 0),
            rear_bgr=(int(rear[0]), int(rear[1]), int(rear[2])) if len(rear) == 3 else (0, 0, 0),
            diameter=p("marker_diameter").value,
            spacing=p("marker_spacing").value,
        )
        w, h = cal.image_size
        self.get_logger().info(f"calibration for {w} x {h} images")
        return Localiser(cal, markers, track=True)

    def _rules(self, changed: list[Parameter] | None = None) -> LocaliserRules:
        """The executive's rules from the parameters (``changed`` overriding them).

        Raises:
            VisionError: a value out of range.
        """
        values = {n: self.get_parameter(n).value for n in _RULES}
        values.update({q.name: q.value for q in changed or [] if q.name in _RULES})
        return LocaliserRules(
            obstacle_tolerance=float(values["obstacle_tolerance"]),
            obstacle_period=float(values["obstacle_period"]),
            obstacle_every=int(values["obstacle_every"]),
            stale_timeout=float(values["stale_timeout"]),
            frozen_timeout=float(values["frozen_timeout"]),
        )

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        try:
            self._rules(params)
        except VisionError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _after_set_parameters(self, params: list[Parameter]) -> None:
        ex = self._executive
        if ex is not None and any(q.name in _RULES for q in params):
            with self._lock:
                ex.rules = self._rules(params)

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    # ----- input --------------------------------------------------------------------------
    def _on_image(self, msg: Image) -> None:
        try:
            img = image_from_buffer(
                msg.encoding, msg.width, msg.height, msg.step, msg.data, msg.is_bigendian
            )
        except ImageError as exc:
            ex = self._executive
            if ex is not None:
                with self._lock:
                    out = ex.on_bad_frame(self._now(), str(exc))
                self._status.set(status_code(out.status), out.message)
            return
        self._process(img, msg.header.stamp)

    def _capture(self, source: str | int) -> None:
        cap = cv2.VideoCapture(source)
        if not cap.isOpened():
            self._status.set(
                status_code(Status.INVALID_INPUT), f"cannot open video source {source!r}"
            )
            return
        fps = cap.get(cv2.CAP_PROP_FPS) if isinstance(source, str) else 0.0
        period = 1.0 / fps if fps and 0 < fps < 1000 else 0.0
        try:
            while not self._stop.is_set():
                t0 = time.monotonic()
                ok, frame = cap.read()
                if not ok or frame is None:
                    if isinstance(source, str):
                        self.get_logger().info(f"end of video {source}")
                        return  # the watchdog reports STALE_INPUT after stale_timeout
                    self._status.set(
                        status_code(Status.INVALID_INPUT), f"cannot read from {source!r}"
                    )
                    time.sleep(0.1)
                    continue
                self._process(np.asarray(frame, dtype=np.uint8), self.get_clock().now().to_msg())
                if period:
                    time.sleep(max(0.0, period - (time.monotonic() - t0)))
        finally:
            cap.release()

    # ----- processing ---------------------------------------------------------------------
    def _process(self, img: np.ndarray, stamp: Any) -> None:
        ex = self._executive
        if ex is None:  # it could not start: its status says why
            return
        with self._lock:
            out = ex.on_frame(img, self._now(), stamp_to_seconds(stamp))
        if out.pose is not None:
            r = out.pose
            pose = pose_stamped(r.x, r.y, r.theta, stamp)
            cov = PoseWithCovarianceStamped()
            cov.header = pose.header
            cov.pose.pose = pose.pose
            cov.pose.covariance = r.covariance_6x6()
            self._pose_pub.publish(pose)
            self._cov_pub.publish(cov)
        if out.obstacles is not None:
            msg = ObstacleArray()
            msg.header.stamp = stamp
            msg.header.frame_id = "map"
            msg.obstacles = [polygon_to_msg(t.polygon, t.id) for t in out.obstacles]
            msg.outline_bound = ex.outline_bound
            self._obs_pub.publish(msg)
        if out.tracks is not None:
            arr = TrackedObstacleArray()
            arr.header.stamp = stamp
            arr.header.frame_id = "map"
            arr.obstacles = [_track_msg(t) for t in out.tracks]
            arr.outline_bound = ex.outline_bound
            self._track_pub.publish(arr)
        self._status.set(status_code(out.status), out.message)

    def _watchdog(self) -> None:
        now = self._now()
        ex = self._executive
        if ex is not None:
            with self._lock:
                stale = ex.check_input(now)
            if stale is not None:
                self._status.set(status_code(stale[0]), stale[1])
        if now - self._status_at >= 1.0:  # periodic status, for late joiners and monitors
            self._status.republish()
            self._status_at = now

    def on_shutdown(self) -> None:
        """Stop the capture thread."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)


def _track_msg(t: Track) -> TrackedObstacle:
    return TrackedObstacle(
        id=int(t.id),
        moving=bool(t.moving),
        position=Point(x=float(t.position[0]), y=float(t.position[1]), z=0.0),
        velocity=Vector3(x=float(t.velocity[0]), y=float(t.velocity[1]), z=0.0),
        position_covariance=[float(v) for v in t.position_cov],
        velocity_covariance=[float(v) for v in t.velocity_cov],
        age=float(t.age),
        pieces=[polygon_to_msg(p, t.id) for p in t.pieces],
    )


def main(args: list[str] | None = None) -> None:
    """Run the node (``ros2 run hierplan_vision localiser``)."""
    run_node(LocaliserNode, args, threads=1)

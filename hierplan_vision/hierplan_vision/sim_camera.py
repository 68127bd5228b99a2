"""Node ``sim_camera``: the simulated overhead camera of the closed loop (paper Sec. IV.B).

Renders the field of ``world_file`` (path or bundled name) through the default simulated
calibration (looking down, optional ``perspective`` tilt) or ``calibration_file``, with the
robot at the latest ``ground_truth_pose``, at ``rate`` Hz of the node clock (so it follows
``use_sim_time``), and publishes ``sensor_msgs/Image`` (bgr8) on ``image_raw`` (QoS SENSOR)
stamped with the render time. Moving obstacles are drawn where they are at the frame's world
time, its stamp less the emulator's latched ``world_epoch`` (until that arrives: at world
time 0). Until a ground-truth pose arrives it renders the empty field
(no robot) and reports NO_POSE on ``planner_status``; a ground-truth pose that is not finite
or not in frame ``map`` is ignored and reported as INVALID_INPUT.

Fault parameters (live; for the fault suite, :class:`hierplan.faults.FrameFaults` decides):
``drop_rate`` (each frame lost with this probability, from a generator seeded with
``fault_seed``), ``delay`` (s: every frame published this late, keeping its render stamp;
at the first frame tick at or after it is due), ``freeze`` ("" off, "repeat": the image of the
moment it froze, again with every new stamp, "silent": no frames).
"""

from __future__ import annotations

import array
import math
import threading
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time as TimeMsg
from geometry_msgs.msg import PoseStamped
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
from hierplan.faults import MAX_DELAY, FrameFaults
from hierplan.ros.convert import pose_to_xytheta
from hierplan.ros.node import StatusPublisher, run_node
from hierplan.ros.qos import LATCHED, POSE, SENSOR
from hierplan.vision import (
    MarkerSpec,
    Renderer,
    RenderOptions,
    default_calibration,
    image_to_buffer,
    load_calibration,
)
from hierplan.world import load_world
from hierplan_msgs.msg import PlannerStatus

__all__ = ["SimCamera", "main"]


class SimCamera(Node):
    """The simulated camera node (see the module docstring)."""

    def __init__(self) -> None:
        super().__init__("sim_camera")

        def ro(text: str, **kw: Any) -> ParameterDescriptor:
            return ParameterDescriptor(description=f"{text} (read at start)", read_only=True, **kw)

        def frange(lo: float, hi: float) -> dict[str, Any]:
            return {"floating_point_range": [FloatingPointRange(from_value=lo, to_value=hi)]}

        def irange(lo: int, hi: int) -> dict[str, Any]:
            return {"integer_range": [IntegerRange(from_value=lo, to_value=hi, step=1)]}

        self.declare_parameter("world_file", "paper_known", ro("world YAML path or bundled name"))
        self.declare_parameter(
            "calibration_file", "", ro("calibration YAML; empty: the simulated camera's own")
        )
        self.declare_parameter("width", 320, ro("image width, px", **irange(16, 4096)))
        self.declare_parameter("height", 240, ro("image height, px", **irange(16, 4096)))
        self.declare_parameter("rate", 30.0, ro("frame rate, Hz", **frange(0.5, 240.0)))
        self.declare_parameter("noise", 2.0, ro("noise std dev, grey levels", **frange(0.0, 50.0)))
        self.declare_parameter("blur", 0.7, ro("blur std dev, px", **frange(0.0, 10.0)))
        self.declare_parameter(
            "lighting", 0.0, ro("lighting gradient, relative", **frange(0.0, 0.9))
        )
        self.declare_parameter(
            "perspective", 0.0, ro("camera tilt: far edge shortened by this", **frange(0.0, 0.6))
        )
        self.declare_parameter("seed", -1, ro("noise seed; -1: random"))
        self.declare_parameter(
            "marker_diameter", 0.06, ro("marker disc diameter, m", **frange(0.005, 0.5))
        )
        self.declare_parameter(
            "marker_spacing", 0.08, ro("marker centre distance, m", **frange(0.005, 0.5))
        )
        self.declare_parameter("frame_id", "camera", ro("frame id of the images"))
        self.declare_parameter(
            "drop_rate",
            0.0,
            ParameterDescriptor(
                description="fault: probability of losing each frame", **frange(0.0, 0.99)
            ),
        )
        self.declare_parameter(
            "delay",
            0.0,
            ParameterDescriptor(
                description="fault: publish every frame this late, s (render stamp kept)",
                **frange(0.0, MAX_DELAY),
            ),
        )
        self.declare_parameter(
            "freeze",
            "",
            ParameterDescriptor(
                description="fault: '' off, 'repeat' the frozen image with new stamps, 'silent'"
            ),
        )
        self.declare_parameter("fault_seed", 0, ro("seed of the frame-loss draws"))

        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._after_set_parameters)
        self._status = StatusPublisher(self)
        p = self.get_parameter
        world = load_world(p("world_file").value)
        calib_file = p("calibration_file").value
        cal = (
            load_calibration(calib_file)
            if calib_file
            else default_calibration(
                world.field_size, p("width").value, p("height").value, p("perspective").value
            )
        )
        opts = RenderOptions(
            noise=p("noise").value, blur=p("blur").value, lighting=p("lighting").value
        )
        markers = MarkerSpec(diameter=p("marker_diameter").value, spacing=p("marker_spacing").value)
        self._renderer = Renderer(world, cal, opts, markers)
        seed = p("seed").value
        self._rng = np.random.default_rng(None if seed < 0 else seed)
        self._frame_id = p("frame_id").value
        self._faults: FrameFaults[Any, tuple[Any, ...]] = FrameFaults(
            p("drop_rate").value, p("delay").value, p("freeze").value, p("fault_seed").value
        )
        self._lock = threading.Lock()
        self._pose: tuple[float, float, float] | None = None
        self._epoch: float | None = None
        self._pub = self.create_publisher(Image, "image_raw", SENSOR)
        self.create_subscription(PoseStamped, "ground_truth_pose", self._on_pose, POSE)
        self.create_subscription(TimeMsg, "world_epoch", self._on_epoch, LATCHED)
        self._timer = self.create_timer(1.0 / p("rate").value, self._tick)
        self._status.set(
            PlannerStatus.NO_POSE, "no ground_truth_pose yet: rendering the field without robot"
        )
        w, h = cal.image_size
        self.get_logger().info(f"rendering {world.name} at {w} x {h}, {p('rate').value} Hz")

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        # Every parameter is read-only (declared so; the descriptors carry the ranges); the
        # width and height must be even for some video consumers, but any size works here.
        for prm in params:
            if prm.name in ("width", "height") and int(prm.value) < 16:
                return SetParametersResult(successful=False, reason=f"{prm.name} must be >= 16")
        new = {prm.name: prm.value for prm in params}
        current = self._fault_settings()
        why = FrameFaults.problem(*(new.get(k, v) for k, v in current.items()))
        if why:
            return SetParametersResult(successful=False, reason=why)
        return SetParametersResult(successful=True)

    def _fault_settings(self) -> dict[str, Any]:
        return {k: self.get_parameter(k).value for k in ("drop_rate", "delay", "freeze")}

    def _after_set_parameters(self, params: list[Parameter]) -> None:
        if hasattr(self, "_faults") and any(
            prm.name in ("drop_rate", "delay", "freeze") for prm in params
        ):
            with self._lock:
                self._faults.configure(*self._fault_settings().values())
            self.get_logger().info(f"camera faults: {self._fault_settings()}")

    def _on_pose(self, msg: PoseStamped) -> None:
        x, y, th = pose_to_xytheta(msg)
        if not all(math.isfinite(c) for c in (x, y, th)):
            self._status.set(PlannerStatus.INVALID_INPUT, "ground_truth_pose is not finite")
            return
        if msg.header.frame_id not in ("map", ""):
            self._status.set(
                PlannerStatus.INVALID_INPUT,
                f"ground_truth_pose in frame {msg.header.frame_id!r}, expected 'map'",
            )
            return
        with self._lock:
            self._pose = (x, y, th)
        self._status.set(PlannerStatus.OK, "rendering")

    def _on_epoch(self, msg: TimeMsg) -> None:
        with self._lock:
            self._epoch = msg.sec + msg.nanosec * 1e-9

    def _tick(self) -> None:
        with self._lock:
            pose, epoch = self._pose, self._epoch
        now = self.get_clock().now()
        world_time = 0.0 if epoch is None else max(now.nanoseconds * 1e-9 - epoch, 0.0)
        img = self._renderer.render(pose, self._rng, world_time)
        with self._lock:
            self._faults.offer(now.nanoseconds * 1e-9, now.to_msg(), image_to_buffer(img))
            due = self._faults.due(now.nanoseconds * 1e-9)
        for stamp, (enc, w, h, step, data) in due:
            msg = Image()
            msg.header.stamp = stamp
            msg.header.frame_id = self._frame_id
            msg.height, msg.width, msg.encoding, msg.step = h, w, enc, step
            msg.is_bigendian = 0
            msg.data = array.array("B", data)
            self._pub.publish(msg)


def main(args: list[str] | None = None) -> None:
    """Run the node (``ros2 run hierplan_vision sim_camera``)."""
    try:
        run_node(SimCamera, args, threads=1)
    except HierplanError as exc:
        # A bad world or calibration file: say so and exit non-zero instead of a traceback.
        print(f"sim_camera: {exc}")
        raise SystemExit(2) from exc

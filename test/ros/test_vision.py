"""sim_camera + localiser over real DDS: pose and obstacles from rendered frames; statuses."""

from __future__ import annotations

import array
import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from test.harness import Graph, Probe

pytestmark = pytest.mark.ros


def _status_codes(box: list[Any], node: str) -> list[int]:
    return [m.code for m in box if m.node.endswith(node)]


def test_closed_loop_pose_and_obstacles(graph: Graph, probe: Probe) -> None:
    from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped

    from hierplan.ros.convert import msg_to_polygon, pose_stamped, pose_to_xytheta, stamp_to_seconds
    from hierplan.ros.qos import LATCHED, POSE, STATUS
    from hierplan.world import load_world
    from hierplan_msgs.msg import ObstacleArray, PlannerStatus

    world = load_world("paper_known")
    graph.start_node("sim_camera", "hierplan_vision", "sim_camera",
                     params={"world_file": "paper_known", "noise": 3.0, "blur": 0.8, "seed": 1})  # fmt: skip
    loc = graph.start_node("localiser", "hierplan_vision", "localiser",
                           params={"world_file": "paper_known"})  # fmt: skip
    poses = probe.subscribe("robot_pose", PoseStamped, POSE)
    covs = probe.subscribe("robot_pose_cov", PoseWithCovarianceStamped, POSE)
    obstacles = probe.subscribe("obstacles", ObstacleArray, LATCHED)
    status = probe.subscribe("planner_status", PlannerStatus, STATUS)
    # No ground truth yet: the camera shows the empty field, the localiser says NO_POSE.
    probe.spin_until(
        lambda: PlannerStatus.NO_POSE in _status_codes(status, "localiser") and len(obstacles) > 0,
        40.0,
        "NO_POSE from the localiser and a first obstacle set",
    )
    probe.spin_until(lambda: any("robot not found" in m.message for m in status), 10.0, "reason")
    assert poses == []
    assert covs == []
    first = obstacles[-1]
    assert first.header.frame_id == "map"
    assert len(first.obstacles) == len(world.obstacles)
    for truth in world.obstacles:
        centroids = [msg_to_polygon(o).centroid for o in first.obstacles]
        assert min(math.dist(c, truth.centroid) for c in centroids) < 0.03
    ids = sorted(o.id for o in first.obstacles)
    assert ids == list(range(len(world.obstacles)))
    # The detector's bound, m: 0.25 px at the field's largest pixel (1.17 cm) here.
    assert 0.001 < first.outline_bound < 0.01

    gt = probe.node.create_publisher(PoseStamped, "ground_truth_pose", POSE)
    target = (1.0, 0.5, 0.6)

    def close() -> bool:
        gt.publish(pose_stamped(*target, probe.node.get_clock().now().to_msg()))
        for m in poses[-5:]:
            x, y, th = pose_to_xytheta(m)
            if math.hypot(x - target[0], y - target[1]) < 0.01 and abs(th - target[2]) < 0.05:
                return True
        return False

    probe.spin_until(close, 30.0, "robot_pose within 1 cm / 3 deg of the ground truth")
    last = poses[-1]
    assert last.header.frame_id == "map"
    assert stamp_to_seconds(last.header.stamp) > 0
    # robot_pose_cov: the same pose with the same stamp, and a 6 x 6 covariance whose
    # (x, y, yaw) block is the measured one and whose z, roll, pitch are unobserved.
    probe.spin_until(
        lambda: any(c.header.stamp == last.header.stamp for c in covs),
        10.0,
        "robot_pose_cov with the stamp of a robot_pose",
    )
    twin = next(c for c in covs if c.header.stamp == last.header.stamp)
    assert twin.header.frame_id == "map"
    assert pose_to_xytheta(twin.pose) == pose_to_xytheta(last)
    c = np.array(twin.pose.covariance).reshape(6, 6)
    np.testing.assert_array_equal(c, c.T)
    assert np.all(np.diag(c)[[2, 3, 4]] >= 1e3)
    block = c[np.ix_([0, 1, 5], [0, 1, 5])]
    assert np.all(np.linalg.eigvalsh(block) > 0)
    sd_xy, sd_yaw = np.sqrt(np.diag(block)[:2]), math.sqrt(block[2, 2])
    assert np.all((sd_xy > 1e-5) & (sd_xy < 5e-3))  # 0.01-5 mm: pixel 1.2 cm, sub-pixel fits
    assert 1e-4 < sd_yaw < math.radians(3)
    for k in (2, 3, 4):  # z, roll, pitch: no cross terms
        assert np.count_nonzero(c[k]) == 1
        assert np.count_nonzero(c[:, k]) == 1

    # The covariances belong to published poses; the poses at the target are within a few
    # reported standard deviations of the ground truth (the strict consistency test over many
    # frames is in test/core/vision/test_robot.py).
    def key(m: Any) -> tuple[int, int]:
        return (m.header.stamp.sec, m.header.stamp.nanosec)

    by_stamp = {key(m): m for m in poses}
    # (The newest few may still be in flight on the other topic, and a slow subscriber can
    # lose a sample of either stream: most, not all, must pair up.)
    settled = covs[:-3]
    assert sum(key(m) in by_stamp for m in settled) >= 0.8 * len(settled)
    z2 = []
    for m in covs[-20:]:
        x, y, _ = pose_to_xytheta(m.pose)
        if math.hypot(x - target[0], y - target[1]) < 0.01:
            cm = np.array(m.pose.covariance).reshape(6, 6)
            z2.append([(x - target[0]) ** 2 / cm[0, 0], (y - target[1]) ** 2 / cm[1, 1]])
    assert z2
    assert np.all(np.mean(z2, axis=0) < 25), z2
    probe.spin_until(
        lambda: _status_codes(status, "localiser")[-1:] == [PlannerStatus.OK], 10.0, "OK"
    )
    # Obstacles stay latched with the same ids; republished periodically.
    n = len(obstacles)
    probe.spin_until(lambda: len(obstacles) > n, 10.0, "a periodic obstacle republish")
    assert sorted(o.id for o in obstacles[-1].obstacles) == ids
    assert loc.running
    # A ground truth that is not finite is refused by the camera, which says so.
    bad = pose_stamped(math.nan, 0.5, 0.0, probe.node.get_clock().now().to_msg())
    gt.publish(bad)
    probe.spin_until(
        lambda: any(
            m.node.endswith("sim_camera") and m.code == PlannerStatus.INVALID_INPUT for m in status
        ),
        10.0,
        "INVALID_INPUT from sim_camera",
    )


def test_sim_camera_with_a_bad_world_exits_with_a_message(graph: Graph) -> None:
    cam = graph.start_node("sim_camera", "hierplan_vision", "sim_camera",
                           params={"world_file": "no_such_world"})  # fmt: skip
    deadline = time.monotonic() + 30.0
    while cam.running and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not cam.running
    assert cam.proc.returncode == 2
    assert "no_such_world" in cam.log()


def test_localiser_statuses_without_and_with_bad_images(graph: Graph, probe: Probe) -> None:
    from geometry_msgs.msg import PoseStamped
    from sensor_msgs.msg import Image

    from hierplan.ros.qos import POSE, SENSOR, STATUS
    from hierplan.vision import Renderer, RenderOptions, default_calibration, image_to_buffer
    from hierplan.world import load_world
    from hierplan_msgs.msg import PlannerStatus

    graph.start_node("localiser", "hierplan_vision", "localiser",
                     params={"world_file": "paper_known", "stale_timeout": 0.5})  # fmt: skip
    status = probe.subscribe("planner_status", PlannerStatus, STATUS)
    poses = probe.subscribe("robot_pose", PoseStamped, POSE)
    probe.spin_until(
        lambda: PlannerStatus.STALE_INPUT in _status_codes(status, "localiser"), 40.0, "STALE_INPUT"
    )
    pub = probe.node.create_publisher(Image, "image_raw", SENSOR)
    probe.spin_until(lambda: pub.get_subscription_count() > 0, 20.0, "the localiser's subscription")

    def image(data: bytes, w: int, h: int, enc: str = "bgr8", step: int | None = None) -> Image:
        msg = Image()
        msg.header.stamp = probe.node.get_clock().now().to_msg()
        msg.header.frame_id = "camera"
        msg.width, msg.height, msg.encoding = w, h, enc
        msg.step = step if step is not None else 3 * w
        msg.data = array.array("B", data)
        return msg

    def send_until(make: Callable[[], Image], pred: Callable[[], bool], what: str) -> None:
        def done() -> bool:
            pub.publish(make())
            time.sleep(0.02)
            return bool(pred())

        probe.spin_until(done, 20.0, what)

    def latest_is(code: int, text: str) -> bool:
        mine = [m for m in status if m.node.endswith("localiser")]
        return bool(mine) and mine[-1].code == code and text in mine[-1].message

    send_until(lambda: image(bytes(160 * 120), 160, 120, "16UC1", 320),
               lambda: latest_is(PlannerStatus.INVALID_INPUT, "unsupported image encoding"),
               "INVALID_INPUT for a wrong encoding")  # fmt: skip
    send_until(lambda: image(bytes(3 * 160 * 120), 160, 120),
               lambda: latest_is(PlannerStatus.INVALID_INPUT, "160 x 120 px but the calibration"),
               "INVALID_INPUT for a wrong size")  # fmt: skip
    send_until(lambda: image(bytes(100), 320, 240),
               lambda: latest_is(PlannerStatus.INVALID_INPUT, "bytes, expected"),
               "INVALID_INPUT for a truncated buffer")  # fmt: skip
    assert poses == []
    world = load_world("paper_known")
    render = Renderer(world, default_calibration(world.field_size), RenderOptions(noise=2.0))
    empty = image_to_buffer(render.render(None, np.random.default_rng(0)))[4]
    send_until(lambda: image(empty, 320, 240),
               lambda: latest_is(PlannerStatus.NO_POSE, "not in view"),
               "NO_POSE for a frame without robot")  # fmt: skip
    assert poses == []
    frame = image_to_buffer(render.render((2.0, 1.2, -2.0), np.random.default_rng(0)))[4]
    send_until(lambda: image(frame, 320, 240), lambda: len(poses) > 0, "a pose")
    p = poses[-1].pose.position
    assert math.hypot(p.x - 2.0, p.y - 1.2) < 0.01
    probe.spin_until(lambda: latest_is(PlannerStatus.OK, ""), 5.0, "OK")
    # The stream stops: STALE_INPUT again, and no more poses.
    probe.spin_until(lambda: latest_is(PlannerStatus.STALE_INPUT, "no image for"), 10.0, "stale")
    n = len(poses)
    time.sleep(0.3)
    assert len(poses) == n


def test_localiser_without_calibration_reports_invalid_input(graph: Graph, probe: Probe) -> None:
    from hierplan.ros.qos import STATUS
    from hierplan_msgs.msg import PlannerStatus

    graph.start_node("localiser", "hierplan_vision", "localiser",
                     params={"calibration_file": "/nonexistent/calib.yaml"})  # fmt: skip
    status = probe.subscribe("planner_status", PlannerStatus, STATUS)
    probe.spin_until(
        lambda: any(
            m.code == PlannerStatus.INVALID_INPUT and "cannot read" in m.message for m in status
        ),
        40.0,
        "INVALID_INPUT naming the calibration file",
    )


def test_localiser_reads_a_video_file(graph: Graph, probe: Probe, tmp_path: Path) -> None:
    import cv2
    from geometry_msgs.msg import PoseStamped

    from hierplan.ros.convert import pose_to_xytheta
    from hierplan.ros.qos import POSE, STATUS
    from hierplan.vision import Renderer, RenderOptions, default_calibration
    from hierplan.world import load_world
    from hierplan_msgs.msg import PlannerStatus

    world = load_world("paper_known")
    cal = default_calibration(world.field_size)
    render = Renderer(world, cal, RenderOptions(noise=2.0, blur=0.6))
    video = tmp_path / "run.avi"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 30, (320, 240))
    assert writer.isOpened()
    rng = np.random.default_rng(0)
    # 15 s of video: the localiser starts reading at once, and on a loaded machine DDS
    # discovery between it and the probe has taken longer than a 3 s clip (no pose seen).
    for _ in range(450):
        writer.write(render.render((2.5, 1.2, 1.0), rng))
    writer.release()
    status = probe.subscribe("planner_status", PlannerStatus, STATUS)
    poses = probe.subscribe("robot_pose", PoseStamped, POSE)
    graph.start_node("localiser", "hierplan_vision", "localiser",
                     params={"world_file": "paper_known", "video_file": str(video),
                             "stale_timeout": 0.5})  # fmt: skip
    graph.start_node("bad_source", "hierplan_vision", "localiser",
                     params={"world_file": "paper_known", "video_file": str(tmp_path / "none.avi")})  # fmt: skip
    probe.spin_until(lambda: len(poses) >= 3, 40.0, "poses from the video")
    for m in poses:
        x, y, th = pose_to_xytheta(m)
        assert math.hypot(x - 2.5, y - 1.2) < 0.01
        assert abs(th - 1.0) < math.radians(3)
    probe.spin_until(
        lambda: any(
            m.node.endswith("/localiser") and m.code == PlannerStatus.STALE_INPUT for m in status
        ),
        60.0,
        "STALE_INPUT after the end of the video",
    )
    probe.spin_until(
        lambda: any(
            m.node.endswith("bad_source") and m.code == PlannerStatus.INVALID_INPUT for m in status
        ),
        20.0,
        "INVALID_INPUT for a missing video",
    )

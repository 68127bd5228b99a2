"""The localiser node's obstacle_tracks over real DDS: sim_camera renders a moving world (webcam
noise, dropped frames) from the world_epoch the test latches, and the real localiser publishes
the moving box as moving with its velocity and the standing triangle as standing."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import yaml

from test.harness import Graph, Probe

pytestmark = [pytest.mark.ros, pytest.mark.slow]

VELOCITY = (0.06, 0.02)  # m/s
WORLD = {
    "name": "tracked",
    "field": [3.0, 2.0],
    "start": [0.2, 1.8, 0.0],
    "goal": [2.8, 1.8],
    "obstacles": [
        {"outline": [[0.4, 0.4], [0.56, 0.4], [0.56, 0.56], [0.4, 0.56]],
         "motion": {"velocity": list(VELOCITY)}},
        [[2.2, 1.2], [2.5, 1.2], [2.4, 1.5]],
    ],
}  # fmt: skip


def test_a_moving_box_is_published_moving_with_its_velocity_and_a_triangle_standing(
    graph: Graph, probe: Probe, tmp_path: Path
) -> None:
    from builtin_interfaces.msg import Time

    from hierplan.ros.convert import stamp_to_seconds
    from hierplan.ros.qos import LATCHED, TRACKS
    from hierplan.world import load_world
    from hierplan_msgs.msg import TrackedObstacleArray

    path = tmp_path / "tracked.yaml"
    path.write_text(yaml.safe_dump(WORLD))
    world = load_world(path)
    tracks = probe.subscribe("obstacle_tracks", TrackedObstacleArray, TRACKS)
    graph.start_node("sim_camera", "hierplan_vision", "sim_camera",
                     params={"world_file": str(path), "noise": 2.0, "blur": 0.7, "seed": 3,
                             "drop_rate": 0.1})  # fmt: skip
    graph.start_node("localiser", "hierplan_vision", "localiser",
                     params={"world_file": str(path)})  # fmt: skip
    probe.wait_for_publisher("/image_raw", 40.0)
    # World time 0 is now: the test stands in for the emulator's physics start.
    epoch_pub = probe.node.create_publisher(Time, "world_epoch", LATCHED)
    epoch_msg = probe.node.get_clock().now().to_msg()
    epoch_pub.publish(epoch_msg)
    epoch = stamp_to_seconds(epoch_msg)

    def centre(oid: int, tau: float) -> tuple[float, float]:
        c = dict(world.obstacles_at(tau))[oid].centroid
        return float(c[0]), float(c[1])

    def settled() -> list[TrackedObstacleArray]:
        # Messages from 2 s of world time on (the box then long seen moving).
        return [m for m in tracks if stamp_to_seconds(m.header.stamp) - epoch > 2.0]

    probe.spin_until(lambda: len(settled()) >= 60, 60.0, "2 s of obstacle_tracks")
    box_ids, tri_ids = set(), set()
    errors = []
    for m in settled():
        tau = stamp_to_seconds(m.header.stamp) - epoch
        assert m.header.frame_id == "map"
        assert m.outline_bound > 0.0
        for t in m.obstacles:
            values = [t.position.x, t.position.y, t.velocity.x, t.velocity.y,
                      *t.velocity_covariance, *t.position_covariance]  # fmt: skip
            assert all(math.isfinite(v) for v in values)
            assert all(p.id == t.id for p in t.pieces)
            if math.dist((t.position.x, t.position.y), centre(0, tau)) < 0.03:
                box_ids.add(t.id)
                assert t.moving, tau
                errors.append(math.dist((t.velocity.x, t.velocity.y), VELOCITY))
            else:
                assert math.dist((t.position.x, t.position.y), centre(1, tau)) < 0.03
                tri_ids.add(t.id)
                assert not t.moving, tau
                assert math.hypot(t.velocity.x, t.velocity.y) < 0.005
    assert len(box_ids) == 1
    assert len(tri_ids) == 1
    assert len(errors) >= 60
    errors.sort()
    assert errors[len(errors) // 2] < 0.005  # median, m/s
    assert errors[-1] < 0.015

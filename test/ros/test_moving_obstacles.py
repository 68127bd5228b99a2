"""Moving obstacles over real DDS: qwerk_emulator moves them on its physics clock and latches
world_epoch (the stamp of world time 0); sim_camera draws each where it is at the frame's
stamp less that epoch, in real time and with a time scale (/clock); a block driven into the
standing robot is a COLLISION naming it."""

from __future__ import annotations

import copy
import socket
from pathlib import Path

import numpy as np
import pytest
import yaml

from test.harness import Graph, Probe

pytestmark = pytest.mark.ros

# A 0.2 m block closing on the standing robot at 0.2 m/s along y = 0.75 (divided by the time
# scale: the same 5.55 s of wall time to contact either way, for DDS discovery to settle).
WORLD = {
    "name": "rammed",
    "field": [2.0, 1.5],
    "start": [1.5, 0.75, 0.0],
    "goal": [1.8, 1.3],
    "obstacles": [
        {"outline": [[0.1, 0.65], [0.3, 0.65], [0.3, 0.85], [0.1, 0.85]],
         "motion": {"velocity": [0.2, 0.0]}}
    ],
}  # fmt: skip


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.mark.parametrize("scale", [1.0, 4.0], ids=["real-time", "time-scale-4"])
def test_the_camera_draws_the_block_where_the_emulator_has_it_until_it_rams_the_robot(
    graph: Graph, probe: Probe, tmp_path: Path, scale: float
) -> None:
    from builtin_interfaces.msg import Time
    from sensor_msgs.msg import Image

    from hierplan.ros.convert import stamp_to_seconds
    from hierplan.ros.qos import LATCHED, SENSOR, STATUS
    from hierplan.vision import SceneStyle, default_calibration, image_from_buffer
    from hierplan.world import load_world
    from hierplan_msgs.msg import PlannerStatus

    speed = 0.2 / scale
    data = copy.deepcopy(WORLD)
    data["obstacles"][0]["motion"] = {"velocity": [speed, 0.0]}
    path = tmp_path / "rammed.yaml"
    path.write_text(yaml.safe_dump(data))
    world = load_world(path)
    epochs = probe.subscribe("world_epoch", Time, LATCHED)
    frames = probe.subscribe("image_raw", Image, SENSOR)
    status = probe.subscribe("planner_status", PlannerStatus, STATUS)
    # Scaled, the emulator owns simulated time (/clock) and the camera follows it.
    graph.start_node("sim_camera", "hierplan_vision", "sim_camera",
                     params={"world_file": str(path), "noise": 0.0, "blur": 0.0, "rate": 10.0,
                             "use_sim_time": scale != 1.0})  # fmt: skip
    probe.wait_for_publisher("/image_raw", 40.0)  # up before the world's clock starts
    graph.start_node("qwerk_emulator", "hierplan_terk_bridge", "qwerk_emulator",
                     params={"world_file": str(path), "port": free_port(), "time_scale": scale})  # fmt: skip
    probe.spin_until(lambda: len(epochs) > 0, 40.0, "world_epoch from the emulator")
    epoch = stamp_to_seconds(epochs[0])
    probe.spin_until(
        lambda: any(m.code == PlannerStatus.COLLISION for m in status), 60.0, "COLLISION"
    )
    hit = next(m for m in status if m.code == PlannerStatus.COLLISION)
    assert hit.node.endswith("qwerk_emulator")
    assert "moving obstacle 0" in hit.message

    cal = default_calibration(world.field_size, 320, 240, 0.0)
    style = SceneStyle()

    def colour(img: np.ndarray, x: float, y: float) -> np.ndarray:
        u, v = np.round(cal.world_to_pixel([(x, y)])[0]).astype(int)
        return img[v, u].astype(int)

    checked = 0
    for m in frames:
        tau = stamp_to_seconds(m.header.stamp) - epoch
        if not 1.5 * scale <= tau <= 5.0 * scale:
            continue
        img = image_from_buffer(m.encoding, m.width, m.height, m.step, bytes(m.data))
        at_rest = np.abs(colour(img, 0.2, 0.75) - style.obstacle_bgr).max() <= 2
        if at_rest and not checked:
            continue  # rendered before the camera had the epoch: at world time 0
        cx = 0.2 + speed * tau  # the block's centre at the frame's world time
        assert np.abs(colour(img, cx, 0.75) - style.obstacle_bgr).max() <= 2, tau
        for off in (-0.2, 0.2):  # 0.1 m beyond either side: floor
            assert np.abs(colour(img, cx + off, 0.75) - style.floor_bgr).max() <= 2, tau
        checked += 1
    assert checked >= 5

"""The safety filter on the real node graph (issue 15 item 5): with the follower gone, a
foreign publisher drives full speed ahead on ``wheel_speeds``; the ``safety_filter`` node must
stop the robot short of whatever is ahead (obstacle or field edge) in ground truth, say so on
``planner_status``, and keep it there while the commands go on.

Waits on events (ground truth, statuses) with generous deadlines; asserts what happened, never
how fast.
"""

from __future__ import annotations

import signal
import time
from pathlib import Path

import numpy as np
import pytest

from hierplan.faults import field_clearance
from hierplan.ros.faults import FaultRig, topic

pytestmark = pytest.mark.ros

STARTUP = 240.0  # s: imports, DDS discovery and the solver warm-up on a loaded machine


@pytest.mark.slow
def test_a_foreign_full_speed_commander_is_stopped_short_of_contact(tmp_path: Path) -> None:
    from hierplan_msgs.msg import WheelSpeeds

    wheels = topic("wheel_speeds")
    with FaultRig(tmp_path, time_scale=2.0, safety_filter=True) as rig:
        vmax = rig.world.robot.max_wheel_speed
        rig.wait(rig.moved, STARTUP, "the robot to start moving")
        # The follower is gone (its publisher forgotten within the graph's 5 s lease): the
        # stranger is the only commander, so only the filter stands between it and contact.
        rig.signal("rhc_planner", signal.SIGKILL)
        t0 = time.time()

        def push() -> None:
            rig.publish(wheels, WheelSpeeds(left=vmax, right=vmax))
            time.sleep(0.05)

        def intervened() -> bool:
            return any(
                s[3].startswith(("stopped:", "limited:"))
                for s in rig.status_since(t0, "safety_filter", (2,))
            )

        # First the robot drives (once the dead follower's publisher is forgotten), then the
        # filter limits and stops it.
        deadline = time.monotonic() + 180.0
        while not intervened() or rig.at_rest_for() < 3.0:
            assert time.monotonic() < deadline, rig.status_since(t0)[-10:]
            assert not rig.collided(t0), rig.status_since(t0, "qwerk_emulator")
            push()
        rest = rig.track()[-1, 1:3]
        for _ in range(40):  # 2 s more of full speed ahead: the robot stays where it stopped
            push()
        assert np.hypot(*(rig.track()[-1, 1:3] - rest)) < 0.005
        assert not rig.collided()
        track = rig.track()
        after = track[track[:, 0] >= rig.to_stamp(t0)]
        assert float(field_clearance(rig.world, after[:, 1:3]).min()) > 0.0
        assert rig.commands_out_of_bounds() == 0

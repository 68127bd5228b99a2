"""With the camera the lockstep simulator runs the localiser's obstacle tracker through the
same executive as the node, and measures it against the truth: a box shuttling at 5 cm/s is
tracked within a few mm/s away from its turns, and the standing wall is never called moving."""

from __future__ import annotations

from hierplan.sim.lockstep import SimConfig, simulate_world
from hierplan.world import parse_world


def test_the_camera_run_reports_the_trackers_velocity_error_and_no_false_mover() -> None:
    world = parse_world(
        {"name": "shuttle", "field": [2.0, 1.2], "start": [0.3, 0.3, 0.0], "goal": [1.7, 0.3],
         "obstacles": [
             {"outline": [[0.9, 0.85], [1.05, 0.85], [1.05, 1.0], [0.9, 1.0]],
              "motion": {"patrol": {"path": [[0.975, 0.925], [1.6, 0.925]], "speed": 0.05}}},
             [[0.4, 0.8], [0.6, 0.8], [0.6, 1.0], [0.4, 1.0]]]}
    )  # fmt: skip
    run = simulate_world(world, SimConfig(seed=4, camera=True, t_max=8.0))
    assert run.track_velocity_error is not None
    p50, p95 = run.track_velocity_error
    assert p50 < 0.005  # m/s
    assert p95 < 0.03  # includes the first frames and a turn
    assert run.track_false_moving == 0
    assert run.to_record()["track_false_moving"] == 0
    ground = simulate_world(world, SimConfig(seed=4, t_max=1.0))
    assert ground.track_velocity_error is None

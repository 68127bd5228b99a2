"""Closed loop through a field of non-convex obstacles: the whole stack in the lockstep
simulator drives around a U-shaped trap on the straight line to the goal and past an L, to
the goal, the robot's disc clear of every obstacle's outline in ground truth at every tick."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

from hierplan.sim.lockstep import SimConfig, simulate_world
from hierplan.world import load_world

WORLD = load_world("concave_field")


@pytest.mark.parametrize(
    ("camera", "unknown"),
    [(False, False), (True, False), (False, True)],
    ids=["known-ground-truth-noise", "known-camera", "unknown-ground-truth-noise"],
)
def test_the_robot_reaches_the_goal_around_concave_obstacles(camera: bool, unknown: bool) -> None:
    assert any(not o.convex for o in WORLD.outlines)
    run = simulate_world(WORLD, SimConfig(seed=1, camera=camera, unknown=unknown))
    assert run.outcome == "goal", run.reason
    assert not run.collision
    last = run.samples[-1]
    assert math.dist((last.x, last.y), WORLD.goal) <= 0.05 + 1e-3
    # Ground truth, independently of the simulator's own measure: every sampled centre is
    # farther than the robot radius from every outline.
    xy = shapely.points(np.array([(s.x, s.y) for s in run.samples]))
    gaps = [shapely.distance(xy, shapely.Polygon(o.vertices)) for o in WORLD.outlines]
    clear = float(np.min(gaps)) - WORLD.robot.radius
    assert clear > 0.0
    assert 0.0 < run.min_clearance <= clear + 1e-9  # the simulator's measure adds the field edge


def test_the_camera_path_grows_the_map_by_the_localisers_outline_bound(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from hierplan.planning.executive import GlobalExecutive
    from hierplan.vision import Localiser, MarkerSpec
    from hierplan.vision.calibration import default_calibration
    from hierplan.vision.executive import LocaliserExecutive

    seen: list[float] = []
    original = GlobalExecutive.on_obstacles

    def recording(self: GlobalExecutive, *args: object, **kw: object):  # type: ignore[no-untyped-def]
        seen.append(float(kw.get("outline_bound", 0.0)))  # type: ignore[arg-type]
        return original(self, *args, **kw)  # type: ignore[arg-type]

    monkeypatch.setattr(GlobalExecutive, "on_obstacles", recording)
    simulate_world(WORLD, SimConfig(seed=2, camera=True, t_max=1.0))
    cal = default_calibration(WORLD.field_size, 320, 240, 0.0)
    published = LocaliserExecutive(Localiser(cal, MarkerSpec(), track=True)).outline_bound
    assert seen
    assert published > 0.0
    assert seen == pytest.approx([published] * len(seen))

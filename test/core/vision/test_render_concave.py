"""The simulated camera draws a non-convex obstacle as its outline: the notch of a U is floor."""

from __future__ import annotations

import numpy as np

from hierplan.vision import Renderer, RenderOptions
from hierplan.vision.calibration import default_calibration
from hierplan.world import load_world


def test_the_notch_of_a_u_shaped_obstacle_is_drawn_as_floor() -> None:
    world = load_world("concave_field")
    cal = default_calibration(world.field_size, 320, 240, 0.0)
    r = Renderer(world, cal, RenderOptions())
    img = r.render(None)
    floor, obstacle = np.array(r.style.floor_bgr), np.array(r.style.obstacle_bgr)

    def colour(x: float, y: float) -> np.ndarray:
        u, v = np.round(cal.world_to_pixel([(x, y)])[0]).astype(int)
        return img[v, u].astype(int)

    assert np.abs(colour(1.7, 1.2) - floor).max() <= 2  # inside the U's notch
    for arm in ((1.8, 0.82), (1.8, 1.58), (2.03, 1.2)):  # the two arms and the back wall
        assert np.abs(colour(*arm) - obstacle).max() <= 2
    assert np.abs(colour(2.53, 0.6) - obstacle).max() <= 2  # the L's leg
    assert np.abs(colour(2.9, 0.7) - floor).max() <= 2  # the L's inner corner

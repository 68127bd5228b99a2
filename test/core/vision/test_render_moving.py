"""The simulated camera draws each moving obstacle where it is at the frame's time: floor where
it was, obstacle where it is, nothing before it appears, a non-convex one by its moved outline;
the robot is drawn over it, and a world without motion renders as before."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from hierplan.vision import Renderer, RenderOptions
from hierplan.vision.calibration import default_calibration
from hierplan.world import parse_world

U = [[1.0, 0.5], [1.6, 0.5], [1.6, 1.1], [1.45, 1.1], [1.45, 0.65], [1.15, 0.65],
     [1.15, 1.1], [1.0, 1.1]]  # fmt: skip


def scene(*obstacles: Any) -> tuple[Renderer, Any]:
    world = parse_world(
        {"field": [3.0, 2.0], "start": [0.2, 1.8], "goal": [2.8, 1.8],
         "obstacles": list(obstacles)}
    )  # fmt: skip
    cal = default_calibration(world.field_size, 320, 240, 0.0)
    return Renderer(world, cal, RenderOptions()), cal


def is_colour(r: Renderer, cal: Any, img: np.ndarray, x: float, y: float, which: str) -> bool:
    u, v = np.round(cal.world_to_pixel([(x, y)])[0]).astype(int)
    want = np.array(getattr(r.style, f"{which}_bgr"))
    return bool(np.abs(img[v, u].astype(int) - want).max() <= 2)


def test_a_moving_obstacle_is_drawn_where_it_is_at_the_frame_time() -> None:
    block = [[0.4, 0.4], [0.6, 0.4], [0.6, 0.6], [0.4, 0.6]]
    r, cal = scene({"outline": block, "motion": {"velocity": [0.25, 0.0]}})
    at0, at4 = r.render(None, t=0.0), r.render(None, t=4.0)  # at 4 s: x 1.4-1.6
    assert is_colour(r, cal, at0, 0.5, 0.5, "obstacle")
    assert is_colour(r, cal, at0, 1.5, 0.5, "floor")
    assert is_colour(r, cal, at4, 0.5, 0.5, "floor")
    assert is_colour(r, cal, at4, 1.5, 0.5, "obstacle")
    assert is_colour(r, cal, r.render(None, t=2.0), 0.95, 0.5, "obstacle")  # on the way


def test_an_obstacle_is_not_drawn_before_it_appears() -> None:
    r, cal = scene({"outline": [[2.0, 1.0], [2.4, 1.0], [2.4, 1.4], [2.0, 1.4]], "appear_at": 3.0})
    assert is_colour(r, cal, r.render(None, t=2.9), 2.2, 1.2, "floor")
    assert is_colour(r, cal, r.render(None, t=3.0), 2.2, 1.2, "obstacle")


def test_a_moving_u_is_drawn_by_its_moved_outline_with_the_robot_on_top() -> None:
    r, cal = scene(
        {"outline": U, "motion": {"patrol": {"path": [[1.0, 0.5], [2.0, 0.5]], "speed": 0.1}}}
    )
    img = r.render((2.03, 0.6, 0.0), t=5.0)  # the U moved 0.5 m along +x; robot on its arm
    assert is_colour(r, cal, img, 1.8, 0.9, "floor")  # the moved notch
    assert is_colour(r, cal, img, 1.57, 0.9, "obstacle")  # its left arm
    assert is_colour(r, cal, img, 2.03, 0.95, "obstacle")  # its right arm
    assert is_colour(r, cal, img, 1.07, 0.9, "floor")  # where the left arm was
    assert is_colour(r, cal, img, 2.03, 0.6 + 0.07, "body")  # the robot, drawn over the arm


def test_a_static_world_renders_the_same_at_any_time() -> None:
    r, _ = scene([[0.4, 0.4], [0.6, 0.4], [0.6, 0.6], [0.4, 0.6]])
    assert np.array_equal(r.render((1.0, 1.0, 0.3), t=0.0), r.render((1.0, 1.0, 0.3), t=50.0))


def test_a_frame_time_that_is_not_finite_is_refused() -> None:
    r, _ = scene({"outline": U, "motion": {"velocity": [0.1, 0.0]}})
    with pytest.raises(Exception, match="frame time must be finite"):
        r.render(None, t=float("inf"))

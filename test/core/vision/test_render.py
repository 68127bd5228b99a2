"""The renderer: geometry where the calibration says, degradations, reproducibility, errors."""

from __future__ import annotations

import numpy as np
import pytest

from hierplan.vision import (
    MarkerSpec,
    Renderer,
    RenderOptions,
    VisionError,
    default_calibration,
    render_frame,
)
from hierplan.world import World


def test_obstacles_are_dark_floor_is_light_and_y_is_up(world: World) -> None:
    cal = default_calibration(world.field_size)
    img = Renderer(world, cal).render(None)
    for poly in world.obstacles:
        u, v = np.round(cal.world_to_pixel([poly.centroid])[0]).astype(int)
        assert img[v, u].max() < 40
    # The obstacle near the top of the field (y ~ 2.1) is near the top of the image.
    top = max(world.obstacles, key=lambda p: p.centroid[1])
    assert cal.world_to_pixel([top.centroid])[0, 1] < 60
    u, v = np.round(cal.world_to_pixel([[0.3, 1.9]])[0]).astype(int)
    assert img[v, u].min() > 180
    assert img[1, 1].tolist() == [165, 165, 165]  # outside the field


def test_robot_top_is_mid_grey_under_the_markers(world: World) -> None:
    cal = default_calibration(world.field_size)
    img = Renderer(world, cal).render((0.5, 0.5, 0.0))
    # On the robot's axis, 0.075 m to the side: the grey top, not a marker.
    u, v = np.round(cal.world_to_pixel([[0.5, 0.575]])[0]).astype(int)
    assert img[v, u].tolist() == [150, 150, 150]
    u, v = np.round(cal.world_to_pixel([[0.54, 0.5]])[0]).astype(int)
    assert img[v, u].tolist() == [0, 200, 0]  # front disc
    u, v = np.round(cal.world_to_pixel([[0.46, 0.5]])[0]).astype(int)
    assert img[v, u].tolist() == [200, 0, 0]  # rear disc


def test_degradations_and_seed(world: World) -> None:
    cal = default_calibration(world.field_size)
    opts = RenderOptions(noise=4.0, blur=1.0, lighting=0.3)
    a = render_frame(world, (1, 1, 0), cal, opts, seed=3)
    b = render_frame(world, (1, 1, 0), cal, opts, seed=3)
    c = render_frame(world, (1, 1, 0), cal, opts, seed=4)
    assert a.shape == (240, 320, 3)
    assert a.dtype == np.uint8
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)
    clean = render_frame(world, (1, 1, 0), cal, RenderOptions(lighting=0.3))
    # Lighting: one side brighter than the other.
    assert abs(float(clean[120, 20:40].mean()) - float(clean[120, 280:300].mean())) > 30
    noisy = render_frame(world, (1, 1, 0), cal, RenderOptions(noise=4.0), seed=1)
    flat = noisy[100:110, 40:60].astype(float)
    assert 3.0 < flat.std() < 5.0


def test_robot_outside_the_image_renders_the_field(world: World) -> None:
    cal = default_calibration(world.field_size)
    r = Renderer(world, cal)
    assert np.array_equal(r.render((-5.0, -5.0, 0.0)), r.render(None))


def test_bad_render_options(world: World) -> None:
    with pytest.raises(VisionError, match="noise and blur must be >= 0"):
        RenderOptions(noise=-1)
    with pytest.raises(VisionError, match="must be finite"):
        RenderOptions(blur=float("nan"))
    cal = default_calibration(world.field_size)
    with pytest.raises(VisionError, match="too small for the markers"):
        Renderer(world, cal, markers=MarkerSpec(diameter=0.1, spacing=0.15))
    with pytest.raises(VisionError, match="pose must be finite"):
        Renderer(world, cal).render((float("nan"), 0.0, 0.0))

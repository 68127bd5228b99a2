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


def test_noise_is_rounded_gaussian_and_blur_matches_the_float_reference(world: World) -> None:
    """The noise is round(N(0, noise^2)) (drawn by inverse transform from 16-bit uniforms):
    zero mean, the standard deviation of a rounded Gaussian, symmetric, tails cut only beyond
    4.3 sigma; the blur (no lighting: done on the 8-bit image) is within a grey level of a
    float Gaussian blur of the clean frame."""
    import cv2
    from scipy.special import ndtr

    cal = default_calibration(world.field_size)
    r = Renderer(world, cal, RenderOptions(noise=4.0))
    clean = r.clean(None).astype(np.int16)
    d = np.concatenate(
        [
            (r.render(None, np.random.default_rng(k)) - clean)[20:220, 20:300].ravel()
            for k in range(3)
        ]
    )
    flat = clean[20:220, 20:300].ravel()
    d = d[np.tile((flat > 20) & (flat < 235), 3)].astype(float)  # no clipping at 0 or 255
    assert abs(d.mean()) < 0.02
    assert d.std() == pytest.approx(np.sqrt(16.0 + 1.0 / 12.0), rel=0.02)
    assert np.mean(d > 0) == pytest.approx(np.mean(d < 0), abs=0.01)
    assert np.mean(np.abs(d) > 8) == pytest.approx(2 * ndtr(-8.5 / 4.0), abs=0.003)  # |z| > 2.125
    assert np.abs(d).max() <= np.ceil(4.33 * 4.0)
    blurred = Renderer(world, cal, RenderOptions(blur=1.0)).render((1.0, 1.0, 0.4))
    ref = cv2.GaussianBlur(r.clean((1.0, 1.0, 0.4)).astype(np.float32), (0, 0), 1.0)
    err = np.abs(blurred.astype(np.float32) - ref)
    assert err.max() <= 1.0  # OpenCV's 8-bit blur: fixed-point kernel, then rounding
    assert err.mean() < 0.05


def test_robot_outside_the_image_renders_the_field(world: World) -> None:
    cal = default_calibration(world.field_size)
    r = Renderer(world, cal)
    assert np.array_equal(r.render((-5.0, -5.0, 0.0)), r.render(None))


@pytest.mark.parametrize("far", [1e308, -1e308, 1e200])
def test_a_finite_pose_far_beyond_the_field_renders_no_robot_instead_of_raising(
    world: World, far: float
) -> None:
    r = Renderer(world, default_calibration(world.field_size))
    empty = r.render(None)
    assert np.array_equal(r.render((far, 1.0, 0.0)), empty)
    assert np.array_equal(r.render((1.0, far, 0.5)), empty)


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

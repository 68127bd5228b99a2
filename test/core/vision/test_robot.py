"""Robot detection on rendered frames: accuracy, heading sign, absence, occlusion, bad images."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from hierplan.vision import (
    UNOBSERVED_VARIANCE,
    ImageError,
    Localiser,
    MarkerSpec,
    Renderer,
    RenderOptions,
    RobotDetector,
    VisionError,
    default_calibration,
    read_image,
)
from hierplan.world import World
from test.core.vision.conftest import free_poses, heading_error

CONDITIONS = {
    "clean": (RenderOptions(), 0.0),
    "noise_blur": (RenderOptions(noise=4.0, blur=0.8), 0.0),
    "lighting": (RenderOptions(noise=2.0, lighting=0.35, lighting_angle=2.0), 0.0),
    "perspective": (RenderOptions(noise=2.0, blur=0.6), 0.3),
    "all": (RenderOptions(noise=5.0, blur=1.0, lighting=0.3), 0.25),
}


@pytest.mark.parametrize("name", list(CONDITIONS))
def test_pose_accuracy_within_targets(world: World, name: str) -> None:
    opts, tilt = CONDITIONS[name]
    cal = default_calibration(world.field_size, tilt=tilt)
    render = Renderer(world, cal, opts)
    loc = Localiser(cal)
    rng = np.random.default_rng(7)
    pos, head = [], []
    for pose in free_poses(world, 40, seed=hash(name) % 1000):
        found = loc.locate_robot(render.render(pose, rng))
        assert found is not None, f"robot not found at {pose}: {loc.robot.reason}"
        pos.append(math.hypot(found.x - pose[0], found.y - pose[1]))
        head.append(heading_error(found.theta, pose[2]))
    assert np.percentile(pos, 95) <= 0.01
    assert math.degrees(float(np.percentile(head, 95))) <= 3.0


@pytest.mark.parametrize("theta", [0.0, 0.8, math.pi / 2, 2.5, -0.8, -math.pi / 2, -2.5])
def test_heading_sign_and_front_rear_in_the_image(world: World, theta: float) -> None:
    """World +y is image up: a heading of +pi/2 puts the green disc *above* the blue one."""
    cal = default_calibration(world.field_size)
    img = Renderer(world, cal).render((0.5, 0.5, theta))
    # Independent of the detector: where are the green and the blue pixels?
    b, g, r = (img[:, :, k].astype(int) for k in range(3))
    green = np.argwhere((g > 150) & (b < 60) & (r < 60)).mean(axis=0)  # (v, u)
    blue = np.argwhere((b > 150) & (g < 60) & (r < 60)).mean(axis=0)
    du, dv = green[1] - blue[1], green[0] - blue[0]
    assert math.atan2(-dv, du) == pytest.approx(theta, abs=0.15) or abs(theta) == pytest.approx(
        math.pi
    )
    found = Localiser(cal).locate_robot(img)
    assert found is not None
    assert heading_error(found.theta, theta) < math.radians(2)
    assert found.front_px[0] - found.rear_px[0] == pytest.approx(du, abs=0.5)


def test_no_robot_gives_none_with_a_reason(world: World) -> None:
    cal = default_calibration(world.field_size)
    loc = Localiser(cal)
    img = Renderer(world, cal, RenderOptions(noise=5, blur=1, lighting=0.3)).render(
        None, np.random.default_rng(0)
    )
    result = loc.process(img)
    assert result.robot is None
    assert "not in view" in result.reason
    assert len(result.obstacles) == len(world.obstacles)
    assert result.to_json()["robot"] is None


def test_robot_at_the_image_edge_is_null_or_correct(world: World) -> None:
    """Sweep the robot out through the left image border, heading out: each answer is either
    ``None`` or right; once a disc is cut by the border, it is ``None``."""
    cal = default_calibration(world.field_size)
    render = Renderer(world, cal, RenderOptions(noise=3, blur=0.8))
    loc = Localiser(cal)
    rng = np.random.default_rng(3)
    answers = 0
    for x in np.linspace(0.15, -0.12, 28):
        pose = (float(x), 1.0, math.pi)
        found = loc.locate_robot(render.render(pose, rng))
        front_u = cal.world_to_pixel([[x - 0.04, 1.0]])[0, 0]
        if front_u - 3.5 < 0:  # the front disc touches the border
            assert found is None
        if found is not None:
            answers += 1
            assert math.hypot(found.x - x, found.y - 1.0) <= 0.01
            assert heading_error(found.theta, math.pi) <= math.radians(3)
    assert answers >= 5


@pytest.mark.parametrize("direction", [0.0, math.pi / 2, math.pi, 4.0])
def test_partly_covered_marker_is_null_or_correct(world: World, direction: float) -> None:
    """A dark occluder (e.g. a tall obstacle seen in perspective) slides over the front disc:
    the localiser may give up, but never reports a wrong pose."""
    cal = default_calibration(world.field_size)
    render = Renderer(world, cal, RenderOptions(noise=3, blur=0.8))
    loc = Localiser(cal)
    rng = np.random.default_rng(5)
    pose = (0.5, 0.6, 0.4)
    centre = cal.world_to_pixel([[0.5 + 0.04 * math.cos(0.4), 0.6 + 0.04 * math.sin(0.4)]])[0]
    refused = 0
    for cover in np.linspace(0.1, 1.0, 10):
        img = render.render(pose, rng)
        # A half-plane occluder whose edge crosses the disc; ``cover`` of its diameter hidden.
        r = 0.03 * cal.pixels_per_metre(pose[:2])
        n = np.array([math.cos(direction), math.sin(direction)])
        edge = centre + n * r * (1 - 2 * cover)
        vv, uu = np.mgrid[0 : img.shape[0], 0 : img.shape[1]]
        hidden = ((uu - edge[0]) * n[0] + (vv - edge[1]) * n[1]) > 0
        hidden &= np.hypot(uu - centre[0], vv - centre[1]) < 3 * r
        img[hidden] = (25, 25, 25)
        img = cv2.GaussianBlur(img, (0, 0), 0.6)
        found = loc.locate_robot(img)
        if found is None:
            refused += 1
            continue
        assert math.hypot(found.x - pose[0], found.y - pose[1]) <= 0.01, cover
        assert heading_error(found.theta, pose[2]) <= math.radians(3), cover
    assert refused >= 4  # at least the mostly hidden cases are refused


def test_a_stray_green_object_does_not_fool_the_pairing(world: World) -> None:
    cal = default_calibration(world.field_size)
    img = Renderer(world, cal, RenderOptions(noise=3)).render(
        (2.0, 1.1, -1.0), np.random.default_rng(1)
    )
    cv2.circle(img, (40, 40), 3, (0, 200, 0), -1)  # a green disc far from any blue one
    found = Localiser(cal).locate_robot(img)
    assert found is not None
    assert math.hypot(found.x - 2.0, found.y - 1.1) < 0.01


def _wrapped(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


@pytest.mark.parametrize(
    ("opts", "tilt"),
    [(RenderOptions(noise=6.0, blur=0.8), 0.0), (RenderOptions(noise=6.0, blur=1.0), 0.25)],
)
def test_covariance_matches_the_spread_over_noisy_frames(
    world: World, opts: RenderOptions, tilt: float
) -> None:
    """One pose, 60 noise draws: the empirical variance of x, y and theta is within a factor
    of 3 of the mean reported variance (measured: 0.9-1.4 times)."""
    cal = default_calibration(world.field_size, tilt=tilt)
    render = Renderer(world, cal, opts)
    loc = Localiser(cal)
    rng = np.random.default_rng(11)
    pose = (1.0, 1.0, 0.3)  # next to the marker the robot top's edge: no help in the estimate
    errs, covs = [], []
    for _ in range(60):
        found = loc.locate_robot(render.render(pose, rng))
        assert found is not None
        c = found.covariance
        assert c.shape == (3, 3)
        np.testing.assert_allclose(c, c.T)
        assert np.all(np.linalg.eigvalsh(c) > 0)
        errs.append((found.x - pose[0], found.y - pose[1], _wrapped(found.theta - pose[2])))
        covs.append(np.diag(c))
    ratio = np.var(np.array(errs), axis=0) / np.mean(covs, axis=0)
    assert np.all((ratio > 1 / 3) & (ratio < 3)), ratio


#: The simulated camera's default conditions and hard ones (noise, blur, uneven light, tilt).
COV_CONDITIONS = [
    (RenderOptions(noise=2.0, blur=0.7), 0.0),
    (RenderOptions(noise=6.0, blur=1.0, lighting=0.3), 0.25),
]


@pytest.mark.parametrize(("opts", "tilt"), COV_CONDITIONS)
def test_covariance_matches_the_error_over_random_poses(
    world: World, opts: RenderOptions, tilt: float
) -> None:
    """Random poses, one noisy frame each: the mean of error^2 / reported variance (bias
    included, which dominates at low noise) is within a factor of 3 of 1 for x, y and theta
    (measured: 0.6-1.2), i.e. the covariance is neither overconfident nor uselessly wide."""
    cal = default_calibration(world.field_size, tilt=tilt)
    render = Renderer(world, cal, opts)
    loc = Localiser(cal)
    rng = np.random.default_rng(5)
    normalised = []
    for pose in free_poses(world, 150, seed=5):
        found = loc.locate_robot(render.render(pose, rng))
        assert found is not None
        err = np.array([found.x - pose[0], found.y - pose[1], _wrapped(found.theta - pose[2])])
        normalised.append(err**2 / np.diag(found.covariance))
    mean = np.mean(normalised, axis=0)
    assert np.all((mean > 1 / 3) & (mean < 3)), mean


def test_covariance_6x6_layout(world: World) -> None:
    """Row-major (x, y, z, roll, pitch, yaw): the measured (x, y, theta) block in rows and
    columns 0, 1, 5; z, roll, pitch unobserved (large variance, no cross terms)."""
    cal = default_calibration(world.field_size)
    img = Renderer(world, cal, RenderOptions(noise=4.0)).render(
        (2.0, 1.2, 0.7), np.random.default_rng(2)
    )
    found = Localiser(cal).locate_robot(img)
    assert found is not None
    c = np.array(found.covariance_6x6()).reshape(6, 6)
    obs = [0, 1, 5]
    np.testing.assert_array_equal(c[np.ix_(obs, obs)], found.covariance)
    np.testing.assert_array_equal(np.diag(c)[[2, 3, 4]], [UNOBSERVED_VARIANCE] * 3)
    off = c - np.diag(np.diag(c))
    assert not off[[2, 3, 4]].any()
    assert not off[:, [2, 3, 4]].any()
    assert found.covariance_6x6(unobserved=5.0)[14] == 5.0  # z's variance, index 6 * 2 + 2


@pytest.mark.parametrize(("opts", "tilt"), COV_CONDITIONS)
def test_native_kernel_gives_the_python_pose(
    world: World, opts: RenderOptions, tilt: float
) -> None:
    """The C marker kernel (built on first use; this machine has a compiler) and the
    plain-Python reference find the same poses and covariances, whole frame and in a
    tracking window, and the same misses (robot at the image edge, no robot)."""
    cal = default_calibration(world.field_size, tilt=tilt)
    render = Renderer(world, cal, opts)
    rng = np.random.default_rng(4)
    native = RobotDetector(cal, native=True)
    python = RobotDetector(cal, native=False)
    poses = [*free_poses(world, 40, seed=9), (0.02, 1.2, 0.0), None]
    found = 0
    for pose in poses:
        img = render.render(pose, rng)
        a, b = native.detect(img), python.detect(img)
        assert (a is None) == (b is None)
        assert native.reason == python.reason
        if a is None or b is None:
            continue
        found += 1
        assert (a.x, a.y, a.theta) == pytest.approx((b.x, b.y, b.theta), abs=1e-12)
        np.testing.assert_allclose(a.covariance, b.covariance, rtol=1e-9)
        hint = ((a.front_px[0] + a.rear_px[0]) / 2.0, (a.front_px[1] + a.rear_px[1]) / 2.0)
        a2, b2 = native.detect(img, hint=hint), python.detect(img, hint=hint)
        assert a2 is not None
        assert b2 is not None
        assert (a2.x, a2.y, a2.theta) == pytest.approx((b2.x, b2.y, b2.theta), abs=1e-12)
        np.testing.assert_allclose(a2.covariance, b2.covariance, rtol=1e-9)
    assert found >= 40


def test_bigger_markers_work_too(world: World) -> None:
    markers = MarkerSpec(
        front_bgr=(0, 220, 220), rear_bgr=(200, 0, 200), diameter=0.08, spacing=0.1
    )
    cal = default_calibration(world.field_size)
    img = Renderer(world, cal, RenderOptions(noise=3), markers).render(
        (1.2, 1.9, 2.0), np.random.default_rng(2)
    )
    found = Localiser(cal, markers).locate_robot(img)
    assert found is not None
    assert math.hypot(found.x - 1.2, found.y - 1.9) < 0.01
    assert heading_error(found.theta, 2.0) < math.radians(3)
    # The default (green/blue) detector does not see yellow/magenta markers.
    assert Localiser(cal).locate_robot(img) is None


def test_bad_images_are_refused(world: World, tmp_path: Path) -> None:
    cal = default_calibration(world.field_size)
    loc = Localiser(cal)
    with pytest.raises(ImageError, match=r"is 640 x 480 px but the calibration is for 320 x 240"):
        loc.process(np.zeros((480, 640, 3), np.uint8))
    with pytest.raises(ImageError, match="3-channel BGR"):
        loc.process(np.zeros((240, 320), np.uint8))
    with pytest.raises(ImageError, match="8-bit"):
        loc.process(np.zeros((240, 320, 3), np.float32))
    with pytest.raises(ImageError, match="expected an image array"):
        loc.process(None)
    bad = tmp_path / "bad.png"
    bad.write_bytes(b"\x89PNG\r\n\x1a\n garbage")
    with pytest.raises(ImageError, match="cannot decode"):
        read_image(bad)
    with pytest.raises(ImageError, match="no such image"):
        read_image(tmp_path / "none.png")


def test_bad_detector_settings(world: World) -> None:
    cal = default_calibration(world.field_size)
    with pytest.raises(VisionError, match="floor_chroma < min_chroma"):
        RobotDetector(cal, min_chroma=10, floor_chroma=20)
    with pytest.raises(VisionError, match="same hue class"):
        RobotDetector(cal, MarkerSpec(front_bgr=(0, 200, 0), rear_bgr=(10, 250, 10)))
    with pytest.raises(VisionError, match="overlap"):
        MarkerSpec(diameter=0.1, spacing=0.05)
    with pytest.raises(VisionError, match="too grey"):
        MarkerSpec(front_bgr=(120, 120, 120))


def test_tracking_mode_matches_single_frame_and_recovers(world: World) -> None:
    cal = default_calibration(world.field_size, tilt=0.2)
    render = Renderer(world, cal, RenderOptions(noise=4, blur=0.8))
    single, tracked = Localiser(cal), Localiser(cal, track=True)
    rng = np.random.default_rng(8)
    path = [(0.3 + 0.02 * k, 0.3 + 0.01 * k, 0.4 + 0.05 * k) for k in range(10)]
    path += [(3.2, 2.0, -2.0), (3.21, 2.0, -2.0)]  # a jump: the window misses, full search
    for pose in path:
        img = render.render(pose, rng)
        a, b = single.locate_robot(img), tracked.locate_robot(img)
        assert a is not None
        assert b is not None
        assert (b.x, b.y, b.theta) == pytest.approx((a.x, a.y, a.theta), abs=1e-9)
    assert tracked.locate_robot(render.render(None, rng)) is None
    assert tracked.locate_robot(render.render((1.0, 1.0, 0.0), rng)) is not None

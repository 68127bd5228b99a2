"""LocaliserExecutive: the localiser node's per-frame rules, without ROS."""

from __future__ import annotations

import numpy as np
import pytest

from hierplan.status import Status
from hierplan.vision import Localiser, Renderer, RenderOptions, VisionError, default_calibration
from hierplan.vision.executive import LocaliserExecutive, LocaliserRules
from hierplan.world import World


def _frames(world: World, pose: tuple[float, float, float] | None, n: int) -> list[np.ndarray]:
    cal = default_calibration(world.field_size)
    render = Renderer(world, cal, RenderOptions(noise=2.0, blur=0.7))
    rng = np.random.default_rng(1)
    return [render.render(pose, rng) for _ in range(n)]


def _executive(world: World, **rules: float) -> LocaliserExecutive:
    cal = default_calibration(world.field_size)
    return LocaliserExecutive(Localiser(cal, track=True), LocaliserRules(**rules))  # type: ignore[arg-type]


def test_first_obstacle_list_after_confirmation_then_only_on_change_or_period(
    world: World,
) -> None:
    ex = _executive(world, obstacle_period=1.0)
    frames = _frames(world, (0.3, 0.3, 0.7), 5)
    first = ex.on_frame(frames[0], 0.0)
    assert first.status is Status.OK
    assert first.pose is not None
    assert first.obstacles is None  # not confirmed yet: nothing to publish
    second = ex.on_frame(frames[1], 0.1)
    assert second.obstacles is not None
    assert [t.id for t in second.obstacles] == list(range(len(world.obstacles)))
    assert ex.on_frame(frames[2], 0.2).obstacles is None  # unchanged, within the period
    again = ex.on_frame(frames[3], 1.2)  # the period elapsed: the same list again
    assert again.obstacles is not None
    assert [t.id for t in again.obstacles] == [t.id for t in second.obstacles]


def test_obstacles_only_every_nth_frame_once_published(world: World) -> None:
    ex = _executive(world, obstacle_every=3, obstacle_period=0.05)
    frames = _frames(world, (0.3, 0.3, 0.7), 9)
    published = [ex.on_frame(f, 10.0 * k).obstacles is not None for k, f in enumerate(frames)]
    # Frames 0, 1 detect (confirmation; 1 publishes); then frames 3 and 6 (every third).
    assert published == [False, True, False, True, False, False, True, False, False]


def test_no_robot_gives_no_pose_and_still_the_obstacles(world: World) -> None:
    ex = _executive(world)
    frames = _frames(world, None, 2)
    out = ex.on_frame(frames[0], 0.0)
    assert out.status is Status.NO_POSE
    assert out.pose is None
    assert "robot not found" in out.message
    out = ex.on_frame(frames[1], 0.1)
    assert out.status is Status.NO_POSE
    assert out.obstacles is not None
    assert len(out.obstacles) == len(world.obstacles)


def test_a_bad_frame_is_invalid_input_and_changes_nothing(world: World) -> None:
    ex = _executive(world)
    out = ex.on_frame(np.zeros((10, 10, 3), np.uint8), 0.0)
    assert out.status is Status.INVALID_INPUT
    assert "image" in out.message
    assert out.pose is None
    assert out.obstacles is None
    assert ex.published is None


@pytest.mark.parametrize(
    ("rule", "value"),
    [("obstacle_tolerance", -0.1), ("obstacle_period", 0.0), ("obstacle_every", 0)],
)
def test_bad_rules(rule: str, value: float) -> None:
    with pytest.raises(VisionError, match=rule):
        LocaliserRules(**{rule: value})  # type: ignore[arg-type]


def test_no_frame_for_stale_timeout_is_stale_input_and_a_bad_frame_counts_as_input(
    world: World,
) -> None:
    loc = Localiser(default_calibration(world.field_size), track=True)
    ex = LocaliserExecutive(loc, LocaliserRules(stale_timeout=0.5), started=10.0)
    assert ex.check_input(10.4) is None
    assert ex.check_input(10.6) == (Status.STALE_INPUT, "no image received yet")
    out = ex.on_bad_frame(10.7, "encoding 'rgb16' not supported")
    assert (out.status, out.message) == (
        Status.INVALID_INPUT,
        "image_raw: encoding 'rgb16' not supported",
    )
    assert ex.check_input(11.1) is None
    assert ex.check_input(11.3) == (Status.STALE_INPUT, "no image for more than 0.5 s")
    with pytest.raises(VisionError, match="stale_timeout"):
        LocaliserRules(stale_timeout=0.0)


def test_a_camera_resending_one_image_is_frozen_stale_input_without_poses(world: World) -> None:
    """A hung driver that repeats its last frame with new stamps: after ``frozen_timeout``
    no pose (the robot must not drive on a picture of the past), then a new frame resumes."""
    loc = Localiser(default_calibration(world.field_size), track=True)
    ex = LocaliserExecutive(loc, LocaliserRules(frozen_timeout=0.25))
    a, b = _frames(world, (0.3, 0.3, 0.7), 2)
    outs = [ex.on_frame(a.copy(), t) for t in (0.0, 0.1, 0.2, 0.3, 0.4)]
    assert [o.pose is not None for o in outs] == [True, True, True, False, False]
    assert outs[-1].status is Status.STALE_INPUT
    assert "frozen: the same image for 0.40 s" in outs[-1].message
    assert ex.on_frame(b, 0.5).pose is not None, "a new frame did not resume"
    off = LocaliserExecutive(loc, LocaliserRules(frozen_timeout=0.0))
    assert all(off.on_frame(a, t).pose is not None for t in (0.0, 0.5, 1.0))

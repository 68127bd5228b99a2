"""FrameFaults: a faulty camera's frame stream (loss, delay, freeze), without ROS."""

from __future__ import annotations

import pytest

from hierplan.faults import FaultError, FrameFaults


def run(ff: FrameFaults[float, int], frames: int, period: float = 0.1) -> list[tuple[float, int]]:
    out: list[tuple[float, int]] = []
    for k in range(frames):
        now = k * period
        ff.offer(now, now, k)
        out += ff.due(now)
    return out


def test_without_faults_every_frame_is_published_at_once_unchanged() -> None:
    assert run(FrameFaults(), 5) == [(k * 0.1, k) for k in range(5)]


def test_frame_loss_drops_about_the_rate_and_is_reproducible_from_the_seed() -> None:
    a = run(FrameFaults(drop_rate=0.3, seed=7), 5000)
    b = run(FrameFaults(drop_rate=0.3, seed=7), 5000)
    c = run(FrameFaults(drop_rate=0.3, seed=8), 5000)
    assert a == b
    assert a != c
    assert 0.27 < 1.0 - len(a) / 5000 < 0.33
    assert [p for _, p in a] == sorted(p for _, p in a)  # order kept


def test_delayed_frames_keep_their_render_stamp_and_arrive_after_the_delay() -> None:
    ff: FrameFaults[float, int] = FrameFaults(delay=0.3)
    published: list[tuple[float, float, int]] = []
    for k in range(20):
        now = k * 0.1
        ff.offer(now, now, k)
        published += [(now, s, p) for s, p in ff.due(now)]
    assert [p for _, _, p in published] == list(range(17))
    for at, stamp, payload in published:
        assert stamp == pytest.approx(payload * 0.1)
        assert at - stamp >= 0.3 - 1e-9


def test_a_frozen_camera_repeats_the_last_image_with_new_stamps_then_thaws() -> None:
    ff: FrameFaults[float, int] = FrameFaults()
    assert run(ff, 3)[-1] == (0.2, 2)
    ff.configure(0.0, 0.0, "repeat")
    frozen = []
    for k in range(3, 6):
        ff.offer(k, float(k), k)
        frozen += ff.due(k)
    assert frozen == [(3.0, 2), (4.0, 2), (5.0, 2)]
    ff.configure(0.0, 0.0, "")
    ff.offer(6, 6.0, 6)
    assert ff.due(6) == [(6.0, 6)]


def test_a_silent_camera_publishes_nothing() -> None:
    ff: FrameFaults[float, int] = FrameFaults(freeze="silent")
    assert run(ff, 10) == []


@pytest.mark.parametrize(
    ("drop_rate", "delay", "freeze", "match"),
    [
        (1.0, 0.0, "", "drop_rate"),
        (-0.1, 0.0, "", "drop_rate"),
        (float("nan"), 0.0, "", "drop_rate"),
        (0.0, -1.0, "", "delay"),
        (0.0, 2.5, "", "delay"),
        (0.0, float("inf"), "", "delay"),
        (0.0, 0.0, "stuck", "freeze"),
    ],
)
def test_invalid_settings_are_refused_and_the_old_ones_kept(
    drop_rate: float, delay: float, freeze: str, match: str
) -> None:
    ff: FrameFaults[float, int] = FrameFaults(drop_rate=0.1)
    with pytest.raises(FaultError, match=match):
        ff.configure(drop_rate, delay, freeze)
    assert (ff.drop_rate, ff.delay, ff.freeze) == (0.1, 0.0, "")

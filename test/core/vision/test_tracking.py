"""ObstacleTracker: stable ids, persistence, velocity with covariance and the moving / static
decision, on synthetic outlines and on frames rendered with the camera's noise and localised
as the localiser node does (LocaliserExecutive, frame stamps)."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from hierplan.geometry import ConvexPolygon
from hierplan.vision import Localiser, Renderer, RenderOptions, Track, VisionError
from hierplan.vision.calibration import default_calibration
from hierplan.vision.executive import LocaliserExecutive, LocaliserRules
from hierplan.vision.tracking import ObstacleTracker
from hierplan.world import World, load_world, parse_world

RATE = 30.0  # Hz, the sim camera's


def _square(cx: float, cy: float, s: float = 0.08) -> ConvexPolygon:
    return ConvexPolygon.from_vertices(
        [[cx - s, cy - s], [cx + s, cy - s], [cx + s, cy + s], [cx - s, cy + s]]
    )


def _world(*obstacles: Any, field: tuple[float, float] = (3.0, 2.0)) -> World:
    return parse_world(
        {"field": list(field), "start": [0.2, 0.2, 0.0], "goal": [2.8, 1.8],
         "obstacles": list(obstacles)}
    )  # fmt: skip


def _centre(world: World, oid: int, t: float) -> np.ndarray:
    return np.asarray(dict(world.obstacles_at(t))[oid].centroid)


def _velocity(world: World, oid: int, t: float) -> np.ndarray:
    h = 1e-3
    return (_centre(world, oid, t + h) - _centre(world, oid, t)) / h


def _run(
    world: World,
    seconds: float,
    pose: Callable[[float], tuple[float, float, float] | None] = lambda t: None,
    skip: Callable[[float], bool] = lambda t: False,
    seed: int = 0,
) -> list[tuple[float, list[Track]]]:
    """Render ``world`` at RATE for ``seconds`` (webcam noise and blur), localise every frame
    not ``skip``ped through the executive with its stamp; the tracks after each frame."""
    cal = default_calibration(world.field_size, 320, 240, 0.0)
    render = Renderer(world, cal, RenderOptions(noise=2.0, blur=0.7))
    ex = LocaliserExecutive(Localiser(cal, track=True), LocaliserRules(frozen_timeout=0.0))
    rng = np.random.default_rng(seed)
    out = []
    for k in range(int(seconds * RATE)):
        t = k / RATE
        if skip(t):
            continue
        frame = ex.on_frame(render.render(pose(t), rng, t), now=t + 0.01, stamp=t)
        if frame.tracks is not None:
            out.append((t, frame.tracks))
    return out


def _match(world: World, t: float, tracks: list[Track]) -> dict[int, Track]:
    """Each obstacle present at ``t`` -> the track nearest its centroid (within 5 cm)."""
    found = {}
    for oid, _ in world.obstacles_at(t):
        c = _centre(world, oid, t)
        near = [tr for tr in tracks if math.dist(tr.position, c) < 0.05]
        if near:
            found[oid] = min(near, key=lambda tr: math.dist(tr.position, c))
    return found


def _finite(tracks: list[Track]) -> bool:
    vals = [v for tr in tracks for v in (*tr.position, *tr.velocity, *tr.velocity_cov)]
    return all(math.isfinite(v) for v in vals)


# ----- synthetic outlines ---------------------------------------------------------------------
def test_constant_velocity_is_estimated_with_a_shrinking_covariance_and_called_moving() -> None:
    tr = ObstacleTracker()
    rng = np.random.default_rng(3)
    history = []
    for k in range(90):
        t = k / RATE
        noise = rng.normal(0.0, 5e-4, 4)
        tr.update(
            [_square(1.0 + 0.05 * t + noise[0], 1.0 + noise[1]), _square(2.0 + noise[2], 1.0)],
            stamp=t,
        )
        history.append(tr.tracks())
    mover, still = history[-1]
    assert (mover.id, still.id) == (0, 1)
    assert math.dist(mover.velocity, (0.05, 0.0)) < 0.01
    assert mover.moving
    assert not still.moving
    assert math.hypot(*still.velocity) < 0.005
    assert mover.velocity_cov[0] < history[5][0].velocity_cov[0]
    assert mover.velocity_cov[1] == mover.velocity_cov[2] == 0.0
    assert not any(t.moving for tracks in history for t in tracks if t.id == 1)


def test_frames_out_of_order_or_repeated_change_nothing() -> None:
    tr = ObstacleTracker(confirm=1, window=1)
    tr.update([_square(1.0, 1.0)], stamp=1.0)
    tr.update([_square(1.01, 1.0)], stamp=1.1)
    before = tr.tracks()
    assert tr.update([_square(1.5, 1.0)], stamp=1.05) == tr.confirmed()  # out of order
    tr.update([_square(1.5, 1.0)], stamp=1.1)  # the same stamp again
    assert tr.dropped == 2
    assert tr.tracks() == before
    with pytest.raises(VisionError, match="stamp"):
        tr.update([_square(1.0, 1.0)], stamp=math.nan)


def test_a_long_gap_between_frames_keeps_the_tracks_and_stays_finite() -> None:
    tr = ObstacleTracker(miss_timeout=0.5)
    for k in range(30):
        tr.update([_square(1.0 + 0.002 * k, 1.0)], stamp=k / RATE)
    tr.update([_square(1.0 + 0.002 * 60, 1.0)], stamp=60 / RATE)  # a second of frames lost
    (track,) = tr.tracks()
    assert track.id == 0
    assert _finite([track])
    for k in range(61, 90):  # a frame without it, then more: it survives
        tr.update([] if k == 61 else [_square(1.0 + 0.002 * k, 1.0)], stamp=k / RATE)
    assert [t.id for t in tr.tracks()] == [0]
    assert math.dist(tr.tracks()[0].velocity, (0.06, 0.0)) < 0.01


def test_a_missed_obstacle_goes_after_forget_after_frames_and_miss_timeout() -> None:
    tr = ObstacleTracker(confirm=1, window=1, forget_after=2, miss_timeout=0.5)
    tr.update([_square(1.0, 1.0)], stamp=0.0)
    for k in range(1, 15):  # 0.47 s of frames without it: more than 2 frames, not 0.5 s
        assert [t.id for t in tr.update([], stamp=k / RATE)] == [0]
    assert tr.update([], stamp=16 / RATE) == []


def test_an_outline_that_changes_area_keeps_the_filter_and_its_outline() -> None:
    """The robot covering half of a standing obstacle shifts its centroid by 4 cm: neither a
    velocity nor a new outline, and it is never called moving."""
    tr = ObstacleTracker(confirm=1, window=1)
    whole = _square(1.0, 1.0)
    half = ConvexPolygon.from_vertices([[0.92, 0.92], [1.0, 0.92], [1.0, 1.08], [0.92, 1.08]])
    for k in range(60):
        tr.update([half if 20 <= k < 40 else whole], stamp=k / RATE)
        (track,) = tr.tracks()
        assert not track.moving
        assert track.pieces == (whole,)
        assert math.hypot(*track.velocity) < 1e-3


def test_a_mover_turning_while_its_outline_is_reused_keeps_its_id() -> None:
    """The detector reuses a 5 cm mover's outline (its dark mask did not change) for 12 frames
    while the mover turns from +x to +y at 9 cm/s; the prediction runs on in +x, outside the
    next fresh outline and 5 cm from its centroid."""
    tr = ObstacleTracker()
    rng = np.random.default_rng(5)
    speed, half = 0.09, 0.025
    for k in range(60):
        x = 1.0 + speed * k / RATE + rng.normal(0, 5e-4)
        tr.update([_square(x, 1.0, half)], stamp=k / RATE)
    (track,) = tr.tracks()
    assert track.moving
    corner = 1.0 + speed * 59 / RATE
    held = _square(corner, 1.0, half)
    for k in range(60, 72):
        tr.update([held], stamp=k / RATE)
    for k in range(72, 90):
        up = speed * (k - 59) / RATE
        tr.update([_square(corner + rng.normal(0, 5e-4), 1.0 + up, half)], stamp=k / RATE)
        assert [t.id for t in tr.tracks()] == [track.id], k
    assert math.dist(tr.tracks()[0].position, (corner, 1.0 + speed * 30 / RATE)) < 0.005


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"match_distance": 0.0}, "match_distance"),
        ({"accel_noise": -1.0}, "accel_noise"),
        ({"measurement_sigma": math.nan}, "measurement_sigma"),
        ({"miss_timeout": -0.1}, "miss_timeout"),
        ({"moving_chi2": 5.0, "static_chi2": 6.0}, "static_chi2"),
        ({"confirm": 4, "window": 3}, "confirm"),
        ({"merge_overlap": 0.0}, "merge_overlap"),
        ({"split_area_ratio": 1.0}, "split_area_ratio"),
    ],
)
def test_bad_parameters_are_named(kwargs: dict[str, float], match: str) -> None:
    with pytest.raises(VisionError, match=match):
        ObstacleTracker(**kwargs)  # type: ignore[arg-type]


# ----- rendered frames through the executive ---------------------------------------------------
BOX = [[0.5, 0.9], [0.66, 0.9], [0.66, 1.06], [0.5, 1.06]]


def test_a_box_at_constant_velocity_keeps_its_id_and_is_moving_with_its_speed() -> None:
    world = _world({"outline": BOX, "motion": {"velocity": [0.06, 0.02]}},
                   [[2.2, 1.4], [2.5, 1.4], [2.4, 1.7]])  # fmt: skip
    runs = _run(world, 8.0)
    ids = {oid: set() for oid in (0, 1)}
    for t, tracks in runs:
        assert _finite(tracks)
        for oid, tr in _match(world, t, tracks).items():
            ids[oid].add(tr.id)
            assert not (oid == 1 and tr.moving)
            if oid == 0 and t > 1.0:
                assert tr.moving, t
                assert math.dist(tr.velocity, _velocity(world, 0, t)) < 0.01, t
    assert all(len(v) == 1 for v in ids.values()), ids


def test_a_patrol_round_corners_stays_one_moving_track_and_recovers_its_velocity() -> None:
    square = [[0.8, 0.6], [1.6, 0.6], [1.6, 1.4], [0.8, 1.4]]
    world = _world({"outline": [[0.72, 0.52], [0.88, 0.52], [0.88, 0.68], [0.72, 0.68]],
                    "motion": {"patrol": {"path": square, "speed": 0.08}}})  # fmt: skip
    runs = _run(world, 24.0)  # 1.9 laps: 7 corners, every 10 s
    errors, ids = [], set()
    for t, tracks in runs:
        (tr,) = tracks
        ids.add(tr.id)
        if t > 1.0:
            assert tr.moving, t  # the corners never make it static
        corner = min(abs(t - 10.0 * k) for k in range(4))
        if t > 1.0 and corner > 1.0:  # away from the corners it is on the speed
            errors.append(math.dist(tr.velocity, _velocity(world, 0, t)))
    assert ids == {0}
    assert np.percentile(errors, 95) < 0.01


def test_an_obstacle_dropped_in_mid_run_gets_a_new_id_and_is_static() -> None:
    world = _world(BOX, {"outline": [[1.5, 1.0], [1.7, 1.0], [1.6, 1.2]], "appear_at": 2.0})
    runs = _run(world, 5.0)
    before = {tr.id for t, tracks in runs if t < 2.0 for tr in tracks}
    after = [tracks for t, tracks in runs if t > 2.2]
    assert before == {0}
    assert all({tr.id for tr in tracks} == {0, 1} for tracks in after)
    assert not any(tr.moving for tracks in after for tr in tracks)


def test_two_obstacles_passing_close_keep_their_ids() -> None:
    """Two 12 cm boxes on parallel lanes 16 cm apart (4 cm = 3.4 px of floor between them)
    passing in opposite directions at 8 cm/s."""
    a = [[0.4, 0.84], [0.52, 0.84], [0.52, 0.96], [0.4, 0.96]]
    b = [[2.4, 1.0], [2.52, 1.0], [2.52, 1.12], [2.4, 1.12]]
    world = _world({"outline": a, "motion": {"velocity": [0.08, 0.0]}},
                   {"outline": b, "motion": {"velocity": [-0.08, 0.0]}})  # fmt: skip
    runs = _run(world, 20.0)  # they pass at t = 12.3 s
    seen: dict[int, set[int]] = {0: set(), 1: set()}
    for t, tracks in runs:
        for oid, tr in _match(world, t, tracks).items():
            seen[oid].add(tr.id)
    assert seen == {0: {0}, 1: {1}}


STANDING = [[1.42, 0.92], [1.58, 0.92], [1.58, 1.08], [1.42, 1.08]]  # 16 cm, at (1.5, 1.0)


def _crossing(world: World, seconds: float) -> None:
    """Obstacle 0 stands, obstacle 1 drives into and out of it (one region in the image for
    seconds): the standing one keeps its first id, stays within 1 cm of where it stands and is
    never called moving; the mover has one id whenever it is apart from it (before and after
    the merge), never the standing one's."""
    runs = _run(world, seconds)
    standing_id = None
    mover_ids: set[int] = set()
    apart_after = 0
    merged = False
    for t, tracks in runs:
        assert _finite(tracks)
        c0, c1 = _centre(world, 0, t), _centre(world, 1, t)
        near = [tr for tr in tracks if math.dist(tr.position, c0) < 0.01]
        assert near, t
        standing_id = near[0].id if standing_id is None else standing_id
        assert standing_id in {tr.id for tr in near}, t
        assert not any(tr.moving for tr in tracks if tr.id == standing_id), t
        if math.dist(c0, c1) < 0.2:  # touching or overlapping in the image
            merged = True
            continue
        mover = [tr for tr in tracks if math.dist(tr.position, c1) < 0.05]
        if t > 1.0 and mover:
            mover_ids.add(mover[0].id)
            apart_after += merged
    assert merged
    assert apart_after > 30  # seen apart again after the merge
    assert len(mover_ids) == 1, mover_ids
    assert standing_id not in mover_ids


def test_a_mover_driving_across_a_standing_obstacle_keeps_both_ids_and_it_standing() -> None:
    """A 10 cm box at 6 cm/s drives across the standing box, overlapping half of it in the
    image for 5 s."""
    mover = [[0.85, 0.99], [0.95, 0.99], [0.95, 1.09], [0.85, 1.09]]
    world = _world(STANDING, {"outline": mover, "motion": {"velocity": [0.06, 0.0]}})
    _crossing(world, 16.0)


def test_a_mover_turning_inside_a_standing_obstacle_keeps_both_ids_and_it_standing() -> None:
    """A 10 cm box patrolling at 8 cm/s turns a corner of its path inside the standing box and
    leaves it at a right angle: its prediction through the merge goes the old way."""
    mover = [[0.95, 0.95], [1.05, 0.95], [1.05, 1.05], [0.95, 1.05]]
    path = [[1.0, 1.0], [1.47, 1.0], [1.47, 1.5], [1.0, 1.5]]
    world = _world(
        STANDING, {"outline": mover, "motion": {"patrol": {"path": path, "speed": 0.08}}}
    )
    _crossing(world, 12.0)


def test_frame_loss_keeps_ids_and_velocity() -> None:
    world = _world({"outline": BOX, "motion": {"velocity": [0.07, 0.0]}})
    runs = _run(world, 8.0, skip=lambda t: 3.0 <= t < 3.7 or (t > 5.0 and int(t * RATE) % 3 > 0))
    assert {tr.id for _, tracks in runs for tr in tracks} == {0}
    late = [tracks[0] for t, tracks in runs if t > 4.5]
    assert all(tr.moving for tr in late)
    assert max(math.dist(tr.velocity, (0.07, 0.0)) for tr in late) < 0.01


def test_a_concave_moving_obstacle_is_one_track() -> None:
    ell = [[0.4, 0.4], [0.8, 0.4], [0.8, 0.55], [0.55, 0.55], [0.55, 0.9], [0.4, 0.9]]
    world = _world({"outline": ell, "motion": {"velocity": [0.05, 0.03]}})
    runs = _run(world, 4.0)
    for t, tracks in runs:
        assert {tr.id for tr in tracks} == {0}
        assert len(tracks[0].pieces) >= 2
        if t > 1.0:
            assert tracks[0].moving


@pytest.mark.slow
def test_standing_obstacles_are_never_called_moving_while_the_robot_drives_past() -> None:
    """The paper's six obstacles, webcam noise, 40 s with the robot driving a loop past and
    touching their outlines in the image (its top masked out of them)."""
    world = load_world("paper_known")

    def pose(t: float) -> tuple[float, float, float]:
        a = 2.0 * math.pi * t / 20.0
        return (1.83 + 1.0 * math.cos(a), 1.22 + 0.75 * math.sin(a), a + math.pi / 2)

    runs = _run(world, 40.0, pose=pose, seed=7)
    assert len(runs) > 1000
    for _, tracks in runs:
        assert _finite(tracks)
        assert not any(tr.moving for tr in tracks)
    assert {tr.id for _, tracks in runs[-10:] for tr in tracks} == set(range(6))

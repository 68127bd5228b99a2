"""Random worlds: deterministic, valid, obstacles wide enough, and reachable for the grown disc."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import shapely
from hypothesis import example, given, settings
from hypothesis import strategies as st

from hierplan.geometry import ConvexPolygon
from hierplan.sim.worlds import (
    WorldGenerationError,
    dump_world,
    planning_radius,
    random_concave_world,
    random_world,
    random_worlds,
    reachable,
)
from hierplan.world import Robot, World, load_world, world_to_dict
from test.core.sim.conftest import obstacle_counts, seeds


def box(x0: float, y0: float, x1: float, y1: float) -> ConvexPolygon:
    return ConvexPolygon.from_vertices([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])


def hand_world(*obstacles: ConvexPolygon, field: tuple[float, float] = (2.0, 1.5)) -> World:
    return World(
        field_size=field,
        robot=Robot(),
        start=(0.25, 0.25, 0.0),
        goal=(field[0] - 0.25, field[1] - 0.25),
        obstacles=obstacles,
        name="hand",
        obstacle_ids=tuple(range(len(obstacles))),
    )


def widths(poly: ConvexPolygon) -> list[float]:
    """Width of the polygon across each edge's normal (brute force over every pair)."""
    v = poly.vertices
    out = []
    for i in range(len(v)):
        e = v[(i + 1) % len(v)] - v[i]
        n = np.array([-e[1], e[0]]) / math.hypot(*e)
        out.append(float(max(abs((p - v[i]) @ n) for p in v)))
    return out


@given(n=obstacle_counts, seed=seeds)
@example(n=6, seed=0)
@example(n=8, seed=2**32 - 1)
@settings(max_examples=15)
def test_random_world_is_valid_and_reachable(n: int, seed: int) -> None:
    w = random_world(n, seed)
    assert len(w.obstacles) == n
    assert w.collisions() == []
    assert w.start[:2] == (0.25, 0.25)
    assert -math.pi <= w.start[2] <= math.pi
    assert w.goal == pytest.approx((w.width - 0.25, w.height - 0.25))
    field = shapely.box(0.0, 0.0, w.width, w.height)
    shapes = [shapely.Polygon(p.vertices) for p in w.obstacles]
    for p, s in zip(w.obstacles, shapes, strict=True):
        assert 3 <= len(p.vertices) <= 8
        assert min(widths(p)) >= 0.04  # minimum width, in every direction
        assert field.contains(s)
    for i, a in enumerate(shapes):
        for b in shapes[i + 1 :]:
            assert not a.intersects(b)
    assert reachable(w, Robot().radius + 0.02)


def test_random_world_is_deterministic_per_seed() -> None:
    assert world_to_dict(random_world(6, 7)) == world_to_dict(random_world(6, 7))
    assert world_to_dict(random_world(6, 7)) != world_to_dict(random_world(6, 8))
    assert random_world(12, 1017).name == "random-12-s1017"


def test_six_obstacles_fill_the_papers_field() -> None:
    assert random_world(6, 0).field_size == (3.6576, 2.4384)
    # Twice the obstacles, twice the area: the density stays the paper's.
    assert math.prod(random_world(12, 0).field_size) == pytest.approx(2 * 3.6576 * 2.4384, 1e-3)


def test_obstacle_sizes_vary_small_and_large() -> None:
    extent = [
        max(math.dist(a, b) for a in p.vertices for b in p.vertices)
        for s in range(3)
        for p in random_world(25, s).obstacles
    ]
    assert any(d <= 0.1 for d in extent)  # some small ones
    assert sum(0.12 <= d <= 0.251 for d in extent) > len(extent) / 2  # mostly 12-25 cm


def test_random_worlds_cycle_counts_and_seeds() -> None:
    worlds = list(random_worlds(4, obstacles=(1, 2), seed=5))
    assert [len(w.obstacles) for w in worlds] == [1, 2, 1, 2]
    assert [w.name for w in worlds] == ["random-1-s5", "random-2-s6", "random-1-s7", "random-2-s8"]


def test_negative_count_is_refused() -> None:
    with pytest.raises(WorldGenerationError, match="n_obstacles must be >= 0"):
        random_world(-1, 0)


def test_wall_across_the_field_is_unreachable() -> None:
    assert reachable(hand_world(), planning_radius())
    assert not reachable(hand_world(box(0.0, 0.7, 2.0, 0.8)), planning_radius())


def test_gap_narrower_than_the_grown_disc_is_closed() -> None:
    r = planning_radius()

    def gap_world(gap: float) -> World:
        # A wall across the field with one gap of ``gap`` metres centred on x = 1.
        return hand_world(box(0.0, 0.7, 1.0 - gap / 2, 0.8), box(1.0 + gap / 2, 0.7, 2.0, 0.8))

    assert reachable(gap_world(2 * r + 0.03), r)
    assert not reachable(gap_world(2 * r - 0.002), r)
    # The bare robot fits through where the grown disc does not.
    assert reachable(gap_world(2 * r - 0.002), Robot().radius)


def test_goal_boxed_in_is_unreachable() -> None:
    # The goal (1.75, 1.25) in a room of two walls and the field's corner.
    room = (box(1.5, 1.0, 2.0, 1.05), box(1.5, 1.0, 1.55, 1.5))
    assert not reachable(hand_world(*room), planning_radius())


def test_reachable_refuses_bad_arguments() -> None:
    with pytest.raises(ValueError, match="radius"):
        reachable(hand_world(), -0.1)
    with pytest.raises(ValueError, match="resolution"):
        reachable(hand_world(), 0.1, resolution=0.0)


def test_dump_world_reads_back_identical(tmp_path: Path) -> None:
    w = random_world(12, 3)
    path = dump_world(w, tmp_path / "sub" / "w.yaml")
    back = load_world(path)
    assert world_to_dict(back) == world_to_dict(w)
    assert back.name == "random-12-s3"
    assert reachable(back, planning_radius())
    assert [p.name for p in path.parent.iterdir()] == ["w.yaml"]  # no temporary file left


@settings(max_examples=15, deadline=None)
@given(n=st.integers(min_value=1, max_value=8), seed=seeds)
@example(n=6, seed=0)
def test_random_concave_world_is_valid_reachable_and_reads_back(n: int, seed: int) -> None:
    import tempfile

    world = random_concave_world(n, seed)
    assert world.name == f"concave-{n}-s{seed}"
    assert len(world.outlines) == n
    assert world.collisions() == []
    assert reachable(world, planning_radius(world.robot))
    shapes = [shapely.Polygon(o.vertices) for o in world.outlines]
    assert all(s.is_valid for s in shapes)
    for i, a in enumerate(shapes):
        assert all(a.distance(b) > 0 for b in shapes[i + 1 :])
    with tempfile.TemporaryDirectory() as d:
        back = load_world(dump_world(world, Path(d) / "w.yaml"))
    assert back.outline_ids == world.outline_ids
    assert [len(o.pieces) for o in back.outlines] == [len(o.pieces) for o in world.outlines]


def test_random_concave_worlds_hold_ls_and_us() -> None:
    worlds = [random_concave_world(6, s) for s in range(4)]
    concave = [o for w in worlds for o in w.outlines if not o.convex]
    assert concave
    assert {len(o.vertices) for o in concave} == {6, 8}  # both Ls and Us
    assert random_concave_world(6, 1).outlines[0].vertices.tolist() == (
        worlds[1].outlines[0].vertices.tolist()
    )
    with pytest.raises(WorldGenerationError, match="concave_share"):
        random_concave_world(6, 0, concave_share=1.5)

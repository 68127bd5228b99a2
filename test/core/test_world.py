"""The world loader accepts the bundled worlds and refuses every malformed file by key and fault."""

from __future__ import annotations

import subprocess
from pathlib import Path
from typing import Any

import pytest
import yaml

from hierplan.world import (
    BUNDLED_WORLDS,
    WorldError,
    bundled_world_path,
    load_world,
    parse_world,
    world_to_dict,
)

REPO = Path(__file__).resolve().parents[2]


def good() -> dict[str, Any]:
    return {
        "field": [3.6576, 2.4384],
        "robot": {
            "radius": 0.09,
            "wheel_radius": 0.0254,
            "wheel_separation": 0.1397,
            "max_wheel_speed": 0.1524,
            "min_wheel_speed": 0.0,
        },
        "start": [0.25, 0.25, 0.0],
        "goal": [3.4, 2.19],
        "obstacles": [[[0.9, 1.16], [0.79, 1.22], [0.72, 1.44], [0.96, 1.58]]],
    }


@pytest.mark.parametrize("name", BUNDLED_WORLDS)
def test_bundled_worlds_load_and_are_clear(name: str) -> None:
    world = load_world(bundled_world_path(name))
    assert world.obstacles
    assert world.collisions() == []


def test_paper_known_world_matches_the_paper() -> None:
    w = load_world("paper_known")
    assert w.field_size == pytest.approx((12 * 0.3048, 8 * 0.3048))
    assert len(w.obstacles) == 6
    assert w.robot.max_wheel_speed == pytest.approx(6 * 0.0254)
    assert w.unknown is None
    u = load_world("paper_unknown")
    assert u.unknown is not None
    assert u.unknown.grid_cells == (50, 50)
    assert u.unknown.sensor_horizon == 10


def test_obstacles_are_normalised_counter_clockwise() -> None:
    data = good()
    data["obstacles"] = [[[0, 0], [0, 1], [1, 1], [1, 0]]]  # clockwise
    w = parse_world(data)
    assert w.obstacles[0].area == pytest.approx(1.0)


def test_round_trip_through_a_file(tmp_path: Path) -> None:
    w = load_world("paper_known")
    p = tmp_path / "w.yaml"
    p.write_text(yaml.safe_dump(world_to_dict(w)))
    w2 = load_world(p)
    assert w2.field_size == w.field_size
    assert len(w2.obstacles) == len(w.obstacles)
    for a, b in zip(w.obstacles, w2.obstacles, strict=True):
        assert a.vertices == pytest.approx(b.vertices, abs=1e-6)


def _set(d: dict[str, Any], path: str, value: Any) -> None:
    keys = path.split(".")
    for k in keys[:-1]:
        d = d[k]
    if value is KeyError:
        del d[keys[-1]]
    else:
        d[keys[-1]] = value


BAD = [
    ("field", KeyError, r"^field: missing required key"),
    ("start", KeyError, r"^start: missing"),
    ("goal", KeyError, r"^goal: missing"),
    ("field", "wide", r"^field: expected a list"),
    ("field", [3.0], r"^field: expected 2 numbers"),
    ("field", [0.0, 2.0], r"^field: width and height must be positive"),
    ("field", [-1.0, 2.0], r"^field: width and height must be positive"),
    ("field", [float("nan"), 2.0], r"^field\[0\]: must be finite"),
    ("field", [True, 2.0], r"^field\[0\]: expected a number"),
    ("robot.radius", 0.0, r"^robot.radius: must be positive"),
    ("robot.radius", "big", r"^robot.radius: expected a number"),
    ("robot.wheel_separation", -0.1, r"^robot.wheel_separation: must be positive"),
    ("robot.max_wheel_speed", 0.0, r"^robot.max_wheel_speed: must be positive"),
    ("robot.max_wheel_acceleration", 0.0, r"^robot.max_wheel_acceleration: must be positive"),
    (
        "robot.max_wheel_acceleration",
        float("nan"),
        r"^robot.max_wheel_acceleration: must be finite",
    ),
    ("robot.min_wheel_speed", 0.2, r"^robot.min_wheel_speed: 0.2 is above robot.max_wheel_speed"),
    ("robot.min_wheel_speed", -0.1, r"^robot.min_wheel_speed: must be >= 0"),
    ("robot.colour", "red", r"^robot.colour: unknown key"),
    ("robot", [1, 2], r"^robot: expected a mapping"),
    ("start", [5.0, 0.25, 0.0], r"^start: .* outside the field"),
    ("goal", [3.4, -0.1], r"^goal: .* outside the field"),
    ("goal", [3.4, float("inf")], r"^goal\[1\]: must be finite"),
    ("start", [1.0, 1.0, 0.0, 4.0], r"^start: expected 3 numbers"),
    ("obstacles", "many", r"^obstacles: expected a list"),
    ("obstacles", [[[0, 0], [1, 0]]], r"^obstacles\[0\]: a polygon needs at least 3 vertices"),
    (
        "obstacles",
        [[[0, 0], [1, 0], [float("nan"), 1]]],
        r"^obstacles\[0\]\[2\]\[0\]: must be finite",
    ),
    (
        "obstacles",
        [[[0, 0], [1, 1], [1, 0], [0, 1]]],
        r"^obstacles\[0\]: .*self-intersecting",
    ),
    (
        "obstacles",
        [[[0, 0], [2, 0], [2, 2], [1, -1], [0, 2]]],
        r"^obstacles\[0\]: the polygon is self-intersecting",
    ),
    ("obstacles", [[[0, 0], [1, 1], [2, 2]]], r"^obstacles\[0\]: .*zero area"),
    ("obstacles", [[[0, 0], [1, 0], [1, "a"]]], r"^obstacles\[0\]\[2\]\[1\]: expected a number"),
    ("obstacles", [[0, 0, 1]], r"^obstacles\[0\]\[0\]: expected a list of 2"),
    ("colour", "red", r"^colour: unknown key"),
    ("unknown", {"grid_cells": [50, 1]}, r"^unknown.grid_cells: expected two integers"),
    ("unknown", {"sensor_horizon": 0}, r"^unknown.sensor_horizon: expected an integer >= 1"),
]


@pytest.mark.parametrize(("key", "value", "match"), BAD, ids=[f"{k}={v!r}"[:40] for k, v, _ in BAD])
def test_malformed_world_is_refused_naming_key_and_fault(key: str, value: Any, match: str) -> None:
    data = good()
    _set(data, key, value)
    with pytest.raises(WorldError, match=match):
        parse_world(data)


def test_a_pentagram_is_refused_although_all_its_turns_agree() -> None:
    import math

    star = [[math.cos(4 * math.pi * k / 5), math.sin(4 * math.pi * k / 5)] for k in range(5)]
    data = good()
    data["obstacles"] = [[[x + 2, y + 1.2] for x, y in star]]
    with pytest.raises(WorldError, match=r"obstacles\[0\]: .*self-intersecting"):
        parse_world(data)


def test_a_polygon_a_hair_from_convex_is_taken_as_its_hull() -> None:
    # One vertex 0.04 mm inside the convex hull (was refused "not convex").
    data = good()
    data["obstacles"] = [[[1.0, 1.0], [1.5, 1.0], [1.5, 1.5], [1.25, 1.5 - 4e-5], [1.0, 1.5]]]
    w = parse_world(data)
    assert len(w.obstacles) == 1
    assert w.obstacles[0].area == pytest.approx(0.25)
    assert w.outline_polygons == ()


U_TRAP = [[1.5, 0.75], [2.1, 0.75], [2.1, 1.65], [1.5, 1.65], [1.5, 1.5], [1.95, 1.5],
          [1.95, 0.9], [1.5, 0.9]]  # fmt: skip


def test_a_concave_obstacle_becomes_convex_pieces_sharing_its_id() -> None:
    data = good()
    data["obstacles"] = [data["obstacles"][0], U_TRAP, [[0, 0], [2, 0], [1, 0.3], [1, 2]]]
    data["start"] = [0.3, 2.0, 0.0]
    w = parse_world(data)
    assert w.outline_ids == (0, 1, 2)
    assert [o.convex for o in w.outlines] == [True, False, False]
    assert len(w.obstacles) == sum(len(o.pieces) for o in w.outlines) >= 1 + 2 + 2
    assert w.obstacle_ids == tuple(i for i, o in enumerate(w.outlines) for _ in o.pieces)
    u = w.outlines[1]
    assert sum(p.area for p in u.pieces) == pytest.approx(u.area)
    assert u.area == pytest.approx(0.6 * 0.9 - 0.45 * 0.6)
    # Inside the U's notch: clear of the obstacle, not in collision.
    notch = dict(data, start=[1.6, 1.2, 0.0])
    assert parse_world(notch).collisions() == []
    arm = dict(data, start=[1.7, 0.85, 0.0])
    msgs = parse_world(arm).collisions()
    assert len(msgs) == 1
    assert "inside obstacle 1" in msgs[0]


def test_concave_outlines_round_trip_through_a_file(tmp_path: Path) -> None:
    w = load_world("concave_field")
    assert any(not o.convex for o in w.outlines)
    p = tmp_path / "w.yaml"
    p.write_text(yaml.safe_dump(world_to_dict(w)))
    w2 = load_world(p)
    assert w2.outline_ids == w.outline_ids
    for a, b in zip(w.outlines, w2.outlines, strict=True):
        assert a.vertices == pytest.approx(b.vertices, abs=1e-6)
    assert len(w2.obstacles) == len(w.obstacles)


def test_pieces_that_are_not_the_outlines_pieces_are_refused() -> None:
    import dataclasses

    w = load_world("concave_field")
    with pytest.raises(WorldError, match=r"not the .* pieces of the 3 outlines"):
        dataclasses.replace(w, obstacles=w.obstacles[1:])


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("field: [1, 2\n", "not valid YAML"),
        ("- 1\n- 2\n", "expected a mapping"),
        ("", "expected a mapping"),
    ],
)
def test_unparseable_files_are_refused(tmp_path: Path, text: str, match: str) -> None:
    p = tmp_path / "bad.yaml"
    p.write_text(text)
    with pytest.raises(WorldError, match=match):
        load_world(p)


def test_missing_file_is_refused(tmp_path: Path) -> None:
    with pytest.raises(WorldError, match="no such world file"):
        load_world(tmp_path / "nope.yaml")


def test_start_inside_an_obstacle_is_reported_with_depth() -> None:
    data = good()
    data["start"] = [0.85, 1.35, 0.0]
    msgs = parse_world(data).collisions()
    assert msgs
    assert msgs[0].startswith("start (0.850, 1.350) is ")
    assert "inside obstacle 0" in msgs[0]


def run_cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [str(REPO / "hierplan"), *args], capture_output=True, text=True, timeout=60
    )


@pytest.mark.parametrize("name", BUNDLED_WORLDS)
def test_check_world_cli_accepts_bundled_worlds(name: str) -> None:
    r = run_cli("check-world", str(bundled_world_path(name)))
    assert r.returncode == 0, r.stderr
    assert "ok" in r.stdout


def test_check_world_cli_names_the_crossing_obstacle_with_exit_2(tmp_path: Path) -> None:
    data = good()
    square = [[0.5, 2.0], [0.7, 2.0], [0.7, 2.2], [0.5, 2.2]]
    data["obstacles"] = [square, square, square, [[2, 1], [2.4, 1.4], [2.4, 1], [2, 1.4]]]
    p = tmp_path / "bad.yaml"
    p.write_text(yaml.safe_dump(data))
    r = run_cli("check-world", str(p))
    assert r.returncode == 2
    assert "obstacles[3]: " in r.stderr
    assert "self-intersecting" in r.stderr
    data["obstacles"][3] = [[2, 1], [2.4, 1], [2.4, 1.4], [2.2, 1.4 - 4e-5], [2, 1.4]]
    p.write_text(yaml.safe_dump(data))
    r = run_cli("check-world", str(p))
    assert r.returncode == 0, r.stderr


def test_check_world_cli_refuses_malformed_with_exit_2(tmp_path: Path) -> None:
    data = good()
    data["robot"]["min_wheel_speed"] = 1.0
    p = tmp_path / "bad.yaml"
    p.write_text(yaml.safe_dump(data))
    r = run_cli("check-world", str(p))
    assert r.returncode == 2
    assert "robot.min_wheel_speed" in r.stderr


def test_check_world_cli_refuses_start_in_collision(tmp_path: Path) -> None:
    data = good()
    data["goal"] = [0.85, 1.35]
    p = tmp_path / "bad.yaml"
    p.write_text(yaml.safe_dump(data))
    r = run_cli("check-world", str(p))
    assert r.returncode == 2
    assert "goal (0.850, 1.350)" in r.stderr

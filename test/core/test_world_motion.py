"""The world loader refuses every malformed moving obstacle by key and fault (exit 2 from
check-world): NaN or infinite numbers, a speed that is not positive, waypoint times that do not
increase, a patrol of fewer than 2 points, a motion that leaves the field, unknown keys."""

from __future__ import annotations

import math
import subprocess
from pathlib import Path
from typing import Any

import pytest
import yaml

from hierplan.world import WorldError, parse_world

REPO = Path(__file__).resolve().parents[2]
SQUARE = [[0.4, 0.4], [0.6, 0.4], [0.6, 0.6], [0.4, 0.6]]


def data(**obstacle: Any) -> dict[str, Any]:
    return {
        "field": [3.0, 2.0],
        "start": [0.2, 1.8],
        "goal": [2.8, 1.8],
        "obstacles": [SQUARE, {"outline": SQUARE, **obstacle}],
    }


BAD = [
    ({"motion": {"velocity": [math.nan, 0.0]}}, r"obstacles\[1\]\.motion\.velocity\[0\]: must be finite"),
    ({"motion": {"velocity": [0.1, math.inf]}}, r"obstacles\[1\]\.motion\.velocity\[1\]: must be finite"),
    ({"motion": {"velocity": [0.1]}}, r"obstacles\[1\]\.motion\.velocity: expected 2 numbers"),
    ({"motion": {"patrol": {"path": [[0.5, 0.5], [1.0, 0.5]], "speed": -0.1}}},
     r"obstacles\[1\]\.motion\.patrol\.speed: must be positive"),
    ({"motion": {"patrol": {"path": [[0.5, 0.5], [1.0, 0.5]], "speed": 0.0}}},
     r"obstacles\[1\]\.motion\.patrol\.speed: must be positive"),
    ({"motion": {"patrol": {"path": [[0.5, 0.5], [1.0, 0.5]], "speed": math.nan}}},
     r"obstacles\[1\]\.motion\.patrol\.speed: must be finite"),
    ({"motion": {"patrol": {"path": [[0.5, 0.5]], "speed": 0.1}}},
     r"obstacles\[1\]\.motion\.patrol\.path: needs at least 2 points, got 1"),
    ({"motion": {"patrol": {"path": [[0.5, 0.5], [0.5, 0.5]], "speed": 0.1}}},
     r"obstacles\[1\]\.motion\.patrol\.path: the path has zero length"),
    ({"motion": {"patrol": {"path": [[0.5, 0.5], [1.0, math.inf]], "speed": 0.1}}},
     r"obstacles\[1\]\.motion\.patrol\.path\[1\]\[1\]: must be finite"),
    ({"motion": {"patrol": {"path": [[0.5, 0.5], [2.95, 0.5]], "speed": 0.1}}},
     r"obstacles\[1\]\.motion\.patrol\.path\[1\]: the obstacle leaves the field"),
    ({"motion": {"patrol": {"path": [[0.5, 0.5], [1.0, 0.5]]}}},
     r"obstacles\[1\]\.motion\.patrol\.speed: missing required key"),
    ({"motion": {"waypoints": [[0.0, 0.5, 0.5], [2.0, 1.0, 0.5], [2.0, 1.5, 0.5]]}},
     r"obstacles\[1\]\.motion\.waypoints\[2\]\[0\]: time 2.0 s is not after the previous 2.0 s"),
    ({"motion": {"waypoints": [[3.0, 0.5, 0.5], [1.0, 1.0, 0.5]]}},
     r"obstacles\[1\]\.motion\.waypoints\[1\]\[0\]: time 1.0 s is not after"),
    ({"motion": {"waypoints": [[-1.0, 0.5, 0.5], [1.0, 1.0, 0.5]]}},
     r"obstacles\[1\]\.motion\.waypoints\[0\]\[0\]: time must be >= 0"),
    ({"motion": {"waypoints": [[0.0, 0.5, 0.5], [1.0, math.nan, 0.5]]}},
     r"obstacles\[1\]\.motion\.waypoints\[1\]\[1\]: must be finite"),
    ({"motion": {"waypoints": [[0.0, 0.5, 0.5]]}},
     r"obstacles\[1\]\.motion\.waypoints: needs at least 2 points"),
    ({"motion": {"waypoints": [[0.0, 0.5, 0.5], [9.0, 0.5, -0.2]]}},
     r"obstacles\[1\]\.motion\.waypoints\[1\]: the obstacle leaves the field"),
    ({"motion": {"velocity": [0.1, 0.0], "patrol": {}}},
     r"obstacles\[1\]\.motion: expected exactly one of velocity, patrol, waypoints"),
    ({"motion": {}}, r"obstacles\[1\]\.motion: expected exactly one of"),
    ({"motion": {"teleport": [1, 1]}}, r"obstacles\[1\]\.motion\.teleport: unknown key"),
    ({"motion": [0.1, 0.0]}, r"obstacles\[1\]\.motion: expected a mapping"),
    ({"appear_at": -1.0}, r"obstacles\[1\]\.appear_at: must be >= 0 s"),
    ({"appear_at": math.nan}, r"obstacles\[1\]\.appear_at: must be finite"),
    ({"appear_at": "soon"}, r"obstacles\[1\]\.appear_at: expected a number"),
    ({"speed": 0.1}, r"obstacles\[1\]\.speed: unknown key"),
]  # fmt: skip


@pytest.mark.parametrize(("obstacle", "match"), BAD, ids=[m for _, m in BAD])
def test_a_bad_motion_is_refused_naming_the_key(obstacle: dict[str, Any], match: str) -> None:
    with pytest.raises(WorldError, match=match):
        parse_world(data(**obstacle))


def test_an_obstacle_mapping_needs_an_outline() -> None:
    d = data()
    d["obstacles"][1] = {"motion": {"velocity": [0.1, 0.0]}}
    with pytest.raises(WorldError, match=r"obstacles\[1\]\.outline: missing required key"):
        parse_world(d)
    d["obstacles"][1] = {"outline": [[0, 0], [1, 1]]}
    with pytest.raises(WorldError, match=r"obstacles\[1\]\.outline: a polygon needs at least 3"):
        parse_world(d)


def test_a_bouncing_obstacle_must_start_inside_the_field() -> None:
    d = data(motion={"velocity": [0.1, 0.0]})
    d["obstacles"][1]["outline"] = [[-0.1, 0.4], [0.2, 0.4], [0.2, 0.6]]
    with pytest.raises(WorldError, match=r"obstacles\[1\]\.motion\.velocity: the outline .* not "
                                         r"inside the field"):  # fmt: skip
        parse_world(d)


def test_a_motion_that_touches_the_field_edge_is_accepted() -> None:
    path = [[0.5, 0.5], [2.9, 0.5], [2.9, 1.9]]  # the square's far sides reach x = 3, y = 2
    w = parse_world(data(motion={"patrol": {"path": path, "speed": 0.3}}))
    assert w.moving_ids == {1}


def test_check_world_names_the_bad_motion_with_exit_2(tmp_path: Path) -> None:
    p = tmp_path / "bad.yaml"
    p.write_text(yaml.safe_dump(data(motion={"patrol": {"path": [[0.5, 0.5]], "speed": 0.1}})))
    r = subprocess.run(
        [str(REPO / "hierplan"), "check-world", str(p)], capture_output=True, text=True, timeout=60
    )
    assert r.returncode == 2
    assert "obstacles[1].motion.patrol.path: needs at least 2 points, got 1" in r.stderr


def test_check_world_summarises_the_moving_obstacles_of_the_bundled_moving_field() -> None:
    r = subprocess.run(
        [str(REPO / "hierplan"), "check-world", "moving_field"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 0, r.stderr
    assert (
        "moving obstacles: 1 patrol, 1 velocity, 1 waypoints; 1 appearing after t = 0" in r.stdout
    )

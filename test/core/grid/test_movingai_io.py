"""Moving AI .map/.scen parsing: round trips and a clear, line-numbered error for bad files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hierplan.grid import (
    GridError,
    MapFormatError,
    OccupancyGrid,
    ScenarioFormatError,
    check_scenarios,
    parse_map,
    parse_scenarios,
    read_map,
    read_scenarios,
    write_map,
)

GOOD_MAP = "type octile\nheight 3\nwidth 4\nmap\n.@..\nTGSW\n...O\n"
GOOD_SCEN = "version 1\n0\tmaps/x.map\t4\t3\t0\t0\t3\t0\t3.41421\n1\tx.map\t4\t3\t2\t1\t0\t2\t2\n"


def test_parse_map_characters() -> None:
    g = parse_map(GOOD_MAP)
    assert (g.width, g.height) == (4, 3)
    # Passable . G S, blocked @ O T W; (0, 0) is the upper-left, x the column.
    assert g.blocked.tolist() == [
        [False, True, False, False],
        [True, False, False, True],
        [False, False, False, True],
    ]
    assert g.is_free((2, 1))
    assert not g.is_free((1, 0))


def test_map_round_trip(tmp_path: Path) -> None:
    rng = np.random.default_rng(3)
    grid = OccupancyGrid(rng.random((7, 11)) < 0.3)
    write_map(grid, tmp_path / "r.map")
    back = read_map(tmp_path / "r.map")
    assert np.array_equal(back.blocked, grid.blocked)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("", r"line 1: expected 'type octile'"),
        ("kind octile\nheight 3\nwidth 4\nmap\n", r"line 1: expected 'type octile'"),
        ("type octile\nheight x\nwidth 4\nmap\n", r"line 2: height must be an integer"),
        ("type octile\nheight 0\nwidth 4\nmap\n", r"line 2: height must be >= 1"),
        ("type octile\nheight 3\nbreadth 4\nmap\n", r"line 3: expected 'width N'"),
        ("type octile\nheight 3\nwidth 4\nmaps\n", r"line 4: expected 'map'"),
        ("type octile\nheight 3\nwidth 4\nmap\n....\n..\n....\n", r"line 6: expected 4 characters"),
        ("type octile\nheight 3\nwidth 4\nmap\n....\n..X.\n....\n", r"line 6: unknown map char"),
        ("type octile\nheight 3\nwidth 4\nmap\n....\n....\n", r"line 7: expected 3 map rows"),
        ("type octile\nheight 1\nwidth 2\nmap\n..\n..\n", r"line 6: unexpected content"),
    ],
)
def test_malformed_map(text: str, match: str) -> None:
    with pytest.raises(MapFormatError, match=match):
        parse_map(text, name="bad.map")


def test_missing_files(tmp_path: Path) -> None:
    with pytest.raises(MapFormatError, match="no such file"):
        read_map(tmp_path / "none.map")
    with pytest.raises(ScenarioFormatError, match="no such file"):
        read_scenarios(tmp_path / "none.scen")
    assert issubclass(MapFormatError, GridError)
    assert issubclass(ScenarioFormatError, GridError)


def test_parse_scenarios() -> None:
    rows = parse_scenarios(GOOD_SCEN)
    assert [r.index for r in rows] == [0, 1]
    assert rows[0].start == (0, 0)
    assert rows[0].goal == (3, 0)
    assert rows[0].optimal == pytest.approx(3.41421)
    assert rows[1].line == 3
    assert rows[1].map_name == "x.map"


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("", r"line 1: expected 'version 1'"),
        ("version 2\n", r"line 1: only version 1"),
        ("version 1\n0\tm\t4\t3\t0\t0\t3\t0\n", r"line 2: expected 9 tab-separated fields, got 8"),
        ("version 1\n0\tm\t4\t3\t0\ta\t3\t0\t1\n", r"line 2: start y must be an integer"),
        ("version 1\n\n0\tm\t4\t3\t0\t-1\t3\t0\t1\n", r"line 3: start y must be >= 0"),
        ("version 1\n0\tm\t4\t3\t0\t0\t3\t0\tnan\n", r"line 2: optimal length must be finite"),
        ("version 1\n0\tm\t4\t3\t0\t0\t3\t0\tfar\n", r"line 2: optimal length must be a num"),
    ],
)
def test_malformed_scenarios(text: str, match: str) -> None:
    with pytest.raises(ScenarioFormatError, match=match):
        parse_scenarios(text, name="bad.scen")


def test_scenarios_must_fit_the_map() -> None:
    grid = parse_map(GOOD_MAP)
    check_scenarios(parse_scenarios(GOOD_SCEN), grid)
    wrong_size = "version 1\n0\tm\t5\t3\t0\t0\t3\t0\t3\n"
    with pytest.raises(ScenarioFormatError, match=r"line 2: scenario is for a 5 x 3 map"):
        check_scenarios(parse_scenarios(wrong_size), grid)
    outside = "version 1\n0\tm\t4\t3\t0\t0\t3\t0\t3\n0\tm\t4\t3\t0\t0\t9\t0\t3\n"
    with pytest.raises(ScenarioFormatError, match=r"line 3: goal \(9, 0\) is outside"):
        check_scenarios(parse_scenarios(outside), grid)
    on_wall = "version 1\n0\tm\t4\t3\t1\t0\t3\t0\t3\n"
    with pytest.raises(ScenarioFormatError, match=r"line 2: start \(1, 0\) is a blocked cell"):
        check_scenarios(parse_scenarios(on_wall), grid)

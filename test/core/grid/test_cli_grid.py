"""``hierplan grid`` and ``hierplan explore``: outputs, JSON and exit codes."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from hierplan.cli import main

MAP = "type octile\nheight 4\nwidth 6\nmap\n......\n.@@@@.\n......\n......\n"


def test_grid_runs_scenarios(movingai: Path, tmp_path: Path) -> None:
    out = tmp_path / "g.json"
    m, s = movingai / "arena.map", movingai / "arena.map.scen"
    code = main(["grid", str(m), str(s), "--algorithm", "dstar-lite", "--every", "10",
                 "--limit", "7", "--json", str(out)])  # fmt: skip
    assert code == 0
    data = json.loads(out.read_text())
    assert data["algorithm"] == "dstar-lite"
    assert [r["index"] for r in data["results"]] == [0, 10, 20, 30, 40, 50, 60]
    for r in data["results"]:
        assert set(r) >= {"index", "bucket", "start", "goal", "length", "optimal", "expansions",
                          "time_ms"}  # fmt: skip
        assert r["length"] == pytest.approx(r["optimal"], rel=1e-5)
    assert data["summary"]["matched"] == 7


def test_grid_wrong_optimum_exits_1(tmp_path: Path) -> None:
    (tmp_path / "m.map").write_text(MAP)
    (tmp_path / "m.scen").write_text("version 1\n0\tm.map\t6\t4\t0\t0\t5\t0\t4\n")
    assert main(["grid", str(tmp_path / "m.map"), str(tmp_path / "m.scen")]) == 1


def test_grid_no_path_is_null(tmp_path: Path) -> None:
    walled = "type octile\nheight 3\nwidth 3\nmap\n.@.\n.@.\n.@.\n"
    (tmp_path / "w.map").write_text(walled)
    (tmp_path / "w.scen").write_text("version 1\n0\tw.map\t3\t3\t0\t0\t2\t0\t0\n")
    out = tmp_path / "w.json"
    assert (
        main(["grid", str(tmp_path / "w.map"), str(tmp_path / "w.scen"), "--json", str(out)]) == 1
    )
    assert json.loads(out.read_text())["results"][0]["length"] is None


def test_grid_malformed_files_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "bad.map").write_text(MAP.replace(".@@@@.", ".@@x@."))
    (tmp_path / "ok.scen").write_text("version 1\n")
    assert main(["grid", str(tmp_path / "bad.map"), str(tmp_path / "ok.scen")]) == 2
    assert "line 6: unknown map character 'x'" in capsys.readouterr().err
    (tmp_path / "ok.map").write_text(MAP)
    (tmp_path / "bad.scen").write_text("version 1\n0\tm\t6\t4\t0\t0\n")
    assert main(["grid", str(tmp_path / "ok.map"), str(tmp_path / "bad.scen")]) == 2
    assert "line 2: expected 9 tab-separated fields" in capsys.readouterr().err


def test_explore_world_json_and_figure(tmp_path: Path) -> None:
    out, fig = tmp_path / "e.json", tmp_path / "e.png"
    code = main(["explore", "paper_unknown", "--json", str(out), "--figure", str(fig)])
    assert code == 0
    data = json.loads(out.read_text())
    assert data["status"] == "reached"
    assert data["units"] == "m"
    assert data["sensor_horizon"] == 10  # from world.unknown
    assert data["path"][0] == pytest.approx([0.225, 0.225])  # centre of the start cell
    assert data["replans"] > 0
    assert data["expansions"] > 0
    assert data["time_ms"] > 0
    assert fig.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_explore_replan_policy_option(tmp_path: Path) -> None:
    """--replan changed searches after every map change; the default only when the plan breaks.
    Both reach the goal on the same world, and the JSON says which policy ran."""
    runs = {}
    for policy in ("invalidated", "changed"):
        out = tmp_path / f"{policy}.json"
        assert main(["explore", "paper_unknown", "--replan", policy, "--json", str(out)]) == 0
        runs[policy] = json.loads(out.read_text())
        assert runs[policy]["replan_policy"] == policy
        assert runs[policy]["status"] == "reached"
    assert runs["changed"]["replans"] > runs["invalidated"]["replans"]
    out = tmp_path / "every.json"
    assert main(["explore", "paper_unknown", "--replan", "every", "--json", str(out)]) == 0
    every = json.loads(out.read_text())
    assert every["replans"] == len(every["path_cells"]) - 2  # a search before every move
    with pytest.raises(SystemExit) as exc:
        main(["explore", "paper_unknown", "--replan", "never"])
    assert exc.value.code == 2


def test_explore_map_cells_and_exit_codes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "m.map").write_text(MAP)
    out = tmp_path / "m.json"
    args = ["explore", str(tmp_path / "m.map"), "--start", "0", "0", "--goal", "3", "3"]
    assert main([*args, "--connectivity", "4", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["units"] == "cells"
    assert data["path"][0] == [0, 0]
    assert data["path"][-1] == [3, 3]
    assert main(["explore", str(tmp_path / "m.map"), "--start", "0", "0"]) == 2
    assert "--goal X Y is required" in capsys.readouterr().err
    assert main(["explore", str(tmp_path / "m.map"), "--start", "1", "1", "--goal", "3", "3"]) == 2
    assert "start cell (1, 1) is blocked" in capsys.readouterr().err
    boxed = "type octile\nheight 3\nwidth 5\nmap\n..@..\n..@..\n..@..\n"
    (tmp_path / "b.map").write_text(boxed)
    assert main(["explore", str(tmp_path / "b.map"), "--start", "0", "0", "--goal", "4", "0"]) == 1
    assert "unreachable" in capsys.readouterr().out


def test_explore_bad_world_exits_2(tmp_path: Path) -> None:
    (tmp_path / "w.yaml").write_text("field: [1, 1]\nstart: [0.5, 0.5]\n")
    assert main(["explore", str(tmp_path / "w.yaml")]) == 2


def test_grid_bad_arguments_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "m.map").write_text(MAP)
    (tmp_path / "m.scen").write_text("version 1\n0\tm.map\t6\t4\t0\t0\t5\t0\t5\n")
    args = ["grid", str(tmp_path / "m.map"), str(tmp_path / "m.scen")]
    assert main([*args, "--every", "0"]) == 2
    assert "--every must be >= 1" in capsys.readouterr().err
    assert main([*args, "--limit", "-1"]) == 2
    assert main([*args, "--limit", "0"]) == 0  # no rows: nothing to mismatch


def test_explore_world_pose_in_collision_exits_2(capsys: pytest.CaptureFixture[str]) -> None:
    # (0.55, 0.4) is inside the first obstacle of paper_unknown.
    assert main(["explore", "paper_unknown", "--start", "0.55", "0.4"]) == 2
    assert "start (0.550, 0.400) is" in capsys.readouterr().err


def test_explore_world_start_near_obstacle(tmp_path: Path) -> None:
    # 0.095 m from the obstacle's face (radius 0.09 m): clear, though its cell touches the grown
    # obstacle in the conservative raster; the traverse must still run.
    out = tmp_path / "n.json"
    assert main(["explore", "paper_unknown", "--start", "0.355", "0.3", "--json", str(out)]) == 0
    assert json.loads(out.read_text())["status"] == "reached"


def test_explore_heuristic_option(tmp_path: Path) -> None:
    """--heuristic euclidean (the paper's) also reaches the goal, with more expansions of
    repeated A* than the default octile; manhattan on an 8-connected grid is an error."""
    runs = {}
    for h in ("octile", "euclidean"):
        out = tmp_path / f"{h}.json"
        argv = ["explore", "paper_unknown", "--algorithm", "astar", "--json", str(out)]
        assert main([*argv, "--heuristic", h]) == 0
        runs[h] = json.loads(out.read_text())
        assert runs[h]["heuristic"] == h
    assert runs["euclidean"]["status"] == runs["octile"]["status"] == "reached"
    assert runs["euclidean"]["expansions"] > runs["octile"]["expansions"]
    default = tmp_path / "default.json"
    assert main(["explore", "paper_unknown", "--json", str(default)]) == 0
    assert json.loads(default.read_text())["heuristic"] == "octile"
    assert main(["explore", "paper_unknown", "--heuristic", "manhattan"]) == 2

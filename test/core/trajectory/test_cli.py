"""``./hierplan trajectory``: the JSON record, the figure and the exit codes."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import yaml

from hierplan.cli import main
from hierplan.world import world_to_dict
from test.core.trajectory.worlds import l_world


def test_invalid_world_exits_2(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("field: [1, 1]\nstart: [0.5, 0.5]\n")  # no goal
    out = tmp_path / "o.json"
    assert main(["trajectory", str(bad), "--json", str(out)]) == 2
    rec = json.loads(out.read_text())
    assert rec["status"] == "invalid_world"
    assert rec["reached_goal"] is False


def test_unreachable_goal_exits_1(tmp_path: Path) -> None:
    d = world_to_dict(l_world())
    # A wall across the whole field between start and goal.
    d["obstacles"] = [[[0.0, 1.0], [2.5, 1.0], [2.5, 1.2], [0.0, 1.2]]]
    p = tmp_path / "walled.yaml"
    p.write_text(yaml.safe_dump(d))
    out = tmp_path / "o.json"
    assert main(["trajectory", str(p), "--json", str(out)]) == 1
    assert json.loads(out.read_text())["status"] == "unreachable"


def test_bad_period_exits_2(tmp_path: Path) -> None:
    assert main(["trajectory", "paper_known", "--period", "5", "--horizon", "4"]) == 2
    assert main(["trajectory", "paper_known", "--period", "nan"]) == 2


def test_closed_loop_record_and_figure(tmp_path: Path) -> None:
    p = tmp_path / "l.yaml"
    p.write_text(yaml.safe_dump(world_to_dict(l_world())))
    out, fig = tmp_path / "run.json", tmp_path / "fig.png"
    code = main(["trajectory", str(p), "--json", str(out), "--figure", str(fig)])
    rec = json.loads(out.read_text())
    assert code == 0, rec.get("message")
    assert rec["status"] == "ok"
    assert rec["reached_goal"] is True
    assert set(rec) >= {
        "status",
        "reached_goal",
        "samples",
        "solve_ms",
        "feasible_sets",
        "waypoints",
    }
    ts = [s["t"] for s in rec["samples"]]
    assert max(b - a for a, b in itertools.pairwise(ts)) <= 0.05 + 1e-9
    assert set(rec["samples"][0]) == {"t", "x", "y", "theta", "u_left", "u_right"}
    assert len(rec["solve_ms"]) > 10
    assert rec["feasible_sets"]
    assert len(rec["waypoints"]) >= 2
    assert rec["min_clearance"] >= 0.09
    assert fig.stat().st_size > 10_000

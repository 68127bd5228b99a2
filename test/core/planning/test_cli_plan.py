"""``hierplan plan`` and ``hierplan figure plan``: output shape and exit codes."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from hierplan.cli import main
from hierplan.world import load_world, world_to_dict


def _write(tmp_path: Path, **changes: object) -> Path:
    d = world_to_dict(load_world("paper_known"))
    d.update(changes)
    p = tmp_path / "w.yaml"
    p.write_text(yaml.safe_dump(d))
    return p


def test_plan_writes_the_json_and_exits_0(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "sub" / "plan.json"
    assert main(["plan", "paper_known", "--json", str(out)]) == 0
    d = json.loads(out.read_text())
    assert set(d) == {
        "status",
        "message",
        "method",
        "waypoints",
        "feasible_sets",
        "path_length",
        "timing_ms",
    }
    assert d["status"] == "ok"
    assert d["method"] == "funnel"
    assert d["message"] == ""
    assert d["waypoints"][0] == [0.25, 0.25]
    assert d["waypoints"][-1] == [3.4, 2.19]
    assert "feasible sets" in capsys.readouterr().out


def test_plan_json_to_stdout(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["plan", "paper_known", "--method", "centroid", "--json", "-"]) == 0
    assert json.loads(capsys.readouterr().out)["method"] == "centroid"


def test_unreachable_exits_1(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    wall = [[[1.7, -0.1], [1.9, -0.1], [1.9, 2.6], [1.7, 2.6]]]
    p = _write(tmp_path, obstacles=wall)
    out = tmp_path / "u.json"
    assert main(["plan", str(p), "--json", str(out)]) == 1
    assert json.loads(out.read_text())["status"] == "unreachable"
    assert "unreachable" in capsys.readouterr().err


def test_start_in_collision_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    p = _write(tmp_path, start=[1.5, 0.6, 0.0])
    out = tmp_path / "i.json"
    assert main(["plan", str(p), "--json", str(out)]) == 2
    d = json.loads(out.read_text())
    assert d["status"] == "invalid_world"
    assert "start" in d["message"]
    assert "inside obstacle 1" in capsys.readouterr().err


def test_malformed_world_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    p = tmp_path / "bad.yaml"
    p.write_text("field: [1, 2]\nstart: [0.5, 0.5]\n")
    assert main(["plan", str(p)]) == 2
    assert "goal: missing required key" in capsys.readouterr().err


def test_figure_plan_writes_a_png(tmp_path: Path) -> None:
    out = tmp_path / "fig" / "plan.png"
    assert main(["figure", "plan", "paper_known", "--out", str(out)]) == 0
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(data) > 20_000


def test_figure_of_an_unreachable_world_still_draws_and_exits_1(tmp_path: Path) -> None:
    wall = [[[1.7, -0.1], [1.9, -0.1], [1.9, 2.6], [1.7, 2.6]]]
    out = tmp_path / "u.png"
    assert main(["figure", "plan", str(_write(tmp_path, obstacles=wall)), "--out", str(out)]) == 1
    assert out.read_bytes()[:4] == b"\x89PNG"


def test_figure_rejects_a_bad_dpi(tmp_path: Path) -> None:
    assert (
        main(["figure", "plan", "paper_known", "--out", str(tmp_path / "x.png"), "--dpi", "0"]) == 2
    )

"""``hierplan render`` and ``hierplan localise`` compose; bad input exits 2, no robot exits 1."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from hierplan.cli import main


def test_render_then_localise(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    img, cal, out = tmp_path / "f.png", tmp_path / "c.yaml", tmp_path / "o.json"
    rc = main(
        ["render", "paper_known", "--pose", "1.0", "0.5", "0.5", "--out", str(img),
         "--write-calibration", str(cal), "--noise", "4", "--blur", "0.8", "--perspective", "0.2"]
    )  # fmt: skip
    assert rc == 0
    assert main(["localise", str(img), "--calibration", str(cal), "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert json.loads(capsys.readouterr().out.split("\n", 1)[1]) == data
    assert math.hypot(data["robot"]["x"] - 1.0, data["robot"]["y"] - 0.5) < 0.01
    assert abs(data["robot"]["theta"] - 0.5) < math.radians(3)
    assert len(data["obstacles"]) == 6
    assert all(len(p) >= 3 and all(len(v) == 2 for v in p) for p in data["obstacles"])
    # Rendering with the written calibration gives the same picture geometry.
    img2 = tmp_path / "g.png"
    assert main(["render", "paper_known", "--calibration", str(cal), "--out", str(img2)]) == 0
    # No robot in that one: exit 1 and robot null.
    assert main(["localise", str(img2), "--calibration", str(cal), "--json", str(out)]) == 1
    assert json.loads(out.read_text())["robot"] is None


def test_bad_inputs_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cal = tmp_path / "c.yaml"
    img = tmp_path / "f.png"
    assert main(["render", "paper_known", "--out", str(img), "--write-calibration", str(cal)]) == 0
    corrupt = tmp_path / "corrupt.png"
    corrupt.write_bytes(b"not an image")
    assert main(["localise", str(corrupt), "--calibration", str(cal)]) == 2
    assert "cannot decode" in capsys.readouterr().err
    bad = tmp_path / "bad.yaml"
    bad.write_text("image_size: [320, 240]\npoints: [{pixel: [0, 0], world: [0, 0]}]\n")
    assert main(["localise", str(img), "--calibration", str(bad)]) == 2
    assert "at least 4 points" in capsys.readouterr().err
    assert main(["render", "paper_known", "--out", str(img), "--calibration", str(bad)]) == 2
    big = tmp_path / "big.yaml"
    assert main(["render", "paper_known", "--out", str(img), "--width", "640", "--height",
                 "480", "--write-calibration", str(big)]) == 0  # fmt: skip
    assert main(["localise", str(img), "--calibration", str(cal)]) == 2
    assert "640 x 480 px but the calibration is for 320 x 240" in capsys.readouterr().err
    assert main(["render", "paper_known", "--out", str(img), "--perspective", "0.9"]) == 2
    assert main(["render", "no_such_world", "--out", str(img)]) == 2

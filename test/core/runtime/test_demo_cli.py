"""``hierplan demo`` input checks that need no processes (the runs are in test/ros)."""

from __future__ import annotations

from pathlib import Path

import pytest

from hierplan.cli import main


def test_demo_rejects_bad_arguments(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["demo", "--timeout", "0", "--out", str(tmp_path)]) == 2
    assert "--timeout must be > 0" in capsys.readouterr().err
    assert main(["demo", "--stall", "-1", "--out", str(tmp_path)]) == 2
    assert "--stall must be >= 0" in capsys.readouterr().err
    assert main(["demo", "--startup-timeout", "0", "--out", str(tmp_path)]) == 2
    assert "--startup-timeout must be > 0" in capsys.readouterr().err
    assert main(["demo", str(tmp_path / "nowhere.yaml"), "--out", str(tmp_path)]) == 2
    assert "invalid world" in capsys.readouterr().err
    assert main(["demo", "--time-scale", "1000", "--out", str(tmp_path)]) == 2
    assert "time scale must be in" in capsys.readouterr().err
    assert not (tmp_path / "bag").exists()


def test_demo_names_missing_nodes(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setenv("HIERPLAN_ROOT", str(tmp_path))  # nothing built there
    assert main(["demo", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    for exe in (
        "hierplan_vision/sim_camera",
        "hierplan_global/global_planner",
        "hierplan_mid/rhc_planner",
    ):
        assert exe in err
    assert "make setup" in err

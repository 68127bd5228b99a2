"""The sweep: one row per world, a summary, atomic JSON, and no run can sink the sweep."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import pytest

from hierplan.sim.sweep import (
    ROW_KEYS,
    SweepError,
    SweepOptions,
    dir_jobs,
    format_progress,
    format_summary,
    random_jobs,
    run_sweep,
    summarise,
    write_json,
)
from hierplan.sim.worlds import dump_world, random_world
from hierplan.world import load_world, world_to_dict
from test.core.sim import fakes


def test_rows_summary_and_progress() -> None:
    seen: list[tuple[int, int, str]] = []
    res = run_sweep(
        random_jobs(4, obstacles=(0, 1), seed=0),
        fakes.fake(fakes.collide_odd_seed),
        SweepOptions(jobs=2, unknown=True),
        progress=lambda done, total, row: seen.append((done, total, row["world"])),
    )
    assert [d for d, _, _ in seen] == [1, 2, 3, 4]
    assert {t for _, t, _ in seen} == {4}
    rows = res.rows
    assert [r["world"] for r in rows] == [
        "random-0-s0",
        "random-1-s1",
        "random-0-s2",
        "random-1-s3",
    ]
    assert all(set(ROW_KEYS) <= set(r) for r in rows)
    assert [r["outcome"] for r in rows] == ["goal", "collision", "goal", "collision"]
    assert [r["obstacles"] for r in rows] == [0, 1, 0, 1]
    assert rows[0]["time_to_goal"] == 10.0
    assert rows[0]["min_clearance"] == 0.03
    # The simulator got each world's seed and the sweep's options.
    assert rows[1]["reason"] == "hit obstacle 0 (seed=1 unknown=True)"
    assert rows[1]["collision"]
    assert rows[1]["wheel_violations"] == 2
    assert rows[1]["command"] == "./hierplan simulate --random 1 --seed 1 --unknown"
    assert "record" in rows[1]
    assert "record" not in rows[0]
    assert not res.all_reached

    s = summarise(rows)
    assert s["by_obstacles"]["0"] == {
        "runs": 2,
        "reached": 2,
        "success_pct": 100.0,
        "collisions": 0,
        "min_clearance": 0.03,
        "median_time_to_goal": 10.0,
    }
    assert s["by_obstacles"]["1"]["reached"] == 0
    assert s["by_obstacles"]["1"]["median_time_to_goal"] is None
    assert s["total"]["success_pct"] == 50.0
    assert s["total"]["collisions"] == 2
    assert s["total"]["min_clearance"] == -0.004
    assert [f["world"] for f in s["failures"]] == ["random-1-s1", "random-1-s3"]
    table = format_summary(res)
    assert "total" in table
    assert "50.0%" in table
    assert "./hierplan simulate --random 1 --seed 3 --unknown" in table


def test_progress_line() -> None:
    row: dict[str, Any] = {
        "world": "random-12-s1017",
        "outcome": "goal",
        "reached_goal": True,
        "time_to_goal": 41.23,
        "min_clearance": 0.0312,
        "reason": "",
    }
    assert (
        format_progress(17, 200, row) == "[ 17/200] random-12-s1017 goal 41.2 s clearance 0.031 m"
    )
    row |= {"outcome": "stopped", "reached_goal": False, "time_to_goal": None, "reason": "no plan"}
    assert format_progress(3, 9, row) == "[3/9] random-12-s1017 stopped clearance 0.031 m: no plan"


def test_exception_becomes_an_error_row() -> None:
    res = run_sweep(random_jobs(3, (0,), seed=0), fakes.fake(fakes.raise_on_seed_1))
    assert [r["outcome"] for r in res.rows] == ["goal", "error", "goal"]
    assert "RuntimeError: boom in the solver" in res.rows[1]["reason"]


def test_dead_worker_becomes_an_error_row() -> None:
    res = run_sweep(random_jobs(2, (0,), seed=0), fakes.fake(fakes.die_on_seed_1))
    assert [r["outcome"] for r in res.rows] == ["goal", "error"]
    assert "exit code 3" in res.rows[1]["reason"]


def test_hung_run_is_killed_by_the_guard() -> None:
    res = run_sweep(
        random_jobs(3, (0,), seed=0),
        fakes.fake(fakes.hang_on_seed_1),
        SweepOptions(jobs=2, guard_s=1.0),
    )
    assert [r["outcome"] for r in res.rows] == ["goal", "timeout", "goal"]
    assert "wall-clock guard" in res.rows[1]["reason"]
    assert summarise(res.rows)["total"]["reached"] == 2


def test_world_directory_skips_and_counts_a_bad_file(tmp_path: Path) -> None:
    dump_world(random_world(1, 4), tmp_path / "a.yaml")
    (tmp_path / "b.yaml").write_text("field: [1, 1]\nstart: [0.5, 0.5]\n")  # no goal
    dump_world(random_world(0, 5), tmp_path / "c.yml")
    (tmp_path / "notes.txt").write_text("not a world")
    jobs, skipped = dir_jobs(tmp_path, seed=100)
    assert [j.name for j in jobs] == ["random-1-s4", "random-0-s5"]
    assert [j.seed for j in jobs] == [100, 101]
    assert [s.path.name for s in skipped] == ["b.yaml"]
    assert "goal: missing required key" in skipped[0].reason
    res = run_sweep(jobs, fakes.fake(fakes.goal), skipped=skipped)
    assert [r["outcome"] for r in res.rows] == ["goal", "goal"]
    assert res.rows[0]["command"] == f"./hierplan simulate {tmp_path / 'a.yaml'} --seed 100"
    assert not res.all_reached  # a skipped file is not a success
    assert summarise(res.rows, res.skipped)["skipped"] == 1
    assert "b.yaml" in format_summary(res)


def test_world_directory_errors(tmp_path: Path) -> None:
    with pytest.raises(SweepError, match="not a directory"):
        dir_jobs(tmp_path / "missing")
    with pytest.raises(SweepError, match="no world files"):
        dir_jobs(tmp_path)


def test_bad_options_are_refused() -> None:
    with pytest.raises(SweepError, match="--random"):
        random_jobs(0)
    with pytest.raises(SweepError, match="--obstacles"):
        random_jobs(2, ())
    with pytest.raises(SweepError, match="--jobs"):
        run_sweep(random_jobs(1), fakes.fake(fakes.goal), SweepOptions(jobs=0))


def test_saved_worlds_reproduce_the_run(tmp_path: Path) -> None:
    run_sweep(
        random_jobs(2, (1,), seed=7),
        fakes.fake(fakes.goal),
        SweepOptions(save_worlds=tmp_path / "worlds"),
    )
    saved = sorted(p.name for p in (tmp_path / "worlds").iterdir())
    assert saved == ["random-1-s7.yaml", "random-1-s8.yaml"]
    back = load_world(tmp_path / "worlds" / "random-1-s8.yaml")
    assert world_to_dict(back) == world_to_dict(random_world(1, 8))


def test_json_is_written_whole_or_not_at_all(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    res = run_sweep(random_jobs(2, (0,), seed=0), fakes.fake(fakes.collide_odd_seed))
    out = tmp_path / "sweep.json"
    write_json(res, out)
    data = json.loads(out.read_text())
    assert [r["outcome"] for r in data["rows"]] == ["goal", "collision"]
    assert data["rows"][1]["record"]["samples"] == [None]  # NaN is not JSON
    assert data["summary"]["total"]["runs"] == 2
    assert data["skipped"] == []

    def broken(*args: Any, **kwargs: Any) -> None:
        raise OSError("disk full")

    monkeypatch.setattr(json, "dump", broken)
    with pytest.raises(OSError, match="disk full"):
        write_json(res, out)
    assert json.loads(out.read_text()) == data  # the old file, intact
    assert [p.name for p in tmp_path.iterdir()] == ["sweep.json"]  # no temporary file left


@pytest.mark.skipif(
    not hasattr(__import__("os"), "fork"), reason="workers inherit the warm-up only when forked"
)
def test_the_parent_warms_up_once_and_forked_workers_inherit_it() -> None:
    fakes.WARMED.clear()
    sim = dataclasses.replace(fakes.fake(fakes.needs_warm), warm_up=fakes.warm)
    res = run_sweep(random_jobs(3, obstacles=(0,), seed=5), sim, SweepOptions(jobs=2))
    assert [r["outcome"] for r in res.rows] == ["goal"] * 3, [r["reason"] for r in res.rows]
    assert fakes.WARMED == [5], "warm-up ran other than once, with the first world, in the parent"

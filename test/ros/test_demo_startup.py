"""``hierplan demo`` on a graph that never engages: it ends with a clear "not ready" outcome
after ``--startup-timeout`` instead of a stall verdict, and says which node holds it up."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import pytest

from test.harness import Graph

pytestmark = [pytest.mark.ros, pytest.mark.slow]

#: The goal sits in a closed box: the global planner answers UNREACHABLE, so the rhc_planner
#: never gets sets and never reports OK.
BOXED_GOAL = """
name: boxed_goal
field: [3.0, 2.0]
start: [0.5, 1.0, 0.0]
goal: [2.3, 1.0]
obstacles:
  - [[1.9, 0.6], [2.7, 0.6], [2.7, 0.7], [1.9, 0.7]]
  - [[1.9, 1.3], [2.7, 1.3], [2.7, 1.4], [1.9, 1.4]]
  - [[1.9, 0.7], [2.0, 0.7], [2.0, 1.3], [1.9, 1.3]]
  - [[2.6, 0.7], [2.7, 0.7], [2.7, 1.3], [2.6, 1.3]]
"""


def test_a_graph_that_never_engages_ends_not_ready(graph: Graph, tmp_path: Path) -> None:
    world = tmp_path / "boxed.yaml"
    world.write_text(BOXED_GOAL)
    out = graph.log_dir / "demo-boxed"
    argv = [sys.executable, "-m", "hierplan.cli", "demo", str(world), "--out", str(out)]
    argv += ["--startup-timeout", "25", "--stall", "5", "--timeout", "240"]
    proc = graph.start("demo", argv)
    deadline = time.monotonic() + 300.0
    while proc.running:
        assert time.monotonic() < deadline, "the demo did not end"
        time.sleep(0.2)
    assert proc.proc.returncode == 1, proc.log()[-4000:]
    summary = json.loads((out / "summary.json").read_text())
    # Not a stall after 5 s: the stall clock never started, the start-up limit ended the run.
    assert summary["outcome"].startswith("not ready: no trajectory from rhc_planner after 25 s")
    assert "rhc_planner NO_PLAN" in summary["outcome"], summary["outcome"]
    assert summary["goal_reached"] is False

"""Fixtures for tests that start node processes over real DDS."""

from __future__ import annotations

import shutil
from collections.abc import Iterator
from pathlib import Path

import pytest

from test.harness import Graph, Probe

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture
def graph(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[Graph]:
    """Processes started for one test; all stopped afterwards, logs kept if the test failed."""
    g = Graph(tmp_path / "logs")
    yield g
    g.stop()
    rep = getattr(request.node, "rep_call", None)
    if rep is not None and rep.failed:
        dest = REPO / "test-logs" / request.node.name
        shutil.rmtree(dest, ignore_errors=True)
        shutil.copytree(g.log_dir, dest)
        print(f"\nlogs of the failed test kept in {dest}")
        for name, proc in g.nodes.items():
            print(f"----- {name} (exit {proc.proc.returncode}) -----\n{proc.log()[-4000:]}")


@pytest.fixture
def probe() -> Iterator[Probe]:
    """An rclpy node on a private Context in the test process."""
    p = Probe()
    yield p
    p.close()

"""After set-up the colcon workspace holds what `ros2 run` and the ament index need."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from hierplan.runtime.env import ROS_PACKAGES

REPO = Path(__file__).resolve().parents[2]
INSTALL = REPO / "install"


@pytest.mark.parametrize("package", ROS_PACKAGES)
def test_every_package_is_in_the_ament_index(package: str) -> None:
    marker = INSTALL / package / "share" / "ament_index" / "resource_index" / "packages" / package
    assert marker.is_file(), f"{marker} missing: run make setup"
    assert (INSTALL / package / "share" / package / "package.xml").is_file()


def test_messages_are_generated_for_python() -> None:
    site = INSTALL / "hierplan_msgs" / "lib" / "python3.11" / "site-packages" / "hierplan_msgs"
    for name in ("ConvexPolygon", "ObstacleArray", "FeasibleSetArray", "BSplineTrajectory",
                 "WheelSpeeds", "PlannerStatus"):  # fmt: skip
        assert (
            INSTALL / "hierplan_msgs" / "share" / "hierplan_msgs" / "msg" / f"{name}.msg"
        ).is_file()
    assert (site / "msg" / "__init__.py").is_file()


def _declared_nodes(package: str) -> dict[str, str]:
    tree = ast.parse((REPO / package / "setup.py").read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.AnnAssign) and getattr(node.target, "id", "") == "NODES":
            value = ast.literal_eval(node.value) if node.value is not None else {}
            assert isinstance(value, dict)
            return value
    raise AssertionError(f"{package}/setup.py declares no NODES")


@pytest.mark.parametrize("package", [p for p in ROS_PACKAGES if p != "hierplan_msgs"])
def test_node_executables_are_where_ros2_run_looks(package: str) -> None:
    nodes = _declared_nodes(package)
    assert nodes, f"{package} declares no executables"
    for exe in nodes:
        path = INSTALL / package / "lib" / package / exe
        assert path.is_file(), f"{path} missing"
        assert path.stat().st_mode & 0o111, f"{path} is not executable"

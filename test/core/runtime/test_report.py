"""The demo's summary and figures computed from a synthetic bag with known answers."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hierplan.bag import BagWriter, TopicQos, hierplan_typestore
from hierplan.runtime.report import ReportError, load_run, plot_map, plot_wheels, summarise
from hierplan.world import load_world


def T() -> Any:
    return hierplan_typestore().types


def header(t: float) -> Any:
    sec = math.floor(t)
    stamp = T()["builtin_interfaces/msg/Time"](sec=sec, nanosec=round((t - sec) * 1e9))
    return T()["std_msgs/msg/Header"](stamp=stamp, frame_id="map")


def point(x: float, y: float) -> Any:
    return T()["geometry_msgs/msg/Point"](x=x, y=y, z=0.0)


def write(w: BagWriter, topic: str, msgtype: str, t: float, msg: Any) -> None:
    w.add_topic(topic, msgtype, [TopicQos()]) if topic not in w.topics else None
    w.write(topic, round(t * 1e9), bytes(hierplan_typestore().serialize_cdr(msg, msgtype)))


def pose(t: float, x: float, y: float) -> Any:
    g = T()
    return g["geometry_msgs/msg/PoseStamped"](
        header=header(t),
        pose=g["geometry_msgs/msg/Pose"](
            position=point(x, y),
            orientation=g["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
        ),
    )


def status(t: float, node: str, code: int) -> Any:
    return T()["hierplan_msgs/msg/PlannerStatus"](
        header=header(t), node=node, code=code, message="m"
    )


def fsets(t: float, plan_id: int) -> Any:
    g = T()
    poly = g["hierplan_msgs/msg/ConvexPolygon"](
        id=0,
        vertices=[
            g["geometry_msgs/msg/Point32"](x=x, y=y, z=0.0)
            for x, y in ((0.1, 0.1), (1.1, 0.1), (1.1, 0.3), (0.1, 0.3))
        ],
        a=np.zeros(8),
        b=np.zeros(4),
    )
    return g["hierplan_msgs/msg/FeasibleSetArray"](
        header=header(t),
        plan_id=plan_id,
        planner="known",
        sets=[poly],
        waypoints=[point(0.25, 0.25), point(1.0, 0.25)],
        status=0,
    )


def traj(t: float, solve: float) -> Any:
    return T()["hierplan_msgs/msg/BSplineTrajectory"](
        header=header(t),
        start_time=header(t).stamp,
        degree=3,
        knots=np.array([0, 0, 0, 0, 1, 2, 2, 2, 2], dtype=np.float64),
        control_points=[point(0.25 + 0.15 * i, 0.25) for i in range(5)],
        horizon=2.0,
        solver_status=0,
        iterations=5,
        solve_time=solve,
    )


def make_run(path: Path) -> None:
    ws = "hierplan_msgs/msg/WheelSpeeds"
    with BagWriter(path) as w:
        for i in range(11):  # along y = 0.25 from x = 0.25 to 1.0, t = 0..10
            write(
                w,
                "/ground_truth_pose",
                "geometry_msgs/msg/PoseStamped",
                i,
                pose(i, 0.25 + 0.075 * i, 0.25),
            )
        for i in range(1, 10):
            v = 0.0 if i == 1 else (0.16 if i == 5 else 0.1)
            write(w, "/wheel_speeds", ws, i, T()[ws](header=header(i), left=v, right=v))
        for i, s in enumerate(np.arange(1, 11) / 100):
            write(w, "/trajectory", "hierplan_msgs/msg/BSplineTrajectory", 1 + i, traj(1 + i, s))
        for t, pid in ((0.5, 1), (0.6, 1), (5.0, 2)):
            write(w, "/feasible_sets", "hierplan_msgs/msg/FeasibleSetArray", t, fsets(t, pid))
        st = "hierplan_msgs/msg/PlannerStatus"
        write(w, "/planner_status", st, 1.0, status(1.0, "/rhc_planner", 0))
        write(w, "/planner_status", st, 12.5, status(12.5, "/rhc_planner", 7))


def test_summary_numbers(tmp_path: Path) -> None:
    make_run(tmp_path / "bag")
    world = load_world("paper_known")
    s = summarise(load_run(tmp_path / "bag"), world)
    assert s["goal_reached"] is True
    assert s["goal_reached_by"] == "/rhc_planner"
    assert s["time_to_goal_s"] == pytest.approx(12.5 - 2.0)  # from the first non-zero command
    assert s["path_length_m"] == pytest.approx(0.75)
    # Nearest obstacle point to (1.0, 0.25) is obstacle 1's vertex (1.25, 0.35).
    assert s["min_clearance_m"] == pytest.approx(math.hypot(0.25, 0.1) - 0.09)
    assert s["min_clearance_at"] == pytest.approx([1.0, 0.25])
    assert s["max_wheel_speed_cmd_mps"] == pytest.approx(0.16)
    assert s["wheel_commands"] == 9
    assert s["wheel_commands_out_of_bounds"] == 1
    assert s["wheel_speed_limits_mps"] == [0.0, 0.1524]
    assert s["solve_time_p50_s"] == pytest.approx(0.055)
    assert s["solve_time_p99_s"] == pytest.approx(np.percentile(np.arange(1, 11) / 100, 99))
    assert s["plans"] == 2
    assert s["replans"] == 1
    assert s["final_distance_to_goal_m"] == pytest.approx(math.hypot(3.4 - 1.0, 2.19 - 0.25))
    assert s["final_distance_ok"] is False
    assert s["last_status"] == {"/rhc_planner": "GOAL_REACHED: m"}
    assert s["collision_reported"] is False


def test_goal_not_reached_without_status(tmp_path: Path) -> None:
    ws = "hierplan_msgs/msg/WheelSpeeds"
    with BagWriter(tmp_path / "bag") as w:
        write(w, "/ground_truth_pose", "geometry_msgs/msg/PoseStamped", 0, pose(0, 0.25, 0.25))
        write(w, "/wheel_speeds", ws, 1, T()[ws](header=header(1), left=0.0, right=0.0))
        st = "hierplan_msgs/msg/PlannerStatus"
        write(w, "/planner_status", st, 1.0, status(1.0, "/qwerk_emulator", 8))
    s = summarise(load_run(tmp_path / "bag"), load_world("paper_known"))
    assert s["goal_reached"] is False
    assert s["time_to_goal_s"] is None
    assert s["collision_reported"] is True
    assert s["path_length_m"] == 0.0
    assert s["solve_time_p50_s"] is None


def test_no_ground_truth_is_an_error(tmp_path: Path) -> None:
    ws = "hierplan_msgs/msg/WheelSpeeds"
    with BagWriter(tmp_path / "bag") as w:
        write(w, "/wheel_speeds", ws, 1, T()[ws](header=header(1), left=0.0, right=0.0))
    with pytest.raises(ReportError, match="no ground_truth_pose"):
        summarise(load_run(tmp_path / "bag"), load_world("paper_known"))


def test_figures_are_written(tmp_path: Path) -> None:
    make_run(tmp_path / "bag")
    world = load_world("paper_known")
    run = load_run(tmp_path / "bag")
    plot_map(run, world, tmp_path / "map.png")
    plot_wheels(run, world, tmp_path / "wheels.png")
    for name in ("map.png", "wheels.png"):
        data = (tmp_path / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n"
        assert len(data) > 10_000


def test_clearance_matches_polygon_margin() -> None:
    """The vectorised clearance equals ConvexPolygon.margin point by point (in and outside)."""
    from hierplan.runtime.report import clearance

    world = load_world("paper_known")
    rng = np.random.default_rng(1)
    pts = rng.uniform([0, 0], [world.width, world.height], size=(400, 2))
    expected = [min(-p.margin(q) for p in world.obstacles) - world.robot.radius for q in pts]
    assert clearance(world, pts) == pytest.approx(expected, abs=1e-12)
    assert (clearance(world, pts) < -world.robot.radius).any()  # some points fell inside

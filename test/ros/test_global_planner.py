"""The global_planner node over real DDS: plans, replan triggers, bad input, unknown mode."""

from __future__ import annotations

import itertools
import time
from typing import Any

import numpy as np
import pytest
import shapely

from test.harness import Graph, NodeProcess, Probe

pytestmark = pytest.mark.ros

START = (0.25, 0.25)
GOAL = (3.4, 2.19)


def _msgs() -> Any:
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Path
    from visualization_msgs.msg import MarkerArray

    from hierplan_msgs.msg import FeasibleSetArray, ObstacleArray, PlannerStatus

    return FeasibleSetArray, Path, MarkerArray, PlannerStatus, PoseStamped, ObstacleArray


def _subscribe(probe: Probe) -> tuple[list[Any], list[Any], list[Any], list[Any]]:
    from hierplan.ros.qos import LATCHED, STATUS

    fsa, path, markers, status, _, _ = _msgs()
    return (
        probe.subscribe("/feasible_sets", fsa, LATCHED),
        probe.subscribe("/global_path", path, LATCHED),
        probe.subscribe("/feasible_set_markers", markers, LATCHED),
        probe.subscribe("/planner_status", status, STATUS),
    )


def _wait(probe: Probe, node: NodeProcess, cond: Any, what: str, timeout: float = 20.0) -> None:
    probe.spin_until(lambda: cond() or not node.running, timeout, what)
    assert node.running, f"global_planner died:\n{node.log()}"
    assert cond(), what


def _replan_rig(graph: Graph, probe: Probe) -> tuple[Any, ...]:
    """The known-map global_planner on paper_known (pose-triggered replans not rate limited)
    with the probe's subscriptions and its ``robot_pose`` and ``replan_request`` publishers,
    once the first plan arrived: (fsa type, status type, sets, status, pose_pub, req_pub,
    node)."""
    from hierplan.ros.qos import COMMAND, POSE

    fsa, _, _, status_t, pose_t, _ = _msgs()
    sets, _, _, status = _subscribe(probe)
    pose_pub = probe.node.create_publisher(pose_t, "/robot_pose", POSE)
    req_pub = probe.node.create_publisher(status_t, "/replan_request", COMMAND)
    node = graph.start_node(
        "global_planner",
        "hierplan_global",
        "global_planner",
        params={"world_file": "paper_known", "min_replan_interval": 0.0},
    )
    _wait(probe, node, lambda: bool(sets), "the first plan")
    return fsa, status_t, sets, status, pose_pub, req_pub, node


def _spin_for(probe: Probe, seconds: float) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        probe.executor.spin_once(timeout_sec=0.05)


def _xy(points: Any) -> np.ndarray:
    return np.array([[p.x, p.y] for p in points])


def _check_plan(msg: Any, start: tuple[float, float], goal: tuple[float, float]) -> None:
    fsa = _msgs()[0]
    assert msg.header.frame_id == "map"
    assert msg.status == fsa.STATUS_OK
    assert msg.sets
    wp = _xy(msg.waypoints)
    assert np.allclose(wp[0], start, atol=1e-6)
    assert np.allclose(wp[-1], goal, atol=1e-6)
    polys = []
    for i, s in enumerate(msg.sets):
        v = _xy(s.vertices)
        a = np.asarray(s.a).reshape(-1, 2)
        b = np.asarray(s.b)
        assert s.id == i
        assert a.shape[0] == b.shape[0] == v.shape[0]
        # A x <= b at every vertex (vertices are float32 Point32 in the message).
        assert np.all(a @ v.T <= b[:, None] + 1e-6)
        polys.append(shapely.Polygon(v))
    for p, q in itertools.pairwise(polys):
        assert shapely.area(shapely.intersection(p, q)) > 0.0
    union = shapely.buffer(shapely.union_all(polys), 1e-6)
    assert union.covers(shapely.LineString(wp))


def _pose(probe: Probe, pub: Any, x: float, y: float) -> None:
    from hierplan.ros.convert import pose_stamped

    pub.publish(pose_stamped(x, y, 0.0, probe.node.get_clock().now().to_msg()))


def _polygon(vertices: list[tuple[float, float]], pid: int) -> Any:
    from geometry_msgs.msg import Point32

    from hierplan_msgs.msg import ConvexPolygon

    return ConvexPolygon(id=pid, vertices=[Point32(x=x, y=y, z=0.0) for x, y in vertices])


def test_static_map_plans_replans_only_when_needed_and_survives_bad_input(
    graph: Graph, probe: Probe
) -> None:
    from hierplan.ros.qos import LATCHED, POSE

    fsa, _, _, status_t, pose_t, obstacles_t = _msgs()
    sets, paths, markers, status = _subscribe(probe)
    pose_pub = probe.node.create_publisher(pose_t, "/robot_pose", POSE)
    goal_pub = probe.node.create_publisher(pose_t, "/goal_pose", LATCHED)
    obs_pub = probe.node.create_publisher(obstacles_t, "/obstacles", LATCHED)
    node = graph.start_node(
        "global_planner",
        "hierplan_global",
        "global_planner",
        params={"world_file": "paper_known", "min_replan_interval": 0.0},
    )
    _wait(probe, node, lambda: sets and paths and markers, "the first plan")
    first = sets[-1]
    _check_plan(first, START, GOAL)
    assert first.planner == "known/funnel"
    assert paths[-1].header.frame_id == "map"
    assert len(paths[-1].poses) == len(first.waypoints)
    assert len(markers[-1].markers) == 1 + len(first.sets) + 1  # clear, sets, path
    _wait(probe, node, lambda: status and status[-1].code == status_t.OK, "status OK")

    # Poses inside the corridor do not replan.
    wp = _xy(first.waypoints)
    inside = 0.5 * (wp[0] + wp[1])
    for _ in range(10):
        _pose(probe, pose_pub, *inside)
        _spin_for(probe, 0.1)
    _spin_for(probe, 0.5)
    assert sets[-1].plan_id == first.plan_id

    # Leaving the corridor replans from where the robot is.
    away = (3.4, 0.25)
    _pose(probe, pose_pub, *away)
    _wait(probe, node, lambda: sets[-1].plan_id > first.plan_id, "a replan off the corridor")
    _check_plan(sets[-1], away, GOAL)

    # A new goal replans to it.
    from hierplan.ros.convert import pose_stamped

    goal = (0.4, 2.2)
    before = sets[-1].plan_id
    goal_pub.publish(pose_stamped(*goal, 0.0, probe.node.get_clock().now().to_msg()))
    _wait(probe, node, lambda: sets[-1].plan_id > before, "a replan to the new goal")
    _check_plan(sets[-1], away, goal)
    # The same goal again replans too.
    before = sets[-1].plan_id
    goal_pub.publish(pose_stamped(*goal, 0.0, probe.node.get_clock().now().to_msg()))
    _wait(probe, node, lambda: sets[-1].plan_id > before, "a replan for the same goal")
    valid = sets[-1].plan_id

    # An empty obstacle list, or a polygon of 10,000 vertices, never replaces the map.
    empty = obstacles_t()
    empty.header.frame_id = "map"
    obs_pub.publish(empty)
    _wait(
        probe,
        node,
        lambda: (
            status[-1].code == status_t.INVALID_INPUT
            and status[-1].message.startswith("obstacles: an empty obstacle list")
        ),
        "INVALID_INPUT for an empty obstacle list",
    )
    ring = [
        (1.5 + 0.1 * np.cos(t), 1.0 + 0.1 * np.sin(t))
        for t in np.linspace(0.0, 2.0 * np.pi, 10_000, endpoint=False)
    ]
    huge = obstacles_t()
    huge.header.frame_id = "map"
    huge.obstacles = [_polygon(ring, 3)]
    obs_pub.publish(huge)
    _wait(
        probe,
        node,
        lambda: "10000 vertices, more than the limit" in status[-1].message,
        "INVALID_INPUT for a polygon of 10,000 vertices",
    )

    # A non-convex obstacle: INVALID_INPUT, the plan stays.
    bad = obstacles_t()
    bad.header.frame_id = "map"
    bad.obstacles = [_polygon([(1.0, 1.0), (2.0, 1.0), (1.2, 1.2), (1.0, 2.0)], 5)]
    obs_pub.publish(bad)
    _wait(
        probe,
        node,
        lambda: status[-1].code == status_t.INVALID_INPUT and "obstacles[0]" in status[-1].message,
        "INVALID_INPUT for a non-convex obstacle",
    )
    # A goal inside an obstacle: GOAL_OCCUPIED naming the goal, the plan stays.
    goal_pub.publish(pose_stamped(1.9, 1.45, 0.0, probe.node.get_clock().now().to_msg()))
    _wait(
        probe,
        node,
        lambda: status[-1].code == status_t.GOAL_OCCUPIED and "goal" in status[-1].message,
        "GOAL_OCCUPIED for a goal in an obstacle",
    )
    # A goal in the wrong frame is refused too.
    wrong = pose_stamped(1.0, 1.0, 0.0, probe.node.get_clock().now().to_msg(), "odom")
    goal_pub.publish(wrong)
    _wait(probe, node, lambda: "frame 'odom'" in status[-1].message, "frame refused")
    _spin_for(probe, 0.3)
    assert sets[-1].plan_id == valid

    # Valid obstacles that wall the robot in: an explicit UNREACHABLE plan (no sets).
    goal_pub.publish(pose_stamped(*goal, 0.0, probe.node.get_clock().now().to_msg()))
    wall = obstacles_t()
    wall.header.frame_id = "map"
    wall.obstacles = [_polygon([(2.9, 0.0), (3.0, 0.0), (3.0, 2.4), (2.9, 2.4)], 9)]
    obs_pub.publish(wall)
    _wait(
        probe,
        node,
        lambda: sets[-1].status == fsa.STATUS_UNREACHABLE,
        "an UNREACHABLE feasible-set message",
    )
    assert sets[-1].sets == []
    _wait(probe, node, lambda: status[-1].code == status_t.UNREACHABLE, "status UNREACHABLE")


def test_without_pose_or_goal_it_reports_and_waits(graph: Graph, probe: Probe) -> None:
    _, _, _, status_t, _, _ = _msgs()
    _, _, _, status = _subscribe(probe)
    node = graph.start_node("global_planner", "hierplan_global", "global_planner")
    _wait(probe, node, lambda: status and status[-1].code == status_t.NO_POSE, "NO_POSE")


def test_without_a_map_nothing_is_planned_until_the_obstacles_arrive(
    graph: Graph, probe: Probe
) -> None:
    """No world file: a pose and a goal before the camera's first obstacles give NO_PLAN, not
    a plan for an empty field (seen in CI: the robot followed such a plan into an obstacle);
    the obstacles then give a plan around them."""
    from hierplan.ros.convert import pose_stamped
    from hierplan.ros.qos import LATCHED, POSE

    _, _, _, status_t, pose_t, obstacles_t = _msgs()
    sets, _, _, status = _subscribe(probe)
    pose_pub = probe.node.create_publisher(pose_t, "/robot_pose", POSE)
    goal_pub = probe.node.create_publisher(pose_t, "/goal_pose", LATCHED)
    obs_pub = probe.node.create_publisher(obstacles_t, "/obstacles", LATCHED)
    node = graph.start_node(
        "global_planner",
        "hierplan_global",
        "global_planner",
        params={"field_size": [3.0, 2.0], "robot_radius": 0.1, "min_replan_interval": 0.0},
    )
    goal_pub.publish(pose_stamped(2.5, 1.0, 0.0, probe.node.get_clock().now().to_msg()))

    def waiting() -> bool:
        _pose(probe, pose_pub, 0.5, 1.0)
        return bool(status) and "waiting for obstacles" in status[-1].message

    _wait(probe, node, waiting, "NO_PLAN waiting for obstacles")
    assert status[-1].code == status_t.NO_PLAN
    _spin_for(probe, 0.5)
    assert sets == []
    wall = obstacles_t()
    wall.header.frame_id = "map"
    wall.obstacles = [_polygon([(1.4, 0.5), (1.6, 0.5), (1.6, 1.5), (1.4, 1.5)], 0)]
    obs_pub.publish(wall)
    _wait(probe, node, lambda: bool(sets), "a plan once the obstacles arrived")
    _check_plan(sets[-1], (0.5, 1.0), (2.5, 1.0))
    path = shapely.LineString(_xy(sets[-1].waypoints))
    assert path.distance(shapely.box(1.4, 0.5, 1.6, 1.5)) >= 0.1 - 1e-6
    # The same wall with an outline bound: the node hands it on, the executive grows the wall
    # by it, and the new path keeps the planned radius (0.1 + 0.02 m margin) from the grown one.
    count = len(sets)
    wall.outline_bound = 0.05
    obs_pub.publish(wall)
    _wait(probe, node, lambda: len(sets) > count, "a plan around the wall grown by the bound")
    path = shapely.LineString(_xy(sets[-1].waypoints))
    assert path.distance(shapely.box(1.4, 0.5, 1.6, 1.5)) >= 0.12 + 0.05 - 1e-6


def test_a_bad_world_file_is_reported_not_fatal(graph: Graph, probe: Probe) -> None:
    _, _, _, status_t, _, _ = _msgs()
    _, _, _, status = _subscribe(probe)
    node = graph.start_node(
        "global_planner",
        "hierplan_global",
        "global_planner",
        params={"world_file": "/no/such.yaml"},
    )
    _wait(
        probe,
        node,
        lambda: any(s.code == status_t.INVALID_INPUT and "world_file" in s.message for s in status),
        "INVALID_INPUT for the world file",
    )


def test_unknown_mode_plans_through_the_registry(graph: Graph, probe: Probe) -> None:
    sets, _, _, _ = _subscribe(probe)
    node = graph.start_node(
        "global_planner",
        "hierplan_global",
        "global_planner",
        params={"world_file": "paper_known", "mode": "unknown", "sensor_horizon": 10},
    )
    _wait(probe, node, lambda: bool(sets), "a plan from the unknown-map planner", 30.0)
    msg = sets[-1]
    assert msg.planner.startswith("unknown/")
    assert msg.sets
    assert np.allclose(_xy(msg.waypoints)[0], START, atol=1e-6)


def test_parameters_are_validated_and_a_method_change_replans(graph: Graph, probe: Probe) -> None:
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient

    sets, _, _, _ = _subscribe(probe)
    node = graph.start_node(
        "global_planner", "hierplan_global", "global_planner", params={"world_file": "paper_known"}
    )
    _wait(probe, node, lambda: bool(sets), "the first plan")
    client = AsyncParameterClient(probe.node, "/global_planner")
    probe.spin_until(lambda: client.services_are_ready(), 20.0, "the parameter services")

    def set_params(*params: Parameter) -> list[Any]:
        future = client.set_parameters(list(params))
        probe.spin_until(future.done, 20.0, "set_parameters")
        return list(future.result().results)

    bad = set_params(Parameter("method", value="dijkstra"))
    assert not bad[0].successful
    assert "method must be one of" in bad[0].reason
    out_of_range = set_params(Parameter("corridor_tolerance", value=-1.0))
    assert not out_of_range[0].successful
    assert set_params(Parameter("method", value="centroid"))[0].successful
    _wait(probe, node, lambda: sets[-1].planner == "known/centroid", "a centroid replan")
    _check_plan(sets[-1], START, GOAL)


_NO_GRID = """
import sys


class _BlockGrid:
    # Hide hierplan.grid, as on an installation without the unknown-map planner.
    def find_spec(self, name, path=None, target=None):
        if name == "hierplan.grid" or name.startswith("hierplan.grid."):
            raise ImportError("hierplan.grid hidden by the test")
        return None


sys.meta_path.insert(0, _BlockGrid())
from hierplan_global.global_planner import main

main(sys.argv)
"""


def test_unknown_mode_without_its_planner_reports_invalid_input(
    graph: Graph, probe: Probe, tmp_path: Any
) -> None:
    _, _, _, status_t, _, _ = _msgs()
    _, _, _, status = _subscribe(probe)
    script = tmp_path / "no_grid.py"
    script.write_text(_NO_GRID)
    args = ["--ros-args", "-r", "__node:=global_planner", "-p", "mode:=unknown"]
    node = graph.python("global_planner", script, *args, "-p", "world_file:=paper_known")
    _wait(
        probe,
        node,
        lambda: any(
            s.code == status_t.INVALID_INPUT and "'unknown' not available" in s.message
            for s in status
        ),
        "INVALID_INPUT for the missing planner",
    )
    _spin_for(probe, 0.5)
    assert node.running


def test_a_replan_request_replans_from_the_robot_and_names_the_requester(
    graph: Graph, probe: Probe
) -> None:
    """A stuck follower's request on ``replan_request`` replans even with the robot inside
    its corridor (no pose trigger fires), and the plan's status says who asked and why."""
    _, status_t, sets, status, pose_pub, req_pub, node = _replan_rig(graph, probe)
    first = sets[-1]
    wp = _xy(first.waypoints)
    inside = 0.5 * (wp[0] + wp[1])
    for _ in range(5):
        _pose(probe, pose_pub, *inside)
        _spin_for(probe, 0.1)
    assert sets[-1].plan_id == first.plan_id  # inside the corridor: no pose-driven replan
    _spin_for(probe, 0.5)  # let the request publisher match the node's subscription
    req = status_t()
    req.node = "/rhc_planner"
    req.code = status_t.SOLVER_FAILED
    req.message = "stuck: test"
    req_pub.publish(req)
    _wait(probe, node, lambda: sets[-1].plan_id > first.plan_id, "a replan on request")
    assert np.allclose(_xy(sets[-1].waypoints)[0], inside, atol=1e-6)
    _wait(
        probe,
        node,
        lambda: any("/rhc_planner asked: stuck: test" in s.message for s in status),
        "the requester and its reason in the status",
    )


def test_unknown_mode_leads_a_pose_inside_the_margin_back(graph: Graph, probe: Probe) -> None:
    """A robot pose 5 mm inside the safety margin (the world's bare 0.09 m robot_radius + the
    default 0.02 m safety_margin) gets a plan whose first set holds it; with the planned 0.11 m
    as a bare radius and safety_margin 0 the same pose is refused."""
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient

    from hierplan.ros.qos import POSE
    from hierplan.world import load_world

    world = load_world("paper_unknown")
    # Below-right of obstacle 7's corner (2.05, 1.75), on the diagonal: clearance 0.105 m.
    d = (0.11 - 0.005) / np.sqrt(2.0)
    x, y = 2.05 + d, 1.75 - d
    assert min(-o.margin((x, y)) for o in world.obstacles) == pytest.approx(0.105, abs=1e-6)
    _, _, _, _, pose_t, _ = _msgs()
    sets, _, _, status = _subscribe(probe)
    pose_pub = probe.node.create_publisher(pose_t, "/robot_pose", POSE)
    node = graph.start_node(
        "global_planner",
        "hierplan_global",
        "global_planner",
        params={"world_file": "paper_unknown", "mode": "unknown", "min_replan_interval": 0.0},
    )
    _wait(probe, node, lambda: bool(sets), "a first plan", 30.0)
    client = AsyncParameterClient(probe.node, "/global_planner")
    probe.spin_until(lambda: client.services_are_ready(), 20.0, "the parameter services")

    def set_params(**values: float) -> None:
        future = client.set_parameters([Parameter(k, value=v) for k, v in values.items()])
        probe.spin_until(future.done, 20.0, "set_parameters")
        assert all(r.successful for r in future.result().results)

    def held() -> bool:
        if not sets or sets[-1].status != _msgs()[0].STATUS_OK:
            return False
        wp = _xy(sets[-1].waypoints)
        return bool(np.allclose(wp[0], (x, y), atol=1e-6))

    def publish_until(cond: Any, what: str) -> None:
        end = time.monotonic() + 20.0
        while not cond() and time.monotonic() < end and node.running:
            _pose(probe, pose_pub, x, y)
            _spin_for(probe, 0.2)
        assert node.running, node.log()
        assert cond(), what

    publish_until(held, "a plan from the pose inside the margin")
    msg = sets[-1]
    _wait(
        probe,
        node,
        lambda: any("way back into the C-space" in s.message for s in status),
        "the way back named in the status",
    )
    first = _xy(msg.sets[0].vertices)
    assert shapely.Polygon(first).buffer(1e-6).covers(shapely.Point(x, y))
    polys = [shapely.Polygon(_xy(s.vertices)) for s in msg.sets]
    for p, q in itertools.pairwise(polys):
        assert shapely.area(shapely.intersection(p, q)) > 0.0
    for p in polys:
        for ob in world.obstacles:
            assert p.distance(shapely.Polygon(ob.vertices)) >= 0.09 - 1e-3  # the bare radius
    # Without a margin to recover from the pose is refused, and the last plan stays. Set at
    # run time, the radius overrides the world file's.
    set_params(robot_radius=0.11, safety_margin=0.0)
    publish_until(
        lambda: any("inside obstacle" in s.message for s in status[-3:]),
        "the pose refused without the recovery margin",
    )


def test_known_mode_leads_a_pose_inside_the_margin_back_on_a_replan_request(
    graph: Graph, probe: Probe
) -> None:
    """Known mode: a robot pose 10 mm inside the safety margin (the world's bare 0.09 m radius +
    the default 0.02 m safety_margin) gets an OK plan whose first set holds it when the stuck
    follower asks for a replan; with the planned 0.11 m as a bare radius and safety_margin 0
    it is refused (START_OCCUPIED) and the plan stays."""
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient

    from hierplan.world import load_world

    world = load_world("paper_known")
    x, y = 1.5, 0.225  # below obstacle 1: 0.0995 m from it
    assert min(-o.margin((x, y)) for o in world.obstacles) == pytest.approx(0.0995, abs=5e-4)
    fsa, status_t, sets, status, pose_pub, req_pub, node = _replan_rig(graph, probe)
    client = AsyncParameterClient(probe.node, "/global_planner")
    probe.spin_until(lambda: client.services_are_ready(), 20.0, "the parameter services")

    def set_params(**values: float) -> None:
        future = client.set_parameters([Parameter(k, value=v) for k, v in values.items()])
        probe.spin_until(future.done, 20.0, "set_parameters")
        assert all(r.successful for r in future.result().results)

    def ask_until(cond: Any, what: str) -> None:
        end = time.monotonic() + 20.0
        while not cond() and time.monotonic() < end and node.running:
            _pose(probe, pose_pub, x, y)
            _spin_for(probe, 0.1)
            req = status_t()
            req.node = "/rhc_planner"
            req.code = status_t.SOLVER_FAILED
            req.message = "stuck: test"
            req_pub.publish(req)
            _spin_for(probe, 0.3)
        assert node.running, node.log()
        assert cond(), what

    def held() -> bool:
        msg = sets[-1]
        return msg.status == fsa.STATUS_OK and bool(
            np.allclose(_xy(msg.waypoints)[0], (x, y), atol=1e-6)
        )

    ask_until(held, "a plan from the pose inside the margin")
    msg = sets[-1]
    _check_plan(msg, (x, y), GOAL)
    assert shapely.Polygon(_xy(msg.sets[0].vertices)).buffer(1e-6).covers(shapely.Point(x, y))
    for s in msg.sets:
        p = shapely.Polygon(_xy(s.vertices))
        for ob in world.obstacles:
            assert p.distance(shapely.Polygon(ob.vertices)) >= 0.09 - 1e-3  # the bare radius
    _wait(
        probe,
        node,
        lambda: any(
            s.code == status_t.OK and "way back into the C-space" in s.message for s in status
        ),
        "the way back named in the status",
    )
    # Without a margin to recover from the pose is refused, and the last plan stays.
    set_params(robot_radius=0.11, safety_margin=0.0)

    def refused() -> bool:
        return any(
            s.code == status_t.START_OCCUPIED and "inside obstacle 1" in s.message
            for s in status[-3:]
        )

    ask_until(refused, "the pose refused without the recovery margin")
    _spin_for(probe, 0.5)  # requests already on their way
    valid = sets[-1].plan_id
    n = len(status)
    ask_until(lambda: len(status) > n and refused(), "refused again")
    assert sets[-1].plan_id == valid


def test_a_second_obstacles_publisher_cannot_replace_the_map(graph: Graph, probe: Probe) -> None:
    """A stranger's obstacle-free field while the localiser's map is matched is refused
    (INVALID_INPUT naming the two publishers): no plan through the real wall is made."""
    from hierplan.ros.convert import pose_stamped
    from hierplan.ros.qos import LATCHED, POSE

    _, _, _, status_t, pose_t, obstacles_t = _msgs()
    sets, _, _, status = _subscribe(probe)
    pose_pub = probe.node.create_publisher(pose_t, "/robot_pose", POSE)
    goal_pub = probe.node.create_publisher(pose_t, "/goal_pose", LATCHED)
    obs_pub = probe.node.create_publisher(obstacles_t, "/obstacles", LATCHED)
    node = graph.start_node(
        "global_planner",
        "hierplan_global",
        "global_planner",
        params={"field_size": [3.0, 2.0], "robot_radius": 0.1, "min_replan_interval": 0.0},
    )
    goal_pub.publish(pose_stamped(2.5, 1.0, 0.0, probe.node.get_clock().now().to_msg()))
    wall = obstacles_t()
    wall.header.frame_id = "map"
    wall.obstacles = [_polygon([(1.4, 0.5), (1.6, 0.5), (1.6, 1.5), (1.4, 1.5)], 0)]
    obs_pub.publish(wall)

    def planned() -> bool:
        _pose(probe, pose_pub, 0.5, 1.0)
        return bool(sets)

    _wait(probe, node, planned, "a plan around the wall")
    count = len(sets)
    stranger = probe.node.create_publisher(obstacles_t, "/obstacles", LATCHED)
    probe.spin_until(lambda: probe.node.count_publishers("/obstacles") == 2, 10.0, "2 publishers")
    empty = obstacles_t()
    empty.header.frame_id = "map"
    stranger.publish(empty)

    def refused() -> bool:
        _pose(probe, pose_pub, 0.5, 1.0)
        return any(
            s.code == status_t.INVALID_INPUT
            and "2 publishers on obstacles, one localiser allowed" in s.message
            for s in status
        )

    _wait(probe, node, refused, "INVALID_INPUT naming the two publishers")
    _spin_for(probe, 1.0)
    for msg in sets[count - 1 :]:
        path = shapely.LineString(_xy(msg.waypoints))
        assert path.distance(shapely.box(1.4, 0.5, 1.6, 1.5)) >= 0.1 - 1e-6

"""One fully populated sample of every hierplan_msgs type, and a field-by-field comparison."""

from __future__ import annotations

from typing import Any


def samples() -> dict[str, Any]:
    """Topic name -> a sample message with every field set to a non-default value."""
    from builtin_interfaces.msg import Time
    from geometry_msgs.msg import Point, Point32, Vector3
    from std_msgs.msg import Header

    from hierplan_msgs.msg import (
        BSplineTrajectory,
        ConvexPolygon,
        FeasibleSetArray,
        ObstacleArray,
        PlannerStatus,
        TrackedObstacle,
        TrackedObstacleArray,
        WheelSpeeds,
    )

    def header(sec: int) -> Header:
        return Header(stamp=Time(sec=sec, nanosec=123456789), frame_id="map")

    def poly(pid: int, dx: float) -> ConvexPolygon:
        return ConvexPolygon(
            id=pid,
            vertices=[Point32(x=0.0 + dx, y=0.0), Point32(x=1.0 + dx, y=0.0), Point32(x=dx, y=1.5)],
            a=[0.0, -1.0, 0.8320502943378437, 0.5547001962252291, -1.0, 0.0],
            b=[0.0, 0.8320502943378437 + dx * 0.8320502943378437, -dx],
        )

    return {
        "sample/convex_polygon": poly(7, 0.25),
        "sample/obstacle_array": ObstacleArray(
            header=header(11), obstacles=[poly(0, 0.0), poly(5, 2.0)]
        ),
        "sample/tracked_obstacle_array": TrackedObstacleArray(
            header=header(16),
            obstacles=[
                TrackedObstacle(
                    id=5,
                    moving=True,
                    position=Point(x=2.3, y=0.5, z=0.0),
                    velocity=Vector3(x=0.05, y=-0.01, z=0.0),
                    position_covariance=[1e-6, 0.0, 0.0, 1e-6],
                    velocity_covariance=[2e-5, 1e-7, 1e-7, 3e-5],
                    age=12.5,
                    pieces=[poly(5, 2.0), poly(5, 2.5)],
                )
            ],
            outline_bound=0.0029,
        ),
        "sample/feasible_set_array": FeasibleSetArray(
            header=header(12),
            plan_id=42,
            planner="known/funnel",
            sets=[poly(0, 0.0), poly(1, 0.5), poly(2, 1.0)],
            waypoints=[Point(x=0.25, y=0.25, z=0.0), Point(x=3.4, y=2.19, z=0.0)],
            status=FeasibleSetArray.STATUS_UNREACHABLE,
        ),
        "sample/bspline_trajectory": BSplineTrajectory(
            header=header(13),
            start_time=Time(sec=13, nanosec=5),
            degree=3,
            knots=[0.0, 0.0, 0.0, 0.0, 1.0, 2.0, 2.0, 2.0, 2.0],
            control_points=[Point(x=float(i), y=0.5 * i, z=0.0) for i in range(5)],
            horizon=4.0,
            solver_status=BSplineTrajectory.SOLVER_FALLBACK,
            iterations=17,
            solve_time=0.0042,
        ),
        "sample/wheel_speeds": WheelSpeeds(header=header(14), left=0.1, right=0.1524),
        "sample/planner_status": PlannerStatus(
            header=header(15),
            node="/global_planner",
            code=PlannerStatus.SOLVER_FAILED,
            message="IPOPT: Infeasible_Problem_Detected (ü)",
        ),
    }


def assert_same(expected: Any, actual: Any, path: str = "msg") -> None:
    """Compare two ROS messages field by field, recursing into nested messages and arrays."""
    if getattr(expected, "ndim", None) == 0:  # an element of a fixed-size (numpy) array
        expected, actual = expected.item(), getattr(actual, "item", lambda: actual)()
    if hasattr(expected, "get_fields_and_field_types"):
        assert type(expected) is type(actual), f"{path}: type {type(actual)} != {type(expected)}"
        for field in expected.get_fields_and_field_types():
            assert_same(getattr(expected, field), getattr(actual, field), f"{path}.{field}")
        return
    if isinstance(expected, list | tuple) or hasattr(expected, "tolist"):
        exp, act = list(expected), list(actual)
        assert len(exp) == len(act), f"{path}: length {len(act)} != {len(exp)}"
        for i, (e, a) in enumerate(zip(exp, act, strict=True)):
            assert_same(e, a, f"{path}[{i}]")
        return
    if isinstance(expected, float):
        # float32 fields (Point32) round-trip through single precision.
        assert abs(expected - actual) <= 1e-6 * max(1.0, abs(expected)), (
            f"{path}: {actual} != {expected}"
        )
        return
    assert expected == actual, f"{path}: {actual!r} != {expected!r}"

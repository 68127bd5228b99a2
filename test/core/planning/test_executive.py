"""GlobalExecutive: the global planner's decisions, driven at simulated time without ROS."""

from __future__ import annotations

import re
from typing import Any

import numpy as np
import pytest

from hierplan.geometry import ConvexPolygon
from hierplan.planning import (
    FAILURE_STATUS,
    STATUS_INVALID_WORLD,
    STATUS_OK,
    STATUS_UNREACHABLE,
    ExecutiveConfigError,
    GlobalExecutive,
    GlobalExecutiveConfig,
    GlobalPlan,
    GlobalPlanner,
    InvalidObstaclesError,
    PlanFailure,
    PlannerNotFoundError,
    PlanRequest,
    check_obstacles,
)
from hierplan.status import Status
from hierplan.world import SAFETY_MARGIN, Robot, load_world

FIELD = (3.0, 2.0)
START = (0.5, 1.0, 0.0)
GOAL = (2.5, 1.0)
BOX = ConvexPolygon.from_vertices([[1.4, 0.1], [1.6, 0.1], [1.6, 0.3], [1.4, 0.3]])
#: The fake planner's corridor: the whole field but a strip along the top.
CORRIDOR = ConvexPolygon.from_vertices([[0.0, 0.0], [3.0, 0.0], [3.0, 1.5], [0.0, 1.5]])


class FakePlanner:
    """A planner whose outcome the test sets; records the requests it is asked."""

    def __init__(self, recovery_margin: float = SAFETY_MARGIN) -> None:
        self._margin = recovery_margin
        self.requests: list[PlanRequest] = []
        self.failure: PlanFailure | None = None
        self.wants_replan = False
        self.raises: Exception | None = None
        self.note = ""

    @property
    def name(self) -> str:
        return "fake/test"

    @property
    def recovery_margin(self) -> float:
        return self._margin

    @property
    def last_note(self) -> str:
        return self.note

    def plan(self, request: PlanRequest) -> GlobalPlan:
        self.requests.append(request)
        if self.raises is not None:
            raise self.raises
        if self.failure is None:
            return GlobalPlan(
                STATUS_OK,
                "",
                "fake",
                waypoints=np.array([request.start[:2], request.goal], dtype=np.float64),
                feasible_sets=[CORRIDOR],
                path_length=1.0,
            )
        status = STATUS_UNREACHABLE if self.failure is PlanFailure.NO_PATH else STATUS_INVALID_WORLD
        return GlobalPlan(status, f"fake {self.failure.name}", "fake", failure=self.failure)

    def needs_replan(self, request: PlanRequest) -> bool:
        return self.wants_replan


def _executive(
    fake: FakePlanner | None = None, interval: float = 0.5, **kw: Any
) -> tuple[GlobalExecutive, FakePlanner]:
    fake = FakePlanner() if fake is None else fake
    kw.setdefault("static_obstacles", [BOX])
    kw.setdefault("start", START)
    kw.setdefault("goal", GOAL)
    ex = GlobalExecutive(
        fake,
        GlobalExecutiveConfig(min_replan_interval=interval, corridor_tolerance=0.05),
        FIELD,
        Robot(radius=0.09),
        SAFETY_MARGIN,
        **kw,
    )
    return ex, fake


def _planned(
    fake: FakePlanner | None = None, interval: float = 0.5
) -> tuple[GlobalExecutive, FakePlanner]:
    """An executive with its first plan (id 1) made at t = 0."""
    ex, fake = _executive(fake, interval)
    out = ex.on_start(0.0)
    assert out.plan is not None
    assert out.plan_id == 1
    assert out.status is Status.OK
    return ex, fake


def _square(x: float, y: float, half: float = 0.05) -> list[tuple[float, float]]:
    return [(x - half, y - half), (x + half, y - half), (x + half, y + half), (x - half, y + half)]


# ----- waiting --------------------------------------------------------------------------------
def test_it_waits_for_a_pose_a_goal_and_a_map_in_turn() -> None:
    ex, fake = _executive(static_obstacles=None, start=None, goal=None)
    assert ex.on_start(0.0).status is Status.NO_POSE
    out = ex.on_pose(START, 1.0)
    assert (out.status, out.message) == (Status.NO_GOAL, "waiting for goal_pose")
    out = ex.on_goal(GOAL, 2.0)
    assert out.status is Status.NO_PLAN
    assert "waiting for obstacles" in out.message
    assert out.plan is None
    assert fake.requests == []
    out = ex.on_obstacles([_square(1.5, 1.0)], [7], 3.0)
    assert out.status is Status.OK
    assert out.plan is not None
    assert out.plan_id == 1
    assert "1 obstacles received" in out.message
    assert list(fake.requests[-1].obstacle_ids) == [7]


def test_an_empty_first_obstacle_list_is_a_map_of_an_empty_field() -> None:
    ex, _ = _executive(static_obstacles=None)
    assert ex.on_start(0.0).status is Status.NO_PLAN
    out = ex.on_obstacles([], [], 1.0)
    assert out.status is Status.OK
    assert ex.has_map
    assert ex.obstacles == []


# ----- triggers -------------------------------------------------------------------------------
def test_the_same_goal_again_forces_a_replan_unthrottled() -> None:
    ex, fake = _planned()
    for k, t in enumerate((0.0, 0.01, 0.02)):
        out = ex.on_goal(GOAL, t)
        assert out.plan is not None
        assert out.plan_id == 2 + k
        assert out.status is Status.OK
    assert len(fake.requests) == 4


def test_a_pose_inside_the_corridor_does_not_replan_one_outside_does() -> None:
    ex, fake = _planned(interval=0.0)
    out = ex.on_pose((1.0, 0.5, 0.0), 1.0)
    assert out.plan is None
    assert out.status is None
    assert ex.in_corridor((1.0, 0.5))
    assert ex.corridor_distance((1.0, 0.5)) == pytest.approx(-0.5)
    # 4 cm above the corridor: within corridor_tolerance.
    assert ex.on_pose((1.0, 1.54, 0.0), 2.0).plan is None
    assert ex.in_corridor((1.0, 1.54))
    assert not ex.in_corridor((1.0, 1.6))
    out = ex.on_pose((1.0, 1.6, 0.0), 3.0)
    assert out.plan is not None
    assert out.plan_id == 2
    assert "robot left the corridor by 0.100 m" in out.message
    assert fake.requests[-1].start == (1.0, 1.6, 0.0)


def test_without_a_plan_there_is_no_corridor() -> None:
    ex, _ = _executive()
    assert ex.corridor_distance((1.0, 0.5)) == float("inf")
    assert not ex.in_corridor((1.0, 0.5))


def test_the_planner_can_ask_for_a_replan() -> None:
    ex, fake = _planned(interval=0.0)
    fake.wants_replan = True
    out = ex.on_pose((1.0, 0.5, 0.0), 1.0)
    assert out.plan is not None
    assert "the planner asked to replan" in out.message


def test_a_replan_request_replans_and_names_the_requester() -> None:
    ex, _fake = _planned()
    out = ex.on_replan_request("/rhc_planner", "stuck: facing an edge", 1.0)
    assert out.plan is not None
    assert out.plan_id == 2
    assert "/rhc_planner asked: stuck: facing an edge" in out.message
    out = ex.on_replan_request("", "why", 2.0)
    assert "a follower asked: why" in out.message


def test_a_new_map_replans_the_same_map_does_not() -> None:
    ex, fake = _planned()
    out = ex.on_obstacles([BOX.vertices.copy()], [0], 0.1)
    assert out.plan is None
    assert out.status is None
    out = ex.on_obstacles([_square(1.0, 1.7)], [3], 0.2)
    assert out.plan is not None
    assert out.plan_id == 2
    assert len(fake.requests) == 2


def test_a_pose_without_a_valid_plan_retries_at_the_throttled_rate() -> None:
    fake = FakePlanner()
    fake.failure = PlanFailure.START_OCCUPIED
    ex, _ = _executive(fake, interval=0.5)
    assert ex.on_start(0.0).status is Status.START_OCCUPIED
    assert ex.on_pose(START, 0.2).status is None
    fake.failure = None
    out = ex.on_pose(START, 0.6)
    assert out.plan is not None
    assert "no valid plan yet" in out.message


# ----- throttling -----------------------------------------------------------------------------
def test_pose_triggers_and_requests_are_throttled_by_min_replan_interval() -> None:
    ex, fake = _planned(interval=0.5)
    away = (1.0, 1.9, 0.0)
    assert ex.on_pose(away, 0.3).plan is None
    out = ex.on_replan_request("/rhc_planner", "stuck", 0.4)
    assert out.plan is None
    assert out.status is None
    assert "within min_replan_interval" in out.message
    out = ex.on_pose(away, 0.5)
    assert out.plan is not None
    assert out.plan_id == 2
    assert ex.on_replan_request("/rhc_planner", "stuck", 0.9).plan is None
    assert ex.on_replan_request("/rhc_planner", "stuck", 1.0).plan is not None
    assert len(fake.requests) == 3


def test_a_failed_attempt_also_starts_the_interval() -> None:
    ex, fake = _planned(interval=0.5)
    fake.failure = PlanFailure.START_OUTSIDE_CSPACE
    assert ex.on_replan_request("/rhc", "stuck", 1.0).status is Status.START_OUTSIDE_CSPACE
    assert ex.on_replan_request("/rhc", "stuck", 1.2).status is None


# ----- outcomes -------------------------------------------------------------------------------
@pytest.mark.parametrize("failure", [f for f in PlanFailure if f is not PlanFailure.NO_PATH])
def test_a_failure_keeps_the_last_valid_plan_and_reports_its_status(
    failure: PlanFailure,
) -> None:
    ex, fake = _planned()
    first = ex.plan
    fake.failure = failure
    out = ex.on_goal(GOAL, 1.0)
    assert out.plan is None
    assert out.plan_id == 1
    assert out.status is FAILURE_STATUS[failure]
    assert out.message == f"fake {failure.name}; keeping the last valid plan"
    assert ex.plan is first
    assert ex.in_corridor((1.0, 0.5))


def test_no_path_publishes_an_empty_plan() -> None:
    ex, fake = _planned()
    fake.failure = PlanFailure.NO_PATH
    out = ex.on_obstacles([_square(1.5, 1.0, 0.4)], [], 1.0)
    assert out.status is Status.UNREACHABLE
    assert out.plan is not None
    assert out.plan_id == 2
    assert not out.plan.ok
    assert out.plan.feasible_sets == []
    assert out.plan.waypoints.shape == (0, 2)
    assert not ex.in_corridor((1.0, 0.5))


def test_typed_failures_map_to_their_status() -> None:
    assert FAILURE_STATUS[PlanFailure.START_OCCUPIED] is Status.START_OCCUPIED
    assert FAILURE_STATUS[PlanFailure.GOAL_OCCUPIED] is Status.GOAL_OCCUPIED
    assert FAILURE_STATUS[PlanFailure.START_OUTSIDE_CSPACE] is Status.START_OUTSIDE_CSPACE
    assert FAILURE_STATUS[PlanFailure.NO_PATH] is Status.UNREACHABLE
    assert FAILURE_STATUS[PlanFailure.INVALID_REQUEST] is Status.INVALID_INPUT
    assert set(FAILURE_STATUS) == set(PlanFailure)


def test_a_planner_that_raises_keeps_the_plan() -> None:
    ex, fake = _planned()
    fake.raises = ArithmeticError("division by zero")
    out = ex.on_goal(GOAL, 1.0)
    assert out.status is Status.INVALID_INPUT
    assert out.message == "planning failed: division by zero; keeping the last valid plan"
    assert ex.plan_id == 1


def test_the_note_of_the_planner_goes_into_the_ok_status() -> None:
    ex, fake = _executive()
    fake.note = "way back into the C-space from 0.005 m inside the safety margin"
    assert ex.on_start(0.0).message.endswith("; " + fake.note)


# ----- bad input ------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("obstacles", "match"),
    [
        ([[(1.0, 1.0), (2.0, 1.0), (1.2, 1.2), (1.0, 2.0)]], r"obstacles\[0\] \(id 5\).*convex"),
        ([[(1.0, 1.0), (float("nan"), 1.0), (1.0, 1.5)]], r"obstacles\[0\].*NaN"),
        ([_square(1.0, 1.0), [(1.0, 1.0), (2.0, 1.0)]], r"obstacles\[1\] \(id 1\): 2 vertices"),
        ([_square(9.0, 1.0)], r"more than 1.0 m outside the field"),
        ([[(0, 0, 0), (1, 0, 0), (0, 1, 0)]], r"must be \(n, 2\)"),
        ([[("a", "b"), ("c", "d"), ("e", "f")]], r"not numbers"),
    ],
)
def test_a_bad_obstacle_list_keeps_the_last_map_and_plan(obstacles: Any, match: str) -> None:
    ex, fake = _planned()
    ids = [5] + [-1] * (len(obstacles) - 1)
    out = ex.on_obstacles(obstacles, ids, 1.0)
    assert out.status is Status.INVALID_INPUT
    assert out.plan is None
    assert out.message.startswith("obstacles: ")
    assert "keeping the last valid map" in out.message
    assert re.search(match, out.message), out.message
    assert ex.obstacles == [BOX]
    assert ex.plan_id == 1
    assert len(fake.requests) == 1


def test_an_empty_obstacle_list_never_replaces_a_known_map() -> None:
    ex, _fake = _planned()
    out = ex.on_obstacles([], [], 1.0, topic="/obstacles")
    assert out.status is Status.INVALID_INPUT
    assert out.message.startswith("/obstacles: an empty obstacle list")
    assert ex.obstacles == [BOX]
    assert ex.plan_id == 1


def test_huge_obstacle_lists_are_refused_before_any_polygon_is_built(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    ex, _ = _planned()

    def forbidden(*_: object) -> ConvexPolygon:
        raise AssertionError("a polygon was built for input that should be refused first")

    monkeypatch.setattr(ConvexPolygon, "from_vertices", forbidden)
    ring = np.column_stack(
        [1.5 + 0.1 * np.cos(np.linspace(0, 2 * np.pi, 10_000, endpoint=False)),
         1.0 + 0.1 * np.sin(np.linspace(0, 2 * np.pi, 10_000, endpoint=False))]
    )  # fmt: skip
    out = ex.on_obstacles([ring], [], 1.0)
    assert out.status is Status.INVALID_INPUT
    assert "10000 vertices, more than the limit of 256" in out.message
    out = ex.on_obstacles([_square(1.0, 1.0)] * 1001, [], 1.0)
    assert "1001 obstacles, more than the limit of 1000" in out.message
    # A bad last polygon: nothing is built for the good ones before it either.
    out = ex.on_obstacles(
        [_square(1.0, 1.0), [(0.0, 0.0), (1.0, float("inf")), (1.0, 0.0)]], [], 1.0
    )
    assert "obstacles[1]" in out.message
    assert "NaN or infinite" in out.message
    assert ex.obstacles == [BOX]


def test_check_obstacles_numbers_negative_ids_and_refuses_a_wrong_id_count() -> None:
    cfg = GlobalExecutiveConfig()
    polys, ids = check_obstacles([_square(1.0, 1.0), BOX], [-1, 9], FIELD, cfg)
    assert ids == [0, 9]
    assert polys[1] is BOX
    assert check_obstacles([_square(1.0, 1.0)], [], FIELD, cfg)[1] == [0]
    with pytest.raises(InvalidObstaclesError, match="2 ids for 1 obstacles"):
        check_obstacles([_square(1.0, 1.0)], [1, 2], FIELD, cfg)
    with pytest.raises(InvalidObstaclesError, match="4 vertices, more than the limit of 3"):
        check_obstacles([_square(1.0, 1.0)], [], FIELD, GlobalExecutiveConfig(max_vertices=3))


@pytest.mark.parametrize("pose", [(float("nan"), 1.0, 0.0), (1.0, 1.0, float("inf"))])
def test_a_non_finite_pose_is_refused_and_the_pose_kept(pose: tuple[float, float, float]) -> None:
    ex, _ = _planned(interval=0.0)
    out = ex.on_pose(pose, 1.0)
    assert out.status is Status.INVALID_INPUT
    assert out.message.startswith("robot_pose: ")
    assert "NaN or infinite" in out.message
    assert ex.start == START


def test_a_non_finite_goal_is_refused_and_the_goal_kept() -> None:
    ex, fake = _planned()
    out = ex.on_goal((float("nan"), 1.0), 1.0)
    assert out.status is Status.INVALID_INPUT
    assert out.message.startswith("goal_pose: ")
    assert ex.goal == GOAL
    assert len(fake.requests) == 1


def test_reject_reports_a_fault_found_by_the_caller() -> None:
    ex, _ = _planned()
    out = ex.reject("goal_pose", "frame 'odom' is not 'map'")
    assert (out.status, out.message, out.plan, out.plan_id) == (
        Status.INVALID_INPUT,
        "goal_pose: frame 'odom' is not 'map'",
        None,
        1,
    )


# ----- safety margin --------------------------------------------------------------------------
def test_it_plans_for_the_bare_radius_plus_the_safety_margin() -> None:
    ex, fake = _planned()
    assert ex.planned_radius == pytest.approx(0.09 + SAFETY_MARGIN)
    assert fake.requests[-1].robot.radius == pytest.approx(0.11)
    assert ex.robot.radius == 0.09


def test_a_planner_by_name_gets_the_safety_margin_as_its_recovery_margin() -> None:
    ex = GlobalExecutive("known", None, FIELD, Robot(radius=0.09), 0.03, static_obstacles=[])
    assert isinstance(ex.planner, GlobalPlanner)
    assert ex.planner.recovery_margin == 0.03
    assert ex.planner_name == "known/funnel"
    with pytest.raises(ExecutiveConfigError, match="must not set recovery_margin"):
        GlobalExecutive("known", planner_options={"recovery_margin": 0.01})
    with pytest.raises(
        ExecutiveConfigError, match=r"recovery_margin 0\.01 m, not the safety margin"
    ):
        GlobalExecutive(FakePlanner(recovery_margin=0.01), safety_margin=0.02)
    with pytest.raises(ExecutiveConfigError, match="only apply to a planner given by name"):
        GlobalExecutive(FakePlanner(), planner_options={"method": "funnel"})
    with pytest.raises(PlannerNotFoundError, match="'nope'"):
        GlobalExecutive("nope")


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"field_size": (0.0, 2.0)}, "field size"),
        ({"robot": Robot(radius=-0.1)}, "robot radius"),
        ({"safety_margin": float("nan")}, "safety margin"),
        ({"safety_margin": -0.01}, "safety margin"),
        ({"static_obstacles": [BOX], "static_obstacle_ids": [1, 2]}, "2 static obstacle ids"),
    ],
)
def test_bad_settings_raise(kw: dict[str, Any], match: str) -> None:
    with pytest.raises(ExecutiveConfigError, match=match):
        GlobalExecutive("known", **kw)


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"corridor_tolerance": -1.0}, "corridor_tolerance"),
        ({"min_replan_interval": float("inf")}, "min_replan_interval"),
        ({"max_obstacles": 0}, "max_obstacles"),
        ({"max_vertices": 2}, "max_vertices"),
        ({"field_slack": True}, "field_slack"),
    ],
)
def test_bad_config_values_raise(kw: dict[str, Any], match: str) -> None:
    with pytest.raises(ExecutiveConfigError, match=match):
        GlobalExecutiveConfig(**kw)


# ----- reconfigure ----------------------------------------------------------------------------
def test_reconfigure_replans_for_the_robot_and_not_for_the_config_alone() -> None:
    ex, fake = _planned()
    out = ex.reconfigure(1.0, config=GlobalExecutiveConfig(corridor_tolerance=0.5))
    assert out.plan is None
    assert out.status is None
    assert ex.config.corridor_tolerance == 0.5
    out = ex.reconfigure(1.1, why="parameters changed: robot_radius", robot=Robot(radius=0.1))
    assert out.plan is not None
    assert "parameters changed: robot_radius" in out.message
    assert fake.requests[-1].robot.radius == pytest.approx(0.1 + SAFETY_MARGIN)


def test_reconfigure_rebuilds_a_named_planner_with_the_new_margin() -> None:
    ex = GlobalExecutive("known", None, FIELD, Robot(radius=0.09), 0.02, [], START, GOAL)
    assert ex.on_start(0.0).status is Status.OK
    out = ex.reconfigure(1.0, safety_margin=0.0, planner_options={"method": "centroid"})
    assert out.status is Status.OK
    assert out.plan_id == 2
    assert ex.planner.recovery_margin == 0.0
    assert ex.planner_name == "known/centroid"


def test_a_refused_reconfiguration_keeps_every_setting() -> None:
    ex = GlobalExecutive("known", None, FIELD, Robot(radius=0.09), 0.02, [], START, GOAL)
    ex.on_start(0.0)
    planner = ex.planner
    out = ex.reconfigure(1.0, why="parameters changed: mode", planner="nope", safety_margin=0.05)
    assert out.status is Status.INVALID_INPUT
    assert out.message.startswith("parameters changed: mode: no global planner registered")
    assert ex.planner is planner
    assert ex.safety_margin == 0.02
    out = ex.reconfigure(1.0, planner_options={"method": "dijkstra"})
    assert out.status is Status.INVALID_INPUT
    assert "unknown planning method" in out.message
    out = ex.reconfigure(1.0, field_size=(-1.0, 1.0))
    assert out.status is Status.INVALID_INPUT
    assert ex.field_size == FIELD


# ----- with the real known-map planner ---------------------------------------------------------
def test_known_planner_failures_become_typed_statuses() -> None:
    world = load_world("paper_known")
    inside = tuple(float(v) for v in world.obstacles[0].centroid)
    ex = GlobalExecutive(
        "known",
        None,
        world.field_size,
        world.robot,
        SAFETY_MARGIN,
        world.obstacles,
        world.start,
        world.goal,
        static_obstacle_ids=world.obstacle_ids,
    )
    first = ex.on_start(0.0)
    assert first.status is Status.OK
    assert first.plan is not None
    assert first.plan.ok
    out = ex.on_goal((inside[0], inside[1]), 1.0)
    assert out.status is Status.GOAL_OCCUPIED
    assert "goal" in out.message
    ex.on_goal(world.goal, 2.0)
    out = ex.on_pose((inside[0], inside[1], 0.0), 3.0)
    assert out.status is Status.START_OCCUPIED
    assert f"obstacle {world.obstacle_ids[0]}" in out.message
    assert ex.plan_id == 2


# ----- the outline bound of an obstacle list ---------------------------------------------------
def test_an_outline_bound_grows_every_obstacle_before_it_becomes_the_map() -> None:
    import shapely

    from hierplan.planning.executive import OUTLINE_GROWTH_TOLERANCE

    ex, fake = _planned()
    pieces = [_square(1.0, 1.0), [(2.0, 0.5), (2.3, 0.5), (2.1, 0.8)]]
    out = ex.on_obstacles(pieces, [3, 3], 1.0, outline_bound=0.04)
    assert out.status is Status.OK
    assert out.plan is not None
    seen = fake.requests[-1].obstacles
    assert list(fake.requests[-1].obstacle_ids) == [3, 3]
    for given, grown in zip(pieces, seen, strict=True):
        g, exact = shapely.Polygon(grown.vertices), shapely.Polygon(given).buffer(0.04, 64)
        assert g.covers(exact)
        assert exact.buffer(OUTLINE_GROWTH_TOLERANCE + 1e-9).covers(g)
    assert ex.obstacles == seen
    # The same list with the same bound changes nothing; with another bound it replans.
    assert ex.on_obstacles(pieces, [3, 3], 2.0, outline_bound=0.04).plan is None
    again = ex.on_obstacles(pieces, [3, 3], 3.0, outline_bound=0.0)
    assert again.plan is not None
    assert fake.requests[-1].obstacles[0].vertices == pytest.approx(np.array(pieces[0]))


@pytest.mark.parametrize("bound", [float("nan"), -0.01, float("inf"), 0.6, True])
def test_a_bad_outline_bound_keeps_the_last_map_and_plan(bound: Any) -> None:
    ex, fake = _planned()
    out = ex.on_obstacles([_square(1.0, 1.0)], [], 1.0, outline_bound=bound)
    assert out.status is Status.INVALID_INPUT
    assert out.message.startswith("obstacles: outline_bound: ")
    assert ex.obstacles == [BOX]
    assert len(fake.requests) == 1


def test_a_gap_narrower_than_the_robot_once_grown_by_the_bound_is_not_planned_through() -> None:
    # Two walls leave a 0.26 m gap: the planned disc (0.22 m across) fits; grown by 0.03 m on
    # each side the gap is 0.20 m and the only way is shut.
    walls = [
        [(1.4, 0.0), (1.6, 0.0), (1.6, 0.87), (1.4, 0.87)],
        [(1.4, 1.13), (1.6, 1.13), (1.6, 2.0), (1.4, 2.0)],
    ]
    ex = GlobalExecutive("known", None, FIELD, Robot(radius=0.09), SAFETY_MARGIN, None, START, GOAL)
    out = ex.on_obstacles(walls, [0, 1], 0.0)
    assert out.status is Status.OK, out.message
    out = ex.on_obstacles(walls, [0, 1], 1.0, outline_bound=0.03)
    assert out.status is Status.UNREACHABLE, out.message
    assert out.plan is not None
    assert out.plan.feasible_sets == []


def test_a_goal_pose_or_map_in_another_frame_is_refused_by_topic_and_changes_nothing() -> None:
    ex, fake = _planned()
    n = len(fake.requests)
    for out in (
        ex.on_goal((1.0, 1.0), 5.0, frame="odom"),
        ex.on_pose((0.5, 0.5, 0.0), 5.0, frame="base_link"),
        ex.on_obstacles([_square(1.5, 1.0)], [7], 5.0, frame="camera"),
    ):
        assert out.status is Status.INVALID_INPUT
        assert out.plan is None
        assert "is not 'map'" in out.message
    assert [o.message.split(":")[0] for o in (
        ex.on_goal((1.0, 1.0), 6.0, frame="odom"),
        ex.on_pose((0.5, 0.5, 0.0), 6.0, frame="odom"),
        ex.on_obstacles([], [], 6.0, frame="odom"),
    )] == ["goal_pose", "robot_pose", "obstacles"]  # fmt: skip
    assert len(fake.requests) == n, "a refused message reached the planner"
    # An empty frame id means map.
    assert ex.on_goal((1.0, 1.0), 7.0, frame="").status is Status.OK

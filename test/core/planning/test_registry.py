"""The planner registry the global_planner node uses to pick a planner by name."""

from __future__ import annotations

import pytest

from hierplan.planning import (
    STATUS_INVALID_WORLD,
    STATUS_OK,
    GlobalPlan,
    GlobalPlanner,
    KnownPlanner,
    PlannerNotFoundError,
    PlanningError,
    PlanRequest,
    available_planners,
    make_planner,
    register_planner,
)
from hierplan.world import load_world

PAPER = load_world("paper_known")


def _request(**kw: object) -> PlanRequest:
    base: dict[str, object] = {
        "field_size": PAPER.field_size,
        "robot": PAPER.robot,
        "obstacles": list(PAPER.obstacles),
        "start": PAPER.start,
        "goal": PAPER.goal,
        "obstacle_ids": [100 + i for i in range(len(PAPER.obstacles))],
    }
    base.update(kw)
    return PlanRequest(**base)  # type: ignore[arg-type]


def test_known_is_registered_and_plans() -> None:
    assert "known" in available_planners()
    planner = make_planner("known", method="centroid")
    assert isinstance(planner, GlobalPlanner)
    assert isinstance(planner, KnownPlanner)
    plan = planner.plan(_request())
    assert plan.status == STATUS_OK
    assert plan.method == "centroid"
    assert planner.needs_replan(_request()) is False


def test_obstacle_ids_reach_the_message() -> None:
    plan = make_planner("known").plan(_request(start=(1.5, 0.6, 0.0)))
    assert plan.status == STATUS_INVALID_WORLD
    assert "obstacle 101" in plan.message


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"start": (float("nan"), 0.2, 0.0)}, "start"),
        ({"goal": (9.0, 9.0)}, "outside the field"),
        ({"field_size": (-1.0, 2.0)}, "field size"),
        ({"obstacle_ids": [1]}, "obstacle ids"),
    ],
)
def test_bad_requests_give_a_status_not_an_exception(kw: dict[str, object], match: str) -> None:
    plan = make_planner("known").plan(_request(**kw))
    assert plan.status == STATUS_INVALID_WORLD
    assert match in plan.message


def test_unknown_name_raises_with_the_registered_names() -> None:
    with pytest.raises(
        PlannerNotFoundError, match=r"no global planner registered as 'nope'.*known"
    ):
        make_planner("nope")


def test_bad_configuration_raises_planning_error() -> None:
    with pytest.raises(PlanningError, match="unknown planning method"):
        make_planner("known", method="bogus")
    with pytest.raises(PlanningError, match="rejected its configuration"):
        make_planner("known", sensor_horizon=3)
    with pytest.raises(PlanningError, match="tolerance"):
        make_planner("known", tolerance=0.0)
    with pytest.raises(PlanningError, match="unknown feasible-set method"):
        make_planner("known", sets="blobs")


def test_the_feasible_set_construction_is_passed_through() -> None:
    inflated = make_planner("known").plan(_request())
    triangles = make_planner("known", sets="triangles").plan(_request())
    assert inflated.ok
    assert triangles.ok
    assert triangles.channel == inflated.channel
    # Algorithm A's sets are unions of channel triangles: the path's triangles, each in a set.
    tri = triangles.triangulation
    assert tri is not None
    for t in triangles.channel:
        c = tri.centroids[t]
        assert any(s.contains(c, tol=1e-9) for s in triangles.feasible_sets)
    # The inflated sets are one per path part and differ from Algorithm A's.
    assert [s.vertices.shape for s in inflated.feasible_sets] != [
        s.vertices.shape for s in triangles.feasible_sets
    ]


def test_a_registered_factory_receives_its_config() -> None:
    seen: dict[str, object] = {}

    class Fixed:
        def __init__(self, **config: object) -> None:
            seen.update(config)

        def plan(self, request: PlanRequest) -> GlobalPlan:
            return GlobalPlan("unreachable", "always", "fixed")

    register_planner("test-fixed", Fixed)
    p = make_planner("test-fixed", sensor_horizon=10, grid_resolution=0.05)
    assert seen == {"sensor_horizon": 10, "grid_resolution": 0.05}
    assert p.plan(_request()).message == "always"

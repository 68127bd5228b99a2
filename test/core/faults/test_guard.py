"""single_source_problem: a node's plan input comes from one publisher."""

from __future__ import annotations

from hierplan.faults import single_source_problem


def test_one_publisher_is_fine_and_two_are_refused_naming_the_topic_and_the_count() -> None:
    assert single_source_problem("feasible_sets", 0, "global planner") == ""
    assert single_source_problem("feasible_sets", 1, "global planner") == ""
    assert (
        single_source_problem("feasible_sets", 2, "global planner")
        == "2 publishers on feasible_sets, one global planner allowed"
    )

"""The safety filter in the lockstep simulator: deliberately bad command streams (straight ahead
at full speed, steering at the nearest obstacle, random wheel pairs) are stopped before contact
in ground truth, the same stream without the filter hits something, and a correct run reaches
the goal without the filter ever changing a command."""

from __future__ import annotations

import pytest

from hierplan.safety import FilterConfig
from hierplan.sim.lockstep import SimConfig, simulate_world
from hierplan.world import load_world

PAPER = load_world("paper_known")


@pytest.mark.parametrize(
    "adversary",
    [
        "ahead",
        pytest.param("toward", marks=pytest.mark.slow),
        pytest.param("random", marks=pytest.mark.slow),
    ],
)
def test_a_bad_command_stream_is_stopped_before_contact(adversary: str) -> None:
    cfg = SimConfig(seed=4, adversary=adversary, t_max=25.0, stall_time=10.0)
    run = simulate_world(PAPER, cfg)
    assert not run.collision, run.reason
    assert run.outcome in ("stopped", "timeout"), run.reason
    # Ground truth: the disc kept (nearly: pose noise) the filter's distance from everything.
    assert run.min_clearance > 0.5 * FilterConfig().safety_distance
    assert run.filter_interventions > 0
    assert run.filter_stops > 0
    assert run.wheel_violations == 0
    record = run.to_record()
    assert record["filter_interventions"] == run.filter_interventions
    assert record["safety_filter"] is True


def test_without_the_filter_the_same_stream_hits_an_obstacle() -> None:
    cfg = SimConfig(seed=4, adversary="ahead", t_max=25.0, safety_filter=False)
    run = simulate_world(PAPER, cfg)
    assert run.collision
    assert run.outcome == "collision"
    assert run.filter_interventions == 0
    assert run.to_record()["safety_filter"] is False


def test_a_correct_run_reaches_the_goal_and_the_filter_never_fires() -> None:
    run = simulate_world(PAPER, SimConfig(seed=3))
    assert run.outcome == "goal", run.reason
    assert run.safety_filter
    assert run.filter_interventions == 0, run.filter_kinds
    assert run.statuses["safety_filter"].startswith("OK")


def test_an_unknown_adversary_is_refused() -> None:
    with pytest.raises(ValueError, match="adversary"):
        SimConfig(adversary="sideways")

"""Stand-ins for hierplan.sim.lockstep: a config type and simulate functions with set outcomes."""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from typing import Any

from hierplan.sim.sweep import Simulator
from hierplan.world import World


@dataclass(frozen=True)
class FakeConfig:
    unknown: bool = False
    seed: int = 0
    camera: bool = False
    t_max: float | None = None


@dataclass(frozen=True)
class FakeRun:
    outcome: str
    reason: str
    reached_goal: bool
    collision: bool
    min_clearance: float
    time_to_goal: float | None
    wheel_violations: int
    sim_time: float
    wall_time: float
    config: FakeConfig
    filter_interventions: int = 0

    def to_record(self) -> dict[str, Any]:
        return {"status": self.outcome, "seed": self.config.seed, "samples": [float("nan")]}


def goal(world: World, config: FakeConfig) -> FakeRun:
    """Reaches the goal in 10 s plus one per obstacle, 3 cm from everything."""
    t = 10.0 + len(world.obstacles)
    return FakeRun("goal", "", True, False, 0.03, t, 0, t, 0.01, config)


def collide_odd_seed(world: World, config: FakeConfig) -> FakeRun:
    """Collides when the seed is odd (the reason names the config it got), else reaches it."""
    if config.seed % 2:
        reason = f"hit obstacle 0 (seed={config.seed} unknown={config.unknown})"
        return FakeRun("collision", reason, False, True, -0.004, None, 2, 5.0, 0.01, config)
    return goal(world, config)


def raise_on_seed_1(world: World, config: FakeConfig) -> FakeRun:
    if config.seed == 1:
        raise RuntimeError("boom in the solver")
    return goal(world, config)


def hang_on_seed_1(world: World, config: FakeConfig) -> FakeRun:
    if config.seed == 1:
        time.sleep(120.0)
    return goal(world, config)


def die_on_seed_1(world: World, config: FakeConfig) -> FakeRun:
    if config.seed == 1:
        os._exit(3)
    return goal(world, config)


def fake(fn: Any) -> Simulator:
    return Simulator(simulate=fn, config=FakeConfig)


#: What :func:`warm` built in this process (a forked worker inherits it).
WARMED: list[int] = []


def warm(world: World, config: FakeConfig) -> None:
    WARMED.append(config.seed)


def needs_warm(world: World, config: FakeConfig) -> FakeRun:
    """A run that fails unless its process inherited the parent's warm-up."""
    if not WARMED:
        raise RuntimeError("not warmed up")
    return goal(world, config)

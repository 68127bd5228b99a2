"""Shared helpers of the vision tests: the paper's world, poses clear of obstacles, errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hierplan.world import World, load_world


@pytest.fixture(scope="session")
def world() -> World:
    return load_world("paper_known")


def free_poses(world: World, n: int, seed: int, clearance: float = 0.12) -> list[tuple[float, ...]]:
    """``n`` random poses whose robot top (radius + clearance) touches no obstacle and the field."""
    rng = np.random.default_rng(seed)
    out: list[tuple[float, ...]] = []
    while len(out) < n:
        x = rng.uniform(clearance, world.width - clearance)
        y = rng.uniform(clearance, world.height - clearance)
        if all(-p.margin((x, y)) > clearance for p in world.obstacles):
            out.append((x, y, rng.uniform(-math.pi, math.pi)))
    return out


def heading_error(a: float, b: float) -> float:
    """|a - b| wrapped to [0, pi] (rad)."""
    return abs((a - b + math.pi) % (2 * math.pi) - math.pi)

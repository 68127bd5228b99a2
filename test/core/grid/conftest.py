"""Shared fixtures of the grid tests: the Moving AI files and small random grids."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import strategies as st

REPO = Path(__file__).resolve().parents[3]
#: In CI the checkout is a fresh clone with a copy of shared/ beside it.
MOVINGAI = REPO.parent / "shared" / "movingai"


@pytest.fixture(scope="session")
def movingai() -> Path:
    """The directory of the Moving AI maps and scenarios (skips when it is absent)."""
    if not (MOVINGAI / "arena.map").is_file():
        pytest.skip(f"Moving AI benchmark files not found at {MOVINGAI} (<repo>/../shared)")
    return MOVINGAI


@st.composite
def small_grids(draw: st.DrawFn, max_side: int = 9) -> np.ndarray:
    """A random ``blocked[row, col]`` grid, 2..max_side cells a side, 0-40 % blocked."""
    w = draw(st.integers(2, max_side))
    h = draw(st.integers(2, max_side))
    density = draw(st.sampled_from([0, 15, 30, 40]))
    cells = draw(st.lists(st.integers(0, 99), min_size=w * h, max_size=w * h))
    return np.array(cells).reshape(h, w) < density

"""Fault injection and fault measurements (issue 14: faults and hostile input).

- :class:`FrameFaults`: which camera frames a faulty camera publishes, and when (seeded frame
  loss, a fixed delay, a frozen image); the simulated camera node applies it.
- :func:`measure_fault`: from a ground-truth track, the stop time, distance after the fault,
  recovery time and clearance the fault suite (``bench/bench_faults.py``) reports.
- :func:`single_source_problem`: the one-source rule a node applies to its plan input.
"""

from __future__ import annotations

from hierplan.faults.errors import FaultError
from hierplan.faults.frames import FREEZE_MODES, MAX_DELAY, FrameFaults
from hierplan.faults.guard import single_source_problem
from hierplan.faults.measure import (
    REST_HOLD,
    REST_SPEED,
    FaultMeasures,
    field_clearance,
    measure_fault,
    point_speed,
)

__all__ = [
    "FREEZE_MODES",
    "MAX_DELAY",
    "REST_HOLD",
    "REST_SPEED",
    "FaultError",
    "FaultMeasures",
    "FrameFaults",
    "field_clearance",
    "measure_fault",
    "point_speed",
    "single_source_problem",
]

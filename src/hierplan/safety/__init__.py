"""The last-line safety filter between the follower's wheel commands and the robot.

See :mod:`hierplan.safety.filter`. Independent of the planners: it reads only the perceived map,
the pose, the robot's disc and the motors' limits.
"""

from __future__ import annotations

from hierplan.safety.errors import SafetyConfigError, SafetyError
from hierplan.safety.filter import (
    FilterConfig,
    FilterOutput,
    FilterStats,
    PredictedObstacle,
    SafetyFilter,
    motor_deceleration,
)

__all__ = [
    "FilterConfig",
    "FilterOutput",
    "FilterStats",
    "PredictedObstacle",
    "SafetyConfigError",
    "SafetyError",
    "SafetyFilter",
    "motor_deceleration",
]

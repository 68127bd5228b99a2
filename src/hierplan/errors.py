"""The root of every error the hierplan core raises."""

from __future__ import annotations

__all__ = ["HierplanError"]


class HierplanError(Exception):
    """Base class of all hierplan core errors; the ROS layer maps subclasses to status codes."""

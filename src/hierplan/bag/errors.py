"""Errors of :mod:`hierplan.bag` (rosbag2 recordings)."""

from __future__ import annotations

from hierplan.errors import HierplanError

__all__ = ["BagError", "BagNotFoundError", "BagReadError", "BagWriteError", "UnknownTypeError"]


class BagError(HierplanError):
    """A recording cannot be read or written."""


class BagNotFoundError(BagError):
    """The bag directory (or its ``metadata.yaml``) does not exist."""


class BagReadError(BagError):
    """The bag exists but is corrupt, truncated or of an unsupported format."""


class BagWriteError(BagError):
    """The bag cannot be created (e.g. the output already exists) or written."""


class UnknownTypeError(BagError):
    """A message type has no definition hierplan knows (not in ROS 2 Jazzy nor hierplan_msgs)."""

"""rosbag2 recordings (MCAP storage) written and read with rosbags, without rclpy.

- :mod:`hierplan.bag.types`: a rosbags type store of ROS 2 Jazzy plus ``hierplan_msgs``.
- :mod:`hierplan.bag.io`: :class:`BagWriter`, :func:`open_bag` / :class:`BagReader`,
  :class:`TopicQos`, :func:`bag_info`.

The DDS side (subscribing to discovered topics, republishing) lives in :mod:`hierplan.ros.bag`.
"""

from __future__ import annotations

from hierplan.bag.errors import (
    BagError,
    BagNotFoundError,
    BagReadError,
    BagWriteError,
    UnknownTypeError,
)
from hierplan.bag.io import (
    STORAGES,
    STORAGES_DOC,
    BagInfo,
    BagReader,
    BagWriter,
    RawMessage,
    TopicQos,
    TopicSummary,
    bag_info,
    open_bag,
)
from hierplan.bag.types import hierplan_typestore

__all__ = [
    "STORAGES",
    "STORAGES_DOC",
    "BagError",
    "BagInfo",
    "BagNotFoundError",
    "BagReadError",
    "BagReader",
    "BagWriteError",
    "BagWriter",
    "RawMessage",
    "TopicQos",
    "TopicSummary",
    "UnknownTypeError",
    "bag_info",
    "hierplan_typestore",
    "open_bag",
]

"""A rosbags type store that knows ROS 2 Jazzy's standard messages and ``hierplan_msgs``.

The hierplan message definitions are read from the ``.msg`` files (the colcon install's share
directory when built, else the source package), so the bag's metadata and MCAP schemas carry
the same text ``ros2 bag`` would store, and rosbags computes the same RIHS01 type hashes.
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Any

from hierplan.bag.errors import UnknownTypeError
from hierplan.runtime.env import workspace_root

__all__ = ["hierplan_msg_dir", "hierplan_typestore", "message_definition"]


def hierplan_msg_dir(root: Path | None = None) -> Path:
    """The directory holding ``hierplan_msgs``' ``.msg`` files.

    Raises :class:`UnknownTypeError` when neither the install nor the source has them.
    """
    root = root or workspace_root()
    for cand in (
        root / "install/hierplan_msgs/share/hierplan_msgs/msg",
        root / "hierplan_msgs/msg",
    ):
        if any(cand.glob("*.msg")):
            return cand
    raise UnknownTypeError(f"no hierplan_msgs .msg files under {root}")


@functools.cache
def hierplan_typestore() -> Any:
    """The shared type store (ROS 2 Jazzy + hierplan_msgs); built once per process."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    types: dict[str, Any] = {}
    for path in sorted(hierplan_msg_dir().glob("*.msg")):
        types.update(get_types_from_msg(path.read_text(), f"hierplan_msgs/msg/{path.stem}"))
    store.register(types)
    return store


def message_definition(msgtype: str) -> tuple[str, str]:
    """``(msgdef text, RIHS01 hash)`` of ``msgtype`` (e.g. ``hierplan_msgs/msg/WheelSpeeds``).

    Raises :class:`UnknownTypeError` when the type is unknown.
    """
    store = hierplan_typestore()
    if msgtype not in store.fielddefs:
        raise UnknownTypeError(f"message type {msgtype!r} is not known to hierplan's type store")
    text, _ = store.generate_msgdef(msgtype, ros_version=2)
    return str(text), str(store.hash_rihs01(msgtype))

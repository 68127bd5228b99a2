"""Writing and reading rosbag2 recordings (metadata.yaml + MCAP by default) with rosbags.

Messages stay CDR bytes end to end: the recorder takes them from DDS serialized (exactly what
``ros2 bag record`` stores), the writer stores them as they are, and the reader hands them back
raw (for republishing) or decoded by :func:`hierplan.bag.types.hierplan_typestore` (for
analysis without rclpy). Times are integer nanoseconds.
"""

from __future__ import annotations

import threading
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from hierplan.bag.errors import BagNotFoundError, BagReadError, BagWriteError, UnknownTypeError
from hierplan.bag.types import hierplan_typestore, message_definition

__all__ = [
    "STORAGES",
    "STORAGES_DOC",
    "BagInfo",
    "BagReader",
    "BagWriter",
    "RawMessage",
    "TopicQos",
    "TopicSummary",
    "bag_info",
    "open_bag",
]

#: Storage plugins hierplan can write: rosbag2's default for Jazzy (mcap) and the older sqlite3.
STORAGES = ("mcap", "sqlite3")

#: How the command line describes :data:`STORAGES`.
STORAGES_DOC = "mcap (default, as ros2 bag in Jazzy) or sqlite3"


@dataclass(frozen=True)
class TopicQos:
    """The QoS a publisher offered, in rosbag2's terms (what ``offered_qos_profiles`` stores).

    ``reliability`` is ``"reliable"`` or ``"best_effort"``, ``durability`` ``"volatile"`` or
    ``"transient_local"``, ``history`` ``"keep_last"`` or ``"keep_all"``, ``depth`` a count.
    """

    reliability: str = "reliable"
    durability: str = "volatile"
    history: str = "keep_last"
    depth: int = 10

    def to_rosbags(self) -> Any:
        """The equivalent ``rosbags.interfaces.Qos``."""
        from rosbags.interfaces import (
            Qos,
            QosDurability,
            QosHistory,
            QosLiveliness,
            QosReliability,
            QosTime,
        )

        zero = QosTime(0, 0)
        return Qos(
            history=QosHistory[self.history.upper()],
            depth=self.depth,
            reliability=QosReliability[self.reliability.upper()],
            durability=QosDurability[self.durability.upper()],
            deadline=zero,
            lifespan=zero,
            liveliness=QosLiveliness.AUTOMATIC,
            liveliness_lease_duration=zero,
            avoid_ros_namespace_conventions=False,
        )

    @classmethod
    def from_rosbags(cls, qos: Any) -> TopicQos:
        """From a ``rosbags.interfaces.Qos``; unknown/system-default values map to the
        rosbag2 player's defaults (reliable, volatile, keep last)."""
        rel = qos.reliability.name.lower()
        dur = qos.durability.name.lower()
        hist = qos.history.name.lower()
        return cls(
            reliability=rel if rel in ("reliable", "best_effort") else "reliable",
            durability=dur if dur in ("volatile", "transient_local") else "volatile",
            history=hist if hist in ("keep_last", "keep_all") else "keep_last",
            depth=max(1, int(qos.depth)),
        )


@dataclass(frozen=True)
class RawMessage:
    """One recorded message: topic, type (``pkg/msg/Name``), receive time (ns), CDR bytes."""

    topic: str
    msgtype: str
    timestamp: int
    data: bytes


@dataclass(frozen=True)
class TopicSummary:
    """One topic of a bag: name, type, message count, offered QoS profiles."""

    topic: str
    msgtype: str
    count: int
    qos: tuple[TopicQos, ...]


@dataclass(frozen=True)
class BagInfo:
    """What ``bag-info`` prints: storage, times (ns), counts and topics."""

    path: Path
    storage: str
    start_ns: int
    end_ns: int
    message_count: int
    topics: tuple[TopicSummary, ...]

    @property
    def duration(self) -> float:
        """Time from the first to the last message, s (0 for an empty bag)."""
        return max(0, self.end_ns - self.start_ns) / 1e9 if self.message_count else 0.0

    def format(self) -> str:
        """A human-readable summary, one topic per line."""
        lines = [
            f"bag:       {self.path}",
            f"storage:   {self.storage}",
            f"duration:  {self.duration:.3f} s",
            f"messages:  {self.message_count}",
            f"topics:    {len(self.topics)}",
        ]
        width = max((len(t.topic) for t in self.topics), default=5)
        for t in self.topics:
            qos = ", ".join(f"{q.reliability}/{q.durability}/depth {q.depth}" for q in t.qos)
            lines.append(
                f"  {t.topic.ljust(width)}  {t.msgtype}  count {t.count}"
                + (f"  qos {qos}" if qos else "")
            )
        return "\n".join(lines)


class BagWriter:
    """A new rosbag2 directory at ``path`` (must not exist), storage ``mcap`` or ``sqlite3``.

    Thread-safe: DDS callbacks on several threads may :meth:`write` at once. Use as a context
    manager or call :meth:`close` (which writes ``metadata.yaml``).
    Raises :class:`BagWriteError` when the path exists or the storage is unknown.
    """

    def __init__(self, path: str | Path, storage: str = "mcap") -> None:
        from rosbags.rosbag2 import StoragePlugin, Writer

        self.path = Path(path)
        if storage not in STORAGES:
            raise BagWriteError(f"unknown storage {storage!r}; choose one of {', '.join(STORAGES)}")
        if self.path.exists():
            raise BagWriteError(f"{self.path} already exists; rosbag2 writes a new directory")
        if not self.path.parent.is_dir():
            raise BagWriteError(f"{self.path.parent} is not a directory")
        plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
        self._writer = Writer(self.path, version=9, storage_plugin=plugin)
        try:
            self._writer.open()
        except Exception as exc:  # rosbags raises WriterError and OSError here
            raise BagWriteError(f"cannot create {self.path}: {exc}") from exc
        self._lock = threading.Lock()
        self._connections: dict[str, Any] = {}
        self.counts: dict[str, int] = {}
        self.closed = False

    @property
    def topics(self) -> list[str]:
        """The topics added so far."""
        return list(self._connections)

    def add_topic(self, topic: str, msgtype: str, qos: Sequence[TopicQos] = ()) -> None:
        """Declare ``topic`` of ``msgtype`` with the QoS profiles its publishers offered.

        Raises :class:`UnknownTypeError` for a type without a definition and
        :class:`BagWriteError` when the topic was already added.
        """
        msgdef, rihs01 = message_definition(msgtype)
        with self._lock:
            if topic in self._connections:
                raise BagWriteError(f"topic {topic!r} already added")
            self._connections[topic] = self._writer.add_connection(
                topic,
                msgtype,
                msgdef=msgdef,
                rihs01=rihs01,
                offered_qos_profiles=[q.to_rosbags() for q in qos],
            )
            self.counts[topic] = 0

    def write(self, topic: str, timestamp: int, data: bytes) -> None:
        """Store one CDR-serialized message received at ``timestamp`` (ns).

        Raises :class:`BagWriteError` for an undeclared topic or a closed bag.
        """
        with self._lock:
            if self.closed:
                raise BagWriteError(f"{self.path} is closed")
            conn = self._connections.get(topic)
            if conn is None:
                raise BagWriteError(f"topic {topic!r} was not added")
            self._writer.write(conn, int(timestamp), bytes(data))
            self.counts[topic] += 1

    def close(self) -> None:
        """Finish the storage file and write ``metadata.yaml``. Idempotent."""
        with self._lock:
            if self.closed:
                return
            self.closed = True
            self._writer.close()

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class BagReader:
    """An open rosbag2 recording; see :func:`open_bag`."""

    def __init__(self, path: Path, reader: Any, storage: str) -> None:
        self.path = path
        self._reader = reader
        self.storage = storage

    def info(self) -> BagInfo:
        """The bag's summary."""
        r = self._reader
        by_topic: dict[str, list[Any]] = {}
        for conn in r.connections:
            by_topic.setdefault(conn.topic, []).append(conn)
        topics = []
        for topic, conns in sorted(by_topic.items()):
            qos: list[TopicQos] = []
            for conn in conns:
                qos += [TopicQos.from_rosbags(q) for q in conn.ext.offered_qos_profiles]
            topics.append(
                TopicSummary(topic, conns[0].msgtype, sum(c.msgcount for c in conns), tuple(qos))
            )
        count = int(r.message_count)
        start = int(r.start_time) if count else 0
        end = int(r.end_time) if count else 0
        return BagInfo(self.path, self.storage, start, end, count, tuple(topics))

    def qos(self, topic: str) -> TopicQos | None:
        """The first QoS profile recorded for ``topic`` (``None`` when none was recorded)."""
        for t in self.info().topics:
            if t.topic == topic and t.qos:
                return t.qos[0]
        return None

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[RawMessage]:
        """The recorded messages in time order, optionally only of ``topics``.

        Raises :class:`BagReadError` when the storage turns out corrupt while reading.
        """
        wanted = None if topics is None else set(topics)
        conns = [c for c in self._reader.connections if wanted is None or c.topic in wanted]
        if not conns:
            return
        try:
            for conn, timestamp, data in self._reader.messages(connections=conns):
                yield RawMessage(conn.topic, conn.msgtype, int(timestamp), bytes(data))
        except BagReadError:
            raise
        except Exception as exc:  # rosbags/mcap/sqlite raise many types on a damaged file
            raise BagReadError(f"{self.path}: corrupt recording: {exc}") from exc

    def decode(self, msg: RawMessage) -> Any:
        """Decode a message with rosbags (field names as in the .msg; arrays as numpy).

        Raises :class:`BagReadError` when the bytes do not decode as the recorded type.
        """
        try:
            return hierplan_typestore().deserialize_cdr(msg.data, msg.msgtype)
        except KeyError as exc:
            raise UnknownTypeError(f"message type {msg.msgtype!r} is unknown") from exc
        except Exception as exc:
            raise BagReadError(
                f"{self.path}: cannot decode a {msg.msgtype} on {msg.topic}: {exc}"
            ) from exc

    def close(self) -> None:
        """Close the storage."""
        self._reader.close()

    def __enter__(self) -> BagReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def open_bag(path: str | Path) -> BagReader:
    """Open the rosbag2 directory ``path`` for reading.

    Raises :class:`BagNotFoundError` when it (or its ``metadata.yaml``) is missing and
    :class:`BagReadError` when it is corrupt or of an unsupported storage.
    """
    from rosbags.rosbag2 import Reader

    p = Path(path)
    if not p.exists():
        raise BagNotFoundError(f"{p}: no such bag")
    if not p.is_dir():
        raise BagReadError(
            f"{p}: not a rosbag2 directory (expected a directory with metadata.yaml)"
        )
    meta_path = p / "metadata.yaml"
    if not meta_path.is_file():
        raise BagNotFoundError(f"{p}: no metadata.yaml; not a rosbag2 recording")
    try:
        meta = yaml.safe_load(meta_path.read_text())
        storage = str(meta["rosbag2_bagfile_information"]["storage_identifier"])
    except Exception as exc:
        raise BagReadError(f"{meta_path}: unreadable metadata: {exc}") from exc
    try:
        reader = Reader(p)
        reader.open()
    except Exception as exc:
        raise BagReadError(f"{p}: corrupt or unsupported recording: {exc}") from exc
    return BagReader(p, reader, storage)


def bag_info(path: str | Path) -> BagInfo:
    """The summary of the bag at ``path`` (see :func:`open_bag` for what is raised)."""
    with open_bag(path) as bag:
        info = bag.info()
        # Read every message once so a truncated storage file is reported, not summarised.
        for _ in bag.messages():
            pass
        return info

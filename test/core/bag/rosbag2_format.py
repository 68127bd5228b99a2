"""An independent check that a bag directory is what rosbag2 (Jazzy) reads, for the tests.

No rosbag2 C++ (and no ``ros2 bag``) is installed here, so the facts its Jazzy reader relies on
are checked directly, with a small MCAP record parser of our own (not the rosbags library that
wrote the bag, so a writer bug cannot hide itself):

``metadata.yaml`` (rosbag2_storage's YAML decoder, metadata version 9):
  - ``rosbag2_bagfile_information`` with ``version: 9``, ``storage_identifier: mcap``,
    ``duration.nanoseconds``, ``starting_time.nanoseconds_since_epoch``, ``message_count``,
    ``relative_file_paths``, ``compression_format`` and ``compression_mode`` (strings),
    ``files`` (``path``, ``starting_time``, ``duration``, ``message_count``), ``custom_data``
    (null or a string map), ``ros_distro`` (string) - each decoded unconditionally for v9;
  - per topic ``topic_metadata`` with ``name``, ``type`` (``pkg/msg/Name``),
    ``serialization_format: cdr``, ``type_description_hash`` (``RIHS01_`` + 64 hex digits) and,
    new in version 9, ``offered_qos_profiles`` as a YAML *sequence* (no longer a string) of
    profiles with ``history``, ``depth``, ``reliability``, ``durability``, ``deadline``,
    ``lifespan``, ``liveliness``, ``liveliness_lease_duration`` (``sec``/``nsec``) and
    ``avoid_ros_namespace_conventions``, policies as rmw's lower-case names (``keep_last``,
    ``reliable``, ``best_effort``, ``transient_local``, ``automatic``, ...).

The MCAP file (rosbag2_storage_mcap, the ``ros2`` profile of the MCAP specification):
  - magic at both ends, header profile ``ros2``;
  - schemas with encoding ``ros2msg``, named by the full type (``pkg/msg/Name``), holding the
    message definition text;
  - channels with message encoding ``cdr`` and the ``offered_qos_profiles`` metadata entry (a
    YAML string of the same profiles);
  - messages whose payload starts with a CDR encapsulation header (little-endian CDR: 00 01,
    options 00 00), and per-channel counts equal to the metadata's.
"""

from __future__ import annotations

import re
import struct
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

MAGIC = b"\x89MCAP0\r\n"
QOS_KEYS = {
    "history",
    "depth",
    "reliability",
    "durability",
    "deadline",
    "lifespan",
    "liveliness",
    "liveliness_lease_duration",
    "avoid_ros_namespace_conventions",
}
#: rmw's policy names, as rosbag2 >= metadata version 9 writes and parses them.
POLICIES = {
    "history": {"system_default", "keep_last", "keep_all", "unknown"},
    "reliability": {"system_default", "reliable", "best_effort", "unknown", "best_available"},
    "durability": {"system_default", "transient_local", "volatile", "unknown", "best_available"},
    "liveliness": {"system_default", "automatic", "manual_by_topic", "unknown", "best_available"},
}
TYPE_RE = re.compile(r"^[A-Za-z][A-Za-z0-9_]*/msg/[A-Z][A-Za-z0-9]*$")
HASH_RE = re.compile(r"^RIHS01_[0-9a-f]{64}$")


class FormatError(AssertionError):
    """The bag breaks a rosbag2 format fact (the message names it)."""


def _need(cond: bool, what: str) -> None:
    if not cond:
        raise FormatError(what)


@dataclass
class McapContent:
    """What the parser found in an MCAP file."""

    profile: str = ""
    library: str = ""
    schemas: dict[int, tuple[str, str, bytes]] = field(default_factory=dict)  # name, enc, data
    channels: dict[int, tuple[int, str, str, dict[str, str]]] = field(default_factory=dict)
    counts: Counter[int] = field(default_factory=Counter)
    first_payloads: dict[int, bytes] = field(default_factory=dict)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)


class _Buf:
    def __init__(self, data: bytes) -> None:
        self.data, self.pos = data, 0

    def take(self, n: int) -> bytes:
        _need(self.pos + n <= len(self.data), "MCAP record runs past its end")
        out = self.data[self.pos : self.pos + n]
        self.pos += n
        return out

    def u16(self) -> int:
        return int(struct.unpack("<H", self.take(2))[0])

    def u32(self) -> int:
        return int(struct.unpack("<I", self.take(4))[0])

    def u64(self) -> int:
        return int(struct.unpack("<Q", self.take(8))[0])

    def string(self) -> str:
        return self.take(self.u32()).decode("utf-8")

    def string_map(self) -> dict[str, str]:
        end = self.pos + self.u32()
        out = {}
        while self.pos < end:
            key = self.string()
            out[key] = self.string()
        return out

    @property
    def done(self) -> bool:
        return self.pos >= len(self.data)


def _records(data: bytes, out: McapContent, top: bool) -> None:
    buf = _Buf(data)
    while not buf.done:
        op = buf.take(1)[0]
        body = _Buf(buf.take(buf.u64()))
        if op == 0x01:  # Header
            _need(top, "MCAP header inside a chunk")
            out.profile, out.library = body.string(), body.string()
        elif op == 0x03:  # Schema
            sid, name, enc = body.u16(), body.string(), body.string()
            out.schemas[sid] = (name, enc, body.take(body.u32()))
        elif op == 0x04:  # Channel
            cid, sid = body.u16(), body.u16()
            topic, enc = body.string(), body.string()
            out.channels[cid] = (sid, topic, enc, body.string_map())
        elif op == 0x05:  # Message
            cid = body.u16()
            body.u32()  # sequence
            body.u64()  # log time
            body.u64()  # publish time
            out.counts[cid] += 1
            out.first_payloads.setdefault(cid, body.data[body.pos :])
        elif op == 0x06:  # Chunk
            body.u64(), body.u64(), body.u64(), body.u32()
            compression = body.string()
            records = body.take(body.u64())
            _need(compression == "", f"chunk compression {compression!r}: only '' is parsed here")
            _records(records, out, top=False)
        elif op == 0x0C:  # Metadata
            name = body.string()
            out.metadata[name] = body.string_map()
        elif op == 0x02:  # Footer: the summary (repeated schemas/channels) follows no data
            return


def read_mcap(path: Path) -> McapContent:
    """Parse the data section of an MCAP file (schemas, channels, messages, metadata)."""
    raw = path.read_bytes()
    _need(raw[:8] == MAGIC, f"{path.name}: no MCAP magic at the start")
    _need(raw[-8:] == MAGIC, f"{path.name}: no MCAP magic at the end (truncated?)")
    out = McapContent()
    # The summary section repeats schemas and channels; the data section alone is enough, and
    # the Footer record ends the walk.
    _records(raw[8:-8], out, top=True)
    return out


def _check_qos_list(profiles: Any, where: str, strings_only: bool) -> None:
    _need(isinstance(profiles, list), f"{where}: offered_qos_profiles is not a sequence")
    for p in profiles:
        _need(isinstance(p, dict) and set(p) == QOS_KEYS, f"{where}: QoS keys {sorted(p)}")
        _need(isinstance(p["depth"], int) and p["depth"] >= 0, f"{where}: depth {p['depth']!r}")
        for key, names in POLICIES.items():
            v = p[key]
            ok = v in names if isinstance(v, str) else (not strings_only and isinstance(v, int))
            _need(ok, f"{where}: {key} {v!r} is not an rmw policy name")
        for key in ("deadline", "lifespan", "liveliness_lease_duration"):
            d = p[key]
            _need(
                isinstance(d, dict)
                and set(d) == {"sec", "nsec"}
                and all(isinstance(d[k], int) and d[k] >= 0 for k in d),
                f"{where}: {key} {d!r} is not {{sec, nsec}} of non-negative integers",
            )
        _need(isinstance(p["avoid_ros_namespace_conventions"], bool), f"{where}: avoid_ros_...")


def _nanos(node: Any, key: str, where: str) -> int:
    _need(isinstance(node, dict) and isinstance(node.get(key), int), f"{where}.{key} missing")
    return int(node[key])


def check_rosbag2_bag(bag: Path) -> dict[str, Any]:
    """Raise :class:`FormatError` naming the first broken fact; return the metadata dict."""
    meta_path = bag / "metadata.yaml"
    _need(meta_path.is_file(), f"{bag}: no metadata.yaml")
    doc = yaml.safe_load(meta_path.read_text())
    _need(isinstance(doc, dict) and "rosbag2_bagfile_information" in doc, "no top-level key")
    m = doc["rosbag2_bagfile_information"]
    _need(m.get("version") == 9, f"metadata version {m.get('version')!r}, Jazzy writes 9")
    _need(m.get("storage_identifier") == "mcap", f"storage {m.get('storage_identifier')!r}")
    _nanos(m.get("duration"), "nanoseconds", "duration")
    _nanos(m.get("starting_time"), "nanoseconds_since_epoch", "starting_time")
    _need(isinstance(m.get("message_count"), int), "message_count missing")
    for key in ("compression_format", "compression_mode", "ros_distro"):
        _need(isinstance(m.get(key), str), f"{key} missing or not a string")
    _need(m["compression_format"] == "", "compressed bag: only uncompressed is checked")
    custom = m.get("custom_data", "missing")
    _need(
        custom is None
        or (isinstance(custom, dict) and all(isinstance(v, str) for v in custom.values())),
        f"custom_data {custom!r} is neither null nor a string map",
    )
    paths = m.get("relative_file_paths")
    _need(isinstance(paths, list) and paths, "relative_file_paths missing")
    files = m.get("files")
    _need(isinstance(files, list) and len(files) == len(paths), "files missing")
    for f in files:
        _need(isinstance(f.get("path"), str), "files[].path missing")
        _nanos(f.get("starting_time"), "nanoseconds_since_epoch", "files[].starting_time")
        _nanos(f.get("duration"), "nanoseconds", "files[].duration")
        _need(isinstance(f.get("message_count"), int), "files[].message_count missing")
    topics: dict[str, tuple[str, int]] = {}
    for entry in m.get("topics_with_message_count") or []:
        t = entry["topic_metadata"]
        name = t.get("name")
        where = f"topic {name}"
        _need(isinstance(name, str) and name.startswith("/"), f"{where}: bad name")
        _need(isinstance(t.get("type"), str) and TYPE_RE.match(t["type"]), f"{where}: type")
        _need(t.get("serialization_format") == "cdr", f"{where}: serialization_format")
        _need(isinstance(t.get("type_description_hash"), str), f"{where}: no type hash")
        _need(bool(HASH_RE.match(t["type_description_hash"])), f"{where}: hash not RIHS01")
        _check_qos_list(t.get("offered_qos_profiles"), where, strings_only=True)
        _need(isinstance(entry.get("message_count"), int), f"{where}: message_count")
        topics[name] = (t["type"], entry["message_count"])
    _need(sum(c for _, c in topics.values()) == m["message_count"], "message counts disagree")

    mcap_files = [bag / p for p in paths]
    for p in mcap_files:
        _need(p.is_file(), f"{p.name} listed but missing")
    content = McapContent()
    for p in mcap_files:
        part = read_mcap(p)
        _need(part.profile == "ros2", f"{p.name}: MCAP profile {part.profile!r}, not 'ros2'")
        content.schemas.update(part.schemas)
        content.channels.update(part.channels)
        content.counts.update(part.counts)
        content.first_payloads.update(part.first_payloads)
    by_topic: dict[str, int] = Counter()
    for cid, (sid, topic, enc, md) in content.channels.items():
        where = f"channel {topic}"
        _need(sid in content.schemas, f"{where}: schema {sid} missing")
        sname, senc, sdata = content.schemas[sid]
        _need(senc == "ros2msg", f"{where}: schema encoding {senc!r}, not 'ros2msg'")
        _need(enc == "cdr", f"{where}: message encoding {enc!r}, not 'cdr'")
        _need(topic in topics, f"{where}: not in metadata.yaml")
        _need(sname == topics[topic][0], f"{where}: schema {sname} vs type {topics[topic][0]}")
        _need(len(sdata) > 0 and sdata.decode("utf-8") is not None, f"{where}: empty schema")
        _need("offered_qos_profiles" in md, f"{where}: no offered_qos_profiles metadata")
        # rosbag2 auto-detects the integer (<= v8) and the string (v9) style here.
        _check_qos_list(yaml.safe_load(md["offered_qos_profiles"]), where, strings_only=False)
        by_topic[topic] += content.counts[cid]
        payload = content.first_payloads.get(cid)
        if payload is not None:
            _need(payload[:4] == b"\x00\x01\x00\x00", f"{where}: payload is not CDR_LE")
    for topic, (_, count) in topics.items():
        _need(by_topic.get(topic, 0) == count, f"topic {topic}: {by_topic.get(topic)} != {count}")
    return dict(m)

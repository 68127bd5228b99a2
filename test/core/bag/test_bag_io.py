"""rosbag2 writing and reading through hierplan.bag (rosbags, MCAP and sqlite3; no DDS)."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import pytest

from hierplan.bag import (
    BagNotFoundError,
    BagReadError,
    BagWriteError,
    BagWriter,
    TopicQos,
    UnknownTypeError,
    bag_info,
    hierplan_typestore,
    open_bag,
)
from hierplan.bag.types import message_definition
from hierplan.cli import main

WHEELS = "hierplan_msgs/msg/WheelSpeeds"
STATUS = "hierplan_msgs/msg/PlannerStatus"


def wheel_msg(left: float, right: float, sec: int) -> Any:
    store = hierplan_typestore()
    t = store.types
    header = t["std_msgs/msg/Header"](
        stamp=t["builtin_interfaces/msg/Time"](sec=sec, nanosec=7), frame_id="map"
    )
    return t[WHEELS](header=header, left=left, right=right)


def cdr(msg: Any, msgtype: str) -> bytes:
    return bytes(hierplan_typestore().serialize_cdr(msg, msgtype))


def make_bag(path: Path, storage: str = "mcap") -> None:
    store = hierplan_typestore()
    t = store.types
    with BagWriter(path, storage=storage) as w:
        w.add_topic("/wheel_speeds", WHEELS, [TopicQos("reliable", "volatile", depth=1)])
        w.add_topic("/image_raw", "sensor_msgs/msg/Image", [TopicQos("best_effort", depth=5)])
        w.add_topic("/planner_status", STATUS, [TopicQos("reliable", "transient_local", depth=10)])
        for i in range(5):
            w.write(
                "/wheel_speeds",
                1_000_000_000 + i * 100_000_000,
                cdr(wheel_msg(0.01 * i, -0.02, i), WHEELS),
            )
        img = t["sensor_msgs/msg/Image"](
            header=t["std_msgs/msg/Header"](
                stamp=t["builtin_interfaces/msg/Time"](sec=0, nanosec=0), frame_id="camera"
            ),
            height=2,
            width=3,
            encoding="bgr8",
            is_bigendian=0,
            step=9,
            data=__import__("numpy").arange(18, dtype="uint8"),
        )
        w.write("/image_raw", 1_050_000_000, cdr(img, "sensor_msgs/msg/Image"))
        st = t[STATUS](
            header=t["std_msgs/msg/Header"](
                stamp=t["builtin_interfaces/msg/Time"](sec=3, nanosec=0), frame_id=""
            ),
            node="/rhc_planner",
            code=t[STATUS].GOAL_REACHED,
            message="goal reached (ü)",
        )
        w.write("/planner_status", 1_500_000_000, cdr(st, STATUS))


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_write_and_read_back(tmp_path: Path, storage: str) -> None:
    bag = tmp_path / "bag"
    make_bag(bag, storage)
    info = bag_info(bag)
    assert info.storage == storage
    assert info.message_count == 7
    assert info.duration == pytest.approx(0.5)
    topics = {t.topic: t for t in info.topics}
    assert topics["/wheel_speeds"].count == 5
    assert topics["/wheel_speeds"].msgtype == WHEELS
    assert topics["/image_raw"].qos == (TopicQos("best_effort", "volatile", "keep_last", 5),)
    assert topics["/planner_status"].qos[0].durability == "transient_local"
    text = info.format()
    assert f"storage:   {storage}" in text
    assert re.search(r"/wheel_speeds +hierplan_msgs/msg/WheelSpeeds  count 5", text)
    with open_bag(bag) as r:
        msgs = list(r.messages(["/wheel_speeds"]))
        assert [m.timestamp for m in msgs] == [1_000_000_000 + i * 100_000_000 for i in range(5)]
        decoded = [r.decode(m) for m in msgs]
        assert [d.left for d in decoded] == pytest.approx([0.0, 0.01, 0.02, 0.03, 0.04])
        assert decoded[3].header.stamp.sec == 3
        assert decoded[3].header.frame_id == "map"
        everything = list(r.messages())
        assert [m.timestamp for m in everything] == sorted(m.timestamp for m in everything)
        status = r.decode(next(m for m in everything if m.topic == "/planner_status"))
        assert status.message == "goal reached (ü)"
        image = r.decode(next(m for m in everything if m.topic == "/image_raw"))
        assert list(image.data) == list(range(18))
        assert r.qos("/image_raw") == TopicQos("best_effort", "volatile", "keep_last", 5)
        assert r.qos("/nothing") is None


def test_metadata_is_rosbag2_v9_with_hashes(tmp_path: Path) -> None:
    """What ros2 bag (Jazzy) needs: version 9 metadata, mcap file, type hashes of the .msg."""
    import yaml

    bag = tmp_path / "bag"
    make_bag(bag)
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9
    assert meta["storage_identifier"] == "mcap"
    assert meta["relative_file_paths"] == ["bag.mcap"]
    assert (bag / "bag.mcap").read_bytes()[:8] == b"\x89MCAP0\r\n"
    wheel = next(
        t["topic_metadata"]
        for t in meta["topics_with_message_count"]
        if t["topic_metadata"]["name"] == "/wheel_speeds"
    )
    assert wheel["type"] == WHEELS
    assert wheel["serialization_format"] == "cdr"
    # The hash rosidl generated at build time for the same .msg (install/.../WheelSpeeds.json).
    import json

    from hierplan.bag.types import hierplan_msg_dir

    built = hierplan_msg_dir() / "WheelSpeeds.json"
    if built.exists():
        hashes = json.loads(built.read_text())["type_hashes"]
        expected = next(h["hash_string"] for h in hashes if h["type_name"] == WHEELS)
        assert wheel["type_description_hash"] == expected


def test_missing_bag(tmp_path: Path) -> None:
    with pytest.raises(BagNotFoundError, match="no such bag"):
        open_bag(tmp_path / "nope")
    (tmp_path / "empty").mkdir()
    with pytest.raises(BagNotFoundError, match=r"no metadata\.yaml"):
        bag_info(tmp_path / "empty")
    (tmp_path / "file").write_text("x")
    with pytest.raises(BagReadError, match="not a rosbag2 directory"):
        open_bag(tmp_path / "file")


def test_corrupt_metadata(tmp_path: Path) -> None:
    bag = tmp_path / "bag"
    make_bag(bag)
    (bag / "metadata.yaml").write_text("rosbag2_bagfile_information: [1, 2\n")
    with pytest.raises(BagReadError, match="unreadable metadata"):
        open_bag(bag)


def test_truncated_storage(tmp_path: Path) -> None:
    bag = tmp_path / "bag"
    make_bag(bag)
    data = (bag / "bag.mcap").read_bytes()
    (bag / "bag.mcap").write_bytes(data[: len(data) // 2])
    with pytest.raises(BagReadError, match="corrupt"):
        bag_info(bag)


def test_garbage_storage(tmp_path: Path) -> None:
    bag = tmp_path / "bag"
    make_bag(bag)
    (bag / "bag.mcap").write_bytes(b"this is not an mcap file at all" * 10)
    with pytest.raises(BagReadError, match="corrupt"):
        bag_info(bag)


def test_writer_errors(tmp_path: Path) -> None:
    (tmp_path / "exists").mkdir()
    with pytest.raises(BagWriteError, match="already exists"):
        BagWriter(tmp_path / "exists")
    with pytest.raises(BagWriteError, match="unknown storage"):
        BagWriter(tmp_path / "x", storage="rosbag1")
    with pytest.raises(BagWriteError, match="is not a directory"):
        BagWriter(tmp_path / "no" / "parent")
    with BagWriter(tmp_path / "ok") as w:
        with pytest.raises(UnknownTypeError, match="not known"):
            w.add_topic("/x", "nobody_msgs/msg/Nothing")
        w.add_topic("/w", WHEELS)
        with pytest.raises(BagWriteError, match="already added"):
            w.add_topic("/w", WHEELS)
        with pytest.raises(BagWriteError, match="was not added"):
            w.write("/other", 0, b"")
    with pytest.raises(BagWriteError, match="closed"):
        w.write("/w", 0, b"")


def test_message_definition_unknown() -> None:
    with pytest.raises(UnknownTypeError, match="not known"):
        message_definition("hierplan_msgs/msg/NoSuch")
    text, rihs = message_definition("hierplan_msgs/msg/FeasibleSetArray")
    assert "ConvexPolygon[] sets" in text
    assert rihs.startswith("RIHS01_")


def test_cli_bag_info(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bag = tmp_path / "bag"
    make_bag(bag)
    assert main(["bag-info", str(bag)]) == 0
    out = capsys.readouterr().out
    assert "messages:  7" in out
    assert re.search(
        r"/image_raw +sensor_msgs/msg/Image  count 1  qos best_effort/volatile/depth 5", out
    )


def test_cli_bag_info_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bag-info", str(tmp_path / "missing")]) == 2
    assert "no such bag" in capsys.readouterr().err
    bag = tmp_path / "bag"
    make_bag(bag)
    (bag / "bag.mcap").write_bytes(b"\x89MCAP0\r\n" + b"\x00" * 40)
    assert main(["bag-info", str(bag)]) == 2
    assert "corrupt" in capsys.readouterr().err


def test_cli_replay_and_record_reject_bad_input(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["replay", str(tmp_path / "missing")]) == 2
    assert "no such bag" in capsys.readouterr().err
    assert main(["replay", str(tmp_path / "missing"), "--rate", "0"]) == 2
    assert "--rate must be > 0" in capsys.readouterr().err
    (tmp_path / "exists").mkdir()
    assert main(["record", str(tmp_path / "exists"), "--duration", "1"]) == 2
    assert "already exists" in capsys.readouterr().err
    assert main(["record", str(tmp_path / "new"), "--duration", "-1"]) == 2
    assert "--duration must be > 0" in capsys.readouterr().err

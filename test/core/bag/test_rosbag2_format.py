"""The rosbag2 (Jazzy) format facts of hierplan's bags, checked by ``rosbag2_format`` (an
independent parser): a bag from :class:`hierplan.bag.BagWriter` passes, and bags that break one
fact each are refused, so the check itself can fail. The demo's own bag is checked by
``test/ros/test_closed_loop.py``."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
import yaml

from test.core.bag.rosbag2_format import FormatError, check_rosbag2_bag, read_mcap
from test.core.bag.test_bag_io import WHEELS, make_bag


@pytest.fixture
def bag(tmp_path: Path) -> Path:
    path = tmp_path / "bag"
    make_bag(path)
    return path


def _edit_metadata(bag: Path, edit: object) -> None:
    path = bag / "metadata.yaml"
    doc = yaml.safe_load(path.read_text())
    edit(doc["rosbag2_bagfile_information"])  # type: ignore[operator]
    path.write_text(yaml.safe_dump(doc))


def test_writer_bag_has_every_fact(bag: Path) -> None:
    meta = check_rosbag2_bag(bag)
    assert meta["version"] == 9
    content = read_mcap(bag / "bag.mcap")
    assert content.profile == "ros2"
    assert {enc for _, enc, _ in content.schemas.values()} == {"ros2msg"}
    assert {enc for _, _, enc, _ in content.channels.values()} == {"cdr"}
    wheels = next(s for s in content.schemas.values() if s[0] == WHEELS)
    assert b"float64 left" in wheels[2]  # the .msg text, as rosbag2 stores it
    qos = {
        t["topic_metadata"]["name"]: t["topic_metadata"]["offered_qos_profiles"]
        for t in meta["topics_with_message_count"]
    }
    assert qos["/image_raw"][0]["reliability"] == "best_effort"
    assert qos["/planner_status"][0]["durability"] == "transient_local"
    assert qos["/wheel_speeds"][0]["history"] == "keep_last"


def test_a_string_qos_list_is_version_8_style_and_refused(bag: Path) -> None:
    def v8(m: dict) -> None:  # type: ignore[type-arg]
        for t in m["topics_with_message_count"]:
            t["topic_metadata"]["offered_qos_profiles"] = yaml.safe_dump(
                t["topic_metadata"]["offered_qos_profiles"]
            )

    _edit_metadata(bag, v8)
    with pytest.raises(FormatError, match="not a sequence"):
        check_rosbag2_bag(bag)


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (lambda m: m.update(version=8), "version"),
        (lambda m: m.pop("ros_distro"), "ros_distro"),
        (lambda m: m.update(custom_data=[1]), "custom_data"),
        (lambda m: m.update(message_count=m["message_count"] + 1), "counts disagree"),
        (
            lambda m: m["topics_with_message_count"][0]["topic_metadata"].update(
                type_description_hash="RIHS01_00"
            ),
            "RIHS01",
        ),
        (
            lambda m: m["topics_with_message_count"][0]["topic_metadata"]["offered_qos_profiles"][
                0
            ].update(reliability=1),
            "rmw policy",
        ),
    ],
)
def test_broken_metadata_is_refused(bag: Path, edit: object, match: str) -> None:
    _edit_metadata(bag, edit)
    with pytest.raises(FormatError, match=match):
        check_rosbag2_bag(bag)


def test_a_foreign_mcap_profile_is_refused(bag: Path, tmp_path: Path) -> None:
    raw = bytearray((bag / "bag.mcap").read_bytes())
    i = raw.index(b"ros2")
    raw[i : i + 4] = b"ros1"
    (bag / "bag.mcap").write_bytes(bytes(raw))
    with pytest.raises(FormatError, match="profile"):
        check_rosbag2_bag(bag)


def test_a_truncated_mcap_is_refused(bag: Path, tmp_path: Path) -> None:
    copy = tmp_path / "copy"
    shutil.copytree(bag, copy)
    data = (copy / "bag.mcap").read_bytes()
    (copy / "bag.mcap").write_bytes(data[: len(data) // 2])
    with pytest.raises(FormatError, match="magic"):
        check_rosbag2_bag(copy)

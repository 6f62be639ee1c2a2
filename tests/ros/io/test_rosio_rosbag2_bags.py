"""`skyeye info` and BagReader on bags shaped like rosbag2's own test bags (tests/ros/io/rosbag2_fixtures.py)."""

import json

import pytest
import rosbag2_fixtures as fx

from skyeye_core.errors import InputError
from skyeye_ros.bag import BagReader, bag_info
from skyeye_ros.bag.info import topic_rate_hz
from skyeye_ros.cli import main


@pytest.fixture(scope="module")
def bags(tmp_path_factory):
    root = tmp_path_factory.mktemp("rosbag2_like")
    return {name: getattr(fx, f"write_{name}")(root / name)
            for name in ("talker", "cdr_test", "wbag", "burst", "empty_bag", "service_event_bag",
                         "only_service_events")}


def _info_json(path, capsys) -> dict:
    assert main(["info", str(path), "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_rate_needs_two_distinct_stamps_over_at_least_a_millisecond():
    assert topic_rate_hz(11, 0, 1_000_000_000) == pytest.approx(10.0)
    assert topic_rate_hz(2, 0, 1_000_000) == pytest.approx(1000.0)  # exactly 1 ms: still a rate
    assert topic_rate_hz(2, 0, 999_999) is None
    assert topic_rate_hz(5, 7, 7) is None and topic_rate_hz(1, 0, 10**9) is None


def test_burst_of_50_messages_10ns_apart_has_no_rate(bags, capsys):
    info = _info_json(bags["burst"], capsys)
    imu = info["topics"]["/imu"]
    assert imu["count"] == 50 and imu["stamp_source"] == "header"
    assert imu["last_stamp_ns"] - imu["first_stamp_ns"] == 490
    assert imu["rate_hz"] is None
    assert main(["info", str(bags["burst"])]) == 0
    row = next(line for line in capsys.readouterr().out.splitlines() if line.startswith("/imu"))
    assert row.split()[3] == "-"  # the rate column


def test_wbag_800_messages_within_2us_has_no_rate(bags, capsys):
    info = _info_json(bags["wbag"], capsys)
    assert {t: (v["count"], v["rate_hz"]) for t, v in info["topics"].items()} == {"/AAA": (800, None),
                                                                                  "/BBB": (800, None)}
    assert info["topics"]["/AAA"]["last_stamp_ns"] - info["topics"]["/AAA"]["first_stamp_ns"] < 2000


def test_talker_and_cdr_test_bags_read(bags, capsys):
    info = _info_json(bags["talker"], capsys)
    assert info["topics"]["/topic"]["count"] == 20 and info["topics"]["/topic"]["rate_hz"] == pytest.approx(2.0)
    assert info["topics"]["/rosout"]["type"] == "rcl_interfaces/msg/Log"
    with BagReader(bags["cdr_test"]) as r:
        msgs = list(r.messages())
    assert [m[3].int64_value for m in msgs] == [-64, -65, -66]  # a type defined only inside the bag


def test_empty_bag(bags, capsys):
    info = _info_json(bags["empty_bag"], capsys)
    assert info["topics"] == {} and info["message_count"] == 0 and info["duration_s"] == 0.0


def test_service_event_topic_is_named_and_the_other_topics_are_read(bags, capsys):
    info = _info_json(bags["service_event_bag"], capsys)
    assert list(info["topics"]) == ["/chatter"] and info["topics"]["/chatter"]["count"] == 5
    bad = info["unreadable_topics"]["/add_two_ints/_service_event"]
    assert bad["type"] == "example_interfaces/srv/AddTwoInts_Event" and bad["count"] == 1
    assert bad["reason"].startswith("Could not parse:") and "AddTwoInts" in bad["reason"]
    assert main(["info", str(bags["service_event_bag"])]) == 0
    assert "unreadable topic /add_two_ints/_service_event" in capsys.readouterr().out


def test_bag_of_only_unparsable_topics_names_the_file_and_rosbags_message(bags):
    with pytest.raises(InputError) as e:
        bag_info(bags["only_service_events"])
    msg = str(e.value)
    assert str(bags["only_service_events"]) in msg and "\n" not in msg
    assert "Could not parse: 'MSG: example_interfaces/srv/AddTwoInts_Event" in msg


def test_info_reads_a_truncated_mcap_as_far_as_it_is_intact(bags, tmp_path, capsys):
    src = next(fx.write_chunked(tmp_path / "big").glob("*.mcap"))
    cut = tmp_path / "cut.mcap"
    data = src.read_bytes()
    cut.write_bytes(data[: len(data) * 2 // 3])  # no footer, last chunk cut
    info = _info_json(cut, capsys)
    assert info["damage"] and str(cut) in info["damage"]
    assert 0 < info["topics"]["/big"]["count"] < 30

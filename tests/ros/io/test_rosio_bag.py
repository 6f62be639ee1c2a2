"""rosbag2 writing and reading (skyeye_ros.bag): round trip, storage formats, bad input."""

import dataclasses
import shutil

import numpy as np
import pytest
import yaml
from rosio_samples import (
    LOG_DELAY_NS,
    NUM_FRAMES,
    T0_NS,
    T_BASE_CAMLINK,
    T_CAMLINK_OPT,
    assert_msg_equal,
    write_sample_bag,
)

from skyeye_core.errors import InputError
from skyeye_core.geometry import inv_T
from skyeye_ros.bag import (
    BagReader,
    BagWriter,
    TopicMap,
    header_stamp_ns,
    load_topic_map,
    lookup_transform,
    static_transforms,
    typestore,
)
from skyeye_ros.bag import messages as M


def test_bag_reads_back_identical(sample_bag):
    expected = sorted(sample_bag.written, key=lambda x: x[2])  # log order (stable for equal times)
    with BagReader(sample_bag.path) as bag:
        got = list(bag.messages())
        assert {k: v.count for k, v in bag.topics.items()} == sample_bag.counts
        assert bag.topics["/camera/image_raw"].msgtype == M.MSGTYPE_IMAGE
    assert len(got) == len(expected)
    log_times = [g[2] for g in got]
    assert log_times == sorted(log_times)
    # Match per topic (order among equal log times is the bag's, not ours).
    for topic in sample_bag.counts:
        exp = [e for e in expected if e[0] == topic]
        act = [g for g in got if g[0] == topic]
        assert [e[2] for e in exp] == [a[2] for a in act], topic
        for (_, mt, _, m_exp), (_, mt2, _, m_act) in zip(exp, act):
            assert mt == mt2
            assert_msg_equal(m_exp, m_act, topic)


def test_header_stamps_differ_from_log_time(sample_bag):
    with BagReader(sample_bag.path) as bag:
        stamps = [(log, header_stamp_ns(m)) for _, _, log, m in bag.messages(["/camera/image_raw"])]
        assert stamps[0] == (T0_NS + LOG_DELAY_NS, T0_NS)
        assert len(stamps) == NUM_FRAMES
        _, _, _, tf = next(bag.messages(["/tf_static"]))
    with pytest.raises(InputError, match="TFMessage has no header"):
        header_stamp_ns(tf)


def test_storage_is_mcap_zstd_chunks_version_9_with_latched_tf_static(sample_bag):
    meta = yaml.safe_load((sample_bag.path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap"
    files = list(sample_bag.path.glob("*.mcap"))
    assert [f.name for f in files] == ["sample_drive.mcap"]
    assert b"zstd" in files[0].read_bytes()  # chunk records name their compression
    qos = {t["topic_metadata"]["name"]: t["topic_metadata"]["offered_qos_profiles"] for t in meta["topics_with_message_count"]}
    assert qos["/tf_static"][0]["durability"] == "transient_local"
    assert qos["/tf_static"][0]["reliability"] == "reliable"
    assert qos["/camera/image_raw"] == []
    assert not [p for p in sample_bag.path.parent.iterdir() if p.name.startswith(".")]  # no temporary left


def test_time_window_and_topic_filter(sample_bag):
    with BagReader(sample_bag.path) as bag:
        start = T0_NS + LOG_DELAY_NS + 100_000_000
        msgs = list(bag.messages(["/camera/image_raw", "/odom"], start_ns=start, stop_ns=start + 100_000_000))
    assert {m[0] for m in msgs} == {"/camera/image_raw", "/odom"}
    assert all(start <= m[2] < start + 100_000_000 for m in msgs)
    assert len([m for m in msgs if m[0] == "/camera/image_raw"]) == 1
    assert len([m for m in msgs if m[0] == "/odom"]) == 2


def test_static_transform_chain(sample_bag):
    with BagReader(sample_bag.path) as bag:
        tfs = static_transforms(bag)
    T_base_opt = lookup_transform(tfs, "base_link", "camera_optical_frame")
    np.testing.assert_allclose(T_base_opt, T_BASE_CAMLINK @ T_CAMLINK_OPT, atol=1e-12)
    np.testing.assert_allclose(lookup_transform(tfs, "camera_optical_frame", "base_link"), inv_T(T_base_opt), atol=1e-12)
    with pytest.raises(InputError, match="no transform chain from map to base_link; frames present: base_link"):
        lookup_transform(tfs, "base_link", "map")


def test_bare_mcap_file_and_dir_without_metadata(sample_bag, tmp_path):
    mcap = next(sample_bag.path.glob("*.mcap"))
    with BagReader(mcap) as bag:
        assert bag.topics["/odom"].count == 2 * NUM_FRAMES
    d = tmp_path / "no_meta"
    d.mkdir()
    shutil.copy(mcap, d / "x.mcap")
    with BagReader(d) as bag:
        assert bag.topics["/camera/camera_info"].count == NUM_FRAMES


def test_several_bags_merge_in_log_order(tmp_path):
    ts = typestore()
    for name, t0 in (("a", 0), ("b", 5)):
        with BagWriter(tmp_path / name) as bag:
            for i in range(3):
                t = t0 + 10 * i
                bag.write("/odom", M.MSGTYPE_ODOMETRY, M.odometry_msg(np.eye(4), t), t)
    with BagReader([tmp_path / "a", tmp_path / "b"]) as bag:
        assert bag.topics["/odom"].count == 6
        assert [m[2] for m in bag.messages()] == [0, 5, 10, 15, 20, 25]
        assert bag.duration_s == pytest.approx(25e-9, abs=2e-9)
    assert ts is typestore()  # cached


def test_sqlite3_bag_is_read(tmp_path):
    from rosbags.rosbag2 import Writer

    ts = typestore()
    with Writer(tmp_path / "sq", version=8) as w:  # default storage: sqlite3
        conn = w.add_connection("/camera/semantic", M.MSGTYPE_IMAGE, typestore=ts)
        msg = M.image_msg(np.eye(4, dtype=np.uint8) * 7, "mono8", 99, "cam")
        w.write(conn, 100, ts.serialize_cdr(msg, M.MSGTYPE_IMAGE))
    for path in (tmp_path / "sq", next((tmp_path / "sq").glob("*.db3"))):
        with BagReader(path) as bag:
            (topic, mt, log, got), = list(bag.messages())
        assert (topic, mt, log, header_stamp_ns(got)) == ("/camera/semantic", M.MSGTYPE_IMAGE, 100, 99)
        assert_msg_equal(msg, got)


def test_ros1_bag_is_read(tmp_path):
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    ts1 = get_typestore(Stores.ROS1_NOETIC)
    Odom, Hdr, Time = ts1.types["nav_msgs/msg/Odometry"], ts1.types["std_msgs/msg/Header"], ts1.types["builtin_interfaces/msg/Time"]
    ros2 = M.odometry_msg(np.eye(4), 0)
    msg = Odom(header=Hdr(seq=3, stamp=Time(sec=12, nanosec=5), frame_id="odom"), child_frame_id="base_link",
               pose=ros2.pose, twist=ros2.twist)
    path = tmp_path / "old.bag"
    with Writer(path) as w:
        conn = w.add_connection("/odom", "nav_msgs/msg/Odometry", typestore=ts1)
        w.write(conn, 12_000_000_005, ts1.serialize_ros1(msg, "nav_msgs/msg/Odometry"))
    with BagReader(path) as bag:
        assert bag.topics == {"/odom": ("nav_msgs/msg/Odometry", 1)}
        (_, _, log, got), = list(bag.messages(["/odom"]))
    assert header_stamp_ns(got) == 12_000_000_005 and got.child_frame_id == "base_link"


@pytest.mark.parametrize("kind", ["missing", "text_file", "empty_dir", "garbage_bag", "garbage_mcap"])
def test_not_a_bag_is_a_one_line_input_error_naming_the_path(tmp_path, kind):
    p = {"missing": tmp_path / "nope", "text_file": tmp_path / "notes.txt", "empty_dir": tmp_path / "empty",
         "garbage_bag": tmp_path / "x.bag", "garbage_mcap": tmp_path / "x.mcap"}[kind]
    if kind == "text_file":
        p.write_text("hello")
    elif kind == "empty_dir":
        p.mkdir()
    elif kind.startswith("garbage"):
        p.write_bytes(b"\x00garbage" * 10)
    with pytest.raises(InputError) as ei:
        with BagReader(p):
            pass
    msg = str(ei.value)
    assert str(p) in msg and "\n" not in msg and "expected a rosbag2 directory" in msg


def test_mixing_ros1_and_ros2_is_rejected(sample_bag, tmp_path):
    (tmp_path / "x.bag").write_bytes(b"#ROSBAG V2.0\n")
    with pytest.raises(InputError, match="cannot mix ROS 1"):
        BagReader([sample_bag.path, tmp_path / "x.bag"])


def test_truncated_and_corrupt_bags_name_the_file(tmp_path):
    # ~3.6 MB of incompressible images -> several 1 MiB MCAP chunks.
    rng = np.random.default_rng(3)
    with BagWriter(tmp_path / "big") as bag:
        for i in range(24):
            bag.write("/camera/image_raw", M.MSGTYPE_IMAGE,
                      M.image_msg(rng.integers(0, 256, (200, 250, 3), dtype=np.uint8), "rgb8", i, "cam"), i)
    mcap = tmp_path / "big" / "big.mcap"
    data = mcap.read_bytes()
    (tmp_path / "trunc.mcap").write_bytes(data[: len(data) // 2])
    with pytest.raises(InputError, match=r"trunc\.mcap: not a readable bag"):
        with BagReader(tmp_path / "trunc.mcap"):
            pass
    bad = bytearray(data)
    at = int(len(data) * 0.6)
    bad[at: at + 1_200_000] = bytes(1_200_000)  # wipes a chunk start; the summary at the end stays
    mcap.write_bytes(bytes(bad))
    got = []
    with pytest.raises(InputError, match=r"big: bag is damaged after \d+ readable messages"):
        with BagReader(tmp_path / "big") as bag:
            for item in bag.raw_messages():
                got.append(item[2])
    assert 0 < len(got) < 24 and got == list(range(len(got)))  # what came before the damage


def test_writer_refuses_existing_path_and_overwrites_when_asked(tmp_path):
    p = tmp_path / "out"
    with BagWriter(p) as bag:
        bag.write("/odom", M.MSGTYPE_ODOMETRY, M.odometry_msg(np.eye(4), 1), 1)
    with pytest.raises(InputError, match="bag output exists already"):
        with BagWriter(p):
            pass
    with BagWriter(p, overwrite=True) as bag:
        for t in (5, 6):
            bag.write("/odom", M.MSGTYPE_ODOMETRY, M.odometry_msg(np.eye(4), t), t)
    with BagReader(p) as r:
        assert r.topics["/odom"].count == 2
    assert sorted(x.name for x in tmp_path.iterdir()) == ["out"]


def test_writer_leaves_nothing_on_error(tmp_path):
    p = tmp_path / "broken"
    with pytest.raises(RuntimeError, match="boom"):
        with BagWriter(p) as bag:
            bag.write("/odom", M.MSGTYPE_ODOMETRY, M.odometry_msg(np.eye(4), 1), 1)
            raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(InputError, match="topic /odom: already written as nav_msgs/msg/Odometry"):
        with BagWriter(p) as bag:
            bag.write("/odom", M.MSGTYPE_ODOMETRY, M.odometry_msg(np.eye(4), 1), 1)
            bag.write("/odom", M.MSGTYPE_TF, M.tf_message([]), 2)
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(InputError, match="rigid"):
        M.odometry_msg(np.diag([2.0, 1, 1, 1]), 0)


# ---- topic maps -----------------------------------------------------------------------------


def test_default_topic_map_has_design_names():
    tm = load_topic_map()
    assert tm == TopicMap()
    assert tm.roles() == {
        "image": "/camera/image_raw", "image_compressed": "/camera/image_raw/compressed",
        "camera_info": "/camera/camera_info", "fv_semantic": "/camera/semantic", "odometry": "/odom",
        "extrinsics": "/tf_static", "depth_gt": "/camera/depth", "bev_gt": "/bev/ground_truth",
    }
    assert (tm.base_frame, tm.camera_frame) == ("base_link", "camera_optical_frame")


def test_missing_role_topic_lists_topics_present(sample_bag, tmp_path):
    y = tmp_path / "kitti.yaml"
    y.write_text("image: /kitti/camera/image\nfv_semantic: null\n")
    tm = load_topic_map(y)
    assert tm.image == "/kitti/camera/image" and tm.fv_semantic is None and tm.odometry == "/odom"
    with BagReader(sample_bag.path) as bag:
        with pytest.raises(InputError) as ei:
            tm.require("image", bag.topics, where=str(sample_bag.path))
        assert tm.require("odometry", bag.topics) == "/odom"
        with pytest.raises(InputError, match="role fv_semantic is null"):
            tm.require("fv_semantic", bag.topics)
        with pytest.raises(InputError, match="topic /nope not in bag .*topics present: /bev/ground_truth, "):
            bag.require_topics(["/nope"])
        wrong = dataclasses.replace(tm, image="/odom")
        with pytest.raises(InputError, match="topic /odom \\(role image\\) has type nav_msgs/msg/Odometry; expected sensor_msgs/msg/Image"):
            wrong.require("image", bag.topics)
    msg = str(ei.value)
    assert "topic /kitti/camera/image (role image" in msg and "kitti.yaml" in msg
    assert "topics present: /bev/ground_truth, /camera/camera_info" in msg and "/tf_static" in msg


def test_bad_topic_map_files(tmp_path):
    y = tmp_path / "bad.yaml"
    y.write_text("imgae: /camera/image_raw\n")
    with pytest.raises(InputError, match=r"bad\.yaml: unknown key\(s\) \['imgae'\]"):
        load_topic_map(y)
    y.write_text("image: camera/image_raw\n")
    with pytest.raises(InputError, match="expected an absolute topic name"):
        load_topic_map(y)
    with pytest.raises(InputError, match="config file not found"):
        load_topic_map(tmp_path / "none.yaml")


def test_rewriting_a_sample_bag_is_deterministic(tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    a = write_sample_bag(tmp_path / "a" / "drive", np.random.default_rng(7))
    b = write_sample_bag(tmp_path / "b" / "drive", np.random.default_rng(7))
    assert (tmp_path / "a" / "drive" / "drive.mcap").read_bytes() == (tmp_path / "b" / "drive" / "drive.mcap").read_bytes()
    assert a.counts == b.counts

"""`skyeye info` on a bag written by the tests, and on things that are not bags."""

import json
import re
import subprocess
import sys

import pytest
from rosio_samples import FRAME_DT_NS, IMAGE_WH, NUM_FRAMES, ODOM_DT_NS, T0_NS

from skyeye_ros.bag import bag_info
from skyeye_ros.cli import main


def test_info_json_schema_counts_rates_roles(sample_bag, capsys):
    assert main(["info", str(sample_bag.path), "--json"]) == 0
    out = capsys.readouterr().out
    assert out.count("\n") == 1  # one JSON object on one line
    info = json.loads(out)
    assert {"topics", "roles", "duration_s", "image"} <= set(info)
    img = info["topics"]["/camera/image_raw"]
    assert img["type"] == "sensor_msgs/msg/Image" and img["count"] == NUM_FRAMES
    assert img["rate_hz"] == pytest.approx(1e9 / FRAME_DT_NS)
    assert img["first_stamp_ns"] == T0_NS and img["last_stamp_ns"] == T0_NS + (NUM_FRAMES - 1) * FRAME_DT_NS
    assert img["stamp_source"] == "header"
    odom = info["topics"]["/odom"]
    assert odom["count"] == 2 * NUM_FRAMES and odom["rate_hz"] == pytest.approx(1e9 / ODOM_DT_NS)
    assert info["topics"]["/tf_static"]["count"] == 1 and info["topics"]["/tf_static"]["rate_hz"] is None
    assert info["topics"]["/tf"]["stamp_source"] == "header" and info["topics"]["/tf"]["first_stamp_ns"] == T0_NS
    assert info["roles"] == {
        "image": "/camera/image_raw", "image_compressed": "/camera/image_raw/compressed",
        "camera_info": "/camera/camera_info", "fv_semantic": "/camera/semantic", "odometry": "/odom",
        "extrinsics": "/tf_static", "depth_gt": "/camera/depth", "bev_gt": "/bev/ground_truth",
    }
    assert info["image"] == {"topic": "/camera/image_raw", "width": IMAGE_WH[0], "height": IMAGE_WH[1], "encoding": "rgb8"}
    assert info["duration_s"] == pytest.approx((2 * NUM_FRAMES - 1) * ODOM_DT_NS / 1e9, abs=1e-6)


def test_info_with_topic_map_reports_missing_roles_and_compressed_image(sample_bag, tmp_path):
    y = tmp_path / "tm.yaml"
    y.write_text("image: /other/image\nbev_gt: null\n")
    info = bag_info(sample_bag.path, y)
    assert info["roles"]["image"] is None and info["roles"]["bev_gt"] is None
    assert info["roles"]["odometry"] == "/odom"
    assert info["image"]["topic"] == "/camera/image_raw/compressed"
    assert (info["image"]["width"], info["image"]["height"]) == IMAGE_WH
    assert info["image"]["encoding"] == "rgb8; jpeg compressed bgr8"


def test_info_table(sample_bag, capsys):
    assert main(["info", str(sample_bag.path)]) == 0
    out = capsys.readouterr().out
    assert re.search(rf"^/camera/image_raw\s+sensor_msgs/msg/Image\s+{NUM_FRAMES}\s+10\.00\s", out, re.M)
    assert f"image: /camera/image_raw {IMAGE_WH[0]}x{IMAGE_WH[1]} rgb8" in out
    assert "  fv_semantic       /camera/semantic" in out


def test_info_on_a_non_bag_exits_non_zero_with_one_line(tmp_path):
    p = tmp_path / "notes.txt"
    p.write_text("not a bag")
    r = subprocess.run([sys.executable, "-m", "skyeye_ros.cli", "info", str(p)], capture_output=True, text=True, timeout=60)
    assert r.returncode != 0 and r.stdout == ""
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("skyeye info: error: ") and str(p) in lines[0]

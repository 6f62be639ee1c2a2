"""Odometry buffer of the fusing node (plain Python, no DDS): interpolation, gaps, bad odometry."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from skyeye_core.geometry import make_T, quat_to_R, rpy_to_R
from skyeye_ros.node.odometry import OdomBuffer, odometry_to_T

S = 1_000_000_000


def pose(x, y, yaw):
    return make_T(rpy_to_R(0.0, 0.0, yaw), [x, y, 0.0])


def test_mid_stamp_gives_the_mid_pose():
    b = OdomBuffer(max_gap_s=0.5, max_jump_m=10.0)
    assert b.add(10 * S, pose(0.0, 0.0, 0.0)) == "ok"
    assert b.add(10 * S + S // 5, pose(2.0, 1.0, math.radians(40))) == "ok"
    look = b.lookup(10 * S + S // 10)
    assert look.reason == "ok"
    np.testing.assert_allclose(look.T, pose(1.0, 0.5, math.radians(20)), atol=1e-9)
    # a quarter of the way: linear translation, SLERP rotation
    np.testing.assert_allclose(b.lookup(10 * S + S // 20).T, pose(0.5, 0.25, math.radians(10)), atol=1e-9)
    np.testing.assert_allclose(b.lookup(10 * S).T, pose(0, 0, 0))  # an exact stamp


def test_never_extrapolates_and_respects_the_gap():
    b = OdomBuffer(max_gap_s=0.1, max_jump_m=10.0)
    assert b.lookup(5 * S).reason == "no_odometry"
    b.add(10 * S, pose(0, 0, 0))
    b.add(10 * S + S // 20, pose(0.5, 0, 0))
    b.add(10 * S + S // 2, pose(1.0, 0, 0))  # 0.45 s later: a gap
    assert b.lookup(10 * S + S // 40).reason == "ok"
    assert b.lookup(10 * S + S // 4).reason == "gap"
    assert b.lookup(10 * S + S // 2 + 1).reason == "after"  # newer than the newest: no extrapolation
    assert b.lookup(9 * S).reason == "before"


def test_out_of_order_duplicate_invalid_and_jump():
    b = OdomBuffer(max_gap_s=0.5, max_jump_m=3.0)
    b.add(10 * S, pose(0, 0, 0))
    b.add(11 * S, pose(1, 0, 0))
    assert b.add(10 * S + S // 2, pose(0.5, 0, 0)) == "out_of_order"
    assert b.add(11 * S, pose(1, 0, 0)) == "duplicate"
    assert b.newest_ns == 11 * S
    assert b.add(12 * S, pose(10.0, 0, 0)) == "jump"  # 9 m in one step
    assert b.lookup(11 * S + S // 2).reason == "before"  # nothing interpolates across the jump
    bad = pose(11.0, 0, 0)
    bad[0, 3] = np.nan
    assert b.add(13 * S, bad) == "invalid" and b.lookup(12 * S).reason == "no_odometry"
    assert b.add(14 * S, None) == "invalid"
    assert b.received == 7


def test_odometry_message_to_T():
    def msg(x, q):
        p = SimpleNamespace(x=x, y=2.0, z=0.0)
        o = SimpleNamespace(x=q[0], y=q[1], z=q[2], w=q[3])
        return SimpleNamespace(pose=SimpleNamespace(pose=SimpleNamespace(position=p, orientation=o)))

    s = math.sin(math.radians(45))
    T = odometry_to_T(msg(1.0, (0.0, 0.0, s, s)))
    np.testing.assert_allclose(T[:3, 3], [1.0, 2.0, 0.0])
    np.testing.assert_allclose(T[:3, :3], quat_to_R([0, 0, s, s]))
    assert odometry_to_T(msg(float("nan"), (0, 0, 0, 1))) is None
    assert odometry_to_T(msg(1.0, (0, 0, 0, 0.5))) is None  # not a unit quaternion


def test_wait_for_returns_when_newer_odometry_arrives():
    import threading

    b = OdomBuffer(max_gap_s=0.5, max_jump_m=3.0)
    b.add(10 * S, pose(0, 0, 0))
    assert not b.wait_for(11 * S, 0.01)
    t = threading.Timer(0.05, lambda: b.add(11 * S, pose(1, 0, 0)))
    t.start()
    assert b.wait_for(11 * S, 5.0)
    t.join()


@pytest.mark.parametrize("name", ["fuse", "odom_topic", "odom_frame", "odom_max_gap_s", "odom_wait_s",
                                  "odom_max_jump_m", "fusion_config"])
def test_fusion_parameters_are_declared_and_in_the_yaml(name, repo_root):
    import yaml

    from skyeye_ros.node.params import PARAM_SPECS

    specs = {s.name: s for s in PARAM_SPECS}
    values = yaml.safe_load((repo_root / "msg_configs" / "skyeye_bev.yaml").read_text())["skyeye_bev"]["ros__parameters"]
    assert name in specs and values[name] == specs[name].default


def test_launch_file_opens_rviz_with_the_shipped_config(repo_root, tmp_path):
    import ast

    import yaml

    text = (repo_root / "launch" / "skyeye_bev.launch.py").read_text()
    ast.parse(text)  # launch/launch_ros are apt-only: parse, not run
    for arg in ('"rviz"', '"fuse"', '"odom"', '"rviz_config"', "skyeye_bev.rviz", "IfCondition", '"rviz2"'):
        assert arg in text
    cfg = yaml.safe_load((repo_root / "launch" / "skyeye_bev.rviz").read_text())["Visualization Manager"]
    assert cfg["Global Options"]["Fixed Frame"] == "odom"
    maps = {d["Topic"]["Value"]: d for d in cfg["Displays"] if d["Class"] == "rviz_default_plugins/Map"}
    assert set(maps) == {"/bev/fused_map", "/bev/fused_costmap", "/bev/semantic_grid", "/bev/occupancy_grid"}
    for d in maps.values():  # what the node publishes: reliable + transient local, depth 1
        assert d["Topic"]["Durability Policy"] == "Transient Local" and d["Topic"]["Reliability Policy"] == "Reliable"
    images = {d["Topic"]["Value"] for d in cfg["Displays"] if d["Class"] == "rviz_default_plugins/Image"}
    assert images == {"/camera/image_raw", "/bev/color"}
    assert "launch/*.rviz" in (repo_root / "setup.py").read_text()  # installed beside the launch file

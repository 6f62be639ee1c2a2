"""The fusing node through real DDS (localhost discovery, the per-process ROS_DOMAIN_ID of conftest.py):
images + odometry in, a fused map in the odom frame whose origin moves with the odometry."""

from __future__ import annotations

import queue

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from nav_msgs.msg import OccupancyGrid, Odometry  # noqa: E402
from node_harness import Probe, image_msg, info_msg, stamp, stamp_ns, wait_until  # noqa: E402
from node_models import MARK_CLASS, MARK_ZX, TEST_GRID, make_known_model  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402

from skyeye_core.geometry import make_K  # noqa: E402

CAM_HEIGHT_M = 1.5
K_TEST = make_K(40.0, 40.0, 31.5, 15.5)
W, H = 64, 32
CELL = TEST_GRID.bev_cell_m  # 0.25 m
N_CELLS = 40  # size_m 10
AHEAD_M = 3.0


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    d = tmp_path_factory.mktemp("fusion_models")
    cfg = d / "fusion.yaml"
    cfg.write_text(f"size_m: 10.0\ncentre_ahead_m: {AHEAD_M}\n")
    return str(make_known_model(d / "known.onnx", camera_height_m=CAM_HEIGHT_M)), str(cfg)


class FusionProbe(Probe):
    """Camera driver + odometry source + consumer of the fused maps."""

    def __init__(self, harness, namespace, bev_fqn):
        super().__init__(harness, namespace, bev_fqn)
        self.pub_odom = self.node.create_publisher(Odometry, "odom", QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE))
        qos = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.fused: queue.Queue = queue.Queue()
        self.fused_cost: queue.Queue = queue.Queue()
        self.node.create_subscription(OccupancyGrid, "bev/fused_map", self._put(self.fused), qos)
        self.node.create_subscription(OccupancyGrid, "bev/fused_costmap", self._put(self.fused_cost), qos)

    def odom(self, t_s: float, x: float, frame_id: str = "odom", nan: bool = False) -> None:
        msg = Odometry()
        msg.header.stamp = stamp(int(t_s), int(round((t_s % 1) * 1e9)))
        msg.header.frame_id = frame_id
        msg.child_frame_id = "base_link"
        msg.pose.pose.position.x = float("nan") if nan else float(x)
        msg.pose.pose.orientation.w = 1.0
        self.pub_odom.publish(msg)

    def frame(self, t_s: float):
        t = stamp(int(t_s), int(round((t_s % 1) * 1e9)))
        rgb = np.random.default_rng(int(t_s * 10)).integers(0, 255, (H, W, 3), dtype=np.uint8)
        return image_msg(rgb, t), info_msg(K_TEST, (W, H), t)


@pytest.fixture
def setup(ros, model, request):
    made = []

    def make(params: dict):
        ns = ros.namespace(request.node.name[5:20])
        params = {"model": model[0], "num_threads": 1, "diagnostics_period_s": 0.25, "fuse": True,
                  "odom_topic": "odom", "fusion_config": model[1], "odom_wait_s": 0.2, **params}
        node = ros.bev_node(ns, params)
        probe = FusionProbe(ros, ns, node.get_fully_qualified_name())
        made.append((node, probe))
        assert wait_until(lambda: probe.pub_odom.get_subscription_count() >= 1), "no odometry subscription"
        probe.wait_connected()
        return node, probe

    yield make
    for node, probe in made:
        probe.destroy(ros)
        ros.remove(node)


def fused_for(probe: FusionProbe, t_s: float, timeout_s: float = 20.0) -> OccupancyGrid:
    img, info = probe.frame(t_s)
    probe.request(img, info)
    got = probe.wait_grid(stamp_ns(img.header.stamp), timeout_s, probe.fused)
    assert got is not None, f"no fused map for stamp {t_s}"
    return got


def test_fused_map_origin_moves_with_interpolated_odometry(setup):
    node, probe = setup({})
    for t, x in ((10.0, 0.0), (10.2, 2.0), (10.4, 4.0)):
        probe.odom(t, x)
    assert wait_until(lambda: node._fusion.buffer.received >= 3)
    a = fused_for(probe, 10.1)  # odometry interpolated at the mid stamp: x = 1.0
    b = fused_for(probe, 10.3)  # x = 3.0
    for g in (a, b):
        assert g.header.frame_id == "odom"
        assert (g.info.width, g.info.height, g.info.resolution) == (N_CELLS, N_CELLS, pytest.approx(CELL))
        o = g.info.origin.orientation
        assert (o.x, o.y, o.z, o.w) == (0.0, 0.0, 0.0, 1.0)
    # Window centred AHEAD_M ahead of the camera (at base_link's origin here), whole cells.
    for g, x in ((a, 1.0), (b, 3.0)):
        assert g.info.origin.position.x == pytest.approx((np.floor((x + AHEAD_M) / CELL) - N_CELLS // 2) * CELL)
        assert g.info.origin.position.y == pytest.approx(-(N_CELLS // 2) * CELL)
        assert g.info.origin.position.z == pytest.approx(-CAM_HEIGHT_M)  # the ground below the camera
    assert b.info.origin.position.x - a.info.origin.position.x == pytest.approx(2.0)  # = the odometry step
    # The model's car cell (forward-left) lands in odom at camera x + z forward, y = -x (left is +y).
    x_m, z_m = TEST_GRID.bev_centres_m()[0][MARK_ZX[1]], TEST_GRID.bev_centres_m()[1][MARK_ZX[0]]
    cells = np.frombuffer(bytes(b.data), np.int8).reshape(N_CELLS, N_CELLS)
    row = int(np.floor((-x_m - b.info.origin.position.y) / CELL))
    col_now, col_before = (int(np.floor((x_cam + z_m - b.info.origin.position.x) / CELL)) for x_cam in (3.0, 1.0))
    assert cells[row, col_now] == MARK_CLASS
    # Where the first frame saw the car, the second sees road: car 0.9 * decay_dynamic 0.7 = 0.63 < road 0.9.
    assert cells[row, col_before] == 0
    assert (cells == MARK_CLASS).sum() == 1
    assert (cells == -1).sum() > 0 and (cells == 0).sum() > 0  # unknown outside what was seen, road elsewhere
    cost = probe.wait_grid(stamp_ns(b.header.stamp), 10.0, probe.fused_cost)
    assert cost is not None and (np.frombuffer(bytes(cost.data), np.int8) == 100).sum() == 1
    diag = probe.latest_diagnostics(lambda d: d.get("fused_frames") == "2")
    assert diag["fusion_skipped_no_odometry"] == "0" and diag["map_cells"] == f"{N_CELLS}x{N_CELLS}"


def test_frames_without_odometry_near_their_stamp_are_counted_not_fused(setup):
    node, probe = setup({"odom_max_gap_s": 0.1})
    probe.odom(20.0, 0.0)
    probe.odom(20.5, 1.0)  # 0.5 s apart: more than odom_max_gap_s
    assert wait_until(lambda: node._fusion.buffer.received >= 2)
    img, info = probe.frame(20.25)
    probe.request(img, info)  # the single-frame grid is still served
    assert probe.wait_grid(stamp_ns(img.header.stamp), 1.0, probe.fused) is None
    img, info = probe.frame(21.0)  # newer than any odometry: never extrapolated
    probe.request(img, info)
    d = probe.latest_diagnostics(lambda d: "fusion_skipped_odom_gap" in d and d["fusion_skipped_odom_gap"] != "0"
                                 and d["fusion_skipped_odom_after"] != "0")
    assert d["fused_frames"] == "0" and d["_level"] == b"\x01"


def test_bad_odometry_wrong_frame_nan_jump_and_out_of_order(setup):
    node, probe = setup({"odom_max_jump_m": 3.0})
    probe.odom(30.0, 0.0, frame_id="map")  # not the configured odom_frame: ignored
    probe.odom(30.0, 0.0)
    probe.odom(30.2, 0.5)
    probe.odom(30.1, 0.2)  # out of order: dropped
    assert wait_until(lambda: node._fusion.buffer.received >= 3)
    first = fused_for(probe, 30.1)
    probe.odom(30.3, float("nan"), nan=True)  # resets the map
    probe.odom(30.4, 20.0)
    probe.odom(30.6, 20.5)
    assert wait_until(lambda: node._fusion.buffer.received >= 6)
    second = fused_for(probe, 30.5)
    probe.odom(30.8, 40.0)  # a 19.5 m jump: reset again
    probe.odom(31.0, 40.5)
    assert wait_until(lambda: node._fusion.buffer.received >= 8)
    third = fused_for(probe, 30.9)
    assert second.info.origin.position.x > first.info.origin.position.x + 15
    for g in (second, third):
        assert (np.frombuffer(bytes(g.data), np.int8) == MARK_CLASS).sum() == 1  # the old content is gone
    img, info = probe.frame(30.7)  # older than the last fused image: single-frame only
    probe.request(img, info)
    d = probe.latest_diagnostics(lambda d: d.get("fusion_skipped_out_of_order") == "1")
    assert d["odom_rejected_frame_id"] == "1" and d["odom_out_of_order"] == "1"
    assert d["odom_invalid"] == "1" and d["odom_jump"] == "1" and d["map_resets"] == "2"
    assert "reset" in d["last_reset"]


def test_no_odometry_at_all_keeps_single_frame_outputs_and_warns(setup):
    node, probe = setup({"odom_wait_s": 0.0})
    img, info = probe.frame(40.0)
    grid = probe.request(img, info)
    assert stamp_ns(grid.header.stamp) == stamp_ns(img.header.stamp)
    d = probe.latest_diagnostics(lambda d: d.get("fusion_skipped_no_odometry", "0") != "0")
    assert d["_level"] == b"\x01" and "no odometry" in d["_message"] and d["fused_frames"] == "0"
    assert probe.fused.empty()


def test_a_bad_fusion_config_refuses_to_configure(ros, model, tmp_path):
    from rclpy.lifecycle import TransitionCallbackReturn

    bad = tmp_path / "bad_fusion.yaml"
    bad.write_text("size_m: 10.0\ndecay: 0.5\n")
    node = ros.bev_node(ros.namespace("badcfg"), {"model": model[0], "fuse": True, "fusion_config": str(bad)},
                        start=False)
    try:
        assert node.trigger_configure() == TransitionCallbackReturn.FAILURE
        assert node._fusion is None and node.model is None
    finally:
        ros.remove(node)

"""``skyeye replay --fuse`` (offline, no rclpy): fused topics in the output bag, a ``fused`` section in metrics.json."""

from __future__ import annotations

import json

import numpy as np
import pytest
from node_models import MARK_CLASS, make_known_model

from skyeye_core.geometry import LITE_GRID

BAG_WH = (352, 96)


@pytest.fixture(scope="module")
def replayed(tmp_path_factory):
    pytest.importorskip("skyeye_ros.replay")
    from skyeye_ros.replay import replay
    from skyeye_ros.sim_record import record_drive

    d = tmp_path_factory.mktemp("fused_replay")
    bag = d / "tiny"
    record_drive(bag, 4, BAG_WH, seed=3)
    model = make_known_model(d / "known_lite.onnx", grid=LITE_GRID, image_wh=BAG_WH, camera_height_m=1.55)
    res = replay(bag, model, d / "out", every=100, video="none", num_threads=1, fuse=True, log=lambda *_: None)
    return bag, res


def test_fused_section_in_metrics_json(replayed):
    _, res = replayed
    doc = json.loads((res.out / "metrics.json").read_text())
    f = doc["fused"]
    assert f["fused_frames"] == 4 and f["skipped_no_pose"] == 0 and f["frame_id"] == "odom"
    assert set(f["per_class"]) == {"road", "sidewalk", "building", "terrain", "person", "two_wheeler", "car", "truck"}
    assert 0.0 <= f["miou"] <= 100.0 and f["observed_area_m2"] > 100.0
    # a constant model (road everywhere but one car cell): the fused road IoU is the GT's road share, not 0
    assert f["per_class"]["road"] > 0 and f["single"]["per_class"]["road"] > 0
    assert {"near", "far"} <= set(f["view"]) and "far" in f["delta_pp"]


def test_fused_topics_follow_the_odometry(replayed):
    from skyeye_ros.bag import BagReader
    from skyeye_ros.convert import occupancy_to_bev, pose_to_T

    bag, res = replayed
    fused, odom = [], []
    with BagReader(res.out / "bev.mcap") as r:
        assert {"/bev/fused_map", "/bev/fused_costmap"} <= set(r.topics)
        for topic, _mt, _log, msg in r.messages(["/bev/fused_map", "/odom"]):
            (fused if topic == "/bev/fused_map" else odom).append(msg)
    assert len(fused) == 4
    cell = LITE_GRID.bev_cell_m
    xs = []
    for msg in fused:
        grid, info = occupancy_to_bev(msg)
        assert info["frame_id"] == "odom" and info["resolution"] == pytest.approx(cell)
        assert info["width"] == info["height"] == round(80.0 / cell)
        assert info["origin_quat_xyzw"] == pytest.approx([0, 0, 0, 1])
        o = info["origin_xyz"]
        assert o[0] / cell == pytest.approx(round(o[0] / cell)) and o[1] / cell == pytest.approx(round(o[1] / cell))
        xs.append(o[:2])
        cells = grid.astype(np.int16)
        # road everywhere the constant model looked; its one car cell per frame never outvotes the road seen
        # there before (one observation of 0.9 against >= 0.9 of road), so the fused map has no car yet
        assert (cells == 0).sum() > 10000 and (cells == -1).sum() > 0 and set(np.unique(cells)) <= {-1, 0, MARK_CLASS}
    # The window follows the vehicle: it moves by about the odometry displacement between the first and last frame.
    p = [pose_to_T(m.pose.pose)[:2, 3] for m in odom]
    moved = np.linalg.norm(np.asarray(p[-1]) - np.asarray(p[0]))
    assert moved > 0.5
    assert np.linalg.norm(np.asarray(xs[-1]) - np.asarray(xs[0])) == pytest.approx(moved, abs=0.5)

"""The skyeye_bev node on real rclpy + Fast DDS in this process (localhost, own domain id).

Known-answer models (node_models.py) mark one cell forward-left and one unknown cell; the tests
check where they land in the published grids, in the optical frame and in base_link.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from node_harness import (  # noqa: E402
    Probe,
    compressed_msg,
    image_msg,
    info_msg,
    stamp,
    stamp_ns,
    wait_until,
)
from node_models import MARK_CLASS, MARK_ZX, TEST_GRID, TEST_IMAGE_WH, UNKNOWN_ZX, make_known_model  # noqa: E402
from rclpy.lifecycle import TransitionCallbackReturn  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from skyeye_core.classes import BEV_PALETTE  # noqa: E402
from skyeye_core.errors import InputError  # noqa: E402
from skyeye_core.geometry import make_K, quat_to_R  # noqa: E402
from skyeye_ros.node.bev_node import SkyEyeBevNode  # noqa: E402

CAM_HEIGHT_M = 1.5
K_TEST = make_K(40.0, 40.0, 31.5, 15.5)  # pixels of a 64x32 image
W, H = TEST_IMAGE_WH


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    d = tmp_path_factory.mktemp("models")
    return {
        "known": str(make_known_model(d / "known.onnx", camera_height_m=CAM_HEIGHT_M)),
        "fx": str(make_known_model(d / "fx.onnx", confidence="fx")),
        "plain_onnx": str(make_known_model(d / "plain.onnx", with_metadata=False)),
    }


@pytest.fixture
def setup(ros, models, request):
    """``make(params, start=True, tag=...) -> (node, probe)``; everything is destroyed afterwards."""
    made = []

    def make(params: dict, start: bool = True):
        ns = ros.namespace(request.node.name.split("[")[0][5:20])
        params = {"model": models["known"], "num_threads": 1, "diagnostics_period_s": 0.25, **params}
        node = ros.bev_node(ns, params, start=start)
        probe = Probe(ros, ns, node.get_fully_qualified_name())
        made.append((node, probe))
        return node, probe

    yield make
    for node, probe in made:
        probe.destroy(ros)
        ros.remove(node)


def rgb_frame(w=W, h=H, seed=0):
    return np.random.default_rng(seed).integers(0, 255, (h, w, 3), dtype=np.uint8)


def good(i, w=W, h=H, K=K_TEST, frame_id="camera_optical_frame"):
    t = stamp(100 + i, 5000)
    return image_msg(rgb_frame(w, h, i), t, frame_id), info_msg(K, (w, h), t, frame_id)


def grid_cells(msg) -> np.ndarray:
    """OccupancyGrid data as (rows = height, cols = width) int8."""
    return np.frombuffer(bytes(msg.data), np.int8).reshape(msg.info.height, msg.info.width)


def cell_centre_in_frame(msg, row: int, col: int) -> np.ndarray:
    """Centre of cell (row, col) in header.frame_id, from info.origin (nav_msgs convention)."""
    o = msg.info.origin
    R = quat_to_R([o.orientation.x, o.orientation.y, o.orientation.z, o.orientation.w])
    t = np.array([o.position.x, o.position.y, o.position.z])
    res = msg.info.resolution
    return R @ np.array([(col + 0.5) * res, (row + 0.5) * res, 0.0]) + t


def marked_cell_metres():
    x, z = TEST_GRID.bev_centres_m()
    return x[MARK_ZX[1]], z[MARK_ZX[0]]  # lateral (right +), forward


# ---- the main path -------------------------------------------------------------------------
def test_grid_matches_gridspec_stamp_frame_and_the_marked_cell_lands_forward_left(setup):
    node, probe = setup({})
    probe.wait_connected()
    img, info = good(1)
    grid = probe.request(img, info)
    assert stamp_ns(grid.header.stamp) == stamp_ns(img.header.stamp)
    assert stamp_ns(grid.info.map_load_time) == stamp_ns(img.header.stamp)
    assert grid.header.frame_id == "camera_optical_frame"
    Z, X = TEST_GRID.bev_shape_zx
    assert (grid.info.width, grid.info.height) == (Z, X)
    assert grid.info.resolution == pytest.approx(TEST_GRID.bev_cell_m)
    # Origin: near-right corner on the ground, optical (x_max, camera_height, z_min).
    p = grid.info.origin.position
    assert (p.x, p.y, p.z) == pytest.approx((TEST_GRID.x_max_m, CAM_HEIGHT_M, TEST_GRID.z_min_m))
    cells = grid_cells(grid)
    assert set(np.unique(cells)) <= set(range(8)) | {-1}
    rows, cols = np.nonzero(cells == MARK_CLASS)
    assert len(rows) == 1
    centre = cell_centre_in_frame(grid, rows[0], cols[0])
    x_m, z_m = marked_cell_metres()
    assert x_m < 0  # left of the camera
    assert centre == pytest.approx([x_m, CAM_HEIGHT_M, z_m])  # optical: x right, y down (ground), z forward
    assert (cells == -1).sum() == 1  # the model's 255 cell is unknown
    ux, uz = TEST_GRID.bev_centres_m()[0][UNKNOWN_ZX[1]], TEST_GRID.bev_centres_m()[1][UNKNOWN_ZX[0]]
    r, c = np.argwhere(cells == -1)[0]
    assert cell_centre_in_frame(grid, r, c) == pytest.approx([ux, CAM_HEIGHT_M, uz])

    occ = probe.wait_grid(stamp_ns(img.header.stamp), 10.0, probe.occupancy)
    assert occ is not None and occ.header.frame_id == grid.header.frame_id
    occ_cells = grid_cells(occ)
    assert occ_cells[rows[0], cols[0]] == 100  # car
    assert occ_cells[r, c] == -1
    assert set(np.unique(occ_cells)) == {0, 100, -1}  # everything else is road (cost 0)

    color = probe.wait_grid(stamp_ns(img.header.stamp), 10.0, probe.color)
    assert color is not None and color.encoding == "rgb8" and (color.height, color.width) == (Z, X)
    pic = np.frombuffer(bytes(color.data), np.uint8).reshape(Z, X, 3)
    assert tuple(pic[Z - 1 - MARK_ZX[0], MARK_ZX[1]]) == tuple(BEV_PALETTE[MARK_CLASS])  # forward up, left left
    assert tuple(pic[Z - 1 - UNKNOWN_ZX[0], UNKNOWN_ZX[1]]) == (0, 0, 0)

    diag = probe.latest_diagnostics(lambda d: int(d["frames_published"]) >= 1)
    assert diag["provider"] == "CPUExecutionProvider" and diag["profile"] == "test"
    assert int(diag["frames_rejected"]) == 0 and float(diag["latency_p50_ms"]) >= 0.0


def test_grid_frame_base_link_places_the_marked_cell_forward_left_on_the_ground(setup):
    xyz = [0.5, 0.0, CAM_HEIGHT_M]
    node, probe = setup({"grid_frame": "base_link", "camera_to_grid_frame_xyz": xyz})
    probe.wait_connected()
    img, info = good(2)
    grid = probe.request(img, info)
    assert grid.header.frame_id == "base_link"
    cells = grid_cells(grid)
    rows, cols = np.nonzero(cells == MARK_CLASS)
    x_m, z_m = marked_cell_metres()
    centre = cell_centre_in_frame(grid, rows[0], cols[0])
    # base_link: x forward, y left, z up; the camera is 1.5 m up and 0.5 m ahead, so the ground is z = 0.
    assert centre == pytest.approx([xyz[0] + z_m, -x_m, 0.0])
    assert centre[1] > 0  # left


def test_compressed_input_works(setup):
    node, probe = setup({"image_transport": "compressed"})
    probe.wait_connected(compressed=True)
    t = stamp(300)
    grid = probe.request(compressed_msg(rgb_frame(), t), info_msg(K_TEST, (W, H), t))
    assert stamp_ns(grid.header.stamp) == stamp_ns(t)


def test_compressed_topic_follows_the_image_remap_like_image_transport(ros, models):
    ns = ros.namespace("remap")
    node = SkyEyeBevNode(namespace=ns, context=ros.context, cli_args=["--ros-args", "-r", "image:=/cam9/image_raw"],
                         parameter_overrides=[Parameter("model", value=models["known"])])
    try:
        assert node.compressed_topic() == "/cam9/image_raw/compressed"
    finally:
        node.destroy_node()
    node = SkyEyeBevNode(namespace=ns, context=ros.context,
                         cli_args=["--ros-args", "-r", "image/compressed:=/other/jpeg"])
    try:
        assert node.compressed_topic() == "/other/jpeg"
    finally:
        node.destroy_node()
    node = SkyEyeBevNode(namespace=ns, context=ros.context)
    try:
        assert node.compressed_topic() == f"{ns}/image/compressed"
    finally:
        node.destroy_node()


def test_image_is_resized_to_the_model_input_with_rescaled_intrinsics(setup, models):
    # The 'fx' model's confidence is fx/1000 of the intrinsics it is fed; threshold 0.5.
    node, probe = setup({"model": models["fx"], "confidence_threshold": 0.5})
    probe.wait_connected()
    K_big = make_K(800.0, 800.0, 63.5, 31.5)  # a 128x64 image: fed at 64x32, fx 400 -> confidence 0.4
    t = stamp(400)
    grid = probe.request(image_msg(rgb_frame(2 * W, 2 * H), t), info_msg(K_big, (2 * W, 2 * H), t))
    assert (grid_cells(grid) == -1).all()  # 0.4 < 0.5: the model saw fx = 400, not 800
    t = stamp(401)
    grid = probe.request(image_msg(rgb_frame(), t), info_msg(make_K(800.0, 800.0, 31.5, 15.5), (W, H), t))
    assert (grid_cells(grid) >= 0).sum() == grid.info.width * grid.info.height - 1  # 0.8 >= 0.5: known


def test_parameter_intrinsics_need_no_camera_info(setup):
    node, probe = setup({"intrinsics_source": "parameters", "fx": 40.0, "fy": 40.0, "cx": 31.5, "cy": 15.5})
    probe.wait_connected(info=False)
    t = stamp(500)
    grid = probe.request(image_msg(rgb_frame(), t))
    assert stamp_ns(grid.header.stamp) == stamp_ns(t)


def test_latest_sync_uses_the_newest_camera_info(setup):
    node, probe = setup({"info_sync": "latest"})
    probe.wait_connected()
    probe.pub_info.publish(info_msg(K_TEST, (W, H), stamp(600)))
    assert wait_until(lambda: len(node._cache) >= 1, 10.0)
    t = stamp(601, 123)  # no CameraInfo has this stamp
    assert stamp_ns(probe.request(image_msg(rgb_frame(), t)).header.stamp) == stamp_ns(t)


# ---- bad input: counted, logged, and the next good frame is answered ---------------------------
def _bad_then_good(node, probe, reason, bad_img, bad_info=None, i=0):
    before = node.stats.rejected[reason]
    end = time.monotonic() + 20.0
    while node.stats.rejected[reason] == before and time.monotonic() < end:
        probe.send(bad_img, bad_info)
        wait_until(lambda: node.stats.rejected[reason] > before, 1.0)
    assert node.stats.rejected[reason] > before, f"{reason} was not counted"
    assert reason in node.stats.last_rejection
    # The good frame is stamped just after the bad one: an older stamp would be dropped as out of order (stale).
    t = stamp(bad_img.header.stamp.sec, 500_000_000 + i)
    img, info = image_msg(rgb_frame(W, H, i), t), info_msg(K_TEST, (W, H), t)
    assert stamp_ns(probe.request(img, info).header.stamp) == stamp_ns(img.header.stamp)


def test_every_bad_input_is_rejected_counted_and_the_next_frame_served(setup):
    node, probe = setup({})
    probe.wait_connected()
    t = stamp(700)
    info = info_msg(K_TEST, (W, H), t)
    bayer = image_msg(rgb_frame()[..., 0], t, encoding="bayer_rggb8")
    _bad_then_good(node, probe, "image", bayer, info, 1)
    assert "bayer_rggb8" in node.stats.last_rejection
    short = image_msg(rgb_frame(), stamp(701))
    short.data = bytes(short.data)[: short.step * (H - 3)]
    _bad_then_good(node, probe, "image", short, info_msg(K_TEST, (W, H), stamp(701)), 2)
    assert "step*height" in node.stats.last_rejection
    img, inf = good(702, frame_id="")
    _bad_then_good(node, probe, "empty_frame_id", img, inf, 3)
    t = stamp(703)
    _bad_then_good(node, probe, "size_mismatch", image_msg(rgb_frame(W // 2, H // 2), t), info_msg(K_TEST, (W, H), t), 4)
    t = stamp(704)
    _bad_then_good(node, probe, "camera_info", image_msg(rgb_frame(), t), info_msg(np.zeros((3, 3)), (W, H), t), 5)
    assert "uncalibrated" in node.stats.last_rejection
    _bad_then_good(node, probe, "no_camera_info", image_msg(rgb_frame(), stamp(705)), None, 6)
    diag = probe.latest_diagnostics(lambda d: int(d["rejected_no_camera_info"]) >= 1 and int(d["frames_published"]) >= 6)
    for reason in ("image", "empty_frame_id", "size_mismatch", "camera_info", "no_camera_info"):
        assert int(diag[f"rejected_{reason}"]) >= 1, reason


def test_undecodable_jpeg_is_rejected_and_the_next_frame_served(setup):
    node, probe = setup({"image_transport": "compressed"})
    probe.wait_connected(compressed=True)
    t = stamp(800)
    bad = compressed_msg(rgb_frame(), t)
    bad.data = b"\xff\xd8\xff\xe0 this is not a jpeg"
    before = node.stats.rejected["image"]
    end = time.monotonic() + 20.0
    while node.stats.rejected["image"] == before and time.monotonic() < end:
        probe.send(bad, info_msg(K_TEST, (W, H), t))
        wait_until(lambda: node.stats.rejected["image"] > before, 1.0)
    assert node.stats.rejected["image"] > before and "decode" in node.stats.last_rejection
    t = stamp(801)
    assert stamp_ns(probe.request(compressed_msg(rgb_frame(), t), info_msg(K_TEST, (W, H), t)).header.stamp) == stamp_ns(t)


# ---- lifecycle and parameters -----------------------------------------------------------------
def test_deactivate_stops_serving_and_activate_resumes(setup):
    node, probe = setup({})
    probe.wait_connected()
    img, info = good(900)
    probe.request(img, info)
    assert node.trigger_deactivate() == TransitionCallbackReturn.SUCCESS
    assert wait_until(lambda: probe.pub_image.get_subscription_count() == 0, 10.0)
    assert node.trigger_cleanup() == TransitionCallbackReturn.SUCCESS
    assert node.trigger_configure() == TransitionCallbackReturn.SUCCESS
    assert node.trigger_activate() == TransitionCallbackReturn.SUCCESS
    probe.wait_connected()
    img, info = good(901)
    assert stamp_ns(probe.request(img, info).header.stamp) == stamp_ns(img.header.stamp)


def test_harness_executor_survives_an_exception_of_one_spin(setup, ros, monkeypatch):
    """The flake of session 12: an executor error (InvalidHandle of an entity destroyed by a transition called
    from the test thread) ended the spin thread silently and the next request timed out."""
    from rclpy.exceptions import InvalidHandle

    node, probe = setup({})
    real, raised = ros.executor.spin_once, []

    def once(*args, **kwargs):
        if not raised:
            raised.append(1)
            raise InvalidHandle("destroyed while the executor was dispatching")
        return real(*args, **kwargs)

    before = len(ros.spin_errors)
    monkeypatch.setattr(ros.executor, "spin_once", once)
    assert wait_until(lambda: len(ros.spin_errors) > before, 10.0)
    assert "InvalidHandle" in ros.spin_errors[-1] and ros._thread.is_alive()
    probe.wait_connected()
    img, info = good(950)
    assert stamp_ns(probe.request(img, info).header.stamp) == stamp_ns(img.header.stamp)


def test_missing_or_foreign_model_refuses_to_configure(setup, models, capfd):
    for model, words in (("/nonexistent/model.onnx", "file not found"), (models["plain_onnx"], "not a SkyEye export")):
        node, _ = setup({"model": model}, start=False)
        assert node.trigger_configure() == TransitionCallbackReturn.FAILURE
        assert node._state_machine.current_state[1] == "unconfigured"
        assert not node.start()
        assert words in capfd.readouterr().err
    node, _ = setup({"class_costs": [0, 100]}, start=False)
    assert node.trigger_configure() == TransitionCallbackReturn.FAILURE
    assert "class_costs" in capfd.readouterr().err


def test_invalid_parameter_sets_are_refused_with_a_reason(setup):
    node, _ = setup({}, start=False)
    result = node.set_parameters([Parameter("image_transport", value="theora")])[0]
    assert not result.successful and "image_transport" in result.reason
    assert not node.set_parameters([Parameter("confidence_threshold", value=2.0)])[0].successful
    assert node.set_parameters([Parameter("confidence_threshold", value=0.3)])[0].successful


def test_wrongly_typed_start_up_parameter_is_a_one_line_error(ros):
    with pytest.raises(InputError, match="camera_height"):
        SkyEyeBevNode(namespace=ros.namespace("badtype"), context=ros.context,
                      parameter_overrides=[Parameter("camera_height", value=1)])


def test_runs_on_the_jazzy_rclpy_wheels():
    from importlib.metadata import version

    assert version("ros-rclpy").startswith("7.1.")  # the Jazzy line (ros-conventions.md section 0)
